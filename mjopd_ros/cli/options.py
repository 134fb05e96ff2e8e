"""
Option groups shared by the ``mjopd`` verbs: the task, the GA and the gains.

Each ``add_*_arguments(parser)`` adds a group of flags; the matching
``*_from_args(args)`` builds the core object they describe, raising
:class:`~mjopd_ros.cli.args.UsageError` on inconsistent flags. The bounds
(``MAX_*``) keep a value from exhausting memory or time; ``--help`` states them.
"""

import argparse
import math

from mjopd_ros.cli.args import bad, choice, gain_pair, integer, number, number_list
from mjopd_ros.cli.args import UsageError
from mjopd_ros.config.tuner import ZN_SOURCES
from mjopd_ros.core import gains as gains_mod
from mjopd_ros.core.bounds import (check_factors, KINDS, zn_bounds, ZN_KD_FACTORS,
                                   ZN_KP_FACTORS)
from mjopd_ros.core.objective import NORMALIZATIONS
from mjopd_ros.core.robot import FRICTION_MODES, RobotModel
from mjopd_ros.core.rollout import Task
from mjopd_ros.core.tuning import TuningSettings

MAX_DURATION = 60.0
"""Upper bound of ``--duration`` (s)."""
MAX_CONTROL_PERIOD = 0.1
"""Upper bound of ``--control-period`` (s)."""
MAX_SAMPLES = 100_000
"""Upper bound of the samples of a rollout, duration / control period (about 8 s of
in-process simulation each)."""
MAX_SUBSTEPS = 50
MAX_POPULATION = 1000
MAX_GENERATIONS = 1000
MAX_SEED = 2 ** 32 - 1
MAX_WORKERS = 32
"""Upper bound of ``--workers`` (each worker graph is three processes)."""
MAX_TIMEOUT = 3600.0
"""Upper bound of the timeouts (s)."""

duration_type = number(0.0, MAX_DURATION, low_open=True, unit='seconds')
timeout_type = number(0.0, MAX_TIMEOUT, low_open=True, unit='seconds')
population_type = integer(2, MAX_POPULATION)
generations_type = integer(1, MAX_GENERATIONS)
seed_type = integer(0, MAX_SEED)
workers_type = integer(1, MAX_WORKERS)
preset_name = choice('gains preset', tuple(gains_mod.PRESETS))
PRESETS_TEXT = ', '.join(sorted(gains_mod.PRESETS))


def add_task_arguments(parser):
    """Add the flags that change the default task."""
    group = parser.add_argument_group('task')
    group.add_argument('--start', type=number_list(2), default=(0.0, 0.0), metavar='Q1,Q2',
                       help='start positions (rad), default 0,0')
    group.add_argument('--goal', type=number_list(2), default=(math.pi / 4, math.pi / 8),
                       metavar='Q1,Q2', help='goal positions (rad), default pi/4,pi/8')
    group.add_argument('--duration', type=duration_type, default=2.0, metavar='S',
                       help=f'trajectory duration (s, > 0 and <= {MAX_DURATION:g}; at most '
                            f'{MAX_SAMPLES} samples = duration / control period), default 2')
    group.add_argument('--control-period', type=number(0.0, MAX_CONTROL_PERIOD, low_open=True,
                                                       unit='seconds'),
                       default=0.001, metavar='S',
                       help=f'control period dt (s, > 0 and <= {MAX_CONTROL_PERIOD:g}), '
                            'default 0.001')
    group.add_argument('--substeps', type=integer(1, MAX_SUBSTEPS), default=4, metavar='N',
                       help=f'RK4 steps per control period (1 to {MAX_SUBSTEPS}), default 4')
    group.add_argument('--friction', type=choice('friction model', FRICTION_MODES),
                       default='viscous', metavar='{' + ','.join(FRICTION_MODES) + '}',
                       help='friction model, default viscous')


def check_samples(duration, control_period, flag='--duration'):
    """Raise UsageError if a rollout would have more than :data:`MAX_SAMPLES` samples."""
    samples = duration / control_period
    if samples > MAX_SAMPLES:
        raise UsageError(f'argument {flag}: {duration:g} s / {control_period:g} s = '
                         f'{samples:.3g} samples is too many; expected at most {MAX_SAMPLES} '
                         'samples (duration / control period)')


def task_from_args(args):
    """Build the :class:`Task` the flags describe (UsageError on inconsistent flags)."""
    check_samples(args.duration, args.control_period)
    try:
        robot = RobotModel().with_friction(args.friction)
        return Task(start=tuple(args.start), goal=tuple(args.goal), duration=args.duration,
                    control_period=args.control_period, substeps=args.substeps, robot=robot)
    except ValueError as exc:
        raise UsageError(f'argument --control-period: {exc}; expected a control period '
                         'shorter than the duration') from None


def add_ga_arguments(parser):
    """Add the GA flags shared by ``tune`` and ``compare``."""
    group = parser.add_argument_group('genetic algorithm')
    group.add_argument('--seed', type=seed_type, default=0, metavar='N',
                       help=f'random seed (0 to {MAX_SEED}), default 0')
    group.add_argument('--population', type=population_type, default=20, metavar='M',
                       help=f'population size (2 to {MAX_POPULATION}), default 20')
    group.add_argument('--generations', type=generations_type, default=15, metavar='N',
                       help=f'generations (1 to {MAX_GENERATIONS}), default 15')
    group.add_argument('--normalization', type=choice('normalization', NORMALIZATIONS),
                       default='reference', metavar='{' + ','.join(NORMALIZATIONS) + '}',
                       help='objective normalization, default reference')
    add_bounds_arguments(parser)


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
    group.add_argument('--kp', type=gain_pair, metavar='A,B',
                       help='instead of --gains: Kp of joint1,joint2 (N m/rad, >= 0)')
    group.add_argument('--kd', type=gain_pair, metavar='C,D',
                       help='instead of --gains: Kd of joint1,joint2 (N m s/rad, >= 0)')
    parser.set_defaults(gains_default=default)


def gains_from_args(args, alias=None):
    """
    Return ``(kp, kd)`` from ``--gains PRESET`` (or its hidden ``alias``) or ``--kp/--kd``.

    The default is the preset of :func:`add_gains_arguments`.
    """
    preset = getattr(args, alias, None) if alias else None
    preset = args.gains if preset is None else preset
    if preset is not None:
        if args.kp is not None or args.kd is not None:
            raise UsageError('argument --gains: not allowed with --kp/--kd; expected '
                             '--gains PRESET or --kp A,B --kd C,D')
        return gains_mod.preset(preset)
    if (args.kp is None) != (args.kd is None):
        raise UsageError(f'argument {"--kd" if args.kd is None else "--kp"}: missing; '
                         'expected both --kp A,B and --kd C,D')
    if args.kp is None:
        return gains_mod.preset(args.gains_default)
    return tuple(args.kp), tuple(args.kd)


def settings_from_args(args, initial=None, zn_gains=None):
    """
    Build :class:`TuningSettings` from the GA and search-interval flags.

    ``initial`` is the (kp, kd) of the initial gains (default: the gains flags);
    ``zn_gains`` the (kp, kd) of our ZN experiment, needed by ``--zn-source ours``.
    """
    kp, kd = gains_from_args(args, 'initial_gains') if initial is None else initial
    bounds = bounds_from_args(args, zn_gains) if hasattr(args, 'bounds') else None
    return TuningSettings(population=args.population, generations=args.generations,
                          seed=args.seed, normalization=args.normalization,
                          initial_kp=kp, initial_kd=kd, bounds=bounds)


MAX_FACTOR = 1e6
"""Largest ZN factor of ``--kp-factors`` and ``--kd-factors``."""


def factors(name):
    """Return an argparse type parsing ZN factors ``LO,HI`` (``0 <= LO < HI <= 1e6``)."""
    allowed = f'LO,HI with 0 <= LO < HI <= {MAX_FACTOR:g} (multiples of the ZN gain)'

    def parse(text):
        low, high = number_list(2)(text)
        if low < 0:
            raise bad(f'LO {low:g} is below 0', allowed)
        if not low < high:
            raise bad(f'LO {low:g} is not below HI {high:g}', allowed)
        if high > MAX_FACTOR:
            raise bad(f'HI {high:g} is too large', allowed)
        return check_factors((low, high), name)
    parse.__name__ = name
    return parse


def add_bounds_arguments(parser):
    """Add the search-interval flags (``--bounds``, ``--kp-factors``, ...)."""
    group = parser.add_argument_group('search intervals')
    group.add_argument('--bounds', type=choice('bounds', KINDS), default='fixed',
                       metavar='{' + ','.join(KINDS) + '}',
                       help='fixed: the box 0<Kp<1e4, 0<Kd<1e3 for both joints; zn: '
                            "multiples of each joint's ZN gains, default fixed")
    group.add_argument('--kp-factors', type=factors('kp_factors'), default=ZN_KP_FACTORS,
                       metavar='LO,HI', help='Kp interval of --bounds zn in multiples of the '
                       f'ZN Kp, default {ZN_KP_FACTORS[0]:g},{ZN_KP_FACTORS[1]:g}')
    group.add_argument('--kd-factors', type=factors('kd_factors'), default=ZN_KD_FACTORS,
                       metavar='LO,HI', help='Kd interval of --bounds zn in multiples of the '
                       f'ZN Kd, default {ZN_KD_FACTORS[0]:g},{ZN_KD_FACTORS[1]:g}')
    group.add_argument('--zn-source', type=choice('zn_source', ZN_SOURCES), default='paper',
                       metavar='{' + ','.join(ZN_SOURCES) + '}',
                       help="ZN gains of --bounds zn: the paper's ZN-PD gains or our own ZN "
                            'experiment, default paper')


def bounds_parameters(args):
    """Return the tuner node parameters of the search-interval flags."""
    return {'bounds': args.bounds, 'kp_factors': list(args.kp_factors),
            'kd_factors': list(args.kd_factors), 'zn_source': args.zn_source}


def bounds_from_args(args, zn_gains=None):
    """
    Return the :class:`~mjopd_ros.core.bounds.SearchBounds` of the flags (None: fixed box).

    ``zn_gains`` is ``(kp, kd)`` of our ZN experiment, needed by ``--zn-source ours``.
    """
    if args.bounds != 'zn':
        return None
    if args.zn_source == 'ours':
        if zn_gains is None:
            raise UsageError('argument --zn-source: ours takes the intervals from our ZN '
                             'experiment, so it needs --mode zn+ga')
        try:
            return zn_bounds(*zn_gains, args.kp_factors, args.kd_factors)
        except ValueError as exc:
            raise UsageError(f'argument --zn-source: {exc}') from None
    return zn_bounds(kp_factors=args.kp_factors, kd_factors=args.kd_factors)
