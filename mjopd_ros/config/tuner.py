"""
The tuner's parameter schema, its constants and their validation (no rclpy).

:func:`tuner_config` turns ``{parameter: value}`` into a :class:`TunerConfig` or raises
:class:`~mjopd_ros.config.values.ParameterError` naming the bad parameter; :func:`override_values`
checks overrides (the rclpy Parameters: :func:`mjopd_ros.tuner.run.parameter_overrides`).
"""

from dataclasses import dataclass
import re

from mjopd_ros.config.plant import sensing_of, SENSING_PARAMETERS
from mjopd_ros.config.schema import by_name, check, FRICTION, GA, RUN, SEARCH, TASK, TUNER_OWN
from mjopd_ros.config.schema import zn_source_error
from mjopd_ros.config.tuner_controller import CONTROLLER_PARAMETERS, controller_settings
from mjopd_ros.config.tuner_controller import EXPORT_PARAMETERS, zn_table
from mjopd_ros.config.tuner_margins import margin_limits_of, MARGIN_PARAMETERS, margin_values
from mjopd_ros.config.tuner_robot import robot_task_positions, tuner_robot
from mjopd_ros.config.values import ParameterError, to_float_list
from mjopd_ros.config.values import to_joints
from mjopd_ros.core import gains as core_gains
from mjopd_ros.core.bounds import check_factors, fixed_bounds, FIXED_KI, zn_bounds
from mjopd_ros.core.objective import Weights
from mjopd_ros.core.paper import traits
from mjopd_ros.core.rollout import Task
from mjopd_ros.core.tuning import TuningSettings
from mjopd_ros.interface.names import namespace_name

_SCHEMA = by_name(GA + SEARCH + TASK + RUN + TUNER_OWN)
"""The tuner parameters on the schema (the CLI shares the GA, search, task and run ones)."""
MODES = _SCHEMA['mode'].choices
BACKENDS = _SCHEMA['backend'].choices


def _default(name):
    default = _SCHEMA[name].default
    return list(default) if isinstance(default, list) else default


PARAMETERS = {
    'workers': ['/w0', '/w1'],
    'joint_order': _default('joint_order'),
    'population': _default('population'),
    'generations': _default('generations'),
    'crossover_probability': _default('crossover_probability'),
    'mutation_probability': _default('mutation_probability'),
    'sigma': _default('sigma'),
    'elitism': _default('elitism'),
    'seed': _default('seed'),
    'kp_bounds': [0.0, 10000.0],
    'kd_bounds': [0.0, 1000.0],
    'bounds': _default('bounds'),
    'kp_factors': _default('kp_factors'),
    'kd_factors': _default('kd_factors'),
    'zn_source': _default('zn_source'),
    'weights.alpha': _default('weights.alpha'),
    'weights.beta': _default('weights.beta'),
    'weights.gamma': _default('weights.gamma'),
    'weights.delta': _default('weights.delta'),
    'normalization': _default('normalization'),
    'initial_gains': _default('initial_gains'),
    'initial_kp': [],
    'initial_kd': [],
    'task.start_positions': _default('task.start_positions'),
    'task.goal_positions': _default('task.goal_positions'),
    'task.duration': _default('task.duration'),
    'task.control_period': _default('task.control_period'),
    'task.substeps': _default('task.substeps'),
    'task.friction': FRICTION.default,
    'mode': _default('mode'),
    'zn_step': _default('zn_step'),
    'zn_duration': _default('zn_duration'),
    'zn_hold_gains': _default('zn_hold_gains'),
    'zn_kp': [],
    'zn_kd': [],
    'bag': _default('bag'),
    'record': _default('record'),
    'rollout_timeout': _default('rollout_timeout'),
    'ready_timeout': _default('ready_timeout'),
    'min_workers': _default('min_workers'),
    'backend': _default('backend'),
    'resume': _default('resume'),
    'output': _default('output'),
    'apply': _default('apply'),
    'compare': _default('compare'),
    'robot': '',
    'urdf': '',
    **SENSING_PARAMETERS,
    **CONTROLLER_PARAMETERS,
    **MARGIN_PARAMETERS,
}
"""Parameters of the tuner and their defaults (config/tuner.yaml lists them all)."""

RESULT_PARAMETERS = tuple(name for name in PARAMETERS if name not in (
    'workers', 'min_workers', 'bag', 'record', 'rollout_timeout', 'ready_timeout', 'backend',
    'resume', 'output', 'apply', 'compare', *EXPORT_PARAMETERS))
"""Parameters that change the result; a resumed run must have the same values."""

ROBOT_VALUES = ('task.start_positions', 'task.goal_positions', 'joint_order', 'initial_kp',
                'initial_kd', 'zn_kp', 'zn_kd', 'initial_ki', 'i_clamp', 'bounds', 'zn_source')
"""Parameters whose valid values depend on the robot (checked once it is known)."""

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

AUTO = 'auto'
"""The one entry of ``workers`` that finds the worker graphs in the domain."""

RESCAN_PERIOD = 1.0
"""Least seconds between two scans of the graph for new workers (``workers: [auto]``)."""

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
        Worker namespaces ('' for the root namespace); empty with ``auto``.
    auto : bool
        ``workers: [auto]``: use every worker graph found in the domain.
    min_workers : int
        With ``auto``: the workers to wait for at start.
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
    bounds : str
        'fixed' (``kp_bounds``/``kd_bounds``), 'zn' (``kp_factors``/``kd_factors`` times
        each joint's ZN gains) or 'margins' (the margin-feasible region).
    kp_factors, kd_factors : tuple of float
        ``(low, high)`` multiples of the ZN Kp and Kd (``bounds: zn``).
    zn_source : str
        'paper' (the ``zn-pd-paper`` gains; ``settings.bounds`` holds the intervals) or
        'ours' (our ZN phase's: the intervals are known after it, :func:`zn_search_bounds`).
    bag, output : str
        Bag directory and gains file ('' for none).
    rollout_timeout, ready_timeout : float
        Wall seconds per rollout; and for the workers at start, and for one to answer
        again when none is left during the run.
    resume, apply, compare : bool
        Continue from the bag; set the gains on the live controllers; compare rollouts.
    values : dict
        Every parameter in canonical JSON form (recorded in the bag).
    margin_limits : tuple or None
        ``(min_pm_deg, min_gm_db)`` (:func:`~.tuner_margins.margin_limits_of`).

    """

    workers: tuple
    auto: bool
    min_workers: int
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
    bounds: str
    kp_factors: tuple
    kd_factors: tuple
    zn_source: str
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
    robot: object = None
    sensing: object = None
    seed: int = 0
    zn_first: bool = False
    initial_from_zn: bool = False
    margin_limits: tuple = None

    @property
    def joints(self):
        """Return the robot's joint names, in chain order."""
        return tuple(self.settings.joints)

    @property
    def paper_presets(self):
        """Return True when the paper's gains and settings apply (:mod:`mjopd_ros.core.paper`)."""
        return traits(self.robot).reference_preset is not None


def _bounds(value, name):
    low, high = to_float_list(value, name, 2)
    if not low < high:
        raise ParameterError(f'{name} needs low < high, got [{low}, {high}]')
    return (low, high)


def _factors(value, name):
    low, high = to_float_list(value, name, 2)
    try:
        return check_factors((low, high), name)
    except ValueError as error:
        raise ParameterError(str(error)) from None


def zn_search_bounds(config, zn=None):
    """
    Return the :class:`~mjopd_ros.core.bounds.SearchBounds` a config searches.

    Parameters
    ----------
    config : TunerConfig
        The validated parameters.
    zn : dict or None
        Our ZN results (:func:`~mjopd_ros.core.ziegler_nichols.zn_json`), needed
        for ``bounds: zn`` with ``zn_source: ours``.

    Raises
    ------
    ValueError
        For ``zn_source: ours`` without ZN results, or a ZN gain that is not > 0.

    """
    if config.bounds != 'zn' or config.zn_source == 'paper':
        return config.settings.search_bounds()
    if zn is None:
        raise ValueError('bounds: zn with zn_source: ours needs the ZN results')
    joints = config.joints
    kp, ki, kd = zn_table(zn, joints, config.settings.pid)
    return zn_bounds(kp, kd, config.kp_factors, config.kd_factors, joints=joints, zn_ki=ki)


def _workers(value):
    """Return (namespaces, auto) of the ``workers`` parameter."""
    if isinstance(value, str) or not hasattr(value, '__len__'):
        raise ParameterError(f'workers must be a list of namespaces, got {value!r}')
    if AUTO in list(value):
        if len(value) != 1:
            raise ParameterError(f"workers: '{AUTO}' must be the only entry (it uses every "
                                 f'worker graph in the domain), got {list(value)!r}')
        return (), True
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
    return tuple(out), False


def _optional_gains(values, kp_name, kd_name, n=2):
    kp, kd = values[kp_name], values[kd_name]
    for name, value in ((kp_name, kp), (kd_name, kd)):
        if isinstance(value, str) or not hasattr(value, '__len__'):
            raise ParameterError(f'{name} must be a list of {n} gains (or empty), got '
                                 f'{value!r}')
    if (len(kp) == 0) != (len(kd) == 0):
        raise ParameterError(f'{kp_name}: give {kp_name} and {kd_name} together '
                             f'(or neither)')
    if len(kp) == 0:
        return None
    return (tuple(to_float_list(kp, kp_name, n, nonnegative=True)),
            tuple(to_float_list(kd, kd_name, n, nonnegative=True)))


def tuner_config(values, described=None):
    """
    Return a :class:`TunerConfig` from ``{parameter: value}``; ParameterError names a bad one.

    Parameters
    ----------
    values : dict
        A value for every name of :data:`PARAMETERS`.
    described : tuple or None
        ``(robot, robot_description)`` a worker's plant describes (used when the
        parameters ``robot`` and ``urdf`` are both empty).

    """
    v = dict(values)
    c = {}
    c['workers'], c['auto'] = _workers(v['workers'])
    c['min_workers'] = check(_SCHEMA['min_workers'], v['min_workers'])
    c.update(_robot_values(v, described))
    c.update(_ga_values(v))
    c.update(_search_values(v))
    c.update(_initial_values(v, c['robot'], c['paper_presets'], len(c['joints'])))
    c.update(_task_values(v, c['robot']))
    c.update(_zn_values(v, c['control_period'], len(c['joints'])))
    c.update(_run_values(v))
    _check_together(c)
    c['margin_limits'] = margin_limits_of(v, traits(c['robot']).margin_constraint, c['bounds'])
    c['zn_first'] = (c['pid'] or not c['paper_presets']) and c['mode'] == 'ga' and (
        c['initial_from_zn'] or c['bounds'] in ('zn', 'margins'))
    if c['bounds'] == 'zn' and c['zn_source'] == 'ours' and c['mode'] != 'zn+ga' \
            and not c['zn_first']:
        raise ParameterError(f'zn_source: ours takes the intervals of bounds: zn from '
                             f'the ZN phase, so it needs mode zn+ga, got mode {c["mode"]}')
    settings = _settings(c)
    canonical = _canonical(v, c, settings)
    return TunerConfig(
        workers=c['workers'], auto=c['auto'], min_workers=c['min_workers'], settings=settings,
        **{name: c[name] for name in _CONFIG_FIELDS},
        values={name: canonical[name] for name in PARAMETERS}, robot=c['robot'],
        sensing=c['sensing'], seed=c['noise_seed'], zn_first=c['zn_first'],
        initial_from_zn=c['initial_from_zn'], margin_limits=c['margin_limits'])


_CONFIG_FIELDS = ('start', 'goal', 'duration', 'control_period', 'substeps', 'friction',
                  'mode', 'zn_step', 'zn_duration', 'zn_hold_gains', 'zn_gains', 'bounds',
                  'kp_factors', 'kd_factors', 'zn_source', 'bag', 'record', 'rollout_timeout',
                  'ready_timeout', 'backend', 'resume', 'output', 'apply', 'compare')
"""The :class:`TunerConfig` fields that are the checked parameter values as they are."""


def _robot_values(v, described):
    """Return the robot, its joints and the joint order of the parameters."""
    friction = check(FRICTION, v['task.friction'])
    robot = tuner_robot(v['robot'], v['urdf'], friction or None, described)
    paper = traits(robot).reference_preset is not None
    joints = tuple(robot.joints)
    order = v['joint_order']
    if list(order) == PARAMETERS['joint_order']:
        order = list(joints[::-1])  # The default: from the tip to the base.
    joint_order = tuple(to_joints(order, 'joint_order', size=len(joints)))
    if sorted(joint_order) != sorted(joints):
        raise ParameterError(f'joint_order must name each of {list(joints)} once, '
                             f'got {list(joint_order)}')
    return {'friction': friction, 'robot': robot, 'paper_presets': paper, 'joints': joints,
            'joint_order': joint_order}


def _ga_values(v):
    """Return the GA settings and the objective's weights and normalization."""
    out = {name: check(_SCHEMA[name], v[name]) for name in ('population', 'generations')}
    out.update({name: check(_SCHEMA[name], v[name]) for name in (
        'crossover_probability', 'mutation_probability', 'sigma', 'elitism', 'seed')})
    return out


def _search_values(v):
    """Return the search intervals' parameters, the weights and the normalization."""
    out = {'kp_bounds': _bounds(v['kp_bounds'], 'kp_bounds'),
           'kd_bounds': _bounds(v['kd_bounds'], 'kd_bounds'),
           'bounds': check(_SCHEMA['bounds'], v['bounds']),
           'kp_factors': _factors(v['kp_factors'], 'kp_factors'),
           'kd_factors': _factors(v['kd_factors'], 'kd_factors'),
           'zn_source': check(_SCHEMA['zn_source'], v['zn_source'])}
    out['weights'] = {key: check(_SCHEMA[f'weights.{key}'], v[f'weights.{key}'])
                      for key in ('alpha', 'beta', 'gamma', 'delta')}
    out['normalization'] = check(_SCHEMA['normalization'], v['normalization'])
    return out


def _initial_values(v, robot, paper, n):
    """Return the initial gains, the controller's settings and whether ZN gives the start."""
    initial_preset = check(_SCHEMA['initial_gains'], v['initial_gains'])
    given_initial = _optional_gains(v, 'initial_kp', 'initial_kd', n)
    extras, controller_values = controller_settings(v, robot, n)
    pid = extras['controller'] == 'pid'
    initial = given_initial or (core_gains.preset(initial_preset) if paper
                                else ((1.0,) * n, (1.0,) * n))  # Ours: known after ZN.
    return {'initial_gains': initial_preset, 'initial': initial, 'extras': extras,
            'controller_values': controller_values, 'pid': pid,
            'initial_from_zn': (pid or not paper) and given_initial is None}


def _task_values(v, robot):
    """Return the task's parameters and sensing, checked together as a core Task."""
    start, goal = (robot_task_positions(v, robot, name) for name in
                   ('task.start_positions', 'task.goal_positions'))
    duration, period, substeps = (check(_SCHEMA[name], v[name]) for name in (
        'task.duration', 'task.control_period', 'task.substeps'))
    sensing, noise_seed = sensing_of(v)
    try:
        Task(start=start, goal=goal, duration=duration, control_period=period,
             substeps=substeps, robot=robot, sensing=sensing, seed=noise_seed)
    except ValueError as error:
        raise ParameterError(f'task.duration/task.control_period: {error}') from None
    return {'start': start, 'goal': goal, 'duration': duration, 'control_period': period,
            'substeps': substeps, 'sensing': sensing, 'noise_seed': noise_seed}


def _zn_values(v, period, n):
    """Return the mode and the Ziegler-Nichols experiment's parameters."""
    mode, zn_step, zn_duration = (check(_SCHEMA[name], v[name])
                                  for name in ('mode', 'zn_step', 'zn_duration'))
    if zn_duration < 10 * period:
        raise ParameterError(f'zn_duration must be at least 10 control periods, got '
                             f'{zn_duration}')
    return {'mode': mode, 'zn_step': zn_step, 'zn_duration': zn_duration,
            'zn_hold_gains': check(_SCHEMA['zn_hold_gains'], v['zn_hold_gains']),
            'zn_gains': _optional_gains(v, 'zn_kp', 'zn_kd', n)}


def _run_values(v):
    """Return how the run goes: the bag, what it records, the timeouts, the backend."""
    return {name: check(_SCHEMA[name], v[name]) for name in (
        'bag', 'record', 'rollout_timeout', 'ready_timeout', 'backend', 'resume', 'output',
        'apply', 'compare')}


def _check_together(c):
    """Raise ParameterError for values that are fine alone and not together."""
    if c['resume'] and not c['bag']:
        raise ParameterError('resume: true needs the bag to resume from (parameter bag)')
    if c['backend'] == 'graph' and not c['workers'] and not c['auto']:
        raise ParameterError('workers: the graph backend needs at least one namespace')
    error = zn_source_error(c['zn_source'], c['pid'],
                            None if c['paper_presets'] else c['robot'].name)
    if c['bounds'] == 'zn' and error is not None:
        raise ParameterError(f'zn_source: {error}')


def _settings(c):
    """Return the :class:`TuningSettings` of the checked values ``c``."""
    pid, joints = c['pid'], c['joints']
    try:
        search = None if c['paper_presets'] and not pid else fixed_bounds(
            c['kp_bounds'], c['kd_bounds'], joints=joints, ki_bounds=FIXED_KI if pid else None)
        if c['bounds'] == 'zn' and c['zn_source'] == 'paper':
            search = zn_bounds(kp_factors=c['kp_factors'], kd_factors=c['kd_factors'])
        initial = c['initial']
        return TuningSettings(
            joint_order=c['joint_order'], population=c['population'],
            generations=c['generations'], crossover_probability=c['crossover_probability'],
            mutation_probability=c['mutation_probability'], sigma=c['sigma'],
            elitism=c['elitism'], seed=c['seed'], kp_bounds=c['kp_bounds'],
            kd_bounds=c['kd_bounds'], bounds=search, weights=Weights(**c['weights']),
            normalization=c['normalization'], initial_kp=tuple(initial[0]),
            initial_kd=tuple(initial[1]), joints=joints, **c['extras'])
    except ValueError as error:
        raise ParameterError(str(error)) from None


def _canonical(v, c, settings):
    """Return every parameter in canonical JSON form (recorded in the bag)."""
    zn_gains = c['zn_gains']
    canonical = {name: c[name] for name in _CONFIG_FIELDS + (
        'min_workers', 'population', 'generations', 'crossover_probability',
        'mutation_probability', 'sigma', 'elitism', 'seed', 'normalization', 'initial_gains')}
    canonical.update({
        'workers': [AUTO] if c['auto'] else list(c['workers']),
        'joint_order': list(c['joint_order']), 'kp_bounds': list(c['kp_bounds']),
        'kd_bounds': list(c['kd_bounds']), 'kp_factors': list(c['kp_factors']),
        'kd_factors': list(c['kd_factors']), 'initial_kp': list(settings.initial_kp),
        'initial_kd': list(settings.initial_kd), 'task.start_positions': list(c['start']),
        'task.goal_positions': list(c['goal']), 'task.duration': c['duration'],
        'task.control_period': c['control_period'], 'task.substeps': c['substeps'],
        'task.friction': c['friction'], 'zn_kp': list(zn_gains[0]) if zn_gains else [],
        'zn_kd': list(zn_gains[1]) if zn_gains else [], 'robot': v['robot'],
        'urdf': v['urdf'], **{name: v[name] for name in SENSING_PARAMETERS},
        **c['controller_values'], **margin_values(v)})
    canonical.update({f'weights.{key}': value for key, value in c['weights'].items()})
    return canonical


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
