"""
MJ-OPD tuning: one GA per joint, from the end effector to the base.

:class:`SequentialTuning` is backend-neutral: it asks for rollouts (full gain
vectors for both joints) and is told their records, so the in-process
backend (:func:`tune_inprocess`) and the node-graph tuner drive the very same
object and get the very same gains and history.

Phases: with ``normalization='reference'`` one reference rollout with the
initial gains comes first (its raw terms normalize every later cost); then a
GA for each joint in ``joint_order`` (default joint2, then joint1). While one
joint is tuned, the other uses its tuned gains if it has them, else its
initial gains; a candidate's cost uses that joint's terms only.
"""

from dataclasses import dataclass, field

from mjopd_ros.core.bounds import bound_hits, fixed_bounds, HIT_TOLERANCE, SearchBounds
from mjopd_ros.core.ga import GeneticSolver
from mjopd_ros.core.gains import preset
from mjopd_ros.core.objective import Objective, Weights
from mjopd_ros.core.robot import JOINT_NAMES
from mjopd_ros.core.rollout import simulate
import numpy as np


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
        for name in joints:
            GeneticSolver(None, self.joint_bounds(name), population=self.population,
                          generations=self.generations,
                          crossover_probability=self.crossover_probability,
                          mutation_probability=self.mutation_probability, sigma=self.sigma,
                          elitism=self.elitism, rng=0)

    def joint_bounds(self, joint):
        """Return ``(kp_interval, kd_interval)`` searched for a joint (name or index)."""
        if self.bounds is None:
            return self.kp_bounds, self.kd_bounds
        return self.bounds.for_joint(joint)

    def search_bounds(self):
        """Return the :class:`SearchBounds` of every joint (``kp_bounds``/``kd_bounds`` box)."""
        if self.bounds is None:
            return fixed_bounds(self.kp_bounds, self.kd_bounds, joints=self.joints)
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

    """

    kind: str
    joint: str
    generation: int
    index: int
    kp: tuple
    kd: tuple


@dataclass(frozen=True)
class CandidateResult:
    """A candidate and its :class:`~mjopd_ros.core.objective.Evaluation`."""

    candidate: Candidate
    evaluation: object


class SequentialTuning:
    """
    Drive the per-joint GAs with ask / tell.

    Parameters
    ----------
    settings : TuningSettings
        What to run.

    """

    def __init__(self, settings=None):
        self.settings = TuningSettings() if settings is None else settings
        s = self.settings
        self.rng = np.random.default_rng(s.seed)
        self.objective = None if s.normalization == 'reference' else Objective(
            s.weights, 'none')
        self.reference_terms = None
        self.joint_index = 0
        self.tuned = {}
        self.results = {}
        self.solver = None
        self._pending = None
        if self.objective is not None:
            self._new_solver()

    # -- state ----------------------------------------------------------------------------
    @property
    def phase(self):
        """Return the phase: 'reference', 'ga' or 'done'."""
        if self.objective is None:
            return 'reference'
        if self.joint_index >= len(self.settings.joint_order):
            return 'done'
        return 'ga'

    @property
    def done(self):
        """Return True when every joint is tuned."""
        return self.phase == 'done'

    @property
    def current_joint(self):
        """Return the joint being tuned (None before and after the GAs)."""
        return self.settings.joint_order[self.joint_index] if self.phase == 'ga' else None

    def _new_solver(self):
        s = self.settings
        self.solver = GeneticSolver(
            None, s.joint_bounds(self.current_joint), population=s.population,
            generations=s.generations, crossover_probability=s.crossover_probability,
            mutation_probability=s.mutation_probability, sigma=s.sigma, elitism=s.elitism,
            rng=self.rng)

    def gains(self):
        """Return the current ``(kp, kd)`` vectors: tuned where tuned, initial elsewhere."""
        kp = list(self.settings.initial_kp)
        kd = list(self.settings.initial_kd)
        for name, (p, d) in self.tuned.items():
            j = self.settings.joints.index(name)
            kp[j], kd[j] = p, d
        return tuple(float(v) for v in kp), tuple(float(v) for v in kd)

    # -- ask / tell -----------------------------------------------------------------------
    def ask(self):
        """Return the list of :class:`Candidate` rollouts needed next."""
        if self.done:
            raise StopIteration('tuning is done')
        if self._pending is not None:
            return list(self._pending)
        kp0, kd0 = self.gains()
        if self.phase == 'reference':
            self._pending = [Candidate('reference', None, 0, 0, kp0, kd0)]
            return list(self._pending)
        joint = self.current_joint
        j = self.settings.joints.index(joint)
        generation = self.solver.generation + 1
        batch = []
        for i, (p, d) in enumerate(self.solver.ask()):
            kp = list(kp0)
            kd = list(kd0)
            kp[j], kd[j] = float(p), float(d)
            batch.append(Candidate('candidate', joint, generation, i, tuple(kp), tuple(kd)))
        self._pending = batch
        return list(batch)

    def tell(self, records):
        """
        Give the records of the last :meth:`ask` (same order); return CandidateResults.

        Parameters
        ----------
        records : sequence of RolloutRecord
            One per candidate.

        """
        if self._pending is None:
            raise RuntimeError('tell() called without ask()')
        batch = self._pending
        if len(records) != len(batch):
            raise ValueError(f'expected {len(batch)} records, got {len(records)}')
        self._pending = None
        if self.phase == 'reference':
            self.objective = Objective.from_reference_record(records[0], self.settings.weights)
            self.reference_terms = {k: v.tolist() for k, v in self.objective.reference.items()}
            self._new_solver()
            return [CandidateResult(batch[0], self.objective.evaluate(records[0], 0))]
        j = self.settings.joints.index(self.current_joint)
        results = [CandidateResult(c, self.objective.evaluate(r, j))
                   for c, r in zip(batch, records)]
        self.solver.tell([r.evaluation.cost for r in results])
        if self.solver.done:
            result = self.solver.result()
            self.results[self.current_joint] = result
            self.tuned[self.current_joint] = (float(result.x[0]), float(result.x[1]))
            self.joint_index += 1
            if not self.done:
                self._new_solver()
        return results

    # -- summary --------------------------------------------------------------------------
    @property
    def evaluations(self):
        """Return the GA cost evaluations so far (the reference rollout not included)."""
        total = sum(r.nfev for r in self.results.values())
        if self.solver is not None and self.current_joint not in self.results \
                and self.phase == 'ga':
            total += self.solver.nfev
        return total

    def summary(self):
        """Return the JSON-ready ``{'gains', 'history', 'evaluations', 'at_bound'}`` of the run."""
        kp, kd = self.gains()
        return {
            'gains': {name: {'p': kp[j], 'd': kd[j]}
                      for j, name in enumerate(self.settings.joints)},
            'history': {name: list(self.results[name].history)
                        for name in self.settings.joint_order if name in self.results},
            'evaluations': self.evaluations,
            'at_bound': self.at_bound(),
        }

    def at_bound(self, tolerance=HIT_TOLERANCE):
        """Return the tuned gains at an edge of their interval (:func:`bound_hits`)."""
        gains = {name: {'p': p, 'd': d} for name, (p, d) in self.tuned.items()}
        return bound_hits(gains, self.settings.search_bounds(), tolerance)

    def state(self):
        """Return a JSON-serializable checkpoint (between generations)."""
        if self._pending is not None:
            raise RuntimeError('cannot checkpoint between ask() and tell()')
        return {
            'reference_terms': self.reference_terms,
            'joint_index': self.joint_index,
            'tuned': {k: list(v) for k, v in self.tuned.items()},
            'results': {k: {'x': list(map(float, r.x)), 'fun': r.fun, 'history': r.history,
                            'mean_history': r.mean_history,
                            'best_x_history': r.best_x_history, 'nfev': r.nfev,
                            'nit': r.nit, 'success': r.success, 'message': r.message}
                        for k, r in self.results.items()},
            'solver': None if self.solver is None or self.done else self.solver.state(),
            'rng': self.rng.bit_generator.state,
        }

    def restore(self, state):
        """Continue from a :meth:`state` checkpoint made with the same settings."""
        from mjopd_ros.core.ga import GAResult
        self._pending = None
        self.solver = None
        self.rng = np.random.default_rng(self.settings.seed)
        self.rng.bit_generator.state = state['rng']
        self.reference_terms = state['reference_terms']
        if self.settings.normalization == 'reference':
            self.objective = None if self.reference_terms is None else Objective(
                self.settings.weights, 'reference', self.reference_terms)
        self.joint_index = int(state['joint_index'])
        self.tuned = {k: tuple(v) for k, v in state['tuned'].items()}
        self.results = {k: GAResult(x=np.asarray(v['x']), fun=v['fun'], history=v['history'],
                                    mean_history=v['mean_history'],
                                    best_x_history=v['best_x_history'], nfev=v['nfev'],
                                    nit=v['nit'], success=v['success'], message=v['message'])
                        for k, v in state['results'].items()}
        if state['solver'] is not None:
            self._new_solver()
            self.solver.restore(state['solver'])
        return self


def tune_inprocess(task, settings=None, *, callback=None):
    """
    Run the whole tuning with in-process rollouts.

    Parameters
    ----------
    task : Task
        The tracking task.
    settings : TuningSettings or None
        What to run.
    callback : callable or None
        Called with the list of CandidateResults after every batch.

    Returns
    -------
    SequentialTuning
        The finished tuning (``summary()`` gives gains, history, evaluations).

    """
    tuning = SequentialTuning(settings)
    while not tuning.done:
        batch = tuning.ask()
        records = [simulate(task, c.kp, c.kd) for c in batch]
        results = tuning.tell(records)
        if callback is not None:
            callback(tuning, results)
    return tuning
