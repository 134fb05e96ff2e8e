"""
The tuner's parameter schema, its constants and their validation (no rclpy).

:func:`tuner_config` turns ``{parameter: value}`` into a :class:`TunerConfig` or raises
:class:`~mjopd_ros.config.values.ParameterError` naming the bad parameter; :func:`override_values`
checks overrides (the rclpy Parameters: :func:`mjopd_ros.tuner.run.parameter_overrides`).
"""

from dataclasses import dataclass
import math
import re

from mjopd_ros.config.plant import sensing_of, SENSING_PARAMETERS
from mjopd_ros.config.schema import by_name, check, GA, RUN, SEARCH, TASK
from mjopd_ros.config.schema import zn_source_error
from mjopd_ros.config.tuner_controller import CONTROLLER_PARAMETERS, controller_settings
from mjopd_ros.config.tuner_controller import EXPORT_PARAMETERS, zn_table
from mjopd_ros.config.tuner_margins import margin_limits_of, MARGIN_PARAMETERS, margin_values
from mjopd_ros.config.tuner_robot import robot_task_positions, tuner_robot
from mjopd_ros.config.values import ParameterError, to_bool, to_float, to_float_list
from mjopd_ros.config.values import to_choice, to_int, to_joints, to_string
from mjopd_ros.core import gains as core_gains
from mjopd_ros.core.bounds import check_factors, fixed_bounds, FIXED_KI, zn_bounds
from mjopd_ros.core.objective import Weights
from mjopd_ros.core.robot import FRICTION_MODES, JOINT_NAMES, RobotModel
from mjopd_ros.core.rollout import Task
from mjopd_ros.core.tuning import TuningSettings
from mjopd_ros.interface.names import namespace_name

MODES = ('ga', 'zn', 'zn+ga')
BACKENDS = ('graph', 'inprocess')
_SCHEMA = by_name(GA + SEARCH + TASK + RUN)
"""The tuner parameters the CLI shares (its GA and search-interval flags)."""


def _default(name):
    default = _SCHEMA[name].default
    return list(default) if isinstance(default, list) else default


PARAMETERS = {
    'workers': ['/w0', '/w1'],
    'joint_order': _default('joint_order'),
    'population': _default('population'),
    'generations': _default('generations'),
    'crossover_probability': 0.8,
    'mutation_probability': 0.1,
    'sigma': 0.1,
    'elitism': True,
    'seed': _default('seed'),
    'kp_bounds': [0.0, 10000.0],
    'kd_bounds': [0.0, 1000.0],
    'bounds': _default('bounds'),
    'kp_factors': _default('kp_factors'),
    'kd_factors': _default('kd_factors'),
    'zn_source': _default('zn_source'),
    'weights.alpha': 10.0,
    'weights.beta': 0.01,
    'weights.gamma': 0.1,
    'weights.delta': 1.0,
    'normalization': _default('normalization'),
    'initial_gains': 'zn-pd-paper',
    'initial_kp': [],
    'initial_kd': [],
    'task.start_positions': [0.0, 0.0],
    'task.goal_positions': [math.pi / 4, math.pi / 8],
    'task.duration': _default('task.duration'),
    'task.control_period': _default('task.control_period'),
    'task.substeps': _default('task.substeps'),
    'task.friction': '',
    'mode': 'ga',
    'zn_step': 0.001,
    'zn_duration': 1.0,
    'zn_hold_gains': 'zn-pd-paper',
    'zn_kp': [],
    'zn_kd': [],
    'bag': '',
    'record': _default('record'),
    'rollout_timeout': _default('rollout_timeout'),
    'ready_timeout': 60.0,
    'min_workers': 1,
    'backend': 'graph',
    'resume': False,
    'output': '',
    'apply': False,
    'compare': True,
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
    def paper(self):
        """Return True for the paper arm."""
        return self.robot is None or isinstance(self.robot, RobotModel)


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


def _preset(value, name):
    return to_choice(value, name, sorted(core_gains.PRESETS))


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
    workers, auto = _workers(v['workers'])
    min_workers = to_int(v['min_workers'], 'min_workers', minimum=1)
    friction = to_string(v['task.friction'], 'task.friction')
    if friction:
        to_choice(friction, 'task.friction', FRICTION_MODES)
    robot = tuner_robot(v['robot'], v['urdf'], friction or None, described)
    paper = isinstance(robot, RobotModel)
    joints = JOINT_NAMES if paper else tuple(robot.joints)
    n = len(joints)
    order = v['joint_order']
    if not paper and list(order) == PARAMETERS['joint_order']:
        order = list(joints[::-1])  # The default: from the tip to the base.
    joint_order = tuple(to_joints(order, 'joint_order', size=n))
    if sorted(joint_order) != sorted(joints):
        raise ParameterError(f'joint_order must name each of {list(joints)} once, '
                             f'got {list(joint_order)}')
    population = check(_SCHEMA['population'], v['population'])
    generations = check(_SCHEMA['generations'], v['generations'])
    pc = _probability(v['crossover_probability'], 'crossover_probability')
    pm = _probability(v['mutation_probability'], 'mutation_probability')
    sigma = to_float(v['sigma'], 'sigma', nonnegative=True)
    elitism = to_bool(v['elitism'], 'elitism')
    seed = check(_SCHEMA['seed'], v['seed'])
    kp_bounds = _bounds(v['kp_bounds'], 'kp_bounds')
    kd_bounds = _bounds(v['kd_bounds'], 'kd_bounds')
    bounds_kind = check(_SCHEMA['bounds'], v['bounds'])
    kp_factors = _factors(v['kp_factors'], 'kp_factors')
    kd_factors = _factors(v['kd_factors'], 'kd_factors')
    zn_source = check(_SCHEMA['zn_source'], v['zn_source'])
    weights = {key: to_float(v[f'weights.{key}'], f'weights.{key}', nonnegative=True)
               for key in ('alpha', 'beta', 'gamma', 'delta')}
    normalization = check(_SCHEMA['normalization'], v['normalization'])
    initial_preset = _preset(v['initial_gains'], 'initial_gains')
    given_initial = _optional_gains(v, 'initial_kp', 'initial_kd', n)
    extras, controller_values = controller_settings(v, robot, n)
    pid = extras['controller'] == 'pid'
    initial_from_zn = (pid or not paper) and given_initial is None
    initial = given_initial or (core_gains.preset(initial_preset) if paper
                                else ((1.0,) * n, (1.0,) * n))  # Ours: known after ZN.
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
    mode = to_choice(v['mode'], 'mode', MODES)
    zn_step = to_float(v['zn_step'], 'zn_step', positive=True)
    zn_duration = to_float(v['zn_duration'], 'zn_duration', positive=True)
    if zn_duration < 10 * period:
        raise ParameterError(f'zn_duration must be at least 10 control periods, got '
                             f'{zn_duration}')
    zn_hold = _preset(v['zn_hold_gains'], 'zn_hold_gains')
    zn_gains = _optional_gains(v, 'zn_kp', 'zn_kd', n)
    bag_dir = to_string(v['bag'], 'bag')
    record = check(_SCHEMA['record'], v['record'])
    rollout_timeout = check(_SCHEMA['rollout_timeout'], v['rollout_timeout'])
    ready_timeout = to_float(v['ready_timeout'], 'ready_timeout', positive=True)
    backend = to_choice(v['backend'], 'backend', BACKENDS)
    resume = to_bool(v['resume'], 'resume')
    output = to_string(v['output'], 'output')
    apply = to_bool(v['apply'], 'apply')
    compare = to_bool(v['compare'], 'compare')
    if resume and not bag_dir:
        raise ParameterError('resume: true needs the bag to resume from (parameter bag)')
    if backend == 'graph' and not workers and not auto:
        raise ParameterError('workers: the graph backend needs at least one namespace')
    error = zn_source_error(zn_source, pid, None if paper else robot.name)
    if bounds_kind == 'zn' and error is not None:
        raise ParameterError(f'zn_source: {error}')
    limits = margin_limits_of(v, paper, bounds_kind)
    zn_first = (pid or not paper) and mode == 'ga' and (
        initial_from_zn or bounds_kind in ('zn', 'margins'))
    if bounds_kind == 'zn' and zn_source == 'ours' and mode != 'zn+ga' and not zn_first:
        raise ParameterError(f'zn_source: ours takes the intervals of bounds: zn from '
                             f'the ZN phase, so it needs mode zn+ga, got mode {mode}')
    try:
        search = None if paper and not pid else fixed_bounds(
            kp_bounds, kd_bounds, joints=joints, ki_bounds=FIXED_KI if pid else None)
        if bounds_kind == 'zn' and zn_source == 'paper':
            search = zn_bounds(kp_factors=kp_factors, kd_factors=kd_factors)
        settings = TuningSettings(
            joint_order=joint_order, population=population, generations=generations,
            crossover_probability=pc, mutation_probability=pm, sigma=sigma, elitism=elitism,
            seed=seed, kp_bounds=kp_bounds, kd_bounds=kd_bounds, bounds=search,
            weights=Weights(**weights),
            normalization=normalization, initial_kp=tuple(initial[0]),
            initial_kd=tuple(initial[1]), joints=joints, **extras)
    except ValueError as error:
        raise ParameterError(str(error)) from None
    canonical = {
        'workers': [AUTO] if auto else list(workers), 'min_workers': min_workers,
        'joint_order': list(joint_order), 'population': population,
        'generations': generations, 'crossover_probability': pc, 'mutation_probability': pm,
        'sigma': sigma, 'elitism': elitism, 'seed': seed, 'kp_bounds': list(kp_bounds),
        'kd_bounds': list(kd_bounds), 'bounds': bounds_kind, 'kp_factors': list(kp_factors),
        'kd_factors': list(kd_factors), 'zn_source': zn_source, 'normalization': normalization,
        'initial_gains': initial_preset, 'initial_kp': list(settings.initial_kp),
        'initial_kd': list(settings.initial_kd), 'task.start_positions': list(start),
        'task.goal_positions': list(goal), 'task.duration': duration,
        'task.control_period': period, 'task.substeps': substeps, 'task.friction': friction,
        'mode': mode, 'zn_step': zn_step, 'zn_duration': zn_duration,
        'zn_hold_gains': zn_hold, 'zn_kp': list(zn_gains[0]) if zn_gains else [],
        'zn_kd': list(zn_gains[1]) if zn_gains else [], 'bag': bag_dir, 'record': record,
        'rollout_timeout': rollout_timeout, 'ready_timeout': ready_timeout,
        'backend': backend, 'resume': resume, 'output': output, 'apply': apply,
        'compare': compare, 'robot': v['robot'], 'urdf': v['urdf'],
        **{name: v[name] for name in SENSING_PARAMETERS}, **controller_values,
        **margin_values(v)}
    canonical.update({f'weights.{key}': value for key, value in weights.items()})
    return TunerConfig(
        workers=workers, auto=auto, min_workers=min_workers,
        settings=settings, start=start, goal=goal, duration=duration,
        control_period=period, substeps=substeps, friction=friction, mode=mode,
        zn_step=zn_step, zn_duration=zn_duration, zn_hold_gains=zn_hold, zn_gains=zn_gains,
        bounds=bounds_kind, kp_factors=kp_factors, kd_factors=kd_factors, zn_source=zn_source,
        bag=bag_dir, record=record, rollout_timeout=rollout_timeout,
        ready_timeout=ready_timeout, backend=backend, resume=resume, output=output,
        apply=apply, compare=compare,
        values={name: canonical[name] for name in PARAMETERS}, robot=robot,
        sensing=sensing, seed=noise_seed,
        zn_first=zn_first, initial_from_zn=initial_from_zn, margin_limits=limits)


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
