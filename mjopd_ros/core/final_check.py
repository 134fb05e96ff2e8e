"""
The final check of a tuned set (docs/design.md section 10): all joints together.

After the last joint's GA the whole task runs with every tuned gain on the nominal
plant and on sampled plants (section 8's draw: :data:`CHECK_PLANTS` of them unless the
run had its own robust samples). Per joint the result has the Eq. 14 cost (normalized
by the reference gains' rollout on the same plant), the stability margins, and whether
the torque saturated or chattered:

- **saturated**: the fraction of samples with the torque at its limit
  (``|tau_k| >= (1 - 1e-9) limit``);
- **chatter** (a loop past its stability limit, bang-bang at the torque limit instead
  of diverging): at its limit on at least :data:`CHATTER_AT_LIMIT` (5 %) of the samples
  and changing sign (``tau_k tau_{k-1} < 0``) on at least :data:`CHATTER_FLIPS` (10 %)
  of the steps. The one definition of both (``mjopd robustness`` counts with it too).

The check passes when the nominal rollout completes and every joint's margins meet the
constraint; a set that fails it is never written as a gains file.
"""

from dataclasses import dataclass, replace

from mjopd_ros.core.hardware_profile import profile_dict
from mjopd_ros.core.objective import Objective
from mjopd_ros.core.robust import sample_plants, sampled_task
from mjopd_ros.core.rollout import simulate
import numpy as np

CHECK_PLANTS = 16
"""Sampled plants of the final check when the run had no robust samples."""
AT_LIMIT = 1.0 - 1e-9
"""A torque at or above this fraction of its limit is at the limit."""
CHATTER_AT_LIMIT = 0.05
"""Fraction of samples with the torque at its limit, for chatter (and a saturated joint)."""
CHATTER_FLIPS = 0.10
"""Fraction of steps where the torque changes sign, for chatter."""


def at_limit_fraction(tau, limits):
    """Return per joint the fraction of samples of ``tau`` (K, n) at the torque limit."""
    tau = np.atleast_2d(np.asarray(tau, dtype=float))
    limits = np.asarray(limits, dtype=float)
    if tau.shape[0] == 0:
        return np.zeros(limits.size)
    return np.mean(np.abs(tau) >= AT_LIMIT * limits, axis=0)


def torque_flags(tau, limits):
    """
    Return ``(at-limit fraction, chatter)`` per joint of a torque record (module text).

    Parameters
    ----------
    tau : numpy.ndarray
        (K, n) applied torques.
    limits : sequence of float
        The torque limit of each joint.

    """
    tau = np.atleast_2d(np.asarray(tau, dtype=float))
    fraction = at_limit_fraction(tau, limits)
    if tau.shape[0] < 2:
        return fraction, [False] * fraction.size
    flips = np.mean(tau[1:] * tau[:-1] < 0, axis=0)
    return fraction, [bool(a >= CHATTER_AT_LIMIT and f >= CHATTER_FLIPS)
                      for a, f in zip(fraction, flips)]


@dataclass(frozen=True)
class GainSet:
    """
    Gain vectors of every joint in chain order (``ki`` None: PD).

    Attributes
    ----------
    kp, kd : tuple of float
        Proportional and derivative gains.
    ki : tuple of float or None
        Integral gains (PID).
    i_clamp_min, i_clamp_max : tuple of float or None
        The integral clamps (N m).

    """

    kp: tuple
    kd: tuple
    ki: tuple = None
    i_clamp_min: tuple = None
    i_clamp_max: tuple = None

    @classmethod
    def from_dict(cls, gains, joints):
        """Return the set of a ``{joint: {p, d[, i, i_clamp_min, i_clamp_max]}}`` dict."""
        rows = [gains[j] for j in joints]
        pid = all('i' in r for r in rows)
        pick = (lambda key: tuple(float(r[key]) for r in rows))  # noqa: E731
        if not pid:
            return cls(pick('p'), pick('d'))
        return cls(pick('p'), pick('d'), pick('i'), pick('i_clamp_min'), pick('i_clamp_max'))

    def simulate(self, task):
        """Run the task with these gains."""
        if self.ki is None:
            return simulate(task, self.kp, self.kd)
        return simulate(task, self.kp, self.kd, self.ki, self.i_clamp_min, self.i_clamp_max)


def _joint_costs(objective, record, joints):
    return {name: float(objective.evaluate(record, j).cost) for j, name in enumerate(joints)}


def _plant_summary(task, gains, reference, weights, plants):
    """Return the sampled plants' rollouts summarized (counts and per-joint costs)."""
    limits = task.robot.torque_limits
    costs, diverged, chatter = [], 0, 0
    for plant in plants:
        sampled = sampled_task(task, plant)
        objective = Objective.from_reference_record(reference.simulate(sampled), weights)
        record = gains.simulate(sampled)
        diverged += int(record.diverged)
        chatter += int(any(torque_flags(record.tau, limits)[1]))
        costs.append(_joint_costs(objective, record, task.joints))
    finite = [c for c in costs if all(np.isfinite(v) for v in c.values())]
    cost = {name: None if not finite else {'mean': float(np.mean([c[name] for c in finite])),
                                           'worst': float(np.max([c[name] for c in finite]))}
            for name in task.joints}  # Over the plants that completed (JSON has no inf).
    return {'count': len(plants), 'diverged': diverged, 'chatter': chatter, 'cost': cost}


def final_check(task, gains, reference, *, weights=None, margins=None, feasible=None,
                together=None, plants=CHECK_PLANTS, seed=0):
    """
    Run the final check of ``gains`` (a :class:`GainSet`) against ``reference``'s.

    Parameters
    ----------
    task : Task
        The nominal task and plant.
    gains, reference : GainSet
        The tuned set and the reference gains (the costs' normalization).
    weights : Weights or None
        Eq. 14's weights (default the paper's).
    margins : dict or None
        ``{joint: {'pm_deg', 'gm_db', 'crossover_hz', 'stable', ...}}`` of the set.
    feasible : dict or None
        ``{joint: bool}``: whether each joint's margins meet the constraint.
    together : tuple or None
        ``(stable, spectral radius)`` of all joints together
        (:meth:`~mjopd_ros.core.constraint.MarginConstraint.check_set`).
    plants : int
        Sampled plants (section 8's draw from ``seed``).
    seed : int
        The seed of the sampled plants' draw.

    Returns
    -------
    dict
        ``{status, cost, reference_cost, margins, together, diverged, chatter, saturated,
        plants, failed_joints, reasons}`` (JSON-ready).

    """
    record = gains.simulate(task)
    reference_record = reference.simulate(task)
    objective = Objective.from_reference_record(reference_record, weights)
    saturated, chatter = torque_flags(record.tau, task.robot.torque_limits)
    joints = task.joints
    failed = sorted({*([] if feasible is None else [j for j in joints if not feasible[j]])},
                    key=joints.index)
    reasons = []
    if record.diverged:
        reasons.append(f'the whole task diverged at sample {record.q.shape[0]}')
        failed = list(joints)
    if together is not None and not together[0]:
        reasons.append(f'all joints together are not stable (spectral radius '
                       f'{together[1]:.4f})')
        failed = list(joints)
    if feasible is not None and any(not feasible[j] for j in joints):
        reasons.append('margins below the constraint: '
                       + ', '.join(j for j in joints if not feasible[j]))
    return {
        'status': 'failed' if reasons else 'passed',
        'cost': _joint_costs(objective, record, joints),
        'reference_cost': _joint_costs(objective, reference_record, joints),
        'margins': margins,
        'together': None if together is None else {
            'stable': bool(together[0]), 'spectral_radius': float(together[1])},
        'diverged': bool(record.diverged),
        'chatter': [j for j, c in zip(joints, chatter) if c],
        'saturated': {j: float(f) for j, f in zip(joints, saturated)},
        'plants': _plant_summary(task, gains, reference, weights,
                                 sample_plants(task.robot, plants, seed)),
        'failed_joints': failed,
        'reasons': reasons,
    }


def gain_set(settings, kp, kd, ki=None):
    """Return the :class:`GainSet` of gain vectors under ``settings`` (PID clamps)."""
    if not settings.pid:
        return GainSet(tuple(kp), tuple(kd))
    clamp = tuple(float(c) for c in settings.i_clamp)
    return GainSet(tuple(kp), tuple(kd), tuple(ki), tuple(-c for c in clamp), clamp)


def tuning_check(task, tuning, constraint, reference):
    """Return the final check of a finished tuning against the ``reference`` GainSet."""
    s = tuning.settings
    kp, ki, kd = tuning.pid_gains()
    margins = feasible = together = None
    if constraint is not None:
        together = constraint.check_set(kp, kd, ki if s.pid else None)[::2]
        checked = {name: constraint.check(name, kp[j], kd[j], ki[j] if s.pid else 0.0)
                   for j, name in enumerate(task.joints)}
        margins = {name: c[2].as_dict() for name, c in checked.items()}
        feasible = {name: c[0] for name, c in checked.items()}
    plants = s.robust_samples or 16
    return final_check(task, gain_set(s, kp, kd, ki), reference, weights=s.weights,
                       margins=margins, feasible=feasible, together=together, plants=plants,
                       seed=s.robust_seed)


def next_sweep(settings, tuning):
    """Return the settings of the next sweep: its initial gains the last sweep's."""
    kp, ki, kd = tuning.pid_gains()
    extra = {'initial_ki': ki} if settings.pid else {}
    return replace(settings, initial_kp=kp, initial_kd=kd, **extra)


def final_fields(summary, check, task, reference=None, sweeps=1):
    """Add ``final``, ``profile``, ``task``, ``reference``, ``sweeps``, the final ``improved``."""
    summary['final'] = check
    summary['profile'] = profile_dict(task)
    summary['task'] = {'start': [float(v) for v in task.start],
                       'goal': [float(v) for v in task.goal], 'duration': float(task.duration)}
    summary['sweeps'] = sweeps
    if reference is not None:
        summary['reference'] = reference.as_dict()
    summary['improved'] = {j: bool(check['cost'][j] < check['reference_cost'][j])
                           for j in task.joints}
    return summary
