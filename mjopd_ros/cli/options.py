"""
Option groups shared by the ``mjopd`` verbs: the task, the GA and the gains.

Each ``add_*_arguments(parser)`` adds a group of flags; the matching
``*_from_args(args)`` builds the core object they describe, raising
:class:`~mjopd_ros.cli.args.UsageError` on inconsistent flags. The bounds
(``MAX_*``) keep a value from exhausting memory or time; ``--help`` states them.
"""

import argparse
import pathlib

from mjopd_ros.cli.args import choice, gain_pair, integer, number
from mjopd_ros.cli.args import UsageError
from mjopd_ros.cli.controller_options import integral_from_args, joint_values, tuning_extras
from mjopd_ros.cli.sensing_options import add_sensing_arguments, check_delay
from mjopd_ros.cli.sensing_options import profile_from_args, profile_name
from mjopd_ros.config.schema import add_argument, add_arguments, FRICTION, GA, joint_names
# Re-exported: the bounds and the ZN-factor type of the commands (mjopd study, demo).
from mjopd_ros.config.schema import factors, MAX_FACTOR  # noqa: F401
from mjopd_ros.config.schema import MAX_CONTROL_PERIOD, MAX_DURATION, MAX_GENERATIONS  # noqa: F401
from mjopd_ros.config.schema import MAX_POPULATION, MAX_SAMPLES, MAX_SEED, MAX_SUBSTEPS  # noqa
from mjopd_ros.config.schema import MAX_TIMEOUT, SEARCH, TASK
from mjopd_ros.config.schema import zn_source_error
from mjopd_ros.core import gains as gains_mod
from mjopd_ros.core.bounds import fixed_bounds, FIXED_KI, zn_bounds
from mjopd_ros.core.paper import JOINT_NAMES, traits
from mjopd_ros.core.rollout import check_position_limits, for_robot, Task
from mjopd_ros.core.trajectory import sample_count
from mjopd_ros.core.tuning import TuningSettings
from mjopd_ros.core.ziegler_nichols import holding_gains
from mjopd_ros.robots.catalog import SHIPPED
from mjopd_ros.robots.models import PAPER, paper_task, robot_model

MAX_WORKERS = 32
"""Upper bound of ``--workers`` (each worker graph is three processes)."""

duration_type = number(0.0, MAX_DURATION, low_open=True, unit='seconds')
timeout_type = number(0.0, MAX_TIMEOUT, low_open=True, unit='seconds')
population_type = integer(2, MAX_POPULATION)
generations_type = integer(1, MAX_GENERATIONS)
seed_type = integer(0, MAX_SEED)
workers_type = integer(1, MAX_WORKERS)
preset_name = choice('gains preset', tuple(gains_mod.PRESETS))
PRESETS_TEXT = ', '.join(sorted(gains_mod.PRESETS))


def add_task_arguments(parser):
    """Add the flags that choose the robot and change its default task."""
    group = parser.add_argument_group('task')
    robot = group.add_mutually_exclusive_group()
    robot.add_argument('--robot', type=choice('robot', SHIPPED), default=None,
                       metavar='NAME', help=f'a shipped robot ({", ".join(SHIPPED)}; mjopd '
                       f'robots lists them), default {PAPER}')
    robot.add_argument('--urdf', default=None, metavar='FILE',
                       help='instead of --robot: your own serial arm as a URDF file')
    add_arguments(group, TASK)
    add_argument(group, FRICTION)
    group.add_argument('--allow-still', type=joint_names, default=(), metavar='J1,J2,...',
                       help=f'joints the task may move by less than {MIN_MOVE:g} rad (refused '
                            'otherwise: a joint tuned on no motion gets arbitrary gains)')
    add_sensing_arguments(parser)


MIN_MOVE = 0.05
"""The least motion of a joint in a task (rad), unless ``--allow-still`` names it."""


def check_motion(task, allowed):
    """Raise UsageError if a joint not in ``allowed`` moves less than :data:`MIN_MOVE`."""
    unknown = [j for j in allowed if j not in task.joints]
    if unknown:
        raise UsageError(f'argument --allow-still: {unknown[0]!r} is not a joint of '
                         f'{task.robot.name}; expected some of {", ".join(task.joints)}')
    for joint, s, g in zip(task.joints, task.start, task.goal):
        if abs(g - s) < MIN_MOVE and joint not in allowed:
            raise UsageError(f'argument --goal: the task moves {joint} by {abs(g - s):.3g} rad'
                             f', less than {MIN_MOVE:g} rad; expected a task that moves every '
                             f'joint (--start/--goal), or --allow-still {joint}')


def check_samples(duration, control_period, flag='--duration'):
    """Raise UsageError if a rollout would have more than :data:`MAX_SAMPLES` samples."""
    samples = duration / control_period
    if samples > MAX_SAMPLES:
        raise UsageError(f'argument {flag}: {duration:g} s / {control_period:g} s = '
                         f'{samples:.3g} samples is too many; expected at most {MAX_SAMPLES} '
                         'samples (duration / control period)')


def robot_from_args(args):
    """Return the robot of ``--robot`` / ``--urdf`` (UsageError naming a bad URDF)."""
    urdf = getattr(args, 'urdf', None)
    text = None
    if urdf is not None:
        try:
            with open(urdf, encoding='utf-8') as f:
                text = f.read()
        except (OSError, UnicodeDecodeError) as exc:
            raise UsageError(f'argument --urdf: cannot read {urdf} '
                             f'({getattr(exc, "strerror", None) or exc}); expected a URDF '
                             'file') from None
    try:
        return robot_model(getattr(args, 'robot', None), text, getattr(args, 'friction', None),
                           urdf_name=None if urdf is None else pathlib.Path(urdf).stem)
    except ValueError as exc:
        flag = '--urdf' if urdf is not None else '--robot'
        raise UsageError(f'argument {flag}: {exc}') from None


def task_from_args(args, robot=None):
    """Build the :class:`Task` the flags describe (UsageError on inconsistent flags)."""
    robot = robot_from_args(args) if robot is None else robot
    default = for_robot(robot)
    duration = default.duration if args.duration is None else args.duration
    profile = profile_from_args(args, profile_name(args))
    period = profile.control_period
    check_samples(duration, period)
    start = default.start if args.start is None else joint_values(args.start, robot, '--start')
    goal = default.goal if args.goal is None else joint_values(args.goal, robot, '--goal')
    for flag, what, values in (('--start', 'start', start), ('--goal', 'goal', goal)):
        try:
            check_position_limits(robot, values, what)
        except ValueError as exc:
            raise UsageError(f'argument {flag}: {exc}; expected positions within the '
                             "URDF's <limit lower upper>") from None
    sensing = profile.sensing
    try:
        n_samples = sample_count(duration, period) + 1
    except ValueError:
        n_samples = None
    if n_samples is not None:
        check_delay(sensing, n_samples)
    substeps = default.substeps if args.substeps is None else args.substeps
    try:
        task = Task(start=start, goal=goal, duration=duration,
                    control_period=period, substeps=substeps, robot=robot,
                    sensing=sensing, seed=getattr(args, 'noise_seed', 0) or 0)
    except ValueError as exc:
        raise UsageError(f'argument --control-period: {exc}; expected a control period '
                         'shorter than the duration') from None
    check_motion(task, getattr(args, 'allow_still', ()) or ())
    return task


def add_ga_arguments(parser):
    """Add the GA flags shared by ``tune`` and ``compare``."""
    group = parser.add_argument_group('genetic algorithm')
    add_arguments(group, GA)
    add_bounds_arguments(parser)


def joint_order_from_args(args, joints):
    """Return ``--joint-order`` checked against the robot's ``joints`` (None: the default)."""
    order = getattr(args, 'joint_order', None)
    if order is not None and (sorted(order) != sorted(joints) or len(set(order)) != len(order)):
        raise UsageError(f'argument --joint-order: {",".join(order)} does not name every '
                         f'joint once; expected an order of {",".join(joints)}')
    return order


def add_gains_arguments(parser, what, default='zn-pd-paper', aliases=()):
    """
    Add ``--gains PRESET`` and ``--kp A,B --kd C,D`` (the gains ``what`` is about).

    ``aliases`` are old spellings of ``--gains``, kept hidden so scripts keep working.
    """
    group = parser.add_argument_group('gains')
    group.add_argument('--gains', type=preset_name, metavar='PRESET',
                       help=f'{what}: a preset ({PRESETS_TEXT}), default {default}')
    for alias in aliases:
        group.add_argument(alias, type=preset_name, dest=alias.lstrip('-').replace('-', '_'),
                           help=argparse.SUPPRESS)
    group.add_argument('--kp', type=gain_pair, metavar='A,B,...',
                       help='instead of --gains: Kp of every joint in chain order (N m/rad, '
                            '>= 0; paper arm: joint1,joint2)')
    group.add_argument('--kd', type=gain_pair, metavar='C,D,...',
                       help='instead of --gains: Kd of every joint in chain order '
                            '(N m s/rad, >= 0)')
    parser.set_defaults(gains_default=default)


def gains_from_args(args, alias=None, task=None):
    """
    Return ``(kp, kd)`` from ``--gains PRESET`` (or its hidden ``alias``) or ``--kp/--kd``.

    The default is the preset of :func:`add_gains_arguments`. With ``task`` (of a robot
    without the paper's presets, :attr:`~mjopd_ros.core.paper.RobotTraits.reference_preset`),
    ``--kp/--kd`` need one value per joint, the paper's presets are refused and the default
    is the robot's holding gains (:func:`~mjopd_ros.core.ziegler_nichols.holding_gains`).
    """
    paper = task is None or traits(task.robot).reference_preset is not None
    preset = getattr(args, alias, None) if alias else None
    preset = args.gains if preset is None else preset
    if preset is not None:
        if args.kp is not None or args.kd is not None:
            raise UsageError('argument --gains: not allowed with --kp/--kd; expected '
                             '--gains PRESET or --kp A,B --kd C,D')
        if not paper:
            raise UsageError(f"argument --gains: {preset} is the paper arm's; expected "
                             f'--kp/--kd with one value per joint of {task.robot.name}')
        return gains_mod.preset(preset)
    if (args.kp is None) != (args.kd is None):
        raise UsageError(f'argument {"--kd" if args.kd is None else "--kp"}: missing; '
                         'expected both --kp A,B and --kd C,D')
    if args.kp is None:
        return gains_mod.preset(args.gains_default) if paper else holding_gains(task)
    if task is not None:
        return (joint_values(args.kp, task.robot, '--kp'),
                joint_values(args.kd, task.robot, '--kd'))
    if len(args.kp) != 2 or len(args.kd) != 2:
        raise UsageError(f'argument --kp: {len(args.kp)} and {len(args.kd)} values given; '
                         'expected 2 each (joint1, joint2)')
    return tuple(args.kp), tuple(args.kd)


def settings_from_args(args, initial=None, zn_gains=None, task=None, zn_ki=None,
                       constraint=None):
    """
    Build :class:`TuningSettings` from the GA, search-interval and controller flags.

    ``initial`` is the (kp, kd) of the initial gains (default: the gains flags; for a
    URDF robot or PID tuning without ``--kp/--kd``: ``zn_gains``); ``zn_gains`` the
    (kp, kd) of our ZN experiment (ZN-PID gains with ``--controller pid``), needed by
    ``--zn-source ours`` (a URDF robot's default and PID's); ``zn_ki`` the ZN-PID Ki;
    ``task`` the task (None: the paper arm's default); ``constraint`` the margin
    constraint, whose region is a URDF robot's default search intervals.
    """
    task = paper_task() if task is None else task
    paper = traits(task.robot).reference_preset is not None
    joints = task.joints
    extras = tuning_extras(args, task)
    pid = extras['controller'] == 'pid'
    if initial is None:
        if (pid or not paper) and args.kp is None and zn_gains is not None:
            initial = zn_gains
        else:
            initial = gains_from_args(args, 'initial_gains', task=None if paper else task)
    kp, kd = initial
    integral = integral_from_args(args, task)
    if pid:
        extras['initial_ki'] = tuple(integral[0]) if integral is not None else zn_ki
    bounds = bounds_from_args(args, zn_gains, joints, paper, zn_ki if pid else None,
                              constraint) if hasattr(args, 'bounds') else None
    return TuningSettings(population=args.population, generations=args.generations,
                          seed=args.seed, normalization=args.normalization,
                          initial_kp=kp, initial_kd=kd, bounds=bounds, joints=joints,
                          joint_order=joint_order_from_args(args, joints), **extras)


def add_bounds_arguments(parser):
    """Add the search-interval flags (``--bounds``, ``--kp-factors``, ...)."""
    group = parser.add_argument_group('search intervals')
    add_arguments(group, SEARCH)


def bounds_choice(args, paper=True, pid=False, constrained=False):
    """
    Return ``(bounds, zn_source)`` of the flags, with the robot's defaults filled in.

    The paper arm: ``fixed`` and ``paper``; a URDF robot with a margin constraint
    (``constrained``): ``margins`` (the margin-feasible region, docs/design.md section
    10); a URDF robot without one, and PID tuning on any robot: ``zn`` and ``ours`` (the
    paper's box and ZN gains are its arm's PD ones; they are refused for another robot
    and for PID).
    """
    ours = pid or not paper
    default = 'margins' if constrained and not paper else ('zn' if ours else 'fixed')
    bounds = args.bounds or default
    if bounds == 'margins' and not constrained:
        raise UsageError('argument --bounds: margins is the region that meets the margin '
                         'constraint; expected --min-phase-margin or --min-gain-margin (a '
                         'URDF robot has them by default) or --bounds fixed or zn')
    source = args.zn_source or ('ours' if ours else 'paper')
    error = zn_source_error(source, pid, None if paper else robot_name(args))
    if error is not None:
        raise UsageError(f'argument --zn-source: {error}')
    return bounds, source


def robot_name(args):
    """Return the name of the robot the flags name (a URDF's: its file's stem)."""
    urdf = getattr(args, 'urdf', None)
    return pathlib.Path(urdf).stem if urdf is not None else getattr(args, 'robot', None)


def bounds_parameters(args, paper=True, constrained=False):
    """Return the tuner node parameters of the search-interval flags."""
    bounds, source = bounds_choice(args, paper, getattr(args, 'controller', 'pd') == 'pid',
                                   constrained)
    return {'bounds': bounds, 'kp_factors': list(args.kp_factors),
            'kd_factors': list(args.kd_factors), 'zn_source': source}


def bounds_from_args(args, zn_gains=None, joints=JOINT_NAMES, paper=True, zn_ki=None,
                     constraint=None):
    """
    Return the :class:`~mjopd_ros.core.bounds.SearchBounds` of the flags (None: fixed box).

    ``zn_gains`` is ``(kp, kd)`` of our ZN experiment, needed by ``--zn-source ours``;
    ``joints`` the robot's joints (default the paper arm's); ``zn_ki`` the ZN-PID Ki
    of PID tuning (None: PD); ``constraint`` the margin constraint (None: none).
    """
    pid = zn_ki is not None
    bounds, source = bounds_choice(args, paper, pid, constraint is not None)
    if bounds == 'margins':
        ki = None if zn_ki is None else zn_bounds(*zn_gains, joints=joints, zn_ki=zn_ki).ki
        try:
            return constraint.search_bounds(joints, ki)
        except ValueError as exc:
            raise UsageError(f'argument --min-phase-margin: {exc}; expected limits the '
                             'robot can meet') from None
    if bounds != 'zn':
        if paper and not pid:
            return None
        return fixed_bounds(joints=joints, ki_bounds=FIXED_KI if pid else None)
    if source == 'ours':
        if zn_gains is None:
            raise UsageError('argument --zn-source: ours takes the intervals from our ZN '
                             'experiment, so it needs --mode zn+ga')
        try:
            return zn_bounds(*zn_gains, args.kp_factors, args.kd_factors, joints=joints,
                             zn_ki=zn_ki)
        except ValueError as exc:
            raise UsageError(f'argument --zn-source: {exc}') from None
    return zn_bounds(kp_factors=args.kp_factors, kd_factors=args.kd_factors)
