"""
Settings of an MJ-OPD tuning run and the rollouts it asks for.

:class:`TuningSettings` holds the GA, the search intervals, the objective, the
initial gains, the controller (``pd`` or ``pid``, docs/design.md section 9) and the
robust objective (section 8); :class:`Candidate` is one rollout the tuning wants.
"""

from dataclasses import dataclass, field

from mjopd_ros.core.bounds import fixed_bounds, FIXED_KI, SearchBounds
from mjopd_ros.core.ga import GeneticSolver
from mjopd_ros.core.gains import preset
from mjopd_ros.core.objective import Objective, Weights
from mjopd_ros.core.paper import JOINT_NAMES
from mjopd_ros.core.robust import AGGREGATES, MAX_SAMPLES
import numpy as np

CONTROLLERS = ('pd', 'pid')


@dataclass(frozen=True)
class TuningSettings:
    """
    Settings of an MJ-OPD tuning run (defaults: the paper's Section IV and V).

    Attributes
    ----------
    joint_order : tuple of str or None
        Joints in tuning order (None: from the tip to the base, the paper's order).
    population, generations : int
        M and N of the GA.
    crossover_probability, mutation_probability, sigma : float
        pc, pm and the mutation standard deviation (gene space).
    elitism : bool
        Keep the best individual.
    seed : int
        Seed of the numpy Generator shared by the GAs in sequence.
    kp_bounds, kd_bounds : tuple of float
        Search box of each joint's (Kp, Kd), used when ``bounds`` is None.
    bounds : SearchBounds or None
        Per-joint search intervals (:mod:`mjopd_ros.core.bounds`); they
        replace ``kp_bounds`` and ``kd_bounds``.
    weights : Weights
        alpha, beta, gamma, delta of Eq. 14.
    normalization : str
        'reference' or 'none'.
    initial_kp, initial_kd : tuple of float or None
        Initial gains per joint in chain order (default: the paper's ZN-PD preset,
        for the paper arm only; another robot must give them).
    joints : tuple of str
        The robot's joints in chain order, base to tip (default the paper arm's).
    controller : str
        'pd' (the paper's chromosome [Kp, Kd]) or 'pid' ([Kp, Ki, Kd], docs/design.md
        section 9; ``bounds`` then needs Ki intervals, default the fixed box's
        :data:`~mjopd_ros.core.bounds.FIXED_KI`).
    initial_ki : tuple of float or None
        Initial integral gains of ``pid`` (default zeros).
    i_clamp : tuple of float or None
        ``pid``: each joint's integral clamp is ``[-i_clamp, i_clamp]`` (N m; the
        CLI gives the joint's torque limit); required with ``pid``.
    robust_samples : int
        S, the sampled plants of the robust objective (0: the nominal plant).
    robust_aggregate : str
        'mean', 'cvar' or 'worst' (:mod:`mjopd_ros.core.robust`).
    robust_seed : int
        Seed of the sampled plants.
    seed_initial : bool
        Put the initial gains into the first population of every joint's GA.

    """

    joint_order: tuple = None
    population: int = 20
    generations: int = 15
    crossover_probability: float = 0.8
    mutation_probability: float = 0.1
    sigma: float = 0.1
    elitism: bool = True
    seed: int = 0
    kp_bounds: tuple = (0.0, 1e4)
    kd_bounds: tuple = (0.0, 1e3)
    bounds: SearchBounds = None
    weights: Weights = field(default_factory=Weights)
    normalization: str = 'reference'
    initial_kp: tuple = None
    initial_kd: tuple = None
    joints: tuple = JOINT_NAMES
    controller: str = 'pd'
    initial_ki: tuple = None
    i_clamp: tuple = None
    robust_samples: int = 0
    robust_aggregate: str = 'cvar'
    robust_seed: int = 0
    seed_initial: bool = False

    def __post_init__(self):
        """Validate what the GA and objective do not validate themselves."""
        joints = tuple(self.joints)
        object.__setattr__(self, 'joints', joints)
        if len(set(joints)) != len(joints) or not joints:
            raise ValueError(f'joints must be distinct names, got {list(joints)}')
        if self.joint_order is None:
            object.__setattr__(self, 'joint_order', joints[::-1])
        object.__setattr__(self, 'joint_order', tuple(self.joint_order))
        if sorted(self.joint_order) != sorted(joints) \
                or len(set(self.joint_order)) != len(self.joint_order):
            raise ValueError(f'joint_order must name each of {list(joints)} once, '
                             f'got {list(self.joint_order)}')
        n = len(joints)
        for name, default in zip(('initial_kp', 'initial_kd'), preset('zn-pd-paper')):
            values = getattr(self, name)
            if values is None:
                if joints != JOINT_NAMES:
                    raise ValueError(f"{name} is needed: the paper's gains are for its arm "
                                     f'(joint1, joint2), not for {", ".join(joints)}')
                values = default
            values = tuple(float(v) for v in values)
            object.__setattr__(self, name, values)
            if len(values) != n or not all(np.isfinite(v) and v >= 0 for v in values):
                raise ValueError(f'{name} needs {n} finite values >= 0, got {list(values)}')
        Objective(self.weights, self.normalization,
                  {t: [1.0] * n for t in 'E J T dT'.split()})
        if self.bounds is not None and not isinstance(self.bounds, SearchBounds):
            raise ValueError(f'bounds must be a SearchBounds or None, got '
                             f'{type(self.bounds).__name__}')
        if self.bounds is not None and tuple(self.bounds.joints) != joints:
            raise ValueError(f'bounds are for joints {list(self.bounds.joints)}, the robot '
                             f'has {list(joints)}')
        self._check_controller(n)
        self._check_robust()
        for name in joints:
            GeneticSolver(None, self.joint_bounds(name), population=self.population,
                          generations=self.generations,
                          crossover_probability=self.crossover_probability,
                          mutation_probability=self.mutation_probability, sigma=self.sigma,
                          elitism=self.elitism, rng=0)

    def _check_controller(self, n):
        if self.controller not in CONTROLLERS:
            raise ValueError(f'controller must be one of {", ".join(CONTROLLERS)}, got '
                             f'{self.controller!r}')
        ki = (0.0,) * n if self.initial_ki is None else tuple(float(v) for v in self.initial_ki)
        object.__setattr__(self, 'initial_ki', ki)
        if len(ki) != n or not all(np.isfinite(v) and v >= 0 for v in ki):
            raise ValueError(f'initial_ki needs {n} finite values >= 0, got {list(ki)}')
        if self.controller == 'pid':
            clamp = self.i_clamp
            if clamp is None or len(clamp) != n \
                    or not all(np.isfinite(v) and v >= 0 for v in clamp):
                raise ValueError(f'i_clamp needs {n} finite values >= 0 (the integral clamps, '
                                 f'N m), got {clamp!r}')
            object.__setattr__(self, 'i_clamp', tuple(float(v) for v in clamp))
            if self.bounds is not None and self.bounds.ki is None:
                raise ValueError('PID tuning needs Ki intervals in bounds')

    def _check_robust(self):
        s = self.robust_samples
        if isinstance(s, bool) or not isinstance(s, (int, np.integer)) \
                or not 0 <= s <= MAX_SAMPLES:
            raise ValueError(f'robust_samples must be an integer from 0 to {MAX_SAMPLES}, '
                             f'got {s!r}')
        if self.robust_aggregate not in AGGREGATES:
            raise ValueError(f'robust_aggregate must be one of {", ".join(AGGREGATES)}, got '
                             f'{self.robust_aggregate!r}')
        if isinstance(self.robust_seed, bool) or not isinstance(self.robust_seed, int) \
                or not 0 <= self.robust_seed < 2 ** 32:
            raise ValueError(f'robust_seed must be an integer from 0 to 2^32 - 1, got '
                             f'{self.robust_seed!r}')

    @property
    def pid(self):
        """Return True when the chromosome is [Kp, Ki, Kd]."""
        return self.controller == 'pid'

    def joint_bounds(self, joint):
        """Return the intervals searched for a joint (name or index), in chromosome order."""
        return self.search_bounds().gene_bounds(joint, self.controller)

    def search_bounds(self):
        """Return the :class:`SearchBounds` of every joint (``kp_bounds``/``kd_bounds`` box)."""
        if self.bounds is None:
            return fixed_bounds(self.kp_bounds, self.kd_bounds, joints=self.joints,
                                ki_bounds=FIXED_KI if self.pid else None)
        return self.bounds


@dataclass(frozen=True)
class Candidate:
    """
    One rollout the tuning wants: full gain vectors and what it is for.

    Attributes
    ----------
    kind : str
        'reference' or 'candidate'.
    joint : str or None
        The joint being tuned.
    generation : int
        1-based GA generation (0 for the reference).
    index : int
        Position in this batch.
    kp, kd : tuple of float
        Gains of every joint, in chain order.
    ki : tuple of float or None
        Integral gains (PID tuning; None: PD).
    sample : int or None
        The sampled plant of the robust objective this rollout runs on (None: nominal).

    """

    kind: str
    joint: str
    generation: int
    index: int
    kp: tuple
    kd: tuple
    ki: tuple = None
    sample: int = None


@dataclass(frozen=True)
class CandidateResult:
    """A candidate and its :class:`~mjopd_ros.core.objective.Evaluation`."""

    candidate: Candidate
    evaluation: object
