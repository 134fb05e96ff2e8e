"""
The ``mjopd`` command line.

Subcommands: ``rollout`` (one in-process rollout), ``zn`` (Ziegler-Nichols
experiment), ``tune`` (the paper's GA), ``compare`` (Tables I-V, ZN-PD against
MJ-OPD), ``sim`` (bring up worker graphs) and ``bench``. Bad input prints one
line naming the argument and exits 2, never a traceback.
"""

import argparse
import csv
import json
import math
import os
import sys

from mjopd_ros import __version__
from mjopd_ros.core import gains as gains_mod
from mjopd_ros.core import ziegler_nichols
from mjopd_ros.core.metrics import metrics, UNITS
from mjopd_ros.core.objective import NORMALIZATIONS
from mjopd_ros.core.robot import JOINT_NAMES, RobotModel
from mjopd_ros.core.rollout import simulate, Task
from mjopd_ros.core.tuning import tune_inprocess, TuningSettings
from mjopd_ros.gains_file import GainsFileError, read_gains, write_gains
from mjopd_ros.params_file import worker_params_file
from mjopd_ros.report import column, markdown

FRICTION_MODES = ('viscous', 'none', 'coulomb', 'both')


class UsageError(Exception):
    """Bad command-line input; the message names the argument."""


class ArgumentParser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line on stderr and exit status 2."""

    def error(self, message):
        """Print ``prog: error: message`` and exit 2."""
        self.exit(2, f'{self.prog}: error: {message}\n')


# -- argument types -------------------------------------------------------------------------
def number_list(count):
    """Return an argparse type parsing ``count`` comma-separated finite numbers."""
    def parse(text):
        parts = [p.strip() for p in text.split(',')]
        try:
            values = [float(p) for p in parts]
        except ValueError:
            raise argparse.ArgumentTypeError(
                f'expected {count} comma-separated numbers, got {text!r}') from None
        if len(values) != count:
            raise argparse.ArgumentTypeError(
                f'expected {count} comma-separated numbers, got {len(values)} in {text!r}')
        if not all(math.isfinite(v) for v in values):
            raise argparse.ArgumentTypeError(f'values must be finite, got {text!r}')
        return tuple(values)
    parse.__name__ = f'{count} numbers'
    return parse


def gain_pair(text):
    """Parse two non-negative gains ``A,B``."""
    values = number_list(2)(text)
    if any(v < 0 for v in values):
        raise argparse.ArgumentTypeError(f'gains must be >= 0, got {text!r}')
    return values


def positive_float(text):
    """Parse a positive finite float."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'expected a number, got {text!r}') from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f'must be positive, got {text!r}')
    return value


def positive_int(text):
    """Parse a positive integer."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'expected an integer, got {text!r}') from None
    if value < 1:
        raise argparse.ArgumentTypeError(f'must be >= 1, got {text!r}')
    return value


def population_int(text):
    """Parse a population size (>= 2)."""
    value = positive_int(text)
    if value < 2:
        raise argparse.ArgumentTypeError(f'must be >= 2, got {text!r}')
    return value


def preset_name(text):
    """Parse a gains preset name."""
    if text not in gains_mod.PRESETS:
        raise argparse.ArgumentTypeError(
            f'unknown preset {text!r}; choose one of {", ".join(sorted(gains_mod.PRESETS))}')
    return text


# -- shared options -------------------------------------------------------------------------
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


def settings_from_args(args):
    """Build :class:`TuningSettings` from the GA flags."""
    kp, kd = gains_mod.preset(args.initial_gains)
    return TuningSettings(population=args.population, generations=args.generations,
                          seed=args.seed, normalization=args.normalization,
                          initial_kp=kp, initial_kd=kd)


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


# -- subcommands ----------------------------------------------------------------------------
CSV_COLUMNS = ['t', 'q_joint1', 'q_joint2', 'qd_joint1', 'qd_joint2', 'tau_joint1',
               'tau_joint2', 'q_des_joint1', 'q_des_joint2', 'qd_des_joint1', 'qd_des_joint2']


def write_record_csv(path, record):
    """Write a rollout record with :data:`CSV_COLUMNS`."""
    with open(path, 'w', newline='', encoding='utf-8') as f:
        writer = csv.writer(f)
        writer.writerow(CSV_COLUMNS)
        for k in range(record.t.size):
            writer.writerow([repr(float(v)) for v in (
                record.t[k], *record.q[k], *record.qd[k], *record.tau[k], *record.q_des[k],
                *record.qd_des[k])])


def metrics_text(per_joint):
    """Return a plain-text table of per-joint metrics."""
    lines = [f'{"metric":<16} {"unit":<12} ' + ' '.join(f'{j:>14}' for j in JOINT_NAMES)]
    for key, unit in UNITS.items():
        lines.append(f'{key:<16} {unit:<12} '
                     + ' '.join(f'{per_joint[j][key]:>14.6g}' for j in JOINT_NAMES))
    for term in ('E', 'J', 'T', 'dT'):
        lines.append(f'{"cost " + term:<16} {"":<12} '
                     + ' '.join(f'{per_joint[j]["cost_terms"][term]:>14.6g}'
                                for j in JOINT_NAMES))
    return '\n'.join(lines)


def cmd_rollout(args):
    """Run one rollout and print its metrics."""
    task = task_from_args(args)
    kp, kd = gains_from_args(args)
    record = simulate(task, kp, kd)
    if args.csv:
        try:
            write_record_csv(args.csv, record)
        except OSError as exc:
            raise UsageError(f'argument --csv: cannot write {args.csv} ({exc.strerror})') \
                from None
    per_joint = metrics(record) if record.q.shape[0] >= 2 else None
    if args.json:
        print(json.dumps({'diverged': record.diverged, 'metrics': per_joint}))
    else:
        print(f'rollout {record.status}: {record.q.shape[0]} of {record.n_planned} samples, '
              f'Kp={list(kp)}, Kd={list(kd)}')
        if per_joint is not None:
            print(metrics_text(per_joint))
    return 0


def run_zn(task, args):
    """Run the ZN experiment for both joints; return ``{joint: ZNResult}``."""
    hold = gains_mod.preset(args.hold_gains)
    return {name: ziegler_nichols.run(task, j, simulate, step=args.step, hold_gains=hold)
            for j, name in enumerate(JOINT_NAMES)}


def zn_json(results):
    """Return the JSON-ready ZN results."""
    return {name: {'ku': r.ku, 'tu': r.tu, 'kp': r.kp, 'kd': r.kd, 'rollouts': r.rollouts}
            for name, r in results.items()}


def cmd_zn(args):
    """Run the Ziegler-Nichols experiment."""
    results = run_zn(task_from_args(args), args)
    if args.json:
        print(json.dumps(zn_json(results)))
    else:
        for name, r in results.items():
            print(f'{name}: Ku={r.ku:.6g} N m/rad, Tu={r.tu:.6g} s -> Kp={r.kp:.6g}, '
                  f'Kd={r.kd:.6g} ({r.rollouts} rollouts)')
    return 0


def progress_line(tuning, results):
    """Return one progress line for a finished batch."""
    first = results[0].candidate
    if first.kind == 'reference':
        return 'reference rollout with the initial gains done'
    solver_result = tuning.results.get(first.joint)
    solver = tuning.solver if solver_result is None else None
    history = solver_result.history if solver_result is not None else solver.history
    best = history[-1]
    return (f'{first.joint} generation {first.generation}: best cost {best:.6g}, '
            f'evaluations {tuning.evaluations}')


def tuner_parameters(args):
    """Return the tuner node parameters of the ``tune`` flags."""
    return {'population': args.population, 'generations': args.generations,
            'seed': args.seed, 'normalization': args.normalization,
            'initial_gains': args.initial_gains, 'task.start_positions': list(args.start),
            'task.goal_positions': list(args.goal), 'task.duration': args.duration,
            'task.control_period': args.control_period, 'task.substeps': args.substeps,
            'task.friction': args.friction, 'mode': args.mode}


def cmd_tune_node(args):
    """Run ``tune`` through the tuner node: ``--backend graph``, ``--bag`` or ``--resume``."""
    from mjopd_ros.tuner.errors import TunerError
    from mjopd_ros.tuner.resume import resume_parameters
    from mjopd_ros.tuner.run import run_tuner, run_with_graphs
    from mjopd_ros.tuner.stop import RunStop

    if args.resume:
        if args.bag:
            raise UsageError('argument --bag: not allowed with --resume (the resumed run '
                             'goes to DIR-resumed-N)')
        try:
            parameters = resume_parameters(args.resume)
        except TunerError as exc:
            raise UsageError(f'argument --resume: {exc}') from None
        parameters.update(bag=args.resume, resume=True)
    else:
        task_from_args(args)  # Usage errors first.
        parameters = tuner_parameters(args)
        parameters['bag'] = args.bag or ''
    parameters.update(record=args.record, output=args.output or '',
                      compare=bool(args.bag or args.resume))
    if args.rollout_timeout is not None:
        parameters['rollout_timeout'] = args.rollout_timeout
    log_level = None
    if args.quiet or args.json:
        from rclpy.logging import LoggingSeverity
        log_level = LoggingSeverity.WARN
    stop = RunStop()
    previous = stop.install()
    saved_stdout = None
    if args.json:  # DDS prints its warnings on stdout: keep stdout for the JSON.
        sys.stdout.flush()
        saved_stdout = os.dup(1)
        os.dup2(2, 1)
    try:
        if args.backend == 'graph':
            import subprocess
            status, node = run_with_graphs(parameters, workers=args.workers,
                                           params_file=args.params_file, stop=stop,
                                           log=subprocess.DEVNULL, log_level=log_level)
        else:
            status, node = run_tuner(dict(parameters, backend='inprocess'), stop=stop,
                                     log_level=log_level)
    except TunerError as exc:
        print(f'mjopd tune: error: {exc}', file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return 130
    finally:
        RunStop.restore(previous)
        if saved_stdout is not None:
            sys.stdout.flush()
            os.dup2(saved_stdout, 1)
            os.close(saved_stdout)
    if stop.reason is not None:
        print(f'mjopd tune: interrupted by {stop.reason}'
              + (f'; bag {node.bag_path} closed' if node is not None and node.bag_path else ''),
              file=sys.stderr)
        return stop.exit_status
    if status != 0 or node is None or node.summary is None:
        return status or 1
    summary = node.summary
    if args.json:
        print(json.dumps(summary))
    else:
        for name in JOINT_NAMES:
            g = summary['gains'][name]
            print(f'{name}: Kp={g["p"]:.6g}, Kd={g["d"]:.6g}')
        print(f'evaluations: {summary["evaluations"]}')
        if node.bag_path:
            print(f'bag: {node.bag_path}')
    return 0


def cmd_tune(args):
    """Run the GA with the chosen backend."""
    if args.backend == 'graph' or args.bag or args.resume:
        return cmd_tune_node(args)
    if args.mode != 'ga':
        raise UsageError('argument --mode: the in-process tune without --bag runs the GA only '
                         '(use --bag DIR, or mjopd zn)')
    task = task_from_args(args)
    settings = settings_from_args(args)

    def report(tuning, results):
        if not args.json and not args.quiet:
            print(progress_line(tuning, results), flush=True)

    tuning = tune_inprocess(task, settings, callback=report)
    summary = tuning.summary()
    if args.output:
        kp = [summary['gains'][j]['p'] for j in JOINT_NAMES]
        kd = [summary['gains'][j]['d'] for j in JOINT_NAMES]
        try:
            write_gains(args.output, kp, kd)
        except OSError as exc:
            raise UsageError(f'argument --output: cannot write {args.output} '
                             f'({exc.strerror})') from None
    if args.json:
        print(json.dumps(summary))
    else:
        for name in JOINT_NAMES:
            g = summary['gains'][name]
            print(f'{name}: Kp={g["p"]:.6g}, Kd={g["d"]:.6g}')
        print(f'evaluations: {summary["evaluations"]}')
    return 0


def comparison_columns(task, zn_results, mj_gains):
    """Return report columns: ZN-PD (paper), ZN-PD (ours), MJ-OPD (ours), MJ-OPD (paper)."""
    zn_kp = tuple(zn_results[j].kp for j in JOINT_NAMES)
    zn_kd = tuple(zn_results[j].kd for j in JOINT_NAMES)
    controllers = [
        ('ZN-PD (paper gains)', *gains_mod.preset('zn-pd-paper')),
        ('ZN-PD (our ZN)', zn_kp, zn_kd),
        ('MJ-OPD (our GA)', *mj_gains),
        ('MJ-OPD (paper gains)', *gains_mod.preset('mj-opd-paper')),
    ]
    columns = []
    for label, kp, kd in controllers:
        record = simulate(task, kp, kd)
        columns.append(column(label, kp, kd, metrics(record)))
    return columns


def cmd_compare(args):
    """Print Tables I-V for ZN-PD and MJ-OPD on the default task."""
    task = task_from_args(args)
    if args.gains_file:
        try:
            mj_gains = read_gains(args.gains_file)
        except GainsFileError as exc:
            raise UsageError(f'argument --gains-file: {exc}') from None
        source = f'gains from {args.gains_file}'
    else:
        tuning = tune_inprocess(task, settings_from_args(args))
        summary = tuning.summary()
        mj_gains = (tuple(summary['gains'][j]['p'] for j in JOINT_NAMES),
                    tuple(summary['gains'][j]['d'] for j in JOINT_NAMES))
        source = (f'in-process GA: seed {args.seed}, population {args.population}, '
                  f'{args.generations} generations, normalization {args.normalization}, '
                  f'{summary["evaluations"]} evaluations')
    zn_results = run_zn(task, args)
    print('# MJ-OPD against ZN-PD on the default task\n')
    print(f'MJ-OPD (our GA): {source}.')
    print('ZN-PD (our ZN): ' + '; '.join(
        f'{j} Ku={r.ku:.6g} N m/rad, Tu={r.tu:.6g} s' for j, r in zn_results.items()) + '.\n')
    print(markdown(comparison_columns(task, zn_results, mj_gains)))
    return 0


def cmd_sim(args):
    """Bring up worker graphs (see :mod:`mjopd_ros.bringup`)."""
    from mjopd_ros.bringup import sim_main
    return sim_main(args.rest)


def cmd_demo(args):
    """Run the main job (see :mod:`mjopd_ros.demo`)."""
    from mjopd_ros.demo import demo_main
    return demo_main(args.rest)


def cmd_bench(args):
    """Run a benchmark."""
    if args.what == 'graph':
        from mjopd_ros.bench_graph import bench_main
        return bench_main(args.rest)
    if args.what == 'soak':
        from mjopd_ros.bench_soak import soak_main
        return soak_main(args.rest)
    from mjopd_ros.bench_core import bench_main
    return bench_main(args.rest)


def cmd_evaluate(args):
    """Evaluate a recorded run offline (see :mod:`mjopd_ros.evaluate`)."""
    from mjopd_ros.evaluate import evaluate_main
    return evaluate_main(args.rest)


def cmd_replay(args):
    """Replay a recorded run's streams (see :mod:`mjopd_ros.nodes.bag_replay`)."""
    from mjopd_ros.nodes.bag_replay import replay_main
    return replay_main(args.rest)


def build_parser():
    """Return the ``mjopd`` argument parser."""
    parser = ArgumentParser(prog='mjopd', description=__doc__.split('\n\n')[0])
    parser.add_argument('--version', action='version', version=f'mjopd {__version__}')
    sub = parser.add_subparsers(dest='command', required=True, metavar='COMMAND')

    p = sub.add_parser('rollout', help='one in-process rollout of the task')
    p.add_argument('--kp', type=gain_pair, metavar='A,B', help='Kp of joint1,joint2')
    p.add_argument('--kd', type=gain_pair, metavar='C,D', help='Kd of joint1,joint2')
    p.add_argument('--gains', type=preset_name, metavar='PRESET',
                   help=f'a gains preset ({", ".join(sorted(gains_mod.PRESETS))})')
    p.add_argument('--csv', metavar='FILE', help='write every sample to FILE')
    p.add_argument('--json', action='store_true', help='print metrics as JSON')
    add_task_arguments(p)
    p.set_defaults(func=cmd_rollout)

    p = sub.add_parser('zn', help='Ziegler-Nichols ultimate-gain experiment per joint')
    p.add_argument('--step', type=positive_float, default=0.001, metavar='RAD',
                   help='set-point step of the tested joint, default 0.001 rad')
    p.add_argument('--hold-gains', type=preset_name, default='zn-pd-paper', metavar='PRESET',
                   help='gains holding the other joint, default zn-pd-paper')
    p.add_argument('--json', action='store_true', help='print JSON')
    add_task_arguments(p)
    p.set_defaults(func=cmd_zn)

    p = sub.add_parser('tune', help="the paper's GA, joint2 then joint1")
    p.add_argument('--backend', choices=('inprocess', 'graph'), default='inprocess',
                   help='where rollouts run: inprocess (core) or graph (the tuner node on '
                        'worker graphs it brings up), default inprocess')
    p.add_argument('--workers', type=positive_int, default=2, metavar='N',
                   help='worker graphs of --backend graph, default 2')
    p.add_argument('--params-file', metavar='FILE', type=worker_params_file,
                   help='parameters file of the worker nodes (default config/sim.yaml)')
    p.add_argument('--mode', choices=('ga', 'zn', 'zn+ga'), default='ga',
                   help='what the tuner node runs (zn+ga: Ziegler-Nichols first), default ga')
    p.add_argument('--bag', metavar='DIR', help='record the run into a new bag DIR')
    p.add_argument('--record', choices=('best', 'all', 'none'), default='best',
                   help="rollout streams to record: each generation's best (default), all, "
                        'none')
    p.add_argument('--resume', metavar='DIR',
                   help='continue the run recorded in the bag DIR (into DIR-resumed-N)')
    p.add_argument('--rollout-timeout', type=positive_float, metavar='S',
                   help='wall seconds per graph rollout before the retry, default 30')
    p.add_argument('--json', action='store_true', help='print JSON')
    p.add_argument('--quiet', action='store_true', help='no progress lines')
    p.add_argument('--output', metavar='FILE', help='write the gains as a parameter file')
    add_ga_arguments(p)
    add_task_arguments(p)
    p.set_defaults(func=cmd_tune)

    p = sub.add_parser('compare', help='Tables I-V: ZN-PD against MJ-OPD')
    p.add_argument('--gains-file', metavar='FILE',
                   help='MJ-OPD gains from a parameter file or tune JSON instead of a GA run')
    p.add_argument('--step', type=positive_float, default=0.001, metavar='RAD',
                   help='ZN set-point step, default 0.001 rad')
    p.add_argument('--hold-gains', type=preset_name, default='zn-pd-paper', metavar='PRESET',
                   help='gains holding the other joint during ZN, default zn-pd-paper')
    add_ga_arguments(p)
    add_task_arguments(p)
    p.set_defaults(func=cmd_compare)

    p = sub.add_parser('sim', help='bring up worker graphs (mjopd sim --help)',
                       add_help=False, prefix_chars='+')
    p.add_argument('rest', nargs=argparse.REMAINDER)
    p.set_defaults(func=cmd_sim)

    p = sub.add_parser('demo', help='the main job: ZN and the GA through worker graphs, '
                       'bag, report (mjopd demo --help)', add_help=False, prefix_chars='+')
    p.add_argument('rest', nargs=argparse.REMAINDER)
    p.set_defaults(func=cmd_demo)

    p = sub.add_parser('bench', help='benchmarks: core (in-process), graph or soak (many '
                       'rollouts on one graph) (mjopd bench core|graph|soak --help)',
                       add_help=False, prefix_chars='+')
    p.add_argument('what', choices=('core', 'graph', 'soak'))
    p.add_argument('rest', nargs=argparse.REMAINDER)
    p.set_defaults(func=cmd_bench)

    # evaluate and replay parse their own arguments (prefix_chars='+' hands every
    # token, options included, to `rest`).
    p = sub.add_parser('evaluate', help='report, tables and figures of a recorded run '
                       '(mjopd evaluate --help)', add_help=False, prefix_chars='+')
    p.add_argument('rest', nargs=argparse.REMAINDER)
    p.set_defaults(func=cmd_evaluate)

    p = sub.add_parser('replay', help="publish a recorded run's streams with its sim clock "
                       '(mjopd replay --help)', add_help=False, prefix_chars='+')
    p.add_argument('rest', nargs=argparse.REMAINDER)
    p.set_defaults(func=cmd_replay)
    return parser


NUMBER_LIST_OPTIONS = ('--kp', '--kd', '--start', '--goal')


def join_negative_values(argv):
    """Turn ``--kp -1,2`` into ``--kp=-1,2`` so argparse sees a value, not an option."""
    out = []
    i = 0
    while i < len(argv):
        token = argv[i]
        nxt = argv[i + 1] if i + 1 < len(argv) else ''
        if token in NUMBER_LIST_OPTIONS and len(nxt) > 1 and nxt[0] == '-' \
                and (nxt[1].isdigit() or nxt[1] == '.'):
            out.append(f'{token}={nxt}')
            i += 2
            continue
        out.append(token)
        i += 1
    return out


def main(argv=None):
    """Run ``mjopd``; return the exit status."""
    parser = build_parser()
    argv = sys.argv[1:] if argv is None else list(argv)
    args = parser.parse_args(join_negative_values(argv))
    try:
        return args.func(args)
    except UsageError as exc:
        print(f'mjopd {args.command}: error: {exc}', file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == '__main__':
    sys.exit(main())
