"""
Option groups shared by the ``mjopd`` verbs: the task, the GA and the gains.

Each ``add_*_arguments(parser)`` adds a group of flags; the matching
``*_from_args(args)`` builds the core object they describe, raising
:class:`~mjopd_ros.cli.args.UsageError` on inconsistent flags.
"""

import argparse
import math

from mjopd_ros.cli.args import number_list, population_int, positive_float, positive_int
from mjopd_ros.cli.args import UsageError
from mjopd_ros.core import gains as gains_mod
from mjopd_ros.core.bounds import (check_factors, KINDS, zn_bounds, ZN_KD_FACTORS,
                                   ZN_KP_FACTORS)
from mjopd_ros.core.objective import NORMALIZATIONS
from mjopd_ros.core.robot import FRICTION_MODES, RobotModel
from mjopd_ros.core.rollout import Task
from mjopd_ros.core.tuning import TuningSettings


def preset_name(text):
    """Parse a gains preset name."""
    if text not in gains_mod.PRESETS:
        raise argparse.ArgumentTypeError(
            f'unknown preset {text!r}; choose one of {", ".join(sorted(gains_mod.PRESETS))}')
    return text


def add_task_arguments(parser):
    """Add the flags that change the default task."""
    group = parser.add_argument_group('task')
    group.add_argument('--start', type=number_list(2), default=(0.0, 0.0), metavar='Q1,Q2',
                       help='start positions (rad), default 0,0')
    group.add_argument('--goal', type=number_list(2), default=(math.pi / 4, math.pi / 8),
                       metavar='Q1,Q2', help='goal positions (rad), default pi/4,pi/8')
    group.add_argument('--duration', type=positive_float, default=2.0, metavar='S',
                       help='trajectory duration (s), default 2')
    group.add_argument('--control-period', type=positive_float, default=0.001, metavar='S',
                       help='control period dt (s), default 0.001')
    group.add_argument('--substeps', type=positive_int, default=4, metavar='N',
                       help='RK4 steps per control period, default 4')
    group.add_argument('--friction', choices=FRICTION_MODES, default='viscous',
                       help='friction model, default viscous')


def task_from_args(args):
    """Build the :class:`Task` the flags describe (UsageError on inconsistent flags)."""
    try:
        robot = RobotModel().with_friction(args.friction)
        return Task(start=tuple(args.start), goal=tuple(args.goal), duration=args.duration,
                    control_period=args.control_period, substeps=args.substeps, robot=robot)
    except ValueError as exc:
        raise UsageError(f'argument --duration/--control-period: {exc}') from None


def add_ga_arguments(parser):
    """Add the GA flags shared by ``tune`` and ``compare``."""
    group = parser.add_argument_group('genetic algorithm')
    group.add_argument('--seed', type=int, default=0, help='random seed, default 0')
    group.add_argument('--population', type=population_int, default=20, metavar='M',
                       help='population size, default 20')
    group.add_argument('--generations', type=positive_int, default=15, metavar='N',
                       help='generations, default 15')
    group.add_argument('--normalization', choices=NORMALIZATIONS, default='reference',
                       help='objective normalization, default reference')
    group.add_argument('--initial-gains', type=preset_name, default='zn-pd-paper',
                       metavar='PRESET',
                       help='preset of the initial gains (reference rollout and the joint '
                            'not being tuned), default zn-pd-paper')
    add_bounds_arguments(parser)


def factors(name):
    """Return an argparse type parsing ZN factors ``LO,HI`` (``0 <= LO < HI``, finite)."""
    def parse(text):
        parts = text.split(',')
        try:
            values = [float(p) for p in parts]
        except ValueError:
            raise argparse.ArgumentTypeError(f'needs two numbers LO,HI, got {text!r}') \
                from None
        try:
            return check_factors(values, name)
        except ValueError as exc:
            raise argparse.ArgumentTypeError(str(exc).replace(f'{name} ', '', 1)) from None
    return parse


def add_bounds_arguments(parser):
    """Add the search-interval flags (``--bounds``, ``--kp-factors``, ...)."""
    group = parser.add_argument_group('search intervals')
    group.add_argument('--bounds', choices=KINDS, default='fixed',
                       help='fixed: the box 0<Kp<1e4, 0<Kd<1e3 for both joints; zn: '
                            "multiples of each joint's ZN gains, default fixed")
    group.add_argument('--kp-factors', type=factors('kp_factors'), default=ZN_KP_FACTORS,
                       metavar='LO,HI', help='Kp interval of --bounds zn in multiples of the '
                       f'ZN Kp, default {ZN_KP_FACTORS[0]:g},{ZN_KP_FACTORS[1]:g}')
    group.add_argument('--kd-factors', type=factors('kd_factors'), default=ZN_KD_FACTORS,
                       metavar='LO,HI', help='Kd interval of --bounds zn in multiples of the '
                       f'ZN Kd, default {ZN_KD_FACTORS[0]:g},{ZN_KD_FACTORS[1]:g}')
    group.add_argument('--zn-source', choices=('paper', 'ours'), default='paper',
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


def settings_from_args(args, zn_gains=None):
    """Build :class:`TuningSettings` from the GA and search-interval flags."""
    kp, kd = gains_mod.preset(args.initial_gains)
    bounds = bounds_from_args(args, zn_gains) if hasattr(args, 'bounds') else None
    return TuningSettings(population=args.population, generations=args.generations,
                          seed=args.seed, normalization=args.normalization,
                          initial_kp=kp, initial_kd=kd, bounds=bounds)


def gains_from_args(args):
    """Return ``(kp, kd)`` from ``--gains PRESET`` or ``--kp/--kd``."""
    if args.gains is not None:
        if args.kp is not None or args.kd is not None:
            raise UsageError('argument --gains: not allowed with --kp/--kd')
        return gains_mod.preset(args.gains)
    if (args.kp is None) != (args.kd is None):
        raise UsageError('argument --kp/--kd: give both --kp and --kd')
    if args.kp is None:
        return gains_mod.preset('zn-pd-paper')
    return args.kp, args.kd
