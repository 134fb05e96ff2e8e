"""
The tuner node: it wires the job runner, the run's bag and the phases, and reports.

:class:`Tuner` declares the parameters, sets up the run (the task, the worker graphs,
the bag, a resume) and runs the phases in order, each a function (or small class) of
the :class:`~mjopd_ros.tuner.runner.JobRunner`: :func:`~mjopd_ros.tuner.zn.zn_phase`,
:class:`~mjopd_ros.tuner.ga.GaPhase`, then the comparisons and outputs of
:mod:`.phases`. The decisions live in rclpy-free modules:
:mod:`mjopd_ros.config.tuner` (parameters), :mod:`.pool` (which worker runs which job,
retry, probation), :mod:`.resume` and :mod:`.progress`.
"""

from dataclasses import replace
from pathlib import Path
import time

from diagnostic_msgs.msg import DiagnosticStatus
from diagnostic_msgs.msg import KeyValue
from mjopd_ros import bag
from mjopd_ros.client.worker import RolloutError
from mjopd_ros.config.schema import TUNER as TUNER_SCHEMA
from mjopd_ros.config.tuner import (INPROCESS_NAMESPACE, PARAMETERS, ROBOT_VALUES, TICK,
                                    tuner_config, zn_search_bounds)
from mjopd_ros.config.tuner_controller import zn_table
from mjopd_ros.config.values import ParameterError
from mjopd_ros.core.bounds import zn_bounds
from mjopd_ros.core.constraint import MarginConstraint
from mjopd_ros.core.final_check import final_fields, gain_set, tuning_check
from mjopd_ros.core.reference import NoReferenceError, reference_gains
from mjopd_ros.core.robust import sample_plants, sampled_task
from mjopd_ros.core.rollout import Task
from mjopd_ros.core.tuning import SequentialTuning
from mjopd_ros.interface.qos import reliable
from mjopd_ros.ros.parameters import check_overrides
from mjopd_ros.ros.schema import declare_all
from mjopd_ros.tuner import phases
from mjopd_ros.tuner import progress
from mjopd_ros.tuner import resume
from mjopd_ros.tuner import workers as graphs
from mjopd_ros.tuner.errors import Interrupted, TunerError
from mjopd_ros.tuner.ga import GaPhase
from mjopd_ros.tuner.recording import RunRecording
from mjopd_ros.tuner.runner import JobRunner
from mjopd_ros.tuner.stop import RunStop
from mjopd_ros.tuner.zn import zn_phase
from rclpy.node import Node


class Tuner(Node):
    """
    The tuner node (see :mod:`mjopd_ros.tuner`).

    Parameters
    ----------
    stop : RunStop, optional
        Polled for a stop request (the caller installs it as the signal handler).
    **kwargs
        Passed to :class:`rclpy.node.Node` (context, parameter_overrides, ...).

    """

    NODE_NAME = 'tuner'

    def __init__(self, *, stop=None, **kwargs):
        super().__init__(self.NODE_NAME, **kwargs)
        # The parameters on the schema typed (docs/reference.md, Parameters), the others
        # dynamically typed; tuner_config checks them all.
        values = declare_all(self, PARAMETERS, TUNER_SCHEMA)
        check_overrides(self)
        self._raw_values = values
        try:
            config = tuner_config(values)
        except ParameterError:
            if values['robot'] or values['urdf'] or values['backend'] != 'graph':
                raise
            # The robot is the first worker's (its robot_description): checked with it then.
            config = tuner_config(dict(values, **{n: PARAMETERS[n] for n in ROBOT_VALUES}))
        self.stop = stop if stop is not None else RunStop()
        self.recording = RunRecording(self.get_logger())
        self.runner = JobRunner(self, config, self.stop, self.recording)
        self.exit_status = None
        self.summary = None
        self.zn = None
        self.tuning = None
        self.constraint = None
        self.reference = None
        self.final = None
        self._phases = progress.PhaseTimer('setup', time.monotonic())
        self._resumed_from = None
        self._resume_part = 0
        self._t_start = time.monotonic()
        self._progress_pub = self.create_publisher(
            DiagnosticStatus, '~/progress', reliable(10, transient_local=True))
        self.create_timer(TICK, self._tick)

    # -- what the run holds ------------------------------------------------------------
    @property
    def config(self):
        """Return the run's configuration (rebuilt for the robot the first worker describes)."""
        return self.runner.config

    @property
    def task(self):
        """Return the task of the run; None before the setup."""
        return self.runner.task

    @property
    def stats(self):
        """Return the counts of the run: rollouts, retries, failed, recorded, ..."""
        return self.runner.stats

    @property
    def workers(self):
        """Return the worker graphs (:class:`~mjopd_ros.tuner.pool.Worker`)."""
        return self.runner.workers

    @property
    def bag_path(self):
        """Return the path of the run's bag (None: no bag)."""
        return self.recording.path

    @property
    def timings(self):
        """Return ``{phase: wall seconds}`` of the phases done."""
        return self._phases.timings

    def _tick(self):
        """Wake the executor so that the job notices stop requests and timeouts."""

    def _enter(self, phase):
        """Start a phase; add the wall time of the previous one to ``timings``."""
        self._phases.enter(phase, time.monotonic())

    def _where(self):
        """Return how far the run got, for messages."""
        return progress.where(self._phases.phase, self.tuning, self.config.settings)

    # -- the job -----------------------------------------------------------------------
    async def run(self):
        """Run the whole job; return the exit status (also in ``exit_status``)."""
        state = 'failed'
        reason = ''
        try:
            await self._phases_in_order()
            state, reason = 'completed', 'done'
            self.exit_status = 0
        except Interrupted as stop:
            state, reason = 'interrupted', str(stop)
            self.get_logger().warning(f'{reason}: closing the run ({self._where()})')
            self.exit_status = 0
        except (TunerError, RolloutError, bag.BagError, OSError) as error:
            state, reason = 'failed', str(error).splitlines()[0] if str(error) else repr(error)
            reason = f'{reason}; stopped at {self._where()}'
            self.get_logger().error(reason)
            self.exit_status = 1
        except Exception as error:  # noqa: B902 - a bug: record it, then let it surface
            state, reason = 'failed', f'{type(error).__name__}: {error}'.splitlines()[0]
            self.exit_status = 1
            self.close_bag(state, reason)
            raise
        finally:
            self.runner.ended = self.exit_status is not None
            if self.summary is None and self.tuning is not None:
                self.summary = self._summary()
            self.close_bag(state, reason)
            self._publish_final(state, reason)
        return self.exit_status

    async def _phases_in_order(self):
        """Set up, then ZN, the GA, the comparisons and the outputs, as configured."""
        await self._setup()
        config = self.config  # Rebuilt for the robot the first worker describes.
        if (config.mode in ('zn', 'zn+ga') or config.zn_first) and self.zn is None:
            await self._zn()
        if config.mode in ('ga', 'zn+ga'):
            self._enter('ga')
            await GaPhase(self.runner, self.tuning, self.zn, self._publish_progress).run()
        self.summary = self._summary()
        passed = self._final_check()
        if config.compare:
            self._enter('compare')
            await phases.compare_phase(self.runner,
                                       phases.comparisons(config, self.zn, self.tuning))
        await phases.restore_tasks(self.runner)
        gains = self._final_gains()
        if not passed:
            raise TunerError(self.final['final']['reasons'][0] + ': joints '
                             + ', '.join(self.final['final']['failed_joints'])
                             + '; no gains file written')
        phases.write_output(config, gains, self.summary, self.task, self.get_logger())
        if config.apply:
            await phases.apply(self.runner, gains)
        self._enter('done')

    def _final_check(self):
        """
        Run the final check of all joints together (docs/design.md section 10).

        ``final`` is then the summary with the check (``summary`` stays the tuning's).
        """
        if self.config.mode == 'zn' or self.tuning is None or not self.tuning.done:
            return True
        s = self.tuning.settings
        reference = gain_set(s, s.initial_kp, s.initial_kd, s.initial_ki)
        check = tuning_check(self.task, self.tuning, self.constraint, reference)
        self.final = final_fields(dict(self.summary), check, self.task, self.reference)
        return check['status'] == 'passed'

    async def _zn(self):
        """Run the ZN phase; the GA then starts from its gains or intervals (as configured)."""
        config = self.config
        self._enter('zn')
        self.zn = await zn_phase(self.runner, self.task, self.get_logger())
        if (config.bounds == 'zn' and config.zn_source == 'ours') or config.initial_from_zn \
                or config.settings.pid or config.bounds == 'margins':
            self.tuning = SequentialTuning(self._tuning_settings(), self.constraint)
        if self.recording.on:
            self.recording.write_zn(self.zn, self.tuning.state())

    def _summary(self):
        return phases.summary(self.config, self.zn, self.tuning)

    def _final_gains(self):
        return phases.final_gains(self.config, self.zn, self.tuning)

    # -- setup -------------------------------------------------------------------------
    async def _setup(self):
        config = self.config
        if self.runner.inprocess:
            robot = config.robot
            substeps = config.substeps
        else:
            robot, substeps = await graphs.setup_workers(self.runner, self._raw_values)
            config = self.config  # Rebuilt for the robot the first worker describes.
        task = Task(start=config.start, goal=config.goal, duration=config.duration,
                    control_period=config.control_period, substeps=substeps,
                    robot=robot, sensing=config.sensing, seed=config.seed)
        # The robust objective's plants (docs/design.md section 8): drawn once, set per
        # rollout.
        plants = sample_plants(task.robot, config.settings.robust_samples,
                               config.settings.robust_seed)
        self.runner.use_task(task, bag.dt_ns_of(task), plants,
                             [sampled_task(task, p) for p in plants])
        limits = config.margin_limits
        self.constraint = None if limits is None else MarginConstraint(task, *limits)
        self.tuning = SequentialTuning(config.settings, self.constraint)
        source = self._resume_source() if config.resume else None
        if source is not None:
            self._resumed_from = source.path
            self._resume_part = int(source.settings.get('resume_count', 0) or 0)
        if config.bag:
            self._start_bag(resumed=source is not None)
        if source is not None:
            self._resume_from(source)
        self._enter('ready')

    def _start_bag(self, resumed):
        """Start the run's bag (``<bag>-resumed-<n>`` when resuming)."""
        config = self.config
        path = resume.resumed_path(config.bag) if resumed else Path(config.bag)
        if not resumed and path.exists():
            raise TunerError(f'bag {path} exists: choose another path, or set resume: '
                             f'true to continue it')
        self.recording.start(path, self._settings(), config.record)

    def _tuning_settings(self):
        """Return the GA settings, with the intervals of our ZN when they come from it."""
        config = self.config
        settings = config.settings
        if self.constraint is not None and self.zn is not None:
            return self._constrained_settings(settings)
        if self.zn is not None:  # PID: the ZN-PID rule of our ZN (as mjopd tune).
            kp, ki, kd = zn_table(self.zn, config.joints, settings.pid)
            if config.initial_from_zn:
                settings = replace(settings, initial_kp=kp, initial_kd=kd)
            if settings.pid and not config.values['initial_ki']:
                settings = replace(settings, initial_ki=ki)
        if config.bounds == 'zn' and config.zn_source == 'ours' and self.zn is not None:
            try:
                bounds = zn_search_bounds(config, self.zn)
            except ValueError as error:
                raise TunerError(f'bounds: zn from our ZN: {error}') from None
            return replace(settings, bounds=bounds)
        return settings

    def _constrained_settings(self, settings):
        """Return the settings of a constrained run: the reference gains, the region."""
        config = self.config
        try:
            ki = None
            if settings.pid:  # As mjopd tune: a PD start, Ki around our ZN-PID Ki.
                kp, zn_ki, kd = zn_table(self.zn, config.joints, True)
                ki = zn_bounds(kp, kd, joints=config.joints, zn_ki=zn_ki).ki
                if not config.values['initial_ki']:
                    settings = replace(settings, initial_ki=(0.0,) * len(config.joints))
            if config.initial_from_zn:
                self.reference = reference_gains(self.task, self.constraint, self.zn)
                settings = replace(settings, initial_kp=self.reference.kp,
                                   initial_kd=self.reference.kd)
            if config.bounds == 'margins':
                settings = replace(settings,
                                   bounds=self.constraint.search_bounds(config.joints, ki))
        except (NoReferenceError, ValueError) as error:
            raise TunerError(f'min_phase_margin: {error}') from None
        return settings

    def _bounds_setting(self):
        """Return the search intervals for the bag's settings (ours: known after ZN)."""
        config = self.config
        if config.bounds == 'zn' and config.zn_source == 'ours':
            return {'kind': 'zn', 'zn_source': 'ours', 'kp_factors': list(config.kp_factors),
                    'kd_factors': list(config.kd_factors),
                    'intervals': 'our ZN gains (/mjopd/zn) times the factors'}
        return dict(config.settings.search_bounds().as_dict(), zn_source=config.zn_source)

    def _settings(self):
        return {'task': self.task, 'tuner': self.config.values,
                'tuning': self.config.settings, 'bounds': self._bounds_setting(),
                'backend': self.config.backend,
                'workers': [w.namespace for w in self.workers] if not self.runner.inprocess
                else [INPROCESS_NAMESPACE],
                'record': self.config.record,
                'resumed_from': None if self._resumed_from is None
                else str(self._resumed_from),
                'resume_count': 0 if self._resumed_from is None else self._resume_part + 1}

    # -- resume ------------------------------------------------------------------------
    def _resume_source(self):
        path = Path(self.config.bag)
        if not path.exists():
            self.get_logger().warning(f'resume: no bag at {path}: starting a new run there')
            return None
        run = resume.read_resume_run(path, lambda done: self.get_logger().info(
            f'resume: rebuilt {path} ({done["action"]}, {done["messages"]} messages)'))
        resume.check_resumable(run, path, self.config.values, bag.task_settings(self.task))
        return run

    def _resume_from(self, run):
        """Restore the last checkpoint of ``run`` and copy its records into the new bag."""
        settings = self.config.settings
        state = resume.last_checkpoint(run)
        if state is not None:
            self.zn = state.get('zn')
            self.tuning = SequentialTuning(self._tuning_settings(), self.constraint)
            self.tuning.restore(state)
        reference_done, done = resume.resume_point(state, settings)
        where = ', '.join(f'{joint} {n}/{settings.generations}' for joint, n in done.items())
        log = self.get_logger()
        log.info(f'resume: from {run.path} ({(run.status or {}).get("state", "no status")}),'
                 f' last checkpoint: generations done {where}'
                 f'{", ZN done" if self.zn else ""}')
        recording = self.recording
        if recording.on:
            copied, last_ns = resume.copy_records(run.path, recording.recorder,
                                                  self._resume_part, reference_done, done)
            if last_ns is not None:
                recording.seen(last_ns)
            log.info(f'resume: copied {copied} messages of {run.path} into {recording.path}')
        recording.best_window.update(resume.best_windows(run.rollouts, self._resume_part,
                                                         done))

    # -- progress, closing -------------------------------------------------------------
    def _publish_progress(self, message, values, level=DiagnosticStatus.OK):
        msg = DiagnosticStatus(level=level, name=self.get_fully_qualified_name(),
                               message=message, hardware_id='')
        msg.values = [KeyValue(key=str(k), value=bag.text(v)) for k, v in values.items()]
        self._progress_pub.publish(msg)

    def _status_extra(self):
        """Return what the bag's final status holds beside its state and reason."""
        config = self.config
        extra = {'phase': self._phases.phase, 'stats': dict(self.stats),
                 'bounds': self._bounds_setting(),
                 'timings': dict(self.timings), 'wall_s': time.monotonic() - self._t_start}
        if self.tuning is not None:
            if config.bounds == 'fixed' or self.zn is not None or config.zn_source == 'paper':
                extra['bounds'] = dict(self.tuning.settings.search_bounds().as_dict(),
                                       zn_source=config.zn_source)
            extra['generations_done'] = progress.tuning_generations_done(self.tuning,
                                                                         config.settings)
            extra['evaluations'] = self.tuning.evaluations
            extra['summary'] = self._summary()
        if self.final is not None:  # The final check of all joints together (section 10).
            extra.update({key: self.final[key] for key in ('final', 'profile', 'reference')
                          if key in self.final})
        last = self.recording.last_checkpoint
        if last is not None:
            extra['last_checkpoint'] = {'joint': last['joint'],
                                        'generation': last['generation']}
        if self.zn is not None:
            extra['zn'] = self.zn
        if self._resumed_from is not None:
            extra['resumed_from'] = str(self._resumed_from)
        return extra

    def close_bag(self, state, reason):
        """Close the run's bag (once) with its final ``state`` and ``reason``."""
        self.recording.close(state, reason, self._status_extra)

    def _publish_final(self, state, reason):
        values = {'state': state, 'reason': reason}
        gains = self._final_gains() if self.tuning is not None else None
        if gains is not None:
            for j, joint in enumerate(self.config.joints):
                values[f'kp_{joint}'] = gains[0][j]
                values[f'kd_{joint}'] = gains[1][j]
        if self.tuning is not None:
            values['evaluations'] = self.tuning.evaluations
        level = DiagnosticStatus.OK if state == 'completed' else DiagnosticStatus.WARN
        try:
            self._publish_progress(state, values, level)
        except Exception:  # noqa: B902 - the context may be shut down already
            pass

    def destroy_node(self):
        """Destroy the worker clients and recording subscriptions, then the node."""
        self.runner.destroy()
        return super().destroy_node()
