"""
The tuner's phases: Ziegler-Nichols, the GA, the comparisons, outputs and closing.

A mixin of :class:`mjopd_ros.tuner.node.Tuner`: it uses the node's job queue
(``_submit``, ``_await``), logger, recorder and progress publisher.
"""

import json
import time

from diagnostic_msgs.msg import DiagnosticStatus
from diagnostic_msgs.msg import KeyValue
from mjopd_ros import bag
from mjopd_ros.client.worker import RolloutError
from mjopd_ros.config.tuner import SERVICE_TIMEOUT, ZN_TOPIC
from mjopd_ros.config.tuner_controller import zn_table
from mjopd_ros.core import gains as core_gains
from mjopd_ros.core import ziegler_nichols
from mjopd_ros.core.robot import JOINT_NAMES
from mjopd_ros.core.rollout import FAILED
from mjopd_ros.core.tuning import SequentialTuning
from mjopd_ros.params.gains import write_gains
from mjopd_ros.params.ros2_control import ExportError, write_jtc
from mjopd_ros.tuner import progress
from mjopd_ros.tuner.errors import Interrupted, TunerError
from mjopd_ros.tuner.pool import Alias, Job, PendingGeneration, queue_order


def zn_gains_of(zn, joints=JOINT_NAMES):
    """Return ``(kp, kd)`` vectors of ZN results in the form of ``zn_json``."""
    return (tuple(float(zn[j]['kp']) for j in joints),
            tuple(float(zn[j]['kd']) for j in joints))


class TunerPhases:
    """The phases of the tuner node (a mixin of :class:`~mjopd_ros.tuner.node.Tuner`)."""

    @property
    def _joints(self):
        """Return the robot's joints, chain order."""
        return self.config.joints

    def _summary(self):
        summary = self.tuning.summary() if self.tuning is not None else {}
        if self.zn is not None and self.config.mode in ('zn', 'zn+ga'):
            summary['zn'] = self.zn
            if self.config.mode == 'zn':  # The result of the run is the ZN gains.
                kp, kd = zn_gains_of(self.zn, self._joints)
                summary['gains'] = {joint: {'p': kp[j], 'd': kd[j]}
                                    for j, joint in enumerate(self._joints)}
        return summary

    # -- Ziegler-Nichols ---------------------------------------------------------------
    async def _zn_phase(self):
        config = self.config
        self._enter('zn')
        if config.paper and (config.initial_from_zn or not config.settings.pid):
            hold = core_gains.preset(config.zn_hold_gains)
        elif not config.initial_from_zn:  # As mjopd tune: the given initial gains hold.
            hold = (config.settings.initial_kp, config.settings.initial_kd)
        else:
            hold = ziegler_nichols.holding_gains(self.task)
        experiments = [ziegler_nichols.UltimateGainExperiment(
            self.task, j, step=config.zn_step, duration=config.zn_duration, hold_gains=hold)
            for j in range(len(self._joints))]
        self._info(f'Ziegler-Nichols: Kd = 0, set-point step {config.zn_step:g} rad, '
                   f'{config.zn_duration:g} s rollouts, the other joint held by '
                   f'{config.zn_hold_gains}')

        async def drive(experiment):
            name = self._joints[experiment.joint]
            try:
                while not experiment.done:
                    task, kp, kd = experiment.ask()
                    what = f'ZN {name} Kp={kp[experiment.joint]:.6g}'
                    record = await self._await(self._submit(Job(kp, kd, task,
                                                                what=what)).future)
                    if record.status == FAILED:
                        raise TunerError(f'ZN {name}: a rollout failed twice ({record.reason})')
                    experiment.tell(record)
            except Interrupted:
                return None  # The phase notices the stop request itself.
            except TunerError:
                raise
            except RuntimeError as error:  # No ultimate gain within the rollout budget.
                raise TunerError(f'ZN {name}: {error}') from None
            return experiment.result()

        if self.inprocess:
            results = [await drive(e) for e in experiments]
        else:
            tasks = [self.executor.create_task(drive, e) for e in experiments]
            results = []
            for task in tasks:
                results.append(await self._await(task))
        by_joint = {self._joints[r.joint]: r for r in results}
        for name, r in by_joint.items():
            self._info(f'ZN {name}: Ku={r.ku:.6g} N m/rad, Tu={r.tu:.6g} s -> Kp={r.kp:.6g}, '
                       f'Kd={r.kd:.6g} ({r.rollouts} rollouts)')
        self.zn = ziegler_nichols.zn_json(by_joint)
        if (config.bounds == 'zn' and config.zn_source == 'ours') or config.initial_from_zn \
                or config.settings.pid:
            self.tuning = SequentialTuning(self._tuning_settings())
        if self.recorder is not None:
            stamp = self._next_stamp()
            self.recorder.write(ZN_TOPIC, bag.STRING, {'data': json.dumps(self.zn)}, stamp)
            state = self.tuning.state()
            state['zn'] = self.zn
            self.recorder.checkpoint(state, self._next_stamp())
            self._last_checkpoint = {'joint': 'zn', 'generation': 0}

    # -- the GA ------------------------------------------------------------------------
    async def _ga_phase(self):
        tuning = self.tuning
        self._enter('ga')
        self._ga_mark = (time.monotonic(), self.stats['rollouts'])
        pending = None
        if tuning.done:
            self._info('the tuning is already done (resumed a completed run)')
        bounds = tuning.settings.search_bounds()
        source = ''
        if bounds.kind == 'zn':
            source = (", x the paper's ZN-PD gains" if self.config.zn_source == 'paper'
                      else ', x the gains of our ZN phase')
        self._info(f'search intervals ({bounds.kind}{source}): ' + '; '.join(
            f'{joint} Kp [{kp[0]:.6g}, {kp[1]:.6g}], Kd [{kd[0]:.6g}, {kd[1]:.6g}]'
            for joint, (kp, kd) in ((j, bounds.for_joint(j)) for j in self._joints)))
        while not tuning.done:
            batch = tuning.ask()
            # Queued plant by plant (a stable sort: the candidates' order within a plant),
            # so a worker sets each sampled plant once per batch, not once per rollout;
            # the records are taken in the batch's order, as the GA asked for them.
            jobs = [None] * len(batch)
            for i in queue_order(batch):
                c = batch[i]
                jobs[i] = self._submit(Job(c.kp, c.kd, self.task,
                                           label=self._candidate_label(c), ki=c.ki,
                                           plant=c.sample, what=self._candidate_name(c)))
            if pending is not None:
                await self._finish_generation(pending)
                pending = None
            records = []
            for job in jobs:
                records.append(await self._await(job.future))
            try:
                results = tuning.tell(records)
            except ValueError as error:  # The reference rollout did not complete.
                raise TunerError(str(error)) from None
            if self.recorder is not None:
                for job, result in zip(jobs[::tuning.plants], results):
                    self.recorder.candidate(bag.candidate_values(result, worker=job.worker,
                                                                 joints=self._joints),
                                            self._next_stamp())
            pending = self._after_batch(batch, jobs, records, results)
        if pending is not None:
            await self._finish_generation(pending)
        self._warn_bound_hits()
        self._warn_not_improved()

    def _warn_not_improved(self):
        """Log one warning per joint whose GA ended no better than the initial gains."""
        tuning = self.tuning
        for joint, better in tuning.improved().items():
            if better is False:
                self._warn(f'{joint}: warning: the GA ended no better than the initial gains '
                           f'(its best cost {tuning.results[joint].fun:.6g} is not below '
                           f'theirs, {tuning.reference_costs[joint]:.6g}); try more '
                           'generations or seed_initial: true')

    def _warn_bound_hits(self):
        """Log one warning per tuned gain that ended at an edge of its interval."""
        tuning = self.tuning
        bounds = tuning.settings.search_bounds()
        for hit in tuning.at_bound():
            joint, gain = hit['joint'], hit['gain']
            interval = dict(zip(('p', 'd'), bounds.for_joint(joint)))[gain]
            edge = interval[0] if hit['bound'] == 'lower' else interval[1]
            value = tuning.tuned[joint][0 if gain == 'p' else 1]
            self._warn(f'{joint} K{gain} = {value:.6g} ended at the {hit["bound"]} bound '
                       f'{edge:.6g} of its search interval [{interval[0]:.6g}, '
                       f'{interval[1]:.6g}] ({bounds.kind} bounds): the interval, not the '
                       'objective, decided it')

    def _candidate_label(self, candidate):
        if self.config.record != 'all':
            return None
        plant = '' if candidate.sample is None else f'/plant{candidate.sample}'
        if candidate.kind == 'reference':
            return f'reference{plant}'
        return f'candidate/{candidate.joint}/{candidate.generation}/{candidate.index}{plant}'

    @staticmethod
    def _candidate_name(candidate):
        plant = '' if candidate.sample is None else f' on sampled plant {candidate.sample}'
        if candidate.kind == 'reference':
            return f'reference rollout{plant}'
        return f'{candidate.joint} generation {candidate.generation} #{candidate.index}{plant}'

    def _after_batch(self, batch, jobs, records, results):
        """Log the generation; start recording its best; return what to write after it."""
        tuning = self.tuning
        first = batch[0]
        state = tuning.state()
        if self.zn is not None:
            state['zn'] = self.zn
        if first.kind == 'reference':
            cost = results[0].evaluation
            self._info(f'reference rollout with the initial gains: {cost.status}; raw terms '
                       + ', '.join(f'{k}={v:.6g}' for k, v in cost.raw.items()))
            return PendingGeneration(state=state)
        joint = first.joint
        j = self._joints.index(joint)
        source = tuning.results.get(joint) or tuning.solver
        best, mean = source.history[-1], source.mean_history[-1]
        best_x = tuple(float(v) for v in source.best_x_history[-1])
        generation = first.generation
        rate, eta = self._rate_eta()
        settings = self.config.settings
        ki = f' Ki={best_x[1]:.6g}' if settings.pid else ''
        self._info(f'{joint} generation {generation}/{settings.generations}: best cost '
                   f'{best:.6g}, mean {mean:.6g}, best Kp={best_x[0]:.6g}{ki} '
                   f'Kd={best_x[-1]:.6g}, '
                   f'evaluations {tuning.evaluations}, {rate:.2f} rollouts/s, ETA {eta:.0f} s')
        values = {'joint': joint, 'generation': generation, 'best_cost': best,
                  'mean_cost': mean, 'best_kp': best_x[0], 'best_kd': best_x[-1],
                  'evaluations': tuning.evaluations, 'rollouts_per_s': rate, 'eta_s': eta}
        self._publish_progress(f'{joint} generation {generation}', values)
        if settings.pid:
            values['best_ki'] = best_x[1]
        index = next((i for i, c in enumerate(batch) if c.sample in (None, 0) and (
            (c.kp[j], c.ki[j], c.kd[j]) if settings.pid else (c.kp[j], c.kd[j])) == best_x),
            None)
        label = f'best/{joint}/{generation}'
        pending = PendingGeneration(state=state, progress=values, joint=joint)
        if index is None:
            # The elite stays best: index its earlier window again.
            kp, kd = self._full_gains(joint, best_x)
            pending.alias = Alias(label, self._best_window.get(joint), kp, kd)
        elif self.config.record == 'all':
            pending.alias = Alias(label, jobs[index].window, jobs[index].kp, jobs[index].kd)
        elif self.config.record == 'best' and self.recorder is not None:
            c = batch[index]
            pending.job = self._submit(Job(c.kp, c.kd, self.task, label=label, ki=c.ki,
                                           plant=c.sample, expected=records[index],
                                           what=f'best of {joint} generation {generation}'),
                                       front=True)
        return pending

    def _full_gains(self, joint, x):
        kp, kd = self.tuning.gains()
        j = self._joints.index(joint)
        kp, kd = list(kp), list(kd)
        kp[j], kd[j] = x[0], x[-1]
        return tuple(kp), tuple(kd)

    def _index_alias(self, alias):
        window = alias.window
        if self.recorder is not None and window is not None:
            self.recorder.rollout(alias.label, window.namespace, window.start_ns, window.end_ns,
                                  window.samples, window.status, alias.kp, alias.kd,
                                  ki=window.ki, plant=window.plant, seed=window.seed)

    async def _finish_generation(self, pending):
        job = pending.job
        joint = pending.joint
        if job is not None:
            await self._await(job.future)
            self._best_window[joint] = job.window
        elif pending.alias is not None:
            self._index_alias(pending.alias)
            if joint is not None:
                self._best_window[joint] = pending.alias.window
        if self.recorder is not None:
            if pending.progress is not None:
                self.recorder.progress(pending.progress, self._next_stamp())
            self.recorder.checkpoint(pending.state, self._next_stamp())
            self._last_checkpoint = pending.progress or {'joint': 'reference',
                                                         'generation': 0}
            entry = pending.progress
            after = 'the reference rollout' if entry is None else \
                f'{entry["joint"]} generation {entry["generation"]}/' \
                f'{self.config.settings.generations}'
            self._info(f'checkpoint saved after {after} (a resume restarts here)')

    def _rate_eta(self):
        """Return (rollouts per second of the GA phase so far, ETA of the run in s)."""
        began, rollouts = self._ga_mark
        tuning = self.tuning
        remaining = progress.remaining_rollouts(
            self.config.settings, tuning.joint_index,
            tuning.solver.generation if tuning.solver else 0,
            record_best=self.config.record == 'best' and self.recorder is not None,
            compare=self.config.compare)
        return progress.rate_eta(time.monotonic() - began, self.stats['rollouts'] - rollouts,
                                 remaining)

    # -- comparison, outputs -----------------------------------------------------------
    def _comparisons(self):
        """Return ``(label, (kp, kd), ki)`` of the comparison rollouts (ki None: PD)."""
        pid = self.config.settings.pid
        zn_gains = self.config.zn_gains
        zn_ki = None
        if pid and self.zn is not None:  # The baseline of PID tuning: our ZN-PID gains.
            kp, zn_ki, kd = zn_table(self.zn, self._joints, True)
            zn_gains = (kp, kd)
        if zn_gains is None and self.zn is not None:
            zn_gains = zn_gains_of(self.zn, self._joints)
        if zn_gains is None and self.config.paper:
            zn_gains = core_gains.preset('zn-pd-paper')
        out = [] if zn_gains is None else [('zn-pd', zn_gains, zn_ki)]
        if self.config.mode != 'zn':
            kp, ki, kd = self.tuning.pid_gains()
            out.append(('mj-opd', (kp, kd), ki if pid else None))
        if self.config.paper:  # The paper's gains are its arm's.
            out += [('zn-pd-paper', core_gains.preset('zn-pd-paper'), None),
                    ('mj-opd-paper', core_gains.preset('mj-opd-paper'), None)]
        return out

    async def _compare_phase(self):
        from mjopd_ros.core.metrics import metrics

        self._enter('compare')
        record_it = self.recorder is not None
        jobs = [(label, self._submit(Job(kp, kd, self.task,
                                         label=label if record_it else None, ki=ki,
                                         what=f'comparison {label}')))
                for label, (kp, kd), ki in self._comparisons()]
        for label, job in jobs:
            record = await self._await(job.future)
            if record.q.shape[0] >= 2:
                m = metrics(record)
                text = '; '.join(f'{j} pos RMS {m[j]["pos_err_rms"]:.3g} rad, jerk max '
                                 f'{m[j]["jerk_max"]:.4g} rad/s^3, torque max '
                                 f'{m[j]["torque_max"]:.4g} N m' for j in self._joints)
            else:
                text = 'no samples'
            self._info(f'{label}: {record.status}, Kp={list(job.kp)}, Kd={list(job.kd)}: {text}')

    async def _restore_tasks(self):
        """Set the main task back on every worker a ZN rollout left with its own."""
        for worker in self.workers:
            if worker.state == 'free' and worker.task is not None and worker.task != self.task:
                try:
                    await self._configure(worker, self.task)
                except (RolloutError, TunerError) as error:
                    self._warn(f'{worker.name}: cannot restore the task: {error}')

    def _final_gains(self):
        if self.config.mode == 'zn':
            return zn_gains_of(self.zn, self._joints) if self.zn is not None else None
        return self.tuning.gains()

    def _write_output(self):
        gains = self._final_gains()
        if gains is None:
            return
        if self.config.output:
            write_gains(self.config.output, *gains, joints=self._joints)
            self._info(f'wrote the gains to {self.config.output} (a --params-file for '
                       f'pd_controller)')
        out = self.config.values['ros2_control_out']
        if out:
            name = self.config.values['ros2_control_name']
            robot = self.task.robot
            try:
                write_jtc(out, self.summary['gains'], self._joints, robot.torque_limits, name,
                          robot=robot.name)
            except ExportError as error:
                raise TunerError(f'ros2_control_out: {error}') from None
            self._info(f'wrote the gains to {out} (a joint_trajectory_controller parameter '
                       f'file, entry {name})')

    async def _apply(self):
        gains = self._final_gains()
        if gains is None or self.inprocess:
            return
        for worker in self.workers:
            if worker.state not in ('free', 'busy'):
                continue
            try:
                await self._await(worker.client.set_gains_async(*gains), SERVICE_TIMEOUT,
                                  f'{worker.name}/pd_controller')
                self._info(f'{worker.name}/pd_controller: gains set to Kp={list(gains[0])}, '
                           f'Kd={list(gains[1])}')
            except RolloutError as error:
                self._warn(f'{worker.name}: cannot apply the gains: {error}')

    # -- progress, closing -------------------------------------------------------------
    def _publish_progress(self, message, values, level=DiagnosticStatus.OK):
        msg = DiagnosticStatus(level=level, name=self.get_fully_qualified_name(),
                               message=message, hardware_id='')
        msg.values = [KeyValue(key=str(k), value=bag.text(v)) for k, v in values.items()]
        self._progress_pub.publish(msg)

    def _status_extra(self):
        extra = {'phase': self._phases.phase, 'stats': dict(self.stats),
                 'bounds': self._bounds_setting(),
                 'timings': dict(self.timings), 'wall_s': time.monotonic() - self._t_start}
        if self.tuning is not None:
            if self.config.bounds == 'fixed' or self.zn is not None \
                    or self.config.zn_source == 'paper':
                extra['bounds'] = dict(self.tuning.settings.search_bounds().as_dict(),
                                       zn_source=self.config.zn_source)
            extra['generations_done'] = progress.tuning_generations_done(self.tuning,
                                                                         self.config.settings)
            extra['evaluations'] = self.tuning.evaluations
            extra['summary'] = self._summary()
        if self._last_checkpoint is not None:
            extra['last_checkpoint'] = {'joint': self._last_checkpoint['joint'],
                                        'generation': self._last_checkpoint['generation']}
        if self.zn is not None:
            extra['zn'] = self.zn
        if self._resumed_from is not None:
            extra['resumed_from'] = str(self._resumed_from)
        return extra

    def _close(self, state, reason):
        recorder, self.recorder = self.recorder, None
        if recorder is None:
            return
        try:
            recorder.close(state, reason, self._status_extra())
            self._info(f'bag {self.bag_path} closed: {state}')
        except bag.BagError as error:
            self.get_logger().error(str(error))

    def _publish_final(self, state, reason):
        values = {'state': state, 'reason': reason}
        gains = self._final_gains() if self.tuning is not None else None
        if gains is not None:
            for j, joint in enumerate(self._joints):
                values[f'kp_{joint}'] = gains[0][j]
                values[f'kd_{joint}'] = gains[1][j]
        if self.tuning is not None:
            values['evaluations'] = self.tuning.evaluations
        level = DiagnosticStatus.OK if state == 'completed' else DiagnosticStatus.WARN
        try:
            self._publish_progress(state, values, level)
        except Exception:  # noqa: B902 - the context may be shut down already
            pass
