"""
The tuner's parameter schema, its constants and their validation (no rclpy).

:func:`tuner_config` turns ``{parameter: value}`` into a :class:`TunerConfig` or
raises :class:`~mjopd_ros.config.values.ParameterError` naming the bad parameter;
:func:`override_values` checks ``{name: value}`` overrides (the rclpy Parameters are
made by :func:`mjopd_ros.tuner.run.parameter_overrides`).
"""

from dataclasses import dataclass
import math
import re

from mjopd_ros.config.values import ParameterError, to_bool, to_float, to_float_list
from mjopd_ros.config.values import to_int, to_joints
from mjopd_ros.core import gains as core_gains
from mjopd_ros.core.objective import NORMALIZATIONS, Weights
from mjopd_ros.core.robot import FRICTION_MODES, JOINT_NAMES
from mjopd_ros.core.rollout import Task
from mjopd_ros.core.tuning import TuningSettings
from mjopd_ros.interface.names import namespace_name

MODES = ('ga', 'zn', 'zn+ga')
RECORD_MODES = ('best', 'all', 'none')
BACKENDS = ('graph', 'inprocess')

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
"""Seconds without a new stream message after which a recorded rollout is incomplete.

The writers keep a whole rollout for a reliable reader (issue 10), so a capture
that lags (a loaded machine) loses nothing: it is waited on while its messages
keep coming."""

RECORD_ATTEMPTS = 3
"""Runs of a recorded rollout before giving up on recording it (streams incomplete)."""

INPROCESS_NAMESPACE = '/inprocess'
"""Namespace of the synthesized streams of the in-process backend."""

CLOCK_PERIOD_NS = 10_000_000
"""Sim time between the synthesized clock messages (the plant's default)."""

ZN_TOPIC = '/mjopd/zn'
"""Bag topic (std_msgs/String, JSON) with the Ziegler-Nichols results."""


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
        namespace = namespace_name(entry)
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
    bag_dir = _string(v['bag'], 'bag')
    record = _choice(v['record'], 'record', RECORD_MODES)
    rollout_timeout = to_float(v['rollout_timeout'], 'rollout_timeout', positive=True)
    ready_timeout = to_float(v['ready_timeout'], 'ready_timeout', positive=True)
    backend = _choice(v['backend'], 'backend', BACKENDS)
    resume = to_bool(v['resume'], 'resume')
    output = _string(v['output'], 'output')
    apply = to_bool(v['apply'], 'apply')
    compare = to_bool(v['compare'], 'compare')
    if resume and not bag_dir:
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
        'zn_kd': list(zn_gains[1]) if zn_gains else [], 'bag': bag_dir, 'record': record,
        'rollout_timeout': rollout_timeout, 'ready_timeout': ready_timeout,
        'backend': backend, 'resume': resume, 'output': output, 'apply': apply,
        'compare': compare}
    canonical.update({f'weights.{key}': value for key, value in weights.items()})
    return TunerConfig(
        workers=workers, settings=settings, start=start, goal=goal, duration=duration,
        control_period=period, substeps=substeps, friction=friction, mode=mode,
        zn_step=zn_step, zn_duration=zn_duration, zn_hold_gains=zn_hold, zn_gains=zn_gains,
        bag=bag_dir, record=record, rollout_timeout=rollout_timeout,
        ready_timeout=ready_timeout, backend=backend, resume=resume, output=output,
        apply=apply, compare=compare,
        values={name: canonical[name] for name in PARAMETERS})


def override_values(values):
    """
    Return ``[(name, value)]`` of ``{name: value}`` overrides, as rclpy Parameters take them.

    Empty lists are left out (to the defaults); lists of numbers become lists of floats.

    Raises
    ------
    ParameterError
        If a name is not a tuner parameter.

    """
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
        out.append((name, value))
    return out
