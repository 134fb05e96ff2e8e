"""
The one parameter schema (issue 28 item 3), in the spirit of generate_parameter_library.

Each parameter is declared here once, as a :class:`~mjopd_ros.config.param.Param`: its
node parameter name, type, default, bounds or choices, unit, description and (when the CLI
has one) its flag, in groups. From them come the argparse arguments (:func:`add_arguments`),
the node-side checks (:func:`check`), the typed node declarations (:mod:`mjopd_ros.ros.schema`)
and the parameter tables of docs/reference.md (:func:`render_tables`). No rclpy here: the
nodes and the CLI both import this module. docs/design.md section 2 lists the nodes'
parameters; section 7 the sensing stages; section 11 the GA; section 10 the margin region.
"""

from dataclasses import replace
import math

from mjopd_ros.cli.args import choice, number_list
from mjopd_ros.config import controller
# The machinery of a parameter, re-exported: the CLI and the nodes use it from here.
from mjopd_ros.config.param import add_argument, add_arguments, by_name, check  # noqa: F401
from mjopd_ros.config.param import cli_metavar, cli_type, coerce, descriptor_fields  # noqa
from mjopd_ros.config.param import factors, flag_values, joint_names, markdown_table  # noqa
from mjopd_ros.config.param import MAX_FACTOR, Param, TYPES  # noqa: F401
from mjopd_ros.config.tuner_margins import check_limit, limit_flag, LIMITS, MARGIN_PARAMETERS
from mjopd_ros.config.values import ParameterError, to_choice, to_float, to_string
from mjopd_ros.core import gains as core_gains
from mjopd_ros.core import sensing as sensing_mod
from mjopd_ros.core.bounds import KINDS, ZN_KD_FACTORS, ZN_KP_FACTORS
from mjopd_ros.core.constraint import DEFAULT_MIN_GM_DB, DEFAULT_MIN_PM_DEG
from mjopd_ros.core.objective import NORMALIZATIONS
from mjopd_ros.core.robust import AGGREGATES
from mjopd_ros.core.robust import MAX_SAMPLES as MAX_ROBUST_SAMPLES
from mjopd_ros.core.tuning_settings import CONTROLLERS
from mjopd_ros.robots.models import FRICTION_MODES

ZN_SOURCES = ('paper', 'ours')
"""Where the ZN gains of ``bounds: zn`` come from: the paper's ZN-PD gains or our ZN phase."""

MAX_SEED = 2 ** 32 - 1
MAX_POPULATION = 1000
MAX_GENERATIONS = 1000
MAX_NOISE_SEED = 2 ** 63 - 1
MAX_DURATION = 60.0
"""Upper bound of a task's duration (s)."""
MAX_CONTROL_PERIOD = 0.1
"""Upper bound of a task's control period (s)."""
MAX_SAMPLES = 100_000
"""Upper bound of the samples of a rollout, duration / control period (about 8 s of
in-process simulation each)."""
MAX_SUBSTEPS = 50
MAX_TIMEOUT = 3600.0
"""Upper bound of the timeouts (s)."""
RECORD_MODES = ('best', 'all', 'none')


# -- the parameters ----------------------------------------------------------------------
SENSING = (
    Param('sensing.encoder_counts', 'integer', 0, 'encoder counts per revolution (0 = exact)',
          unit='counts/rev', low=0, high=sensing_mod.MAX_COUNTS, flag='--encoder-counts',
          metavar='N', cli_default=None,
          cli_help=f'encoder counts per revolution (0 = exact, up to '
                   f'{sensing_mod.MAX_COUNTS})'),
    Param('sensing.position_noise', 'double', 0.0,
          'standard deviation of the position noise', unit='rad', low=0.0,
          high=sensing_mod.MAX_NOISE, flag='--position-noise', metavar='RAD', cli_default=None,
          cli_help=f'standard deviation of the position noise (rad, 0 to '
                   f'{sensing_mod.MAX_NOISE:g})'),
    Param('sensing.velocity_estimate', 'string', 'exact',
          'exact velocity, or the difference of measured positions',
          choices=sensing_mod.VELOCITY_ESTIMATES, flag='--velocity-estimate',
          label='velocity estimate', cli_default=None),
    Param('sensing.velocity_filter_hz', 'double', 0.0,
          'first-order low-pass cutoff of the differenced velocity (0 = none)', unit='Hz',
          low=0.0, high=sensing_mod.MAX_FILTER_HZ, flag='--velocity-filter-hz', metavar='F',
          cli_default=None,
          cli_help='first-order low-pass cutoff of the differenced velocity (Hz, 0 = none)'),
    Param('sensing.command_delay', 'integer', 0,
          'control periods between a command and its application', unit='periods', low=0,
          high=sensing_mod.MAX_DELAY, flag='--command-delay', metavar='D', cli_default=None,
          cli_help=f'control periods between a command and its application (0 to '
                   f'{sensing_mod.MAX_DELAY}, shorter than the rollout)'),
    Param('sensing.torque_rate_limit', 'double', 0.0,
          'largest torque change per second (0 = none)', unit='N m/s', low=0.0,
          high=sensing_mod.MAX_RATE, flag='--torque-rate-limit', metavar='R', cli_default=None,
          cli_help='largest torque change per second (N m/s, 0 = none)'),
    Param('sensing.gravity_compensation', 'bool', False,
          'whether the robot adds its own gravity compensation to the torque',
          flag='--gravity-compensation', choices=(), metavar='{on,off}', cli_default=None,
          cli_parse=choice('gravity compensation', ('on', 'off')),
          cli_help='whether the robot adds its own gravity compensation to the torque '
                   "(default the profile's)"),
    Param('sensing.seed', 'integer', 0, 'seed of the position noise', low=0,
          high=MAX_NOISE_SEED, high_rule='below 2^63', flag='--noise-seed', metavar='N',
          cli_help='seed of the position noise, default 0'),
)
"""Sensing and actuation (docs/design.md sections 7 and 10; all off: the ideal plant), the
noise seed: the plant's and the evaluator's parameters, the tuner's, and the flags of every
command with a task."""

SENSING_DEFAULTS = {p.name: p.default for p in SENSING}
"""The ``sensing.*`` parameters and their defaults, in declaration order."""

GA = (
    Param('seed', 'integer', 0, 'random seed of the GA', low=0, high=MAX_SEED, flag='--seed',
          metavar='N', cli_help=f'random seed (0 to {MAX_SEED}), default 0'),
    Param('population', 'integer', 20, 'population size M', low=2, high=MAX_POPULATION,
          flag='--population', metavar='M',
          cli_help=f'population size (2 to {MAX_POPULATION}), default 20'),
    Param('generations', 'integer', 15, 'generations N', low=1, high=MAX_GENERATIONS,
          flag='--generations', metavar='N',
          cli_help=f'generations (1 to {MAX_GENERATIONS}), default 15'),
    Param('normalization', 'string', 'reference', 'objective normalization (Eq. 14)',
          choices=NORMALIZATIONS, flag='--normalization',
          cli_help='objective normalization, default reference'),
    Param('joint_order', 'string_array', ['joint2', 'joint1'],
          'the order the joints are tuned in (every joint once)', flag='--joint-order',
          metavar='J,J,...', cli_default=None, cli_parse=joint_names,
          cli_help='the order the joints are tuned in (every joint once), default from the '
                   'tip to the base (paper arm: joint2,joint1)'),
)
"""The GA settings of the tuner node, ``mjopd tune`` and ``mjopd compare``
(docs/design.md section 11)."""

SEARCH = (
    Param('bounds', 'string', 'fixed',
          'search intervals: fixed (kp_bounds, kd_bounds), zn (multiples of the ZN gains) or '
          'margins (the margin-feasible region, docs/design.md section 10)', choices=KINDS,
          flag='--bounds', cli_default=None,
          cli_help='fixed: the box 0<Kp<1e4, 0<Kd<1e3 for every joint; zn: multiples of each '
                   "joint's ZN gains; margins: around the gains that meet the margin "
                   'constraint (docs/design.md section 10); default fixed for the paper arm, '
                   'margins for a URDF robot (zn with --backend graph)'),
    Param('kp_factors', 'double_array', list(ZN_KP_FACTORS),
          'Kp interval of bounds zn in multiples of the ZN Kp', size=2, low=0.0,
          flag='--kp-factors', metavar='LO,HI', cli_default=ZN_KP_FACTORS,
          cli_parse=factors('kp_factors'),
          cli_help='Kp interval of --bounds zn in multiples of the ZN Kp, default '
                   f'{ZN_KP_FACTORS[0]:g},{ZN_KP_FACTORS[1]:g}'),
    Param('kd_factors', 'double_array', list(ZN_KD_FACTORS),
          'Kd interval of bounds zn in multiples of the ZN Kd', size=2, low=0.0,
          flag='--kd-factors', metavar='LO,HI', cli_default=ZN_KD_FACTORS,
          cli_parse=factors('kd_factors'),
          cli_help='Kd interval of --bounds zn in multiples of the ZN Kd, default '
                   f'{ZN_KD_FACTORS[0]:g},{ZN_KD_FACTORS[1]:g}'),
    Param('zn_source', 'string', 'paper',
          "ZN gains of bounds zn: the paper's ZN-PD gains or our own ZN experiment",
          choices=ZN_SOURCES, flag='--zn-source', cli_default=None,
          cli_help="ZN gains of --bounds zn: the paper's ZN-PD gains or our own ZN "
                   'experiment; default paper for the paper arm, ours for a URDF robot (the '
                   'only choice there)'),
)
"""The search intervals of the tuner node, ``mjopd tune``, ``mjopd compare`` and
``mjopd demo``."""

TASK = (
    Param('task.start_positions', 'double_array', [0.0, 0.0],
          "start positions, one per joint (the paper arm's; another robot: its task's)",
          unit='rad', flag='--start', metavar='Q1,Q2,...', cli_default=None,
          cli_parse=number_list(None),
          cli_help="start positions (rad), one per joint, default the robot's task (paper "
                   'arm: 0,0)'),
    Param('task.goal_positions', 'double_array', [math.pi / 4, math.pi / 8],
          "goal positions, one per joint (the paper arm's; another robot: its task's)",
          unit='rad', flag='--goal', metavar='Q1,Q2,...', cli_default=None,
          cli_parse=number_list(None),
          cli_help="goal positions (rad), one per joint, default the robot's task (paper "
                   'arm: pi/4,pi/8)'),
    Param('task.duration', 'double', 2.0, 'trajectory duration', unit='s', low=0.0,
          low_open=True, high=MAX_DURATION, flag='--duration', metavar='S', cli_default=None,
          cli_help=f'trajectory duration (s, > 0 and <= {MAX_DURATION:g}; at most '
                   f'{MAX_SAMPLES} samples = duration / control period), default the '
                   "robot's task (2)"),
    Param('task.control_period', 'double', 0.001, 'control period dt', unit='s', low=0.0,
          low_open=True, high=MAX_CONTROL_PERIOD, flag='--control-period', metavar='S',
          cli_default=None,
          cli_help=f'control period dt (s, > 0 and <= {MAX_CONTROL_PERIOD:g}), default the '
                   "robot's hardware profile (paper arm 0.001)"),
    Param('task.substeps', 'integer', 4, 'RK4 steps per control period', low=1,
          high=MAX_SUBSTEPS, flag='--substeps', metavar='N', cli_default=None,
          cli_help=f'RK4 steps per control period (1 to {MAX_SUBSTEPS}), default the '
                   "robot's (paper arm 4; a URDF's <mjopd substeps>, else 4)"),
)
"""The task of the tuner node (set on every worker) and of every command with a task."""


def _friction(value, name):
    """Check ``task.friction``: '' (the plant's own) or a friction model."""
    value = to_string(value, name)
    if value:
        to_choice(value, name, FRICTION_MODES)
    return value


FRICTION = Param(
    'task.friction', 'string', '',
    "the friction model set on every plant ('' for the plant's own): the paper arm's, or "
    "which of a URDF robot's <dynamics> terms stay on", checker=_friction,
    allowed="'', " + ', '.join(FRICTION_MODES), flag='--friction',
    metavar='{' + ','.join(FRICTION_MODES) + '}', cli_default=None,
    cli_parse=choice('friction model', FRICTION_MODES),
    cli_help="friction model: the paper arm's (default viscous); of a URDF robot which "
             '<dynamics> terms stay on (viscous = damping, coulomb = friction; default both, '
             'as the URDF says)')
"""The task's friction model (the tuner node; every command with a task)."""

RUN = (
    Param('record', 'string', 'best', 'rollout streams to record into the bag',
          choices=RECORD_MODES, flag='--record',
          cli_help="rollout streams to record: each generation's best (default), all, none"),
    Param('rollout_timeout', 'double', 30.0, 'wall seconds per graph rollout before the retry',
          unit='s', low=0.0, low_open=True, high=MAX_TIMEOUT, flag='--rollout-timeout',
          metavar='S', cli_default=None,
          cli_help=f'wall seconds per graph rollout before the retry (> 0 and <= '
                   f'{MAX_TIMEOUT:g}), default 30'),
)
"""How the tuner node runs and records (``mjopd tune``, ``mjopd demo``)."""

TRAJECTORY = (
    Param('start_positions', 'double_array', [0.0, 0.0], 'start positions, one per joint',
          unit='rad'),
    Param('goal_positions', 'double_array', [math.pi / 4, math.pi / 8],
          'goal positions, one per joint', unit='rad'),
    Param('start_velocities', 'double_array', [0.0, 0.0], 'start velocities, one per joint',
          unit='rad/s'),
    Param('goal_velocities', 'double_array', [0.0, 0.0], 'goal velocities, one per joint',
          unit='rad/s'),
    Param('start_accelerations', 'double_array', [0.0, 0.0],
          'start accelerations, one per joint', unit='rad/s^2'),
    Param('goal_accelerations', 'double_array', [0.0, 0.0],
          'goal accelerations, one per joint', unit='rad/s^2'),
    Param('t0', 'double', 0.0, 'time of the first sample of the plan', unit='s'),
    Param('duration', 'double', 2.0, 'trajectory duration (checked with the plan)', unit='s',
          low=0.0, low_open=True),
    Param('control_period', 'double', 0.001, 'control period dt (checked with the plan)',
          unit='s', low=0.0, low_open=True),
)
"""The minimum-jerk task of the trajectory publisher and the evaluator (docs/design.md
section 2); the robot's task is their default on another arm."""

EVALUATOR = (
    Param('bag', 'string', '', 'bag directory to evaluate offline (empty: live)'),
    Param('out', 'string', '', 'report directory (offline)'),
    Param('count', 'integer', 0, 'rollouts after which the node exits (0: never)', low=0),
    Param('timeout', 'double', 10.0, 'wall seconds a rollout may take to arrive', unit='s',
          low=0.0, low_open=True),
    Param('torque_limits', 'double_array', [150.0, 15.0],
          "the plant's torque limits, one per joint (default the robot's)", unit='N m',
          low=0.0),
)
"""The evaluator's own parameters (besides the task and the sensing)."""


CONTROLLER = (
    Param('controller', 'string', 'pd', "the controller tuned: pd (the paper's [Kp, Kd]) or "
          'pid ([Kp, Ki, Kd], the integral clamped as control_toolbox clamps it)',
          choices=CONTROLLERS, flag='--controller',
          cli_help="pd: the paper's [Kp, Kd]; pid: [Kp, Ki, Kd] in ZN-PID intervals (our ZN: "
                   'Kp = 0.6 Ku, Ki = 2 Kp/Tu, Kd = Kp Tu/8), the integral clamped at the '
                   "joint's torque limit; default pd"),
    Param('seed_initial', 'bool', False,
          'put the initial gains into the first population of every GA', flag='--seed-initial'),
    Param('robust_samples', 'integer', 0,
          'sampled plants each candidate is scored on (0: the nominal plant)', low=0,
          high=MAX_ROBUST_SAMPLES, high_rule=f'from 0 to {MAX_ROBUST_SAMPLES}',
          flag='--robust-samples', metavar='S',
          cli_help=f'score each candidate on S sampled plants (payload up to the rated one, '
                   f'friction x U(0.5, 1.5), noise seed; 0 to {MAX_ROBUST_SAMPLES}), default 0 '
                   f'(the nominal plant)'),
    Param('robust_aggregate', 'string', 'cvar',
          'aggregate of the sampled costs: mean, cvar (mean of the worst 20 %) or worst',
          choices=AGGREGATES, flag='--robust-aggregate', label='robust aggregate',
          cli_help='aggregate of the S costs: mean, cvar (mean of the worst 20 %%) or worst, '
                   'default cvar'),
    Param('robust_seed', 'integer', 0, 'seed of the sampled plants', low=0, high=MAX_SEED,
          high_rule='below 2^32', flag='--robust-seed', metavar='N',
          cli_help='seed of the sampled plants, default 0'),
)
"""The controller and the robust objective (docs/design.md sections 8 and 9): the tuner
node's parameters and the flags of ``mjopd tune`` and ``mjopd compare``."""

MARGINS = (
    Param('min_phase_margin', 'double', MARGIN_PARAMETERS['min_phase_margin'],
          'the least phase margin of every joint loop over the task and payloads (negative: '
          "the robot's default, 45 for a URDF robot, none for the paper's arm; NaN: none)",
          unit='deg', high=LIMITS['min_phase_margin'][0], checker=check_limit,
          allowed='0 to 90, NaN or negative', flag='--min-phase-margin', metavar='DEG',
          cli_default=None, cli_parse=limit_flag('min_phase_margin'),
          cli_help='the least phase margin of every joint loop over the task and payloads (0 '
                   f'to 90 deg, or none); default {DEFAULT_MIN_PM_DEG:g} for a URDF robot, '
                   "none for the paper's arm"),
    Param('min_gain_margin', 'double', MARGIN_PARAMETERS['min_gain_margin'],
          "the least gain margin (negative: the robot's default, 6 for a URDF robot, none "
          "for the paper's arm; NaN: none)", unit='dB', high=LIMITS['min_gain_margin'][0],
          checker=check_limit, allowed='0 to 40, NaN or negative', flag='--min-gain-margin',
          metavar='DB', cli_default=None, cli_parse=limit_flag('min_gain_margin'),
          cli_help=f'the least gain margin (0 to 40 dB, or none); default '
                   f"{DEFAULT_MIN_GM_DB:g} for a URDF robot, none for the paper's arm"),
)
"""The margin constraint (docs/design.md section 10): the tuner node's parameters and
``mjopd tune``'s flags."""


def _probability(value, name):
    """Check a probability: a number in [0, 1]."""
    value = to_float(value, name)
    if not 0.0 <= value <= 1.0:
        raise ParameterError(f'{name} must be in [0, 1], got {value}')
    return value


def _weight(key, default, what):
    return Param(f'weights.{key}', 'double', default, f'Eq. 14 weight of {what}', low=0.0)


TUNER_OWN = (
    Param('crossover_probability', 'double', 0.8, 'GA crossover probability', low=0.0,
          high=1.0, checker=_probability),
    Param('mutation_probability', 'double', 0.1, 'GA mutation probability per gene',
          low=0.0, high=1.0, checker=_probability),
    Param('sigma', 'double', 0.1, 'GA mutation width, a fraction of the search interval',
          low=0.0),
    Param('elitism', 'bool', True, 'the best candidate survives every generation'),
    _weight('alpha', 10.0, 'the acceleration error'),
    _weight('beta', 0.01, 'the jerk'),
    _weight('gamma', 0.1, 'the jerk error'),
    _weight('delta', 1.0, 'the torque'),
    Param('initial_gains', 'string', 'zn-pd-paper',
          'preset of the initial gains (the paper arm; initial_kp/initial_kd override it)',
          choices=tuple(sorted(core_gains.PRESETS))),
    Param('mode', 'string', 'ga', 'what to run: the GA, our Ziegler-Nichols experiment, or both',
          choices=('ga', 'zn', 'zn+ga'), flag='--mode',
          cli_help='what the tuner node runs (zn+ga: Ziegler-Nichols first), default ga'),
    Param('zn_step', 'double', 0.001, 'Ziegler-Nichols set-point step', unit='rad', low=0.0,
          low_open=True),
    Param('zn_duration', 'double', 1.0,
          'Ziegler-Nichols rollout length (at least 10 control periods)', unit='s', low=0.0,
          low_open=True),
    Param('zn_hold_gains', 'string', 'zn-pd-paper',
          'preset holding the other joints during Ziegler-Nichols',
          choices=tuple(sorted(core_gains.PRESETS))),
    Param('bag', 'string', '', 'bag directory to record the run into (empty: none)'),
    Param('output', 'string', '', 'gains file to write at the end (empty: none)'),
    Param('ready_timeout', 'double', 60.0,
          'wall seconds for the workers at start (and for one to answer again)', unit='s',
          low=0.0, low_open=True),
    Param('min_workers', 'integer', 1, 'with workers [auto]: the workers to wait for at start',
          low=1),
    Param('backend', 'string', 'graph', 'where rollouts run: the worker graphs or in-process',
          choices=('graph', 'inprocess'), flag='--backend', cli_default='inprocess',
          metavar='{inprocess,graph}',
          cli_help='where rollouts run: inprocess (core) or graph (the tuner node on worker '
                   'graphs it brings up), default inprocess'),
    Param('resume', 'bool', False, 'continue the run recorded in the bag'),
    Param('apply', 'bool', False, 'set the tuned gains on the live controllers'),
    Param('compare', 'bool', True, 'run the comparison rollouts at the end'),
)
"""The tuner node's own parameters (no CLI flag of their own; docs/design.md section 2)."""

JOINT = '<joint>'
"""Where a per-joint parameter's name takes the joint (``gains.<joint>.p``, as
generate_parameter_library's ``__map_joints``): :func:`for_joint`."""


def _gain_checker(value, name):
    """Check one gain, integral clamp, output clamp or feed-forward as pd_controller does."""
    kind = name.rsplit('.', 1)[-1]
    if kind == 'ff_velocity_scale':
        return controller.check_ff_value(controller.value_type(value), value, name)
    return controller.gain_updates([(name, controller.value_type(value), value)],
                                   {name: (0, kind)})[name]


def _gain(kind, description, unit, default=None, low=0.0):
    return Param(f'gains.{JOINT}.{kind}', 'double', default, description, unit=unit, low=low,
                 checker=_gain_checker, allowed='>= 0' if low == 0.0 else None)


GAINS = (
    _gain('p', 'Kp of the joint (default the zn-pd-paper preset; 0 past its joints)',
          'N m/rad'),
    _gain('d', 'Kd of the joint (default the zn-pd-paper preset; 0 past its joints)',
          'N m s/rad'),
    _gain('i', 'Ki of the joint (0: PD)', 'N m/(rad s)', 0.0),
    _gain('i_clamp_max', 'upper clamp of the integral state (default the torque limit, or '
          '+i_clamp)', 'N m'),
    replace(_gain('i_clamp_min', 'lower clamp of the integral state (default minus the torque '
                  'limit, or -i_clamp)', 'N m', low=None), allowed='<= 0'),
    _gain('i_clamp', "read-only: a joint_trajectory_controller file's deprecated symmetric "
          'integral clamp (default the torque limit)', 'N m'),
    replace(_gain('u_clamp_max', 'upper clamp of the output (inf: none; never inside the '
                  'torque limit)', 'N m', math.inf, low=None),
            allowed='>= the torque limit, inf'),
    replace(_gain('u_clamp_min', 'lower clamp of the output (-inf: none; never inside the '
                  'torque limit)', 'N m', -math.inf, low=None),
            allowed='<= minus the torque limit, -inf'),
    replace(_gain('ff_velocity_scale', 'velocity feed-forward of a joint_trajectory_controller '
                  'file (none applied)', '', 0.0, low=None), allowed='0 only'),
)
"""The pd_controller's gains and clamps of every joint (docs/design.md sections 2 and 9),
the names of a joint_trajectory_controller file."""

JTC = (
    Param('type', 'string', controller.JTC_TYPE,
          "read-only: the controller manager's plugin of a joint_trajectory_controller file",
          checker=lambda value, name: controller.check_type(value),
          allowed=controller.JTC_TYPE),
    Param('command_interfaces', 'string_array', controller.INTERFACES['command_interfaces'],
          'read-only: the commanded interfaces (effort only)', allowed='[effort]',
          checker=lambda value, name: controller.check_interfaces(name, value)),
    Param('state_interfaces', 'string_array', controller.INTERFACES['state_interfaces'],
          'read-only: the state interfaces read (position and velocity)',
          allowed='position and velocity among them',
          checker=lambda value, name: controller.check_interfaces(name, value)),
)
"""The other parameters of a joint_trajectory_controller file, taken as they are."""


def for_joint(param, joint):
    """Return the per-joint ``param`` of ``joint`` (its name with the joint in it)."""
    return replace(param, name=param.name.replace(JOINT, joint))


PAPER_ARM_DEFAULTS = {'friction.viscous': [2.288, 0.175], 'friction.coulomb': [0.0, 0.0],
                      'friction.coulomb_velocity': 0.01, 'torque_limits': [150.0, 15.0]}
"""The plant's defaults of the paper arm, the default robot (robots/paper_2dof.urdf with its
friction model; test/test_schema.py holds them equal): every robot's own come from its URDF
(:func:`mjopd_ros.config.plant.robot_defaults`)."""
MAX_PERIOD = 3600.0
"""The longest control and clock period of the plant (s): sim time counts in int64 ns."""


PLANT = (
    Param('initial_positions', 'double_array', [0.0, 0.0],
          'positions a reset returns to, one per joint', unit='rad'),
    Param('control_period', 'double', 0.001, 'control period dt', unit='s', low=0.0,
          low_open=True, high=MAX_PERIOD, high_rule=f'at most {MAX_PERIOD:g} s'),
    Param('substeps', 'integer', 4, 'RK4 steps per control period', low=1),
    Param('friction.viscous', 'double_array', PAPER_ARM_DEFAULTS['friction.viscous'],
          'viscous friction, one per joint', unit='N m s/rad', low=0.0),
    Param('friction.coulomb', 'double_array', PAPER_ARM_DEFAULTS['friction.coulomb'],
          'Coulomb friction, one per joint', unit='N m', low=0.0),
    Param('friction.coulomb_velocity', 'double',
          PAPER_ARM_DEFAULTS['friction.coulomb_velocity'],
          'velocity of the smoothed Coulomb step', unit='rad/s', low=0.0, low_open=True),
    Param('torque_limits', 'double_array', PAPER_ARM_DEFAULTS['torque_limits'],
          'saturation of the applied torque, one per joint', unit='N m', low=0.0),
    Param('clock_period', 'double', 0.01, 'sim time between two clock messages', unit='s',
          low=0.0, low_open=True, high=MAX_PERIOD, high_rule=f'at most {MAX_PERIOD:g} s'),
    Param('payload_kg', 'double', 0.0,
          "a point mass at the robot's tool point", unit='kg',
          low=0.0),
)
"""The plant's run-time parameters (docs/design.md section 2; the paper arm's defaults, the
robot's friction, limits, start and substeps on another arm), besides ``sensing.*``."""

LOCKSTEP = Param('lockstep', 'bool', True,
                 'lock-step (the plant owns time) or free-running on a wall timer')
"""Read-only: the plant's and the trajectory publisher's mode (docs/design.md section 2)."""

TUNER = GA + SEARCH + TASK + (FRICTION,) + RUN + CONTROLLER + MARGINS + SENSING + TUNER_OWN
"""The tuner node's parameters on the schema (the others: :data:`mjopd_ros.config.tuner.
PARAMETERS`, dynamically typed, checked by :func:`mjopd_ros.config.tuner.tuner_config`)."""

GROUPS = {'sensing': SENSING, 'ga': GA, 'search': SEARCH, 'task': TASK + (FRICTION,), 'run': RUN,
          'controller': CONTROLLER, 'margins': MARGINS, 'trajectory': TRAJECTORY,
          'evaluator': EVALUATOR, 'plant': PLANT + (LOCKSTEP,), 'pd_controller': GAINS + JTC,
          'tuner': TUNER_OWN}
"""The groups of the schema, by the name of their table in docs/reference.md."""


# -- docs --------------------------------------------------------------------------------
BEGIN = '<!-- schema table: {} -->'
END = '<!-- end of the schema table -->'


def render_tables(text):
    """Return ``text`` with every schema table block replaced by its rendering."""
    for name, params in GROUPS.items():
        begin = BEGIN.format(name)
        start = text.find(begin)
        if start < 0:
            continue
        end = text.index(END, start)
        text = f'{text[:start]}{begin}\n{markdown_table(params)}\n{text[end:]}'
    return text


def write_tables(path):
    """Rewrite the schema tables of the markdown file ``path`` (docs/reference.md)."""
    with open(path, encoding='utf-8') as f:
        text = f.read()
    with open(path, 'w', encoding='utf-8') as f:
        f.write(render_tables(text))


def zn_source_error(zn_source, pid, robot_name=None):
    """
    Return the one message of ``zn_source: paper`` where it is not allowed (None: allowed).

    The paper's ZN-PD gains are its arm's PD ones: refused for PID tuning and for another
    robot (``robot_name``: the URDF robot's name, None for the paper arm). The tuner node
    says ``zn_source: <this>``, the CLI ``argument --zn-source: <this>``.
    """
    if zn_source != 'paper' or not (pid or robot_name is not None):
        return None
    what = 'PID tuning' if pid else f'the robot {robot_name}'
    return f"paper is the paper arm's ZN-PD gains; expected ours for {what}"


if __name__ == '__main__':  # python -m mjopd_ros.config.schema docs/reference.md
    import sys

    write_tables(sys.argv[1])
