"""
The tuner node: the paper's GA (and our Ziegler-Nichols baseline) on live worker graphs.

``ros2 run mjopd_ros tuner`` (or ``python -m mjopd_ros.nodes.tuner``) drives the core
:class:`~mjopd_ros.core.tuning.SequentialTuning` with ask / tell. Every batch's
candidates go to every worker graph in parallel (a free worker takes the next
candidate); each rollout is a real lock-step rollout through that worker
(:class:`~mjopd_ros.client.worker.WorkerClient`: gains over the parameter
service, ``plant/reset``, ``trajectory_publisher/start``, the record rebuilt from
``executed_trajectory``). Records are deterministic, results are kept in
candidate order, so the gains and history do not depend on the number of
workers or on timing, and equal those of the in-process backend.

Phases (parameter ``mode``): ``zn`` runs the Ziegler-Nichols ultimate-gain
experiment for joint1 and joint2 (in parallel on two workers when there are
two); ``ga`` runs the GA (reference rollout, joint2, then joint1); ``zn+ga``
runs both, ZN first (the main job). Then, with ``compare: true``, the
comparison rollouts ``zn-pd`` (our ZN gains; ``zn_kp``/``zn_kd`` when given;
else the paper's), ``mj-opd`` (the tuned gains), ``zn-pd-paper`` and
``mj-opd-paper``. At the start the tuner sets the task (start/goal positions,
duration, control period, substeps, optionally friction) on every worker and
builds its core Task from the plant's own parameters, so graph and core agree.

Failures: a rollout that times out or fails (a diverged rollout is a normal,
worst-cost result) is retried once on another worker, then counted as failed
with the worst cost and a warning; a worker whose rollout timed out is put on
probation until its three nodes answer again (a node that ``mjopd sim``
restarted, say). When no worker is left for ``ready_timeout`` seconds, the run
stops with one error saying how far it got, the bag is closed as ``failed``
with that line, and ``resume`` later goes on from its last checkpoint.

Recording (parameter ``bag``, layout of :mod:`mjopd_ros.bag`): the settings,
every candidate, a progress entry and a checkpoint (``SequentialTuning.state()``
plus our ZN results under ``zn``) per generation. ``record: best`` re-runs each
generation's best candidate on one worker while subscribed raw to that
worker's ``joint_states``, ``desired_joint_states``, ``joint_commands``,
``planned_trajectory``, ``executed_trajectory`` and ``clock``, stores the
messages stamped with their header stamps and indexes the rollout as
``best/<joint>/<generation>`` (an elite that stays best is indexed again on the
same time window, not re-run); the re-run must reproduce the original record
exactly. ``record: all`` keeps raw subscriptions on every worker for the whole
run and indexes every rollout (``reference``, ``candidate/<joint>/<generation>/<index>``;
``best/...`` then points at the best candidate's window). The comparison
rollouts are recorded like ``best``. ``/mjopd/zn`` (std_msgs/String) holds the
ZN results. SIGINT/SIGTERM end the run at once: the bag is closed with state
``interrupted`` and how far the tuning got, exit status 0.

Resume (``resume: true``): the tuner reads the last checkpoint of the bag at
``bag`` (rebuilding an interrupted recording's metadata first), checks that the
run settings are the same, restores the tuning and continues into a NEW bag
``<bag>-resumed-<n>`` (first free n). The new bag starts with a copy of the
old one's records up to that checkpoint (candidates, progress, checkpoints, ZN,
the recorded rollouts), the old streams moved under ``/part<k>`` namespaces so
that they never collide with the new rollouts' stamps; so it holds the whole
run, and ends with exactly the gains and history of an uninterrupted one.

Backend ``inprocess`` runs the very same node logic with core
:func:`~mjopd_ros.core.rollout.simulate` instead of workers (the oracle); its
recorded streams are synthesized from the records under ``/inprocess``.
"""

from collections import deque
from dataclasses import dataclass
from functools import partial
import json
import math
import os
from pathlib import Path
import re
import signal
import struct
import sys
import time

from builtin_interfaces.msg import Duration
from diagnostic_msgs.msg import DiagnosticStatus
from diagnostic_msgs.msg import KeyValue
from mjopd_ros import bag as bagio
from mjopd_ros.client.worker import RolloutError, WorkerClient
from mjopd_ros.config.plant import PARAMETERS as PLANT_PARAMETERS, plant_config
from mjopd_ros.config.values import ParameterError, to_bool, to_float, to_float_list, \
    to_int, to_joints
from mjopd_ros.core import gains as core_gains
from mjopd_ros.core import ziegler_nichols
from mjopd_ros.core.objective import NORMALIZATIONS, Weights
from mjopd_ros.core.robot import JOINT_NAMES, RobotModel
from mjopd_ros.core.rollout import FAILED, RolloutRecord, simulate, Task
from mjopd_ros.core.tuning import SequentialTuning, TuningSettings
from mjopd_ros.gains_file import write_gains
from mjopd_ros.interface.names import BURST_DEPTH, NS_PER_S, set_stamp
from mjopd_ros.interface.qos import reliable
from mjopd_ros.ros.parameters import bad_parameter_errors, check_overrides, declare, \
    describe_bad_parameter
from mjopd_ros.ros.runner import init_rclpy
import numpy as np
from rcl_interfaces.msg import Parameter as ParameterMsg
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.serialization import serialize_message
from rclpy.task import Future
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory
from trajectory_msgs.msg import JointTrajectoryPoint

MODES = ('ga', 'zn', 'zn+ga')
RECORD_MODES = ('best', 'all', 'none')
BACKENDS = ('graph', 'inprocess')
FRICTION_MODES = ('viscous', 'none', 'coulomb', 'both')

PARAMETERS = {
    'workers': ['/w0', '/w1'],
    'joint_order': ['joint2', 'joint1'],
    'population': 20,
    'generations': 15,
    'crossover_probability': 0.8,
    'mutation_probability': 0.1,
    'sigma': 0.1,
    'elitism': True,
    'seed': 0,
    'kp_bounds': [0.0, 10000.0],
    'kd_bounds': [0.0, 1000.0],
    'weights.alpha': 10.0,
    'weights.beta': 0.01,
    'weights.gamma': 0.1,
    'weights.delta': 1.0,
    'normalization': 'reference',
    'initial_gains': 'zn-pd-paper',
    'initial_kp': [],
    'initial_kd': [],
    'task.start_positions': [0.0, 0.0],
    'task.goal_positions': [math.pi / 4, math.pi / 8],
    'task.duration': 2.0,
    'task.control_period': 0.001,
    'task.substeps': 4,
    'task.friction': '',
    'mode': 'ga',
    'zn_step': 0.001,
    'zn_duration': 1.0,
    'zn_hold_gains': 'zn-pd-paper',
    'zn_kp': [],
    'zn_kd': [],
    'bag': '',
    'record': 'best',
    'rollout_timeout': 30.0,
    'ready_timeout': 60.0,
    'backend': 'graph',
    'resume': False,
    'output': '',
    'apply': False,
    'compare': True,
}
"""Parameters of the tuner and their defaults (config/tuner.yaml lists them all)."""

RESULT_PARAMETERS = tuple(name for name in PARAMETERS if name not in (
    'workers', 'bag', 'record', 'rollout_timeout', 'ready_timeout', 'backend', 'resume',
    'output', 'apply', 'compare'))
"""Parameters that change the result; a resumed run must have the same values."""

TICK = 0.05
"""Wall seconds between the executor wake-ups that check for a stop request."""

WORKER_GRACE = 5.0
"""Seconds the other workers get after the first one answers at start."""

PROBE_PERIOD = 1.0
"""Seconds between health probes of a worker on probation."""

SERVICE_TIMEOUT = 10.0
"""Seconds for a parameter service of a worker to answer outside a rollout."""

MATCH_TIMEOUT = 10.0
"""Seconds to wait for the raw recording subscriptions to match their publishers."""

MATCH_SETTLE = 0.2
"""Extra seconds after the match, so that the publishers have matched us too."""

STREAM_WAIT = 3.0
"""Seconds after a recorded rollout's result within which all its stream messages arrive."""

RECORD_ATTEMPTS = 3
"""Runs of a recorded rollout before giving up on recording it (streams incomplete)."""

INPROCESS_NAMESPACE = '/inprocess'
"""Namespace of the synthesized streams of the in-process backend."""

CLOCK_PERIOD_NS = 10_000_000
"""Sim time between the synthesized clock messages (the plant's default)."""

ZN_TOPIC = '/mjopd/zn'
"""Bag topic (std_msgs/String, JSON) with the Ziegler-Nichols results."""

_STREAM_CLASSES = {'joint_states': JointState, 'desired_joint_states': JointState,
                   'joint_commands': JointState, 'planned_trajectory': JointTrajectory,
                   'executed_trajectory': JointTrajectory, 'clock': Clock}


class TunerError(Exception):
    """The run cannot go on (no worker, a bad bag to resume, ...); one line."""


class Interrupted(Exception):
    """A stop was requested (SIGINT, SIGTERM)."""


class StopRequest:
    """
    A signal handler that asks the tuner to stop; a second signal raises KeyboardInterrupt.

    Only sets a flag (safe at any point of the main thread); the tuner polls it.
    """

    def __init__(self):
        self.reason = None
        self.signum = None
        self.count = 0

    @property
    def exit_status(self):
        """Return the shell's status for the signal received: 130 (SIGINT), 143 (SIGTERM)."""
        return 128 + int(self.signum) if self.signum is not None else 0

    def __call__(self, signum, frame):
        """Record the signal (the signal-handler signature)."""
        del frame
        self.count += 1
        self.signum = signum
        self.reason = signal.Signals(signum).name
        if self.count > 1:
            raise KeyboardInterrupt

    def install(self, signals=(signal.SIGINT, signal.SIGTERM)):
        """Install as the handler of ``signals``; return the previous handlers."""
        return {sig: signal.signal(sig, self) for sig in signals}

    @staticmethod
    def restore(previous):
        """Put back handlers returned by :meth:`install`."""
        for sig, handler in previous.items():
            signal.signal(sig, handler)


# -- parameters -----------------------------------------------------------------------------
@dataclass(frozen=True)
class TunerConfig:
    """
    Validated tuner parameters.

    Attributes
    ----------
    workers : tuple of str
        Worker namespaces ('' for the root namespace).
    settings : TuningSettings
        The GA settings.
    start, goal : tuple of float
        Task boundary positions (rad).
    duration, control_period : float
        Task length and period (s).
    substeps : int
        RK4 steps per period (set on every plant).
    friction : str
        '' (the plant's own) or a friction mode set on every plant.
    mode, record, backend : str
        What to run, what to record, where rollouts run.
    zn_step, zn_duration : float
        Ziegler-Nichols set-point step (rad) and rollout length (s).
    zn_hold_gains : str
        Preset holding the other joint during ZN.
    zn_gains : tuple or None
        ``(kp, kd)`` of the ZN-PD comparison given as parameters.
    bag, output : str
        Bag directory and gains file ('' for none).
    rollout_timeout, ready_timeout : float
        Wall seconds per rollout; and for the workers at start, and for one
        to answer again when none is left during the run.
    resume, apply, compare : bool
        Continue from the bag; set the gains on the live controllers; run the
        comparison rollouts.
    values : dict
        Every parameter in canonical JSON form (recorded in the bag).

    """

    workers: tuple
    settings: TuningSettings
    start: tuple
    goal: tuple
    duration: float
    control_period: float
    substeps: int
    friction: str
    mode: str
    zn_step: float
    zn_duration: float
    zn_hold_gains: str
    zn_gains: tuple
    bag: str
    record: str
    rollout_timeout: float
    ready_timeout: float
    backend: str
    resume: bool
    output: str
    apply: bool
    compare: bool
    values: dict


def _choice(value, name, choices):
    if not isinstance(value, str) or value not in choices:
        raise ParameterError(f'{name} must be one of {list(choices)}, got {value!r}')
    return value


def _string(value, name):
    if not isinstance(value, str):
        raise ParameterError(f'{name} must be a string, got {value!r}')
    return value


def _probability(value, name):
    value = to_float(value, name)
    if not 0.0 <= value <= 1.0:
        raise ParameterError(f'{name} must be in [0, 1], got {value}')
    return value


def _bounds(value, name):
    low, high = to_float_list(value, name, 2)
    if not low < high:
        raise ParameterError(f'{name} needs low < high, got [{low}, {high}]')
    return (low, high)


def _workers(value):
    if isinstance(value, str) or not hasattr(value, '__len__'):
        raise ParameterError(f'workers must be a list of namespaces, got {value!r}')
    out = []
    for entry in value:
        if not isinstance(entry, str):
            raise ParameterError(f'workers must hold strings, got {entry!r}')
        namespace = bagio.namespace_name(entry)
        if namespace and not re.fullmatch(r'(/[A-Za-z_][A-Za-z0-9_]*)+', namespace):
            raise ParameterError(f'workers: {entry!r} is not a valid namespace')
        if namespace in out:
            raise ParameterError(f'workers: {entry!r} is listed twice')
        out.append(namespace)
    return tuple(out)


def _optional_gains(values, kp_name, kd_name):
    kp, kd = values[kp_name], values[kd_name]
    for name, value in ((kp_name, kp), (kd_name, kd)):
        if isinstance(value, str) or not hasattr(value, '__len__'):
            raise ParameterError(f'{name} must be a list of 2 gains (or empty), got '
                                 f'{value!r}')
    if (len(kp) == 0) != (len(kd) == 0):
        raise ParameterError(f'{kp_name}: give {kp_name} and {kd_name} together '
                             f'(or neither)')
    if len(kp) == 0:
        return None
    return (tuple(to_float_list(kp, kp_name, 2, nonnegative=True)),
            tuple(to_float_list(kd, kd_name, 2, nonnegative=True)))


def _preset(value, name):
    return _choice(value, name, sorted(core_gains.PRESETS))


def tuner_config(values):
    """
    Return a :class:`TunerConfig` from ``{parameter: value}``; ParameterError names a bad one.

    Parameters
    ----------
    values : dict
        A value for every name of :data:`PARAMETERS`.

    """
    v = dict(values)
    workers = _workers(v['workers'])
    joint_order = tuple(to_joints(v['joint_order'], 'joint_order'))
    if sorted(joint_order) != sorted(JOINT_NAMES):
        raise ParameterError(f'joint_order must name each of {list(JOINT_NAMES)} once, '
                             f'got {list(joint_order)}')
    population = to_int(v['population'], 'population', minimum=2)
    generations = to_int(v['generations'], 'generations', minimum=1)
    pc = _probability(v['crossover_probability'], 'crossover_probability')
    pm = _probability(v['mutation_probability'], 'mutation_probability')
    sigma = to_float(v['sigma'], 'sigma', nonnegative=True)
    elitism = to_bool(v['elitism'], 'elitism')
    seed = to_int(v['seed'], 'seed', minimum=0)
    kp_bounds = _bounds(v['kp_bounds'], 'kp_bounds')
    kd_bounds = _bounds(v['kd_bounds'], 'kd_bounds')
    weights = {key: to_float(v[f'weights.{key}'], f'weights.{key}', nonnegative=True)
               for key in ('alpha', 'beta', 'gamma', 'delta')}
    normalization = _choice(v['normalization'], 'normalization', NORMALIZATIONS)
    initial_preset = _preset(v['initial_gains'], 'initial_gains')
    initial = _optional_gains(v, 'initial_kp', 'initial_kd') or core_gains.preset(initial_preset)
    start = tuple(to_float_list(v['task.start_positions'], 'task.start_positions', 2))
    goal = tuple(to_float_list(v['task.goal_positions'], 'task.goal_positions', 2))
    duration = to_float(v['task.duration'], 'task.duration', positive=True)
    period = to_float(v['task.control_period'], 'task.control_period', positive=True)
    substeps = to_int(v['task.substeps'], 'task.substeps', minimum=1)
    friction = _string(v['task.friction'], 'task.friction')
    if friction:
        _choice(friction, 'task.friction', FRICTION_MODES)
    try:
        Task(start=start, goal=goal, duration=duration, control_period=period,
             substeps=substeps)
    except ValueError as error:
        raise ParameterError(f'task.duration/task.control_period: {error}') from None
    mode = _choice(v['mode'], 'mode', MODES)
    zn_step = to_float(v['zn_step'], 'zn_step', positive=True)
    zn_duration = to_float(v['zn_duration'], 'zn_duration', positive=True)
    if zn_duration < 10 * period:
        raise ParameterError(f'zn_duration must be at least 10 control periods, got '
                             f'{zn_duration}')
    zn_hold = _preset(v['zn_hold_gains'], 'zn_hold_gains')
    zn_gains = _optional_gains(v, 'zn_kp', 'zn_kd')
    bag = _string(v['bag'], 'bag')
    record = _choice(v['record'], 'record', RECORD_MODES)
    rollout_timeout = to_float(v['rollout_timeout'], 'rollout_timeout', positive=True)
    ready_timeout = to_float(v['ready_timeout'], 'ready_timeout', positive=True)
    backend = _choice(v['backend'], 'backend', BACKENDS)
    resume = to_bool(v['resume'], 'resume')
    output = _string(v['output'], 'output')
    apply = to_bool(v['apply'], 'apply')
    compare = to_bool(v['compare'], 'compare')
    if resume and not bag:
        raise ParameterError('resume: true needs the bag to resume from (parameter bag)')
    if backend == 'graph' and not workers:
        raise ParameterError('workers: the graph backend needs at least one namespace')
    try:
        settings = TuningSettings(
            joint_order=joint_order, population=population, generations=generations,
            crossover_probability=pc, mutation_probability=pm, sigma=sigma, elitism=elitism,
            seed=seed, kp_bounds=kp_bounds, kd_bounds=kd_bounds, weights=Weights(**weights),
            normalization=normalization, initial_kp=tuple(initial[0]),
            initial_kd=tuple(initial[1]))
    except ValueError as error:
        raise ParameterError(str(error)) from None
    canonical = {
        'workers': list(workers), 'joint_order': list(joint_order), 'population': population,
        'generations': generations, 'crossover_probability': pc, 'mutation_probability': pm,
        'sigma': sigma, 'elitism': elitism, 'seed': seed, 'kp_bounds': list(kp_bounds),
        'kd_bounds': list(kd_bounds), 'normalization': normalization,
        'initial_gains': initial_preset, 'initial_kp': list(settings.initial_kp),
        'initial_kd': list(settings.initial_kd), 'task.start_positions': list(start),
        'task.goal_positions': list(goal), 'task.duration': duration,
        'task.control_period': period, 'task.substeps': substeps, 'task.friction': friction,
        'mode': mode, 'zn_step': zn_step, 'zn_duration': zn_duration,
        'zn_hold_gains': zn_hold, 'zn_kp': list(zn_gains[0]) if zn_gains else [],
        'zn_kd': list(zn_gains[1]) if zn_gains else [], 'bag': bag, 'record': record,
        'rollout_timeout': rollout_timeout, 'ready_timeout': ready_timeout,
        'backend': backend, 'resume': resume, 'output': output, 'apply': apply,
        'compare': compare}
    canonical.update({f'weights.{key}': value for key, value in weights.items()})
    return TunerConfig(
        workers=workers, settings=settings, start=start, goal=goal, duration=duration,
        control_period=period, substeps=substeps, friction=friction, mode=mode,
        zn_step=zn_step, zn_duration=zn_duration, zn_hold_gains=zn_hold, zn_gains=zn_gains,
        bag=bag, record=record, rollout_timeout=rollout_timeout, ready_timeout=ready_timeout,
        backend=backend, resume=resume, output=output, apply=apply, compare=compare,
        values={name: canonical[name] for name in PARAMETERS})


def parameter_overrides(values):
    """Return rclpy Parameters for ``{name: value}`` (empty lists are left to the defaults)."""
    out = []
    for name, value in values.items():
        if name not in PARAMETERS:
            raise ParameterError(f'{name}: unknown parameter (known: '
                                 f'{sorted(PARAMETERS)})')
        if isinstance(value, (list, tuple)):
            if not value:
                continue
            value = list(value)
            if all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in value):
                value = [float(x) for x in value]
        out.append(Parameter(name, value=value))
    return out


# -- helpers --------------------------------------------------------------------------------
class _Yield:
    """An awaitable that hands control back to the executor once."""

    def __await__(self):
        yield


def failed_record(task, reason):
    """Return an empty 'failed' RolloutRecord of ``task`` (its cost is the worst)."""
    empty = np.empty((0, 2))
    return RolloutRecord.from_arrays(task.trajectory, empty, empty, empty, status=FAILED,
                                     reason=reason)


def records_equal(a, b):
    """Return True when two rollout records are bit for bit the same."""
    return (a.status == b.status and a.q.shape == b.q.shape and np.array_equal(a.q, b.q)
            and np.array_equal(a.qd, b.qd) and np.array_equal(a.tau, b.tau))


def header_stamp_ns(data):
    """Return the header stamp (ns) of a serialized JointState, JointTrajectory or Clock."""
    sec, nanosec = struct.unpack_from('<iI' if data[1] else '>iI', data, 4)
    return sec * NS_PER_S + nanosec


def zn_json(results):
    """Return ``{joint: {ku, tu, kp, kd, rollouts}}`` of ZNResults (as ``mjopd zn --json``)."""
    return {name: {'ku': r.ku, 'tu': r.tu, 'kp': r.kp, 'kd': r.kd, 'rollouts': r.rollouts}
            for name, r in results.items()}


def zn_gains_of(zn):
    """Return ``(kp, kd)`` vectors of ZN results as in :func:`zn_json`."""
    return (tuple(float(zn[j]['kp']) for j in JOINT_NAMES),
            tuple(float(zn[j]['kd']) for j in JOINT_NAMES))


def done_generations(state, settings):
    """Return ``(reference done, {joint: generations done})`` of a tuning checkpoint."""
    done = {}
    for i, joint in enumerate(settings.joint_order):
        if i < state['joint_index']:
            done[joint] = settings.generations
        elif i == state['joint_index'] and state.get('solver'):
            done[joint] = int(state['solver']['generation'])
        else:
            done[joint] = 0
    return state.get('reference_terms') is not None, done


def resumed_path(path):
    """Return the first free ``<base>-resumed-<n>`` for a bag at ``path``."""
    base = re.sub(r'-resumed-\d+$', '', str(Path(path)))
    n = 1
    while os.path.exists(f'{base}-resumed-{n}'):
        n += 1
    return Path(f'{base}-resumed-{n}')


def _part_namespace(namespace, part):
    namespace = bagio.namespace_name(namespace)
    if re.match(r'^/part\d+(/|$)', namespace):
        return namespace
    return f'/part{part}{namespace}'


def synthesized_streams(namespace, start_ns, record, trajectory, joints=JOINT_NAMES):
    """
    Yield ``(topic, msgtype, data, stamp_ns)`` of the streams a graph would have sent.

    For the in-process backend: ``joint_states`` (effort = the torque applied over
    the interval that ended at the stamp), ``desired_joint_states``,
    ``joint_commands`` (the saturated torque), ``planned_trajectory``,
    ``executed_trajectory`` and ``clock``, stamped ``start_ns + k dt``.
    """
    dt_ns = int(round(trajectory.dt * NS_PER_S))
    joints = list(joints)
    count = record.q.shape[0]
    topic = {name: bagio.stream_topic(namespace, name) for name in bagio.STREAMS}

    def stamped(msg, ns):
        set_stamp(msg.header.stamp, ns)
        return msg

    def point(k, **fields):
        p = JointTrajectoryPoint(**fields)
        offset = k * dt_ns
        p.time_from_start = Duration(sec=offset // NS_PER_S,
                                     nanosec=offset % NS_PER_S)
        return p

    position = trajectory.position.tolist()
    velocity = trajectory.velocity.tolist()
    acceleration = trajectory.acceleration.tolist()
    plan = stamped(JointTrajectory(joint_names=joints), start_ns)
    plan.points = [point(k, positions=position[k], velocities=velocity[k],
                         accelerations=acceleration[k]) for k in range(len(position))]
    yield topic['planned_trajectory'], bagio.TRAJECTORY, serialize_message(plan), start_ns
    for k in range(len(position)):
        msg = stamped(JointState(name=joints, position=position[k], velocity=velocity[k]),
                      start_ns + k * dt_ns)
        yield (topic['desired_joint_states'], bagio.JOINT_STATE, serialize_message(msg),
               start_ns + k * dt_ns)
    q, qd, tau = record.q.tolist(), record.qd.tolist(), record.tau.tolist()
    for k in range(count):
        stamp = start_ns + k * dt_ns
        applied = tau[k - 1] if k > 0 else [0.0, 0.0]
        msg = stamped(JointState(name=joints, position=q[k], velocity=qd[k], effort=applied),
                      stamp)
        yield topic['joint_states'], bagio.JOINT_STATE, serialize_message(msg), stamp
        msg = stamped(JointState(name=joints, effort=tau[k]), stamp)
        yield topic['joint_commands'], bagio.JOINT_STATE, serialize_message(msg), stamp
    end_ns = start_ns + max(count - 1, 0) * dt_ns
    for stamp in list(range(start_ns, end_ns, CLOCK_PERIOD_NS)) + [end_ns]:
        msg = Clock()
        set_stamp(msg.clock, stamp)
        yield topic['clock'], bagio.CLOCK, serialize_message(msg), stamp
    executed = stamped(JointTrajectory(joint_names=joints), start_ns)
    executed.points = [point(k, positions=q[k], velocities=qd[k], effort=tau[k])
                       for k in range(count)]
    yield topic['executed_trajectory'], bagio.TRAJECTORY, serialize_message(executed), start_ns


class StreamCapture:
    """
    Raw subscriptions to one worker's rollout streams, buffered with their header stamps.

    Parameters
    ----------
    node : rclpy.node.Node
        The node that owns the subscriptions.
    namespace : str
        The worker's namespace.

    """

    def __init__(self, node, namespace):
        self.node = node
        self.namespace = bagio.namespace_name(namespace)
        self.messages = {name: [] for name in bagio.STREAMS}
        self.stamps = {name: set() for name in bagio.STREAMS}
        self.subscriptions = []
        for name in bagio.STREAMS:
            depth = 1000 if name == 'clock' else BURST_DEPTH
            self.subscriptions.append(node.create_subscription(
                _STREAM_CLASSES[name], bagio.stream_topic(namespace, name),
                partial(self._store, name), reliable(depth), raw=True))

    def _store(self, name, data):
        stamp = header_stamp_ns(data)
        self.messages[name].append((stamp, data))
        self.stamps[name].add(stamp)

    def matched(self):
        """Return True when every subscription has matched its publisher."""
        return all(sub.get_publisher_count() >= 1 for sub in self.subscriptions)

    def clear(self):
        """Drop everything buffered."""
        for name in self.messages:
            self.messages[name] = []
            self.stamps[name] = set()

    def complete(self, start_ns, samples, dt_ns):
        """Return True when the streams hold every sample of the rollout at ``start_ns``."""
        expected = set(range(start_ns, start_ns + samples * dt_ns, dt_ns))
        return (all(expected <= self.stamps[name]
                    for name in ('joint_states', 'desired_joint_states', 'joint_commands'))
                and start_ns in self.stamps['planned_trajectory']
                and start_ns in self.stamps['executed_trajectory'])

    def window(self, start_ns, last_ns):
        """Yield ``(topic, msgtype, data, stamp)`` of the messages stamped in [start, last]."""
        for name, messages in self.messages.items():
            topic = bagio.stream_topic(self.namespace, name)
            msgtype = bagio.STREAMS[name]
            for stamp, data in messages:
                if start_ns <= stamp <= last_ns:
                    yield topic, msgtype, data, stamp

    def destroy(self):
        """Destroy the subscriptions."""
        for sub in self.subscriptions:
            self.node.destroy_subscription(sub)
        self.subscriptions = []


class _Job:
    """One rollout to run: gains, task, and whether (and as what) to record it."""

    def __init__(self, kp, kd, task, *, label=None, expected=None, what=''):
        self.kp = tuple(float(v) for v in kp)
        self.kd = tuple(float(v) for v in kd)
        self.task = task
        self.label = label
        self.expected = expected
        self.what = what or label or 'rollout'
        self.future = Future()
        self.tried = set()
        self.failures = 0
        self.worker = None
        self.window = None  # (namespace, start_ns, end_ns, samples, status) once recorded


class _Worker:
    """A worker graph as the tuner sees it."""

    def __init__(self, namespace, client):
        self.namespace = namespace
        self.client = client
        self.state = 'new'  # free, busy, probation, down
        self.task = None
        self.checked = False
        self.capture = None
        self.rollouts = 0

    @property
    def name(self):
        """Return the namespace for messages ('/' for the root)."""
        return self.namespace or '/'


# -- the node -------------------------------------------------------------------------------
class Tuner(Node):
    """
    The tuner node (see the module docstring).

    Parameters
    ----------
    stop : StopRequest, optional
        Polled for a stop request (the caller installs it as the signal handler).
    **kwargs
        Passed to :class:`rclpy.node.Node` (context, parameter_overrides, ...).

    """

    NODE_NAME = 'tuner'

    def __init__(self, *, stop=None, **kwargs):
        super().__init__(self.NODE_NAME, **kwargs)
        values = {name: declare(self, name, default)
                  for name, default in PARAMETERS.items()}
        check_overrides(self)
        self.config = tuner_config(values)
        self.stop = stop if stop is not None else StopRequest()
        self.exit_status = None
        self.summary = None
        self.stats = {'rollouts': 0, 'retries': 0, 'failed': 0, 'recorded': 0,
                      'mismatches': 0}
        self.zn = None
        self.task = None
        self.tuning = None
        self.recorder = None
        self.bag_path = None
        self.workers = []
        self._queue = deque()
        self._stamp_ns = 0
        self._inprocess_clock_ns = 0
        self._best_window = {}
        self._phase = 'setup'
        self.timings = {}
        self._phase_start = time.monotonic()
        self._position = {}
        self._resumed_from = None
        self._resume_part = 0
        self._t_start = time.monotonic()
        self._t_rollouts = None
        self._no_worker_since = None
        self._last_checkpoint = None
        self._progress_pub = self.create_publisher(
            DiagnosticStatus, '~/progress', reliable(10, transient_local=True))
        self.create_timer(TICK, self._tick)

    # -- small tools -------------------------------------------------------------------
    def _tick(self):
        """Wake the executor so that the job notices stop requests and timeouts."""

    def _enter(self, phase):
        """Start a phase; add the wall time of the previous one to ``timings``."""
        now = time.monotonic()
        self.timings[self._phase] = self.timings.get(self._phase, 0.0) + now - self._phase_start
        self._phase = phase
        self._phase_start = now

    def _check_stop(self):
        if self.stop.reason is not None:
            raise Interrupted(f'stopped by {self.stop.reason}')
        if self._no_worker_since is not None and \
                time.monotonic() - self._no_worker_since > self.config.ready_timeout:
            names = ', '.join(w.name for w in self.workers)
            raise TunerError(f'all worker graphs are gone: none of {names} has answered for '
                             f'{time.monotonic() - self._no_worker_since:.0f} s '
                             f'(ready_timeout {self.config.ready_timeout:g} s)')

    async def _await(self, future, timeout=None, what='', interruptible=True):
        """Return the result of ``future`` once done; Interrupted on a stop request."""
        deadline = None if timeout is None else time.monotonic() + timeout
        while True:
            if interruptible:
                self._check_stop()
            if future.done():
                return future.result()
            if deadline is not None and time.monotonic() > deadline:
                raise RolloutError(f'{what}: no answer within {timeout} s')
            await _Yield()

    async def _sleep(self, seconds, interruptible=True):
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            if interruptible:
                self._check_stop()
            await _Yield()

    def _next_stamp(self):
        self._stamp_ns += 1
        return self._stamp_ns

    def _seen(self, end_ns):
        self._stamp_ns = max(self._stamp_ns, int(end_ns))

    def _info(self, text):
        self.get_logger().info(text)

    def _warn(self, text):
        self.get_logger().warning(text)

    @property
    def inprocess(self):
        """Return True for the in-process backend."""
        return self.config.backend == 'inprocess'

    # -- the job -----------------------------------------------------------------------
    async def run(self):
        """Run the whole job; return the exit status (also in ``exit_status``)."""
        config = self.config
        state = 'failed'
        reason = ''
        try:
            await self._setup()
            if config.mode in ('zn', 'zn+ga') and self.zn is None:
                await self._zn_phase()
            if config.mode in ('ga', 'zn+ga'):
                await self._ga_phase()
            self.summary = self._summary()
            if config.compare:
                await self._compare_phase()
            await self._restore_tasks()
            self._write_output()
            if config.apply:
                await self._apply()
            self._enter('done')
            state, reason = 'completed', 'done'
            self.exit_status = 0
        except Interrupted as stop:
            state, reason = 'interrupted', str(stop)
            self._warn(f'{reason}: closing the run ({self._where()})')
            self.exit_status = 0
        except (TunerError, RolloutError, bagio.BagError, OSError) as error:
            state, reason = 'failed', str(error).splitlines()[0] if str(error) else repr(error)
            reason = f'{reason}; stopped at {self._where()}'
            self.get_logger().error(reason)
            self.exit_status = 1
        except Exception as error:  # noqa: B902 - a bug: record it, then let it surface
            state, reason = 'failed', f'{type(error).__name__}: {error}'.splitlines()[0]
            self.exit_status = 1
            self._close(state, reason)
            raise
        finally:
            if self.summary is None and self.tuning is not None:
                self.summary = self._summary()
            self._close(state, reason)
            self._publish_final(state, reason)
        return self.exit_status

    def _where(self):
        """Return how far the run got, for messages."""
        if self.tuning is None:
            return f'phase {self._phase}'
        done = ', '.join(f'{joint} {n}/{self.config.settings.generations}'
                         for joint, n in self._generations_done().items())
        return f'phase {self._phase}; generations done: {done}; ' \
               f'{self.tuning.evaluations} evaluations'

    def _generations_done(self):
        tuning = self.tuning
        state = {'joint_index': tuning.joint_index, 'reference_terms': tuning.reference_terms,
                 'solver': None if tuning.solver is None or tuning.done
                 else {'generation': tuning.solver.generation}}
        return done_generations(state, self.config.settings)[1]

    def _summary(self):
        summary = self.tuning.summary() if self.tuning is not None else {}
        if self.zn is not None:
            summary['zn'] = self.zn
            if self.config.mode == 'zn':  # The result of the run is the ZN gains.
                kp, kd = zn_gains_of(self.zn)
                summary['gains'] = {joint: {'p': kp[j], 'd': kd[j]}
                                    for j, joint in enumerate(JOINT_NAMES)}
        return summary

    # -- setup -------------------------------------------------------------------------
    async def _setup(self):
        config = self.config
        if self.inprocess:
            robot = RobotModel().with_friction(config.friction) if config.friction \
                else RobotModel()
            substeps = config.substeps
        else:
            robot, substeps = await self._setup_workers()
        self.task = Task(start=config.start, goal=config.goal, duration=config.duration,
                         control_period=config.control_period, substeps=substeps,
                         robot=robot)
        self._dt_ns = bagio.dt_ns_of(self.task)
        self.tuning = SequentialTuning(config.settings)
        source = self._resume_source() if config.resume else None
        if source is not None:
            self._resumed_from = source.path
            self._resume_part = int(source.settings.get('resume_count', 0) or 0)
        if config.bag:
            path = resumed_path(config.bag) if source is not None else Path(config.bag)
            if source is None and path.exists():
                raise TunerError(f'bag {path} exists: choose another path, or set resume: '
                                 f'true to continue it')
            path.parent.mkdir(parents=True, exist_ok=True)
            self.recorder = bagio.BagRecorder(path, self._settings())
            self.bag_path = path
            self._info(f'recording to {path} (record: {config.record})')
        if source is not None:
            self._resume_from(source)
        self._enter('ready')

    def _settings(self):
        return {'task': self.task, 'tuner': self.config.values,
                'tuning': self.config.settings, 'backend': self.config.backend,
                'workers': [w.namespace for w in self.workers] if not self.inprocess
                else [INPROCESS_NAMESPACE],
                'record': self.config.record,
                'resumed_from': None if self._resumed_from is None
                else str(self._resumed_from),
                'resume_count': 0 if self._resumed_from is None else self._resume_part + 1}

    async def _setup_workers(self):
        config = self.config
        self.workers = [_Worker(ns, WorkerClient(self, ns)) for ns in config.workers]
        names = ', '.join(w.name for w in self.workers)
        begin = time.monotonic()
        first_ready = None
        while True:
            self._check_stop()
            ready = [w for w in self.workers if w.client.services_ready()]
            now = time.monotonic()
            if len(ready) == len(self.workers):
                break
            if ready and first_ready is None:
                first_ready = now
            if first_ready is not None and now - first_ready > WORKER_GRACE:
                break
            if now - begin > config.ready_timeout:
                if not ready:
                    raise TunerError(f'no worker graph answers under {names} within '
                                     f'{config.ready_timeout:g} s (start them with mjopd sim '
                                     f'--workers N, or set the parameter workers)')
                break
            await _Yield()
        robot = substeps = None
        for worker in ready:
            try:
                robot, substeps = await self._check_plant(worker)
                break
            except RolloutError as error:
                self._warn(f'{worker.name}: {error}; on probation')
                worker.state = 'probation'
        if robot is None:
            raise TunerError(f'no worker plant answers its parameter services ({names})')
        self._robot = robot
        self._substeps = substeps
        for worker in self.workers:
            if worker.state == 'new' and worker in ready:
                worker.state = 'free'
            elif worker.state != 'free':
                if worker not in ready:
                    self._warn(f'{worker.name}: no graph answers yet; on probation (it joins '
                               f'when it answers)')
                worker.state = 'probation'
                self.executor.create_task(self._probe, worker)
        self._info(f'workers: {", ".join(w.name for w in self.workers if w.state == "free")}'
                   f' ready, plant substeps {substeps}, friction viscous '
                   f'{list(robot.viscous)} coulomb {list(robot.coulomb)}')
        return robot, substeps

    async def _check_plant(self, worker):
        """Set substeps (and friction) on the plant; return its (robot, substeps)."""
        client = worker.client
        config = self.config
        updates = [Parameter('substeps', Parameter.Type.INTEGER, int(config.substeps))]
        if config.friction:
            robot = RobotModel().with_friction(config.friction)
            updates += [Parameter('friction.viscous', Parameter.Type.DOUBLE_ARRAY,
                                  [float(v) for v in robot.viscous]),
                        Parameter('friction.coulomb', Parameter.Type.DOUBLE_ARRAY,
                                  [float(v) for v in robot.coulomb])]
        await self._await(client.set_parameters_async(client.plant_parameters, updates, 'plant'),
                          SERVICE_TIMEOUT, f'{worker.name}/plant parameters')
        names = ['joints'] + list(PLANT_PARAMETERS)
        response = await self._await(client.plant_parameters.get_parameters(names),
                                     SERVICE_TIMEOUT, f'{worker.name}/plant parameters')
        if response is None or len(response.values) != len(names):
            raise RolloutError(f'{worker.name}/plant parameters got no answer')
        values = {name: Parameter.from_parameter_msg(ParameterMsg(name=name, value=value)).value
                  for name, value in zip(names, response.values)}
        try:
            plant = plant_config(values)
        except ParameterError as error:
            raise RolloutError(f'{worker.name}/plant: {error}') from None
        if list(plant.joints) != list(JOINT_NAMES):
            raise TunerError(f'{worker.name}/plant joints {list(plant.joints)} differ from '
                             f'{list(JOINT_NAMES)}')
        worker.checked = True
        return plant.robot, plant.substeps

    async def _configure(self, worker, task):
        """Set ``task`` on the worker's publisher and plant; check the plan equals the core's."""
        client = worker.client
        if not worker.checked:
            robot, substeps = await self._check_plant(worker)
            if robot != self._robot or substeps != self._substeps:
                worker.state = 'down'
                raise TunerError(f'{worker.name}: its plant differs from the first worker '
                                 f'(robot {robot}, substeps {substeps}); not used')
        worker.task = None
        initial = task.start if task.initial_positions is None else task.initial_positions
        await self._await(client.set_task_parameters_async(
            start=task.start, goal=task.goal, initial_positions=initial, t0=task.t0,
            duration=task.duration, control_period=task.control_period),
            SERVICE_TIMEOUT, f'{worker.name} task parameters', interruptible=False)
        joints, _, trajectory = await self._await(
            client.task_async(), SERVICE_TIMEOUT, f'{worker.name}/trajectory_publisher',
            interruptible=False)
        reference = task.trajectory
        if list(joints) != list(JOINT_NAMES) or trajectory.n_samples != reference.n_samples \
                or not np.array_equal(trajectory.position, reference.position) \
                or not np.array_equal(trajectory.velocity, reference.velocity):
            worker.state = 'down'
            raise TunerError(f'{worker.name}: its planned trajectory differs from the task '
                             f'(check its boundary velocities and accelerations); not used')
        worker.task = task

    # -- resume ------------------------------------------------------------------------
    def _resume_source(self):
        path = Path(self.config.bag)
        if not path.exists():
            self._warn(f'resume: no bag at {path}: starting a new run there')
            return None
        try:
            run = bagio.read_run(path, labels=[])
        except bagio.BagError as first:
            try:
                done = bagio.recover(path)
                self._info(f'resume: rebuilt {path} ({done["action"]}, {done["messages"]} '
                           f'messages)')
                run = bagio.read_run(path, labels=[])
            except bagio.BagError:
                raise TunerError(f'resume: {first}') from None
        old = run.settings.get('tuner') or {}
        for name in RESULT_PARAMETERS:
            if name not in old:
                raise TunerError(f'resume: {path} has no tuner setting {name}; not a tuner bag?')
            if old[name] != self.config.values[name]:
                raise TunerError(f'resume: {path} was recorded with {name}={old[name]!r}, '
                                 f'this run has {name}={self.config.values[name]!r}')
        if run.settings.get('task') != bagio.task_settings(self.task):
            raise TunerError(f'resume: {path} was recorded on another task or plant '
                             f'({run.settings.get("task")})')
        return run

    def _resume_from(self, run):
        """Restore the last checkpoint of ``run`` and copy its records into the new bag."""
        state = run.checkpoints[-1] if run.checkpoints else None
        settings = self.config.settings
        if state is not None:
            self.tuning.restore(state)
            self.zn = state.get('zn')
            reference_done, done = done_generations(state, settings)
        else:
            reference_done, done = False, dict.fromkeys(settings.joint_order, 0)
        where = ', '.join(f'{joint} {n}/{settings.generations}' for joint, n in done.items())
        self._info(f'resume: from {run.path} ({(run.status or {}).get("state", "no status")}),'
                   f' last checkpoint: generations done {where}'
                   f'{", ZN done" if self.zn else ""}')
        if self.recorder is not None:
            copied = self._copy_records(run, reference_done, done)
            self._info(f'resume: copied {copied} messages of {run.path} into {self.bag_path}')
        part = self._resume_part
        for entry in run.rollouts:
            label = entry['label']
            match = re.fullmatch(r'best/(\w+)/(\d+)', label)
            if match and int(match.group(2)) <= done.get(match.group(1), 0):
                self._best_window[match.group(1)] = (
                    _part_namespace(entry['namespace'], part), entry['start_ns'],
                    entry['end_ns'], entry['samples'], entry['status'])

    def _keep(self, label_or_values, reference_done, done):
        if isinstance(label_or_values, dict):
            joint = label_or_values.get('joint') or ''
            generation = label_or_values.get('generation', 0)
            if not joint or joint == 'reference':
                return reference_done
            return isinstance(generation, int) and generation <= done.get(joint, 0)
        label = label_or_values
        if label == 'reference':
            return reference_done
        match = re.fullmatch(r'(?:best|candidate)/(\w+)/(\d+)(?:/\d+)?', label)
        return bool(match) and int(match.group(2)) <= done.get(match.group(1), 0)

    def _copy_records(self, run, reference_done, done):
        recorder = self.recorder
        part = self._resume_part
        copied = 0
        with bagio.BagReader(run.path) as reader:
            for topic, msgtype, stamp, data in reader.messages():
                if topic in (bagio.SETTINGS_TOPIC, bagio.STATUS_TOPIC):
                    continue
                stream = bagio.split_stream_topic(topic)
                if stream is not None:
                    namespace, name = stream
                    recorder.write_raw(bagio.stream_topic(_part_namespace(namespace, part),
                                                          name), msgtype, data, stamp)
                elif topic in (bagio.CANDIDATES_TOPIC, bagio.PROGRESS_TOPIC,
                               bagio.ROLLOUTS_TOPIC):
                    msg = bagio.deserialize(msgtype, data)
                    values = {kv.key: bagio.parse_value(kv.key, kv.value) for kv in msg.values}
                    if topic == bagio.ROLLOUTS_TOPIC:
                        if not self._keep(values.get('label', ''), reference_done, done):
                            continue
                        for kv in msg.values:
                            if kv.key == 'namespace':
                                kv.value = _part_namespace(kv.value, part)
                        data = bagio.serialize(msgtype, msg)
                    elif not self._keep(values, reference_done, done):
                        continue
                    recorder.write_raw(topic, msgtype, data, stamp)
                else:
                    recorder.write_raw(topic, msgtype, data, stamp)
                self._seen(stamp)
                copied += 1
        recorder.flush()
        return copied

    # -- dispatching -------------------------------------------------------------------
    def _submit(self, job, front=False):
        """Queue a job (``front``: before the others); return it."""
        if self.inprocess:
            self._run_inprocess(job)
            return job
        if front:
            self._queue.appendleft(job)
        else:
            self._queue.append(job)
        self._dispatch()
        return job

    def _dispatch(self):
        if self._t_rollouts is None:
            self._t_rollouts = time.monotonic()
        alive = [w for w in self.workers if w.state in ('free', 'busy')]
        if alive:
            self._no_worker_since = None
        elif self._queue and self._no_worker_since is None:
            self._no_worker_since = time.monotonic()
        for job in list(self._queue):
            free = [w for w in self.workers if w.state == 'free']
            if not free:
                break
            untried = [w for w in free if w.namespace not in job.tried]
            if not untried:
                # Retry on another worker when one may become free; else on a tried one.
                if any(w.namespace not in job.tried and w.state == 'busy'
                       for w in self.workers):
                    continue
                untried = free
            untried.sort(key=lambda w: (w.task != job.task, self.workers.index(w)))
            worker = untried[0]
            self._queue.remove(job)
            worker.state = 'busy'
            self.executor.create_task(self._run_job, worker, job)

    async def _run_job(self, worker, job):
        suspect = False
        failure = None
        record = None
        try:
            record = await self._attempt(worker, job)
            if record.status == FAILED:
                failure = f'rollout failed: {record.reason}'
        except RolloutError as error:
            failure = str(error)
            suspect = True
        except TunerError as error:
            failure = str(error)
        except Exception as error:  # noqa: B902 - keep the pool alive, report the bug
            failure = f'{type(error).__name__}: {error}'
            suspect = True
        if failure is None:
            worker.rollouts += 1
            self.stats['rollouts'] += 1
            job.worker = worker.namespace
            if worker.state == 'busy':
                worker.state = 'free'
            job.future.set_result(record)
        else:
            job.tried.add(worker.namespace)
            job.failures += 1
            if worker.state == 'busy':
                worker.state = 'probation' if suspect else 'free'
            if worker.state == 'probation':
                self.executor.create_task(self._probe, worker)
            if job.failures < 2:
                self.stats['retries'] += 1
                self._warn(f'{worker.name}: {job.what}: {failure}; retrying on another worker')
                self._queue.appendleft(job)
            else:
                self.stats['failed'] += 1
                self._warn(f'{worker.name}: {job.what}: {failure}; failed twice, counted as '
                           f'failed with the worst cost')
                job.worker = worker.namespace
                job.future.set_result(failed_record(job.task, failure))
        self._dispatch()

    async def _probe(self, worker):
        """Put a worker back to work once its three nodes answer again."""
        client = worker.client
        while worker.state == 'probation':
            await self._sleep(PROBE_PERIOD, interruptible=False)
            if self.stop.reason is not None or self.exit_status is not None:
                return
            if not client.services_ready():
                continue
            futures = [parameters.get_parameters(['use_sim_time']) for parameters in
                       (client.plant_parameters, client.controller_parameters,
                        client.publisher_parameters)]
            deadline = time.monotonic() + 2.0
            while not all(f.done() for f in futures) and time.monotonic() < deadline:
                await _Yield()
            if all(f.done() and f.result() is not None for f in futures):
                worker.task = None
                worker.state = 'free'
                self._info(f'{worker.name}: answers again; back to work')
                self._dispatch()
                return

    async def _attempt(self, worker, job):
        """Run one job on one worker (recording its streams when it has a label)."""
        client = worker.client
        if worker.task != job.task:
            await self._configure(worker, job.task)
        timeout = self.config.rollout_timeout
        capture = None
        if job.label is not None:
            capture = await self._capture(worker)
        try:
            for attempt in range(RECORD_ATTEMPTS if capture is not None else 1):
                if capture is not None:
                    capture.clear()
                began = time.monotonic()
                future = client.rollout_async(job.kp, job.kd, timeout=timeout)
                record = await self._await(future, timeout + 5.0, f'{worker.name} rollout',
                                           interruptible=False)
                start_ns = client.last_start_ns
                samples = record.q.shape[0]
                self._account(time.monotonic() - began, samples,
                              client.rollout_info.get(start_ns, {}).get('wall_ns'))
                last_ns = start_ns + (record.n_planned - 1) * self._dt_ns
                self._seen(start_ns + max(samples - 1, 0) * self._dt_ns)
                if capture is None or record.status == FAILED:
                    return record
                deadline = time.monotonic() + STREAM_WAIT
                while not capture.complete(start_ns, samples, self._dt_ns) \
                        and time.monotonic() < deadline:
                    await _Yield()
                if capture.complete(start_ns, samples, self._dt_ns):
                    self._store(job, worker.namespace, record, capture.window(start_ns, last_ns),
                                start_ns)
                    return record
                self._warn(f'{worker.name}: {job.what}: streams incomplete (attempt '
                           f'{attempt + 1} of {RECORD_ATTEMPTS}), running it again')
            self.get_logger().error(f'{worker.name}: {job.what}: could not record its streams '
                                    f'in {RECORD_ATTEMPTS} runs; not indexed')
            self._check_expected(job, record)
            return record
        finally:
            if capture is not None and self.config.record != 'all':
                capture.destroy()
                worker.capture = None

    def _account(self, seconds, samples, loop_ns):
        """Add one rollout's wall time, samples and plant step-loop time to ``timing``."""
        timing = self.stats.setdefault('timing', {'rollout_s': 0.0, 'loop_s': 0.0,
                                                  'samples': 0})
        timing['rollout_s'] += seconds
        timing['samples'] += int(samples)
        try:
            timing['loop_s'] += int(loop_ns) / NS_PER_S
        except (TypeError, ValueError):
            pass

    async def _capture(self, worker):
        if worker.capture is not None:
            return worker.capture
        capture = StreamCapture(self, worker.namespace)
        worker.capture = capture
        deadline = time.monotonic() + MATCH_TIMEOUT
        while not capture.matched() and time.monotonic() < deadline:
            await _Yield()
        if not capture.matched():
            self._warn(f'{worker.name}: recording subscriptions did not match within '
                       f'{MATCH_TIMEOUT:g} s')
        await self._sleep(MATCH_SETTLE, interruptible=False)
        return capture

    def _check_expected(self, job, record):
        if job.expected is not None and not records_equal(job.expected, record):
            self.stats['mismatches'] += 1
            self.get_logger().error(f'{job.what}: the re-run differs from the original record '
                                    f'({record.status}, {record.q.shape[0]} samples vs '
                                    f'{job.expected.status}, {job.expected.q.shape[0]})')

    def _store(self, job, namespace, record, messages, start_ns):
        """Write a recorded rollout's streams and its index entry."""
        self._check_expected(job, record)
        samples = record.q.shape[0]
        end_ns = start_ns + max(samples - 1, 0) * self._dt_ns
        job.window = (namespace, start_ns, end_ns, samples, record.status)
        if self.recorder is None:
            return
        for topic, msgtype, data, stamp in messages:
            self.recorder.write_raw(topic, msgtype, data, stamp)
        self.recorder.rollout(job.label, namespace, start_ns, end_ns, samples, record.status,
                              job.kp, job.kd)
        self.stats['recorded'] += 1

    def _run_inprocess(self, job):
        record = simulate(job.task, job.kp, job.kd)
        self.stats['rollouts'] += 1
        job.worker = INPROCESS_NAMESPACE
        if job.label is not None:
            start_ns = (max(self._inprocess_clock_ns, self._stamp_ns) // NS_PER_S + 1) \
                * NS_PER_S
            trajectory = job.task.trajectory
            self._inprocess_clock_ns = start_ns + (trajectory.n_samples - 1) * self._dt_ns
            self._seen(self._inprocess_clock_ns)
            self._store(job, INPROCESS_NAMESPACE, record,
                        synthesized_streams(INPROCESS_NAMESPACE, start_ns, record, trajectory),
                        start_ns)
        job.future.set_result(record)

    def _index_alias(self, label, window, kp, kd):
        if self.recorder is not None and window is not None:
            namespace, start_ns, end_ns, samples, status = window
            self.recorder.rollout(label, namespace, start_ns, end_ns, samples, status, kp, kd)

    # -- Ziegler-Nichols ---------------------------------------------------------------
    async def _zn_phase(self):
        config = self.config
        self._enter('zn')
        hold = core_gains.preset(config.zn_hold_gains)
        experiments = [ziegler_nichols.UltimateGainExperiment(
            self.task, j, step=config.zn_step, duration=config.zn_duration, hold_gains=hold)
            for j in range(len(JOINT_NAMES))]
        self._info(f'Ziegler-Nichols: Kd = 0, set-point step {config.zn_step:g} rad, '
                   f'{config.zn_duration:g} s rollouts, the other joint held by '
                   f'{config.zn_hold_gains}')

        async def drive(experiment):
            name = JOINT_NAMES[experiment.joint]
            try:
                while not experiment.done:
                    task, kp, kd = experiment.ask()
                    what = f'ZN {name} Kp={kp[experiment.joint]:.6g}'
                    record = await self._await(self._submit(_Job(kp, kd, task,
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
        by_joint = {JOINT_NAMES[r.joint]: r for r in results}
        for name, r in by_joint.items():
            self._info(f'ZN {name}: Ku={r.ku:.6g} N m/rad, Tu={r.tu:.6g} s -> Kp={r.kp:.6g}, '
                       f'Kd={r.kd:.6g} ({r.rollouts} rollouts)')
        self.zn = zn_json(by_joint)
        if self.recorder is not None:
            stamp = self._next_stamp()
            self.recorder.write(ZN_TOPIC, bagio.STRING, {'data': json.dumps(self.zn)}, stamp)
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
        while not tuning.done:
            batch = tuning.ask()
            jobs = [self._submit(_Job(c.kp, c.kd, self.task, label=self._candidate_label(c),
                                      what=self._candidate_name(c))) for c in batch]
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
                for job, result in zip(jobs, results):
                    self.recorder.candidate(bagio.candidate_values(result, worker=job.worker),
                                            self._next_stamp())
            pending = self._after_batch(batch, jobs, records, results)
        if pending is not None:
            await self._finish_generation(pending)

    def _candidate_label(self, candidate):
        if self.config.record != 'all':
            return None
        if candidate.kind == 'reference':
            return 'reference'
        return f'candidate/{candidate.joint}/{candidate.generation}/{candidate.index}'

    @staticmethod
    def _candidate_name(candidate):
        if candidate.kind == 'reference':
            return 'reference rollout'
        return f'{candidate.joint} generation {candidate.generation} #{candidate.index}'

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
            return {'job': None, 'alias': None, 'progress': None, 'state': state}
        joint = first.joint
        j = JOINT_NAMES.index(joint)
        source = tuning.results.get(joint) or tuning.solver
        best, mean = source.history[-1], source.mean_history[-1]
        best_x = tuple(float(v) for v in source.best_x_history[-1])
        generation = first.generation
        rate, eta = self._rate_eta()
        settings = self.config.settings
        self._info(f'{joint} generation {generation}/{settings.generations}: best cost '
                   f'{best:.6g}, mean {mean:.6g}, best Kp={best_x[0]:.6g} Kd={best_x[1]:.6g}, '
                   f'evaluations {tuning.evaluations}, {rate:.2f} rollouts/s, ETA {eta:.0f} s')
        values = {'joint': joint, 'generation': generation, 'best_cost': best,
                  'mean_cost': mean, 'best_kp': best_x[0], 'best_kd': best_x[1],
                  'evaluations': tuning.evaluations, 'rollouts_per_s': rate, 'eta_s': eta}
        self._publish_progress(f'{joint} generation {generation}', values)
        index = next((i for i, c in enumerate(batch) if (c.kp[j], c.kd[j]) == best_x), None)
        label = f'best/{joint}/{generation}'
        pending = {'job': None, 'alias': None, 'progress': values, 'state': state,
                   'joint': joint}
        if index is None:
            # The elite stays best: index its earlier window again.
            kp, kd = self._full_gains(joint, best_x)
            pending['alias'] = (label, self._best_window.get(joint), kp, kd)
        elif self.config.record == 'all':
            pending['alias'] = (label, jobs[index].window, jobs[index].kp, jobs[index].kd)
        elif self.config.record == 'best' and self.recorder is not None:
            c = batch[index]
            pending['job'] = self._submit(_Job(c.kp, c.kd, self.task, label=label,
                                               expected=records[index],
                                               what=f'best of {joint} generation {generation}'),
                                          front=True)
        return pending

    def _full_gains(self, joint, x):
        kp, kd = self.tuning.gains()
        j = JOINT_NAMES.index(joint)
        kp, kd = list(kp), list(kd)
        kp[j], kd[j] = x
        return tuple(kp), tuple(kd)

    async def _finish_generation(self, pending):
        job = pending['job']
        joint = pending.get('joint')
        if job is not None:
            await self._await(job.future)
            self._best_window[joint] = job.window
        elif pending['alias'] is not None:
            label, window, kp, kd = pending['alias']
            self._index_alias(label, window, kp, kd)
            if joint is not None:
                self._best_window[joint] = window
        if self.recorder is not None:
            if pending['progress'] is not None:
                self.recorder.progress(pending['progress'], self._next_stamp())
            self.recorder.checkpoint(pending['state'], self._next_stamp())
            self._last_checkpoint = pending['progress'] or {'joint': 'reference',
                                                            'generation': 0}
            progress = pending['progress']
            after = 'the reference rollout' if progress is None else \
                f'{progress["joint"]} generation {progress["generation"]}/' \
                f'{self.config.settings.generations}'
            self._info(f'checkpoint saved after {after} (a resume restarts here)')

    def _rate_eta(self):
        """Return (rollouts per second of the GA phase so far, ETA of the run in s)."""
        began, rollouts = self._ga_mark
        elapsed = time.monotonic() - began
        rate = (self.stats['rollouts'] - rollouts) / elapsed if elapsed > 0 else 0.0
        tuning = self.tuning
        s = self.config.settings
        per_generation = s.population - (1 if s.elitism else 0)
        remaining = 0
        for i, joint in enumerate(s.joint_order):
            if i < tuning.joint_index:
                continue
            done = tuning.solver.generation if i == tuning.joint_index and tuning.solver else 0
            left = s.generations - done
            remaining += left * per_generation + (s.population - per_generation
                                                  if done == 0 else 0)
            if self.config.record == 'best' and self.recorder is not None:
                remaining += left
        if self.config.compare:
            remaining += 4
        eta = remaining / rate if rate > 0 else float('nan')
        return rate, eta

    # -- comparison, outputs -----------------------------------------------------------
    def _comparisons(self):
        zn_gains = self.config.zn_gains
        if zn_gains is None and self.zn is not None:
            zn_gains = zn_gains_of(self.zn)
        if zn_gains is None:
            zn_gains = core_gains.preset('zn-pd-paper')
        out = [('zn-pd', zn_gains)]
        if self.config.mode != 'zn':
            out.append(('mj-opd', self.tuning.gains()))
        out += [('zn-pd-paper', core_gains.preset('zn-pd-paper')),
                ('mj-opd-paper', core_gains.preset('mj-opd-paper'))]
        return out

    async def _compare_phase(self):
        from mjopd_ros.core.metrics import metrics

        self._enter('compare')
        record_it = self.recorder is not None
        jobs = [(label, self._submit(_Job(kp, kd, self.task,
                                          label=label if record_it else None,
                                          what=f'comparison {label}')))
                for label, (kp, kd) in self._comparisons()]
        for label, job in jobs:
            record = await self._await(job.future)
            if record.q.shape[0] >= 2:
                m = metrics(record)
                text = '; '.join(f'{j} pos RMS {m[j]["pos_err_rms"]:.3g} rad, jerk max '
                                 f'{m[j]["jerk_max"]:.4g} rad/s^3, torque max '
                                 f'{m[j]["torque_max"]:.4g} N m' for j in JOINT_NAMES)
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
            return zn_gains_of(self.zn) if self.zn is not None else None
        return self.tuning.gains()

    def _write_output(self):
        gains = self._final_gains()
        if self.config.output and gains is not None:
            write_gains(self.config.output, *gains)
            self._info(f'wrote the gains to {self.config.output} (a --params-file for '
                       f'pd_controller)')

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
        msg.values = [KeyValue(key=str(k), value=bagio.text(v)) for k, v in values.items()]
        self._progress_pub.publish(msg)

    def _status_extra(self):
        extra = {'phase': self._phase, 'stats': dict(self.stats), 'timings': dict(self.timings),
                 'wall_s': time.monotonic() - self._t_start}
        if self.tuning is not None:
            extra['generations_done'] = self._generations_done()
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
        except bagio.BagError as error:
            self.get_logger().error(str(error))

    def _publish_final(self, state, reason):
        values = {'state': state, 'reason': reason}
        gains = self._final_gains() if self.tuning is not None else None
        if gains is not None:
            for j, joint in enumerate(JOINT_NAMES):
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
        for worker in self.workers:
            if worker.capture is not None:
                worker.capture.destroy()
                worker.capture = None
            worker.client.destroy()
        self.workers = []
        return super().destroy_node()


# -- running it -----------------------------------------------------------------------------
def run_tuner(overrides=None, *, args=None, stop=None, log_level=None):
    """
    Run the tuner node to the end in this process; return ``(exit status, node or None)``.

    Parameters
    ----------
    overrides : dict, optional
        ``{parameter: value}`` (on top of ``--ros-args`` in ``args``).
    args : list of str, optional
        Command-line arguments for ``rclpy.init`` (``--ros-args ...``).
    stop : StopRequest, optional
        Polled for a stop request; the caller installs it as the signal handler.
    log_level : rclpy.logging.LoggingSeverity, optional
        Level of the node's logger.

    """
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    context = rclpy.Context()
    if not init_rclpy(Tuner.NODE_NAME, [] if args is None else args, context=context,
                      signal_handler_options=SignalHandlerOptions.NO):
        return 1, None
    node = None
    executor = None
    try:
        node = Tuner(stop=stop, context=context,
                     parameter_overrides=parameter_overrides(overrides or {}),
                     use_global_arguments=args is not None)
        if log_level is not None:
            node.get_logger().set_level(log_level)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        job = executor.create_task(node.run)
        try:
            executor.spin_until_future_complete(job)
        except (KeyboardInterrupt, ExternalShutdownException):
            node._close('interrupted', 'interrupted (forced)')
            node.exit_status = 0
        if job.done():
            job.result()  # A bug in the job surfaces here.
        return (0 if node.exit_status is None else node.exit_status), node
    except bad_parameter_errors() as error:
        print(f'{Tuner.NODE_NAME}: bad parameter {describe_bad_parameter(error)}',
              file=sys.stderr)
        return 1, node
    finally:
        if executor is not None:
            executor.shutdown(timeout_sec=1.0)
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown(context=context)


def resume_parameters(path):
    """
    Return the result-changing tuner parameters recorded in the bag at ``path``.

    An interrupted recording (no metadata.yaml) is rebuilt first.

    Raises
    ------
    TunerError
        If ``path`` is not a readable tuner bag.

    """
    path = Path(path)
    if not path.exists():
        raise TunerError(f'{path}: no such bag directory')
    try:
        with bagio.BagReader(path) as reader:
            settings = reader.settings
    except bagio.BagError:
        try:
            bagio.recover(path)
            with bagio.BagReader(path) as reader:
                settings = reader.settings
        except bagio.BagError as error:
            raise TunerError(str(error)) from None
    values = settings.get('tuner')
    if not isinstance(values, dict):
        raise TunerError(f'{path}: not a tuner bag (its settings have no tuner parameters)')
    return {name: values[name] for name in RESULT_PARAMETERS if name in values}


def run_with_graphs(overrides=None, *, workers=2, params_file=None, stop=None, log=None,
                    log_level=None, ready_timeout=120.0):
    """
    Bring up ``workers`` worker graphs, run the tuner on them, stop them; as :func:`run_tuner`.

    A node that dies during the run is reported on stderr and restarted (as
    ``mjopd sim`` does); the tuner retries its rollout on another worker.

    Parameters
    ----------
    overrides : dict, optional
        Tuner parameters (``workers`` and ``backend`` are set here).
    workers : int
        Worker graphs to start (:class:`mjopd_ros.bringup.GraphBringup`, as ``mjopd sim``).
    params_file : str, optional
        Parameters file of the worker nodes (default config/sim.yaml).
    stop : StopRequest, optional
        Polled during the bring-up and the run (the caller installs it).
    log : file, optional
        Where the node processes' output goes (default: inherited).
    log_level : rclpy.logging.LoggingSeverity, optional
        Level of the tuner's logger.
    ready_timeout : float
        Seconds for the graphs to come up.

    Raises
    ------
    TunerError
        If the graphs do not come up.

    """
    from mjopd_ros.bringup import BringupError, GraphBringup

    stop = StopRequest() if stop is None else stop
    bringup = GraphBringup(workers, params_file, stdout=log, stderr=log, respawn=True)
    try:
        bringup.start()
        try:
            if not bringup.wait_ready(ready_timeout, cancel=lambda: stop.reason is not None):
                return 0, None
        except BringupError as error:
            raise TunerError(f'worker graphs: {error}') from None
        bringup.start_supervisor()  # Restarts a node that dies, as mjopd sim does.
        overrides = dict(overrides or {}, workers=list(bringup.namespaces), backend='graph')
        return run_tuner(overrides, stop=stop, log_level=log_level)
    finally:
        bringup.stop()


def main(args=None):
    """Run the tuner node (``ros2 run mjopd_ros tuner``); return the exit status."""
    stop = StopRequest()
    previous = stop.install()
    try:
        status, _ = run_tuner(args=sys.argv if args is None else args, stop=stop)
    except KeyboardInterrupt:
        status = 0
    finally:
        StopRequest.restore(previous)
    return status


if __name__ == '__main__':
    sys.exit(main())
