"""
``mjopd study``: which readings of the paper's open choices reproduce which claims.

Runs the grid of :mod:`mjopd_ros.study.grid` in-process on every core
(:mod:`mjopd_ros.study.run`), prints the Markdown table (or, with ``--json``,
the JSON) and with ``--out DIR`` writes ``study.md``, ``study.json``,
``study_heatmap.png`` and the mechanism figure. Every flag is checked before
any work starts: bad input is one line on stderr and exit status 2.
"""

import json
import os
import sys
import time

from mjopd_ros.cli.args import integer
from mjopd_ros.cli.options import add_task_arguments, factors, MAX_FACTOR, MAX_SEED
from mjopd_ros.cli.sensing_options import FLAGS as SENSING_FLAGS
from mjopd_ros.core.bounds import ZN_KD_FACTORS, ZN_KP_FACTORS
from mjopd_ros.core.paper import traits
from mjopd_ros.core.rollout import for_robot
from mjopd_ros.robots.models import PAPER, paper_robot
from mjopd_ros.study import grid as grid_mod
from mjopd_ros.study import mechanism, report
from mjopd_ros.study.run import run_study

HELP = "which readings of the paper's open choices reproduce which claims"
MAX_WORKERS = 64
OUTPUTS = ('study.md', 'study.json', report.HEATMAP, mechanism.FIGURE)


class StudyUsageError(Exception):
    """Bad input; the message names the flag."""


def _csv(text):
    return ','.join(str(v) for v in text)


def add_arguments(parser):
    """Add the ``study`` flags to ``parser``."""
    group = parser.add_argument_group('grid')
    group.add_argument('--seeds', default=_csv(grid_mod.DEFAULT_SEEDS), metavar='S,...',
                       help=f'GA seeds of every reading (at most {grid_mod.MAX_SEEDS}), '
                            f'default {_csv(grid_mod.DEFAULT_SEEDS)}')
    group.add_argument('--control-periods', default=_csv(grid_mod.DEFAULT_PERIODS),
                       metavar='DT,...',
                       help='control periods (s); substeps keep the RK4 step <= 0.25 ms; '
                            f'default {_csv(grid_mod.DEFAULT_PERIODS)}')
    group.add_argument('--bounds', default=_csv(grid_mod.DEFAULT_BOUNDS), metavar='B,...',
                       help='search intervals: fixed (0<Kp<1e4, 0<Kd<1e3) and/or zn '
                            "(multiples of the paper's ZN-PD gains), default fixed,zn")
    group.add_argument('--normalizations', default=_csv(grid_mod.DEFAULT_NORMALIZATIONS),
                       metavar='N,...', help='Eq. 14 normalizations, default reference,none')
    # The one ZN-factor type of tune, compare and demo (cli.options.factors).
    group.add_argument('--kp-factors', type=factors('kp_factors'), default=ZN_KP_FACTORS,
                       metavar='LO,HI',
                       help=f'Kp interval of the zn bounds, x ZN Kp (0 <= LO < HI <= '
                            f'{MAX_FACTOR:g}), default {_csv(ZN_KP_FACTORS)}')
    group.add_argument('--kd-factors', type=factors('kd_factors'), default=ZN_KD_FACTORS,
                       metavar='LO,HI',
                       help=f'Kd interval of the zn bounds, x ZN Kd (0 <= LO < HI <= '
                            f'{MAX_FACTOR:g}), default {_csv(ZN_KD_FACTORS)}')
    group.add_argument('--workers', type=integer(1, MAX_WORKERS), default=None, metavar='N',
                       help=f'processes (1 to {MAX_WORKERS}), default: every core')
    out = parser.add_argument_group('output')
    out.add_argument('--out', metavar='DIR',
                     help=f'write {", ".join(OUTPUTS)} into DIR (created if missing)')
    out.add_argument('--json', action='store_true', help='print the JSON on stdout')
    out.add_argument('--quiet', action='store_true', help='no progress lines on stderr')
    add_task_arguments(parser)
    # The grid sets the control period, substeps and sensing of every reading.
    parser.set_defaults(control_period=None, substeps=None)
    for action in parser._actions:
        if action.dest == 'control_period':
            action.help = 'not used: give the grid with --control-periods'
        elif action.dest == 'sensing':  # A comma-separated axis here, not one preset.
            action.type, action.default, action.metavar = None, _csv(grid_mod.DEFAULT_SENSING), \
                'S,...'
            action.help = ('sensing presets of the grid, a comma-separated subset of '
                           f'{_csv(grid_mod.SENSING)} (typical: a 2^17-count encoder, '
                           'differenced velocity low-passed at 100 Hz, 1 period of delay, '
                           '1000 N m/s rate limit); default ideal')
        elif action.dest in SENSING_FLAGS:
            action.help = 'not used: the study takes sensing presets (--sensing)'
        elif action.dest == 'substeps':
            action.help = ('RK4 steps per control period for every reading, default: the '
                           'fewest keeping the step <= 0.25 ms')


def _allowed():
    """Return ``{flag: what it allows}``, the ``; expected ...`` part of its errors."""
    return {
        '--seeds': f'comma-separated distinct integers from 0 to {MAX_SEED}, at most '
                   f'{grid_mod.MAX_SEEDS}',
        '--control-periods': f'comma-separated distinct periods from {grid_mod.MIN_PERIOD:g} '
                             f'to {grid_mod.MAX_PERIOD:g} s, at most {grid_mod.MAX_PERIODS}',
        '--bounds': f'a comma-separated subset of {_csv(grid_mod.DEFAULT_BOUNDS)}',
        '--normalizations': f'a comma-separated subset of '
                            f'{_csv(grid_mod.DEFAULT_NORMALIZATIONS)}',
        '--seeds/--control-periods': 'fewer seeds or coarser control periods',
        '--sensing': f'a comma-separated subset of {_csv(grid_mod.SENSING)}',
    }


def _flag(name, call, *args):
    try:
        return call(*args)
    except ValueError as exc:
        raise StudyUsageError(f'argument {name}: {exc}; expected {_allowed()[name]}') \
            from None


def check_out_dir(path):
    """Create ``path`` if missing and check it is a writable directory."""
    if os.path.exists(path) and not os.path.isdir(path):
        raise StudyUsageError(f'argument --out: {path} exists and is not a directory')
    try:
        os.makedirs(path, exist_ok=True)
    except OSError as exc:
        raise StudyUsageError(f'argument --out: cannot create {path} ({exc.strerror})') \
            from None
    if not os.access(path, os.W_OK | os.X_OK):
        raise StudyUsageError(f'argument --out: {path} is not writable')


def plan(args):
    """Return ``(task, grid, seeds, options)`` of the flags (StudyUsageError on bad input)."""
    if args.control_period is not None:
        raise StudyUsageError('argument --control-period: mjopd study runs a grid; give '
                              'its control periods with --control-periods')
    seeds = _flag('--seeds', grid_mod.parse_seeds, args.seeds)
    periods = _flag('--control-periods', grid_mod.parse_periods, args.control_periods)
    bounds = _flag('--bounds', grid_mod.parse_choices, args.bounds, 'bounds',
                   grid_mod.DEFAULT_BOUNDS)
    normalizations = _flag('--normalizations', grid_mod.parse_choices, args.normalizations,
                           'normalizations', grid_mod.DEFAULT_NORMALIZATIONS)
    sensing = _flag('--sensing', grid_mod.parse_choices, args.sensing, 'sensing',
                    grid_mod.SENSING)
    for dest, flag in SENSING_FLAGS.items():
        if getattr(args, dest, None) is not None:
            raise StudyUsageError(f'argument {flag}: mjopd study compares sensing presets; '
                                  'expected --sensing ideal,typical (other sensing: mjopd '
                                  'tune)')
    if getattr(args, 'noise_seed', 0):
        raise StudyUsageError('argument --noise-seed: the sensing presets have no position '
                              'noise; expected 0 (noise: mjopd tune --position-noise)')
    kp_factors, kd_factors = tuple(args.kp_factors), tuple(args.kd_factors)
    if args.substeps is not None and args.substeps > grid_mod.MAX_SUBSTEPS:
        raise StudyUsageError(f'argument --substeps: at most {grid_mod.MAX_SUBSTEPS}, got '
                              f'{args.substeps}')
    if args.urdf is not None or not traits(args.robot or PAPER).paper_tables:
        raise StudyUsageError(f'argument --robot: mjopd study reproduces the paper on its arm; '
                              f'expected {PAPER} (tune another robot with mjopd tune)')
    for flag, values in (('--start', args.start), ('--goal', args.goal)):
        if values is not None and len(values) != 2:
            raise StudyUsageError(f'argument {flag}: {len(values)} values given; expected 2 '
                                  '(joint1, joint2)')
    grid = grid_mod.readings(periods, bounds, normalizations, args.substeps, sensing)
    robot = paper_robot(args.friction)
    paper = for_robot(robot)
    duration = paper.duration if args.duration is None else args.duration
    _flag('--seeds/--control-periods', grid_mod.check_grid, grid, seeds, duration)
    try:
        start = paper.start if args.start is None else tuple(args.start)
        goal = paper.goal if args.goal is None else tuple(args.goal)
        task = for_robot(robot, start=start, goal=goal, duration=duration)
        for r in grid:  # Every period must fit the duration (the trajectory's check).
            for_robot(robot, duration=duration, control_period=r.control_period,
                      substeps=r.substeps).trajectory
    except ValueError as exc:
        raise StudyUsageError(f'argument --duration/--control-periods: {exc}') from None
    if args.out:
        check_out_dir(args.out)
    return task, grid, seeds, {'kp_factors': kp_factors, 'kd_factors': kd_factors,
                               'workers': args.workers}


def write_outputs(out, data, details, mechanism_result):
    """Write the study's Markdown, JSON, heatmap and mechanism figure into ``out``."""
    text = report.markdown(data, details, mechanism.markdown(mechanism_result))
    with open(os.path.join(out, 'study.md'), 'w', encoding='utf-8') as f:
        f.write(text)
    with open(os.path.join(out, 'study.json'), 'w', encoding='utf-8') as f:
        json.dump(data, f, indent=1)
        f.write('\n')
    report.write_heatmap(data, os.path.join(out, report.HEATMAP))
    if mechanism_result is not None:
        mechanism.write_figure(mechanism_result, os.path.join(out, mechanism.FIGURE))


def main(args):
    """Run ``mjopd study``; return the exit status."""
    try:
        task, grid, seeds, options = plan(args)
    except StudyUsageError as exc:
        print(f'mjopd study: error: {exc}', file=sys.stderr)
        return 2
    started = time.perf_counter()

    def progress(done, total):
        if not args.quiet and (done == total or done % max(1, total // 10) == 0):
            print(f'mjopd study: {done} of {total} GA runs, '
                  f'{time.perf_counter() - started:.1f} s', file=sys.stderr, flush=True)

    try:
        data, details = run_study(task, grid, seeds, progress=progress, **options)
        mechanism_result = mechanism.explain(task, data, details)
        if args.out:
            write_outputs(args.out, data, details, mechanism_result)
    except KeyboardInterrupt:
        return 130
    except OSError as exc:
        print(f'mjopd study: error: cannot write into {args.out} ({exc.strerror})',
              file=sys.stderr)
        return 1
    if args.json:
        print(json.dumps(data))
    else:
        print(report.table(data))
    if not args.quiet:
        print(f'mjopd study: {len(grid) * len(seeds)} GA runs in '
              f'{time.perf_counter() - started:.1f} s', file=sys.stderr)
    return 0
