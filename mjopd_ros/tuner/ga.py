"""
The tuner's GA phase: the core tuning's batches run on the job runner, generation by generation.

:class:`GaPhase` asks the core :class:`~mjopd_ros.core.tuning.SequentialTuning` for
a batch, submits it to the :class:`~mjopd_ros.tuner.runner.JobRunner`, tells it the
records in the batch's order, logs and publishes the generation, and records its
best (``record: best`` re-runs it while its streams are recorded; an elite that
stays best is indexed again on its earlier window). A generation's checkpoint is
written once its best is recorded, after the next batch is queued.
"""

import time

from mjopd_ros.core.constraint import INFEASIBLE_COST
from mjopd_ros.tuner import progress
from mjopd_ros.tuner.errors import TunerError
from mjopd_ros.tuner.pool import Alias, Job, PendingGeneration, queue_order


def candidate_label(candidate, record):
    """Return the bag label of a candidate's rollout (None: not recorded)."""
    if record != 'all':
        return None
    plant = '' if candidate.sample is None else f'/plant{candidate.sample}'
    if candidate.kind == 'reference':
        return f'reference{plant}'
    return f'candidate/{candidate.joint}/{candidate.generation}/{candidate.index}{plant}'


def candidate_name(candidate):
    """Return a candidate's rollout in words, for messages."""
    plant = '' if candidate.sample is None else f' on sampled plant {candidate.sample}'
    if candidate.kind == 'reference':
        return f'reference rollout{plant}'
    return f'{candidate.joint} generation {candidate.generation} #{candidate.index}{plant}'


class GaPhase:
    """
    The GA of one tuner run.

    Parameters
    ----------
    runner : mjopd_ros.tuner.runner.JobRunner
        Runs the rollouts.
    tuning : mjopd_ros.core.tuning.SequentialTuning
        The core tuning (restored from a checkpoint on resume).
    zn : dict or None
        Our ZN results (kept in every checkpoint).
    publish : callable
        ``publish(message, values)`` publishes a progress entry.

    """

    def __init__(self, runner, tuning, zn, publish):
        self.runner = runner
        self.tuning = tuning
        self.zn = zn
        self.publish = publish
        self.config = runner.config
        self.recording = runner.recording
        self.log = runner.log
        self.joints = runner.config.joints
        self._mark = (time.monotonic(), runner.stats['rollouts'])

    async def run(self):
        """Run the GA to its end (nothing if a resumed run is done)."""
        tuning = self.tuning
        pending = None
        if tuning.done:
            self.log.info('the tuning is already done (resumed a completed run)')
        self._log_bounds()
        while not tuning.done:
            batch = tuning.ask()
            jobs = self._submit(batch)
            if pending is not None:
                await self._finish(pending)
            records = [await self.runner.wait(job.future) for job in jobs]
            try:
                results = tuning.tell(records)
            except ValueError as error:  # The reference rollout did not complete.
                raise TunerError(str(error)) from None
            self.recording.candidates(jobs[::tuning.plants], results, self.joints)
            pending = self._after_batch(batch, jobs, records, results)
        if pending is not None:
            await self._finish(pending)
        self._warn_bound_hits()
        self._warn_not_improved()

    def _log_bounds(self):
        bounds = self.tuning.settings.search_bounds()
        source = ''
        if bounds.kind == 'zn':
            source = (", x the paper's ZN-PD gains" if self.config.zn_source == 'paper'
                      else ', x the gains of our ZN phase')
        self.log.info(f'search intervals ({bounds.kind}{source}): ' + '; '.join(
            f'{joint} Kp [{kp[0]:.6g}, {kp[1]:.6g}], Kd [{kd[0]:.6g}, {kd[1]:.6g}]'
            for joint, (kp, kd) in ((j, bounds.for_joint(j)) for j in self.joints)))

    def _submit(self, batch):
        """Queue a batch's rollouts; return their jobs in the batch's order."""
        # Queued plant by plant (a stable sort: the candidates' order within a plant), so a
        # worker sets each sampled plant once per batch, not once per rollout; the records
        # are taken in the batch's order, as the GA asked for them.
        jobs = [None] * len(batch)
        for i in queue_order(batch):
            c = batch[i]
            jobs[i] = self.runner.submit(Job(
                c.kp, c.kd, self.runner.task, label=candidate_label(c, self.config.record),
                ki=c.ki, plant=c.sample, what=candidate_name(c)))
        return jobs

    def _after_batch(self, batch, jobs, records, results):
        """Log the generation; start recording its best; return what to write after it."""
        state = self.tuning.state()
        if self.zn is not None:
            state['zn'] = self.zn
        if batch[0].kind == 'reference':
            cost = results[0].evaluation
            self.log.info(f'reference rollout with the initial gains: {cost.status}; raw terms '
                          + ', '.join(f'{k}={v:.6g}' for k, v in cost.raw.items()))
            return PendingGeneration(state=state)
        joint, generation = batch[0].joint, batch[0].generation
        values, best_x = self._log_generation(joint, generation)
        pending = PendingGeneration(state=state, progress=values, joint=joint)
        index = self._best_index(batch, joint, best_x)
        label = f'best/{joint}/{generation}'
        record = self.config.record
        if index is None:
            # The elite stays best: index its earlier window again.
            kp, kd = self._full_gains(joint, best_x)
            pending.alias = Alias(label, self.recording.best_window.get(joint), kp, kd)
        elif record == 'all':
            pending.alias = Alias(label, jobs[index].window, jobs[index].kp, jobs[index].kd)
        elif record == 'best' and self.recording.on:
            c = batch[index]
            pending.job = self.runner.submit(Job(
                c.kp, c.kd, self.runner.task, label=label, ki=c.ki, plant=c.sample,
                expected=records[index], what=f'best of {joint} generation {generation}'),
                front=True)
        return pending

    def _log_generation(self, joint, generation):
        """Log and publish a generation's progress; return ``(its values, the best x)``."""
        tuning = self.tuning
        source = tuning.results.get(joint) or tuning.solver
        best, mean = source.history[-1], source.mean_history[-1]
        best_x = tuple(float(v) for v in source.best_x_history[-1])
        rate, eta = self._rate_eta()
        settings = self.config.settings
        ki = f' Ki={best_x[1]:.6g}' if settings.pid else ''
        # Infeasible candidates rank at INFEASIBLE_COST (1 + shortfall): say so, not 1e12.
        costs = (f'best cost {best:.6g}' if best < INFEASIBLE_COST
                 else 'no candidate meets the margin constraint yet') + (
            f', mean {mean:.6g}' if mean < INFEASIBLE_COST else ', some candidates infeasible')
        self.log.info(f'{joint} generation {generation}/{settings.generations}: {costs}, '
                      f'best Kp={best_x[0]:.6g}{ki} '
                      f'Kd={best_x[-1]:.6g}, evaluations {tuning.evaluations}, '
                      f'{rate:.2f} rollouts/s, ETA {eta:.0f} s')
        values = {'joint': joint, 'generation': generation, 'best_cost': best,
                  'mean_cost': mean, 'best_kp': best_x[0], 'best_kd': best_x[-1],
                  'evaluations': tuning.evaluations, 'rollouts_per_s': rate, 'eta_s': eta}
        self.publish(f'{joint} generation {generation}', values)
        if settings.pid:
            values['best_ki'] = best_x[1]
        return values, best_x

    def _best_index(self, batch, joint, best_x):
        """Return the index in ``batch`` of the best candidate (None: an earlier elite)."""
        j = self.joints.index(joint)
        pid = self.config.settings.pid
        return next((i for i, c in enumerate(batch) if c.sample in (None, 0) and (
            (c.kp[j], c.ki[j], c.kd[j]) if pid else (c.kp[j], c.kd[j])) == best_x), None)

    def _full_gains(self, joint, x):
        kp, kd = (list(g) for g in self.tuning.gains())
        j = self.joints.index(joint)
        kp[j], kd[j] = x[0], x[-1]
        return tuple(kp), tuple(kd)

    async def _finish(self, pending):
        """Index a generation's best, then write its progress and checkpoint."""
        job, joint = pending.job, pending.joint
        if job is not None:
            await self.runner.wait(job.future)
            self.recording.best_window[joint] = job.window
        elif pending.alias is not None:
            self.recording.index_alias(pending.alias)
            if joint is not None:
                self.recording.best_window[joint] = pending.alias.window
        self.recording.generation(pending, self.config.settings.generations)

    def _rate_eta(self):
        """Return (rollouts per second of the GA phase so far, ETA of the run in s)."""
        began, rollouts = self._mark
        tuning = self.tuning
        remaining = progress.remaining_rollouts(
            self.config.settings, tuning.joint_index,
            tuning.solver.generation if tuning.solver else 0,
            record_best=self.config.record == 'best' and self.recording.on,
            compare=self.config.compare)
        return progress.rate_eta(time.monotonic() - began,
                                 self.runner.stats['rollouts'] - rollouts, remaining)

    def _warn_not_improved(self):
        """Log one warning per joint whose GA ended no better than the initial gains."""
        tuning = self.tuning
        for joint, why in tuning.kept_reference.items():
            self.log.warning(f'{joint}: keeps its reference gains (the GA answer was {why})')
        for joint, better in tuning.improved().items():
            if better is False and joint not in tuning.kept_reference:
                self.log.warning(
                    f'{joint}: warning: the GA ended no better than the initial gains (its '
                    f'best cost {tuning.results[joint].fun:.6g} is not below theirs, '
                    f'{tuning.reference_costs[joint]:.6g}); try more generations or '
                    'seed_initial: true')

    def _warn_bound_hits(self):
        """Log one warning per tuned gain that ended at an edge of its interval."""
        tuning = self.tuning
        bounds = tuning.settings.search_bounds()
        for hit in tuning.at_bound():
            if hit['bound'] == 'margin':
                self.log.info(f'{hit["joint"]}: its {hit["margin"].upper()} is at the limit '
                              'of the margin constraint, which decided the gains')
                continue
            joint, gain = hit['joint'], hit['gain']
            interval = dict(zip(('p', 'd'), bounds.for_joint(joint)))[gain]
            edge = interval[0] if hit['bound'] == 'lower' else interval[1]
            value = tuning.tuned[joint][0 if gain == 'p' else 1]
            self.log.warning(
                f'{joint} K{gain} = {value:.6g} ended at the {hit["bound"]} bound {edge:.6g} '
                f'of its search interval [{interval[0]:.6g}, {interval[1]:.6g}] '
                f'({bounds.kind} bounds): the interval, not the objective, decided it')
