"""
The robust objective (docs/design.md section 8): sampled plants and the aggregates.

A run draws its S plants once from ``robust_seed`` (the same plants for every
candidate): per plant, with ``rng = numpy.random.default_rng(robust_seed)`` and in
this order for each of the S plants, a payload ``rng.uniform(0, payload)`` (kg, a
point mass at the tool point; the robot's rated payload, 0 for the paper arm),
viscous scales ``rng.uniform(0.5, 1.5, n)`` and Coulomb scales
``rng.uniform(0.5, 1.5, n)`` per joint, and a sensing noise seed
``int(rng.integers(0, 2**63 - 1))``. A candidate's robust cost aggregates its Eq. 14
cost over the plants: ``mean``, ``cvar`` (the mean of the worst ceil(20 %) of the S
costs, at least one) or ``worst``. A diverged rollout's cost is infinite, and so is
every aggregate that includes it.
"""

from dataclasses import dataclass, replace
import math

import numpy as np

AGGREGATES = ('mean', 'cvar', 'worst')
CVAR_FRACTION = 0.2
"""The fraction of worst costs that ``cvar`` averages."""
FRICTION_SCALE = (0.5, 1.5)
"""The range of the per-joint friction scale factors."""
MAX_SAMPLES = 256
"""The most sampled plants of a robust run."""


@dataclass(frozen=True)
class PlantSample:
    """
    One sampled plant.

    Attributes
    ----------
    payload_kg : float
        Point mass at the tool point (kg).
    viscous_scale, coulomb_scale : tuple of float
        Per-joint factors of the viscous and Coulomb friction.
    seed : int
        The sensing noise seed of its rollouts.

    """

    payload_kg: float
    viscous_scale: tuple
    coulomb_scale: tuple
    seed: int

    def as_dict(self):
        """Return the sample as a JSON-ready dict."""
        return {'payload_kg': self.payload_kg, 'viscous_scale': list(self.viscous_scale),
                'coulomb_scale': list(self.coulomb_scale), 'seed': self.seed}


def sample_plants(robot, count, seed):
    """Return ``count`` :class:`PlantSample` drawn from ``seed`` (see the module text)."""
    if isinstance(count, bool) or not isinstance(count, (int, np.integer)) \
            or not 0 <= count <= MAX_SAMPLES:
        raise ValueError(f'robust samples must be an integer from 0 to {MAX_SAMPLES}, '
                         f'got {count!r}')
    rng = np.random.default_rng(seed)
    n = len(robot.joints)
    payload = float(robot.payload_kg)
    samples = []
    for _ in range(int(count)):
        mass = float(rng.uniform(0.0, payload))
        viscous = tuple(float(v) for v in rng.uniform(*FRICTION_SCALE, n))
        coulomb = tuple(float(v) for v in rng.uniform(*FRICTION_SCALE, n))
        samples.append(PlantSample(mass, viscous, coulomb, int(rng.integers(0, 2 ** 63 - 1))))
    return samples


def sampled_robot(robot, sample):
    """Return ``robot`` with the sample's payload and friction scales."""
    return robot.with_payload(sample.payload_kg).with_friction_scale(
        sample.viscous_scale, sample.coulomb_scale)


def sampled_task(task, sample):
    """Return ``task`` on the sampled plant, with the sample's noise seed."""
    return replace(task, robot=sampled_robot(task.robot, sample), seed=sample.seed)


def aggregate(costs, how):
    """
    Aggregate one candidate's costs: ``how`` is 'mean', 'cvar' or 'worst'.

    ``cvar`` is the mean of the worst ``max(1, ceil(0.2 S))`` costs.
    """
    if how not in AGGREGATES:
        raise ValueError(f'robust aggregate must be one of {", ".join(AGGREGATES)}, '
                         f'got {how!r}')
    costs = np.asarray(costs, dtype=float)
    if costs.size == 0:
        raise ValueError('an aggregate needs at least one cost')
    if not np.all(np.isfinite(costs)):
        return math.inf
    if how == 'mean':
        return float(np.mean(costs))
    if how == 'worst':
        return float(np.max(costs))
    count = max(1, math.ceil(CVAR_FRACTION * costs.size))
    return float(np.mean(np.sort(costs)[-count:]))
