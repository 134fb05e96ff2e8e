"""
MJ-OPD tuning: one GA per joint, from the end effector to the base.

:class:`SequentialTuning` is backend-neutral: it asks for rollouts (full gain
vectors for both joints) and is told their records, so the in-process
backend (:func:`tune_inprocess`) and the node-graph tuner drive the very same
object and get the very same gains and history.

Phases: with ``normalization='reference'`` one reference rollout with the
initial gains comes first (its raw terms normalize every later cost); then a
GA for each joint in ``joint_order`` (default from the tip to the base: joint2,
then joint1). While one joint is tuned, the others use their tuned gains if they
have them, else their initial gains; a candidate's cost uses that joint's terms
only. With ``controller='pid'`` the chromosome is [Kp, Ki, Kd] (docs/design.md section
9). With ``robust_samples`` S > 0 every rollout asked for is asked once per sampled
plant (``Candidate.sample``; the reference too, one per plant, each normalizing its
own plant's costs) and a candidate's cost is the aggregate of its S costs
(:mod:`mjopd_ros.core.robust`).

With a margin ``constraint`` (:class:`~mjopd_ros.core.constraint.MarginConstraint`,
docs/design.md section 10) a candidate whose joint loops are unstable or miss the
margins ranks below every feasible one (:func:`~mjopd_ros.core.constraint.penalized`;
the records and the history keep Eq. 14's cost of what was asked); a joint whose GA
ends infeasible, or no better than the initial gains, keeps its initial gains
(``kept_reference``), and the summary has each joint's ``margins`` and the margin
among ``at_bound`` when the constraint is the active one.
"""

from mjopd_ros.core.bounds import bound_hits, HIT_TOLERANCE
from mjopd_ros.core.constraint import penalized
from mjopd_ros.core.ga import GeneticSolver
from mjopd_ros.core.objective import Evaluation, Objective
from mjopd_ros.core.parallel import RolloutPool
from mjopd_ros.core.robust import aggregate, sample_plants, sampled_task
from mjopd_ros.core.rollout import simulate
from mjopd_ros.core.tuning_settings import Candidate, CandidateResult  # noqa: F401
from mjopd_ros.core.tuning_settings import CONTROLLERS, TuningSettings  # noqa: F401
import numpy as np


class SequentialTuning:
    """
    Drive the per-joint GAs with ask / tell.

    Parameters
    ----------
    settings : TuningSettings
        What to run.
    constraint : MarginConstraint or None
        The margin constraint of the task (None: Eq. 14 alone, the paper's GA).

    """

    def __init__(self, settings=None, constraint=None):
        self.settings = TuningSettings() if settings is None else settings
        self.constraint = constraint
        self.kept_reference = {}
        self.margins = {}
        self._feasible = {}
        s = self.settings
        self.rng = np.random.default_rng(s.seed)
        self.objective = None if s.normalization == 'reference' else Objective(
            s.weights, 'none')
        self.objectives = None if self.objective is None else [self.objective] * self.plants
        self.reference_terms = None
        self.reference_costs = None
        self.initial_costs = {}
        self.joint_index = 0
        self.tuned = {}
        self.results = {}
        self.solver = None
        self._pending = None
        if self.objective is not None:
            self._new_solver()

    # -- state ----------------------------------------------------------------------------
    @property
    def plants(self):
        """Return the rollouts per candidate: S sampled plants, or 1 (the nominal)."""
        return max(1, self.settings.robust_samples)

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
        joint = self.current_joint
        initial = None
        if s.seed_initial:
            j = s.joints.index(joint)
            initial = [s.initial_kp[j], s.initial_ki[j], s.initial_kd[j]] if s.pid \
                else [s.initial_kp[j], s.initial_kd[j]]
        self.solver = GeneticSolver(
            None, s.joint_bounds(joint), population=s.population,
            generations=s.generations, crossover_probability=s.crossover_probability,
            mutation_probability=s.mutation_probability, sigma=s.sigma, elitism=s.elitism,
            rng=self.rng, initial=initial)

    def pid_gains(self):
        """Return the current ``(kp, ki, kd)`` vectors: tuned where tuned, initial elsewhere."""
        s = self.settings
        kp, ki, kd = list(s.initial_kp), list(s.initial_ki), list(s.initial_kd)
        for name, x in self.tuned.items():
            j = s.joints.index(name)
            if s.pid:
                kp[j], ki[j], kd[j] = x
            else:
                kp[j], kd[j] = x
        return tuple(tuple(float(v) for v in g) for g in (kp, ki, kd))

    def gains(self):
        """Return the current ``(kp, kd)`` vectors: tuned where tuned, initial elsewhere."""
        kp, _, kd = self.pid_gains()
        return kp, kd

    def _candidates(self, kind, joint, generation, index, kp, ki, kd):
        """Return the rollouts of one candidate: one, or one per sampled plant."""
        ki = ki if self.settings.pid else None
        if not self.settings.robust_samples:
            return [Candidate(kind, joint, generation, index, kp, kd, ki)]
        return [Candidate(kind, joint, generation, index, kp, kd, ki, sample)
                for sample in range(self.settings.robust_samples)]

    # -- ask / tell -----------------------------------------------------------------------
    def ask(self):
        """Return the list of :class:`Candidate` rollouts needed next."""
        if self.done:
            raise StopIteration('tuning is done')
        if self._pending is not None:
            return list(self._pending)
        kp0, ki0, kd0 = self.pid_gains()
        if self.phase == 'reference':
            self._pending = self._candidates('reference', None, 0, 0, kp0, ki0, kd0)
            return list(self._pending)
        joint = self.current_joint
        j = self.settings.joints.index(joint)
        generation = self.solver.generation + 1
        batch = []
        for i, x in enumerate(self.solver.ask()):
            kp, ki, kd = list(kp0), list(ki0), list(kd0)
            if self.settings.pid:
                kp[j], ki[j], kd[j] = (float(v) for v in x)
            else:
                kp[j], kd[j] = (float(v) for v in x)
            batch.extend(self._candidates('candidate', joint, generation, i, tuple(kp),
                                          tuple(ki), tuple(kd)))
        self._pending = batch
        return list(batch)

    def tell(self, records, terms=None):
        """
        Give the records of the last :meth:`ask` (same order); return CandidateResults.

        Parameters
        ----------
        records : sequence of RolloutRecord
            One per candidate rollout (with sampled plants: one per candidate and
            plant, as asked). The results are one per candidate (its aggregate cost).
        terms : sequence of dict or None
            ``cost_terms`` of each record, when computed already (the same values).

        """
        if self._pending is None:
            raise RuntimeError('tell() called without ask()')
        batch = self._pending
        if len(records) != len(batch):
            raise ValueError(f'expected {len(batch)} records, got {len(records)}')
        self._pending = None
        if self.phase == 'reference':
            weights = self.settings.weights
            self.objectives = [Objective.from_reference_record(r, weights) for r in records]
            self.objective = self.objectives[0]
            self.reference_terms = self._reference_terms_of(self.objectives)
            self._new_solver()
            results = self._results(batch, records, 0)
            self.reference_costs = {name: self._results(batch, records, j)[0].evaluation.cost
                                    for j, name in enumerate(self.settings.joints)}
            return results
        j = self.settings.joints.index(self.current_joint)
        results = self._results(batch, records, j, terms)
        if self.settings.seed_initial and self.solver.generation == 0:
            # The seeded initial gains, beside the joints tuned so far: the GA's start.
            self.initial_costs[self.current_joint] = results[0].evaluation.cost
        self.solver.tell(self._ranked_costs(results, j))
        if self.solver.done:
            result = self.solver.result()
            self.results[self.current_joint] = result
            self.tuned[self.current_joint] = self._joint_answer(tuple(float(v)
                                                                      for v in result.x))
            self.joint_index += 1
            if not self.done:
                self._new_solver()
        return results

    def _check(self, joint, kp, kd, ki):
        """
        Return ``(feasible, shortfall, margins)`` of a full gain set for ``joint`` (cached).

        Feasible: the joint's loops meet the margins and all joints together are stable
        (:meth:`~mjopd_ros.core.constraint.MarginConstraint.check_set`).
        """
        key = (joint, tuple(kp), tuple(kd), None if ki is None else tuple(ki))
        if key not in self._feasible:
            j = self.settings.joints.index(joint)
            feasible, shortfall, margins = self.constraint.check(
                joint, kp[j], kd[j], 0.0 if ki is None else ki[j])
            together, extra, _ = self.constraint.check_set(kp, kd, ki)
            self._feasible[key] = (feasible and together, shortfall + extra, margins)
        return self._feasible[key]

    def _ranked_costs(self, results, j):
        """Return the costs the GA ranks by: Eq. 14's, infeasible ones penalized."""
        costs = [r.evaluation.cost for r in results]
        if self.constraint is None:
            return costs
        joint = self.current_joint
        return [penalized(cost, *self._check(joint, r.candidate.kp, r.candidate.kd,
                                             r.candidate.ki)[:2])
                for cost, r in zip(costs, results)]

    def _joint_answer(self, x):
        """Return the joint's gains: the GA's, or its initial ones (``kept_reference``)."""
        if self.constraint is None:
            return x
        joint = self.current_joint
        s = self.settings
        j = s.joints.index(joint)
        kp, ki, kd = (list(g) for g in self.pid_gains())
        if s.pid:
            kp[j], ki[j], kd[j] = x
        else:
            kp[j], kd[j] = x
        feasible, _, margins = self._check(joint, kp, kd, ki if s.pid else None)
        if feasible and self.improved().get(joint) is not False:
            self.margins[joint] = margins
            return x
        self.kept_reference[joint] = 'infeasible' if not feasible else 'not better'
        kp[j], ki[j], kd[j] = s.initial_kp[j], s.initial_ki[j], s.initial_kd[j]
        self.margins[joint] = self.constraint.check(joint, float(kp[j]), float(kd[j]),
                                                    float(ki[j]) if s.pid else 0.0)[2]
        return (float(kp[j]), float(ki[j]), float(kd[j])) if s.pid \
            else (float(kp[j]), float(kd[j]))

    def _reference_terms_of(self, objectives):
        """Return the JSON-ready reference terms: one plant's dict, or a list of S."""
        terms = [{k: v.tolist() for k, v in o.reference.items()} for o in objectives]
        return terms[0] if not self.settings.robust_samples else terms

    def _results(self, batch, records, joint, terms=None):
        """Return one CandidateResult per candidate, its cost aggregated over the plants."""
        terms = [None] * len(records) if terms is None else terms
        if not self.settings.robust_samples:
            return [CandidateResult(c, self.objective.evaluate(r, joint, t))
                    for c, r, t in zip(batch, records, terms)]
        s = self.settings.robust_samples
        out = []
        for start in range(0, len(batch), s):
            end = start + s
            evaluations = [self.objectives[c.sample].evaluate(r, joint, t)
                           for c, r, t in zip(batch[start:end], records[start:end],
                                              terms[start:end])]
            out.append(CandidateResult(batch[start], robust_evaluation(
                evaluations, self.settings.robust_aggregate)))
        return out

    # -- summary --------------------------------------------------------------------------
    @property
    def evaluations(self):
        """Return the GA cost evaluations so far (the reference rollout not included)."""
        total = sum(r.nfev for r in self.results.values())
        if self.solver is not None and self.current_joint not in self.results \
                and self.phase == 'ga':
            total += self.solver.nfev
        return total

    def gains_dict(self):
        """Return ``{joint: {p, d}}``, with ``i, i_clamp_max, i_clamp_min`` for PID."""
        s = self.settings
        kp, ki, kd = self.pid_gains()
        out = {}
        for j, name in enumerate(s.joints):
            out[name] = {'p': kp[j], 'd': kd[j]}
            if s.pid:
                out[name].update(i=ki[j], i_clamp_max=s.i_clamp[j], i_clamp_min=-s.i_clamp[j])
        return out

    def improved(self):
        """
        Return ``{joint: bool}``: whether the GA beat the initial gains' cost.

        A tuned joint whose best cost is not below its initial gains' cost ends no
        better than it started. That cost is the seeded initial individual's (with
        ``seed_initial``: the initial gains beside the joints tuned before it), else
        the reference rollout's; with normalization 'none' and no seeding it is unknown
        and the answer is None.
        """
        out = {}
        for name in self.settings.joint_order:
            if name not in self.results:
                continue
            start = self.initial_costs.get(name)
            if start is None and self.reference_costs is not None:
                start = self.reference_costs[name]
            out[name] = None if start is None else bool(self.results[name].fun < start)
        return out

    def summary(self):
        """Return the JSON-ready ``{'gains', 'history', 'evaluations', 'at_bound', ...}``."""
        out = {
            'gains': self.gains_dict(),
            'history': {name: list(self.results[name].history)
                        for name in self.settings.joint_order if name in self.results},
            'evaluations': self.evaluations,
            'at_bound': self.at_bound(),
            'improved': self.improved(),
        }
        if self.constraint is not None:
            out.update(constraint=self.constraint.as_dict(),
                       margins={k: m.as_dict() for k, m in self.margins.items()},
                       kept_reference=dict(self.kept_reference))
        if self.settings.robust_samples:
            out['robust'] = {'samples': self.settings.robust_samples,
                             'aggregate': self.settings.robust_aggregate,
                             'seed': self.settings.robust_seed}
        return out

    def at_bound(self, tolerance=HIT_TOLERANCE):
        """Return the tuned gains at an edge of their interval (:func:`bound_hits`)."""
        gains = {}
        for name, x in self.tuned.items():
            gains[name] = dict(zip(('p', 'i', 'd') if self.settings.pid else ('p', 'd'), x))
        hits = bound_hits({k: v for k, v in gains.items() if k not in self.kept_reference},
                          self.settings.search_bounds(), tolerance)
        if self.constraint is not None:
            hits.extend({'joint': name, 'bound': 'margin', 'margin': side}
                        for name, m in self.margins.items() if name not in self.kept_reference
                        for side in [self.constraint.active(m)] if side)
        return hits

    def state(self):
        """Return a JSON-serializable checkpoint (between generations)."""
        if self._pending is not None:
            raise RuntimeError('cannot checkpoint between ask() and tell()')
        return {
            'reference_terms': self.reference_terms,
            'reference_costs': self.reference_costs,
            'initial_costs': dict(self.initial_costs),
            'joint_index': self.joint_index,
            'tuned': {k: list(v) for k, v in self.tuned.items()},
            'results': {k: {'x': list(map(float, r.x)), 'fun': r.fun, 'history': r.history,
                            'mean_history': r.mean_history,
                            'best_x_history': r.best_x_history, 'nfev': r.nfev,
                            'nit': r.nit, 'success': r.success, 'message': r.message}
                        for k, r in self.results.items()},
            'solver': None if self.solver is None or self.done else self.solver.state(),
            'rng': self.rng.bit_generator.state,
            'kept_reference': dict(self.kept_reference),
        }

    def restore(self, state):
        """Continue from a :meth:`state` checkpoint made with the same settings."""
        from mjopd_ros.core.ga import GAResult
        self._pending = None
        self.solver = None
        self.rng = np.random.default_rng(self.settings.seed)
        self.rng.bit_generator.state = state['rng']
        self.reference_terms = state['reference_terms']
        self.reference_costs = state.get('reference_costs')
        self.initial_costs = dict(state.get('initial_costs') or {})
        if self.settings.normalization == 'reference':
            terms = self.reference_terms
            if terms is None:
                self.objective = self.objectives = None
            else:
                terms = terms if isinstance(terms, list) else [terms]
                self.objectives = [Objective(self.settings.weights, 'reference', t)
                                   for t in terms]
                self.objective = self.objectives[0]
        self.joint_index = int(state['joint_index'])
        self.tuned = {k: tuple(v) for k, v in state['tuned'].items()}
        self.results = {k: GAResult(x=np.asarray(v['x']), fun=v['fun'], history=v['history'],
                                    mean_history=v['mean_history'],
                                    best_x_history=v['best_x_history'], nfev=v['nfev'],
                                    nit=v['nit'], success=v['success'], message=v['message'])
                        for k, v in state['results'].items()}
        self.kept_reference = dict(state.get('kept_reference') or {})
        if self.constraint is not None:  # The margins are a function of the gains.
            kp, ki, kd = self.pid_gains()
            ki = ki if self.settings.pid else (0.0,) * len(ki)
            self.margins = {k: self.constraint.check(k, kp[j], kd[j], ki[j])[2]
                            for j, k in enumerate(self.settings.joints) if k in self.tuned}
        if state['solver'] is not None:
            self._new_solver()
            self.solver.restore(state['solver'])
        return self


def tune_inprocess(task, settings=None, *, callback=None, jobs=1, constraint=None):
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
    jobs : int
        Processes to spread each batch's rollouts over (1: this process;
        :class:`~mjopd_ros.core.parallel.RolloutPool`); the result is the same.
    constraint : MarginConstraint or None
        The margin constraint (docs/design.md section 10; None: none).

    Returns
    -------
    SequentialTuning
        The finished tuning (``summary()`` gives gains, history, evaluations).

    """
    tuning = SequentialTuning(settings, constraint)
    s = tuning.settings
    tasks = [task] + [sampled_task(task, p) for p in sample_plants(
        task.robot, s.robust_samples, s.robust_seed)]
    clamp = None if not s.pid else np.asarray(s.i_clamp, dtype=float)

    def job(c):
        integral = None if c.ki is None else (c.ki, -clamp, clamp)
        return (0 if c.sample is None else c.sample + 1, c.kp, c.kd, integral)

    pool = None if jobs == 1 else RolloutPool(tasks, jobs)
    try:
        while not tuning.done:
            batch = [job(c) for c in tuning.ask()]
            terms = None
            if pool is None:
                records = [simulate(tasks[i], kp, kd) if integral is None
                           else simulate(tasks[i], kp, kd, *integral)
                           for i, kp, kd, integral in batch]
            elif tuning.phase == 'reference':  # Its objectives are built from the records.
                records = pool.run(batch)
            else:  # Eq. 14's terms computed in the workers: only they and the status return.
                records, terms = pool.outcomes(batch)
            results = tuning.tell(records, terms)
            if callback is not None:
                callback(tuning, results)
    finally:
        if pool is not None:
            pool.close()
    return tuning


def candidate_task(task, settings, candidate):
    """Return the task a candidate's rollout runs on: the nominal, or its sampled plant."""
    if candidate.sample is None:
        return task
    plants = sample_plants(task.robot, settings.robust_samples, settings.robust_seed)
    return sampled_task(task, plants[candidate.sample])


def robust_evaluation(evaluations, how):
    """
    Return one :class:`Evaluation` of a candidate's evaluations on the sampled plants.

    Its cost is the ``how`` aggregate; its raw and normalized terms are the means over
    the plants; its status is the first that is not completed (else completed).
    """
    cost = aggregate([e.cost for e in evaluations], how)
    terms = {kind: {name: float(np.mean([getattr(e, kind)[name] for e in evaluations]))
                    for name in evaluations[0].raw}
             for kind in ('raw', 'normalized')}
    status = next((e.status for e in evaluations if e.status != 'completed'), 'completed')
    return Evaluation(cost, terms['raw'], terms['normalized'], status)
