"""
The main job: ``mjopd demo [--out runs] [--workers 2]`` (what ``make demo`` runs).

In one command: brings up the worker graphs (as ``mjopd sim``), runs the tuner
node on them with ``mode: zn+ga`` -- our Ziegler-Nichols experiment through the
graph, then the paper's GA (M = 20, N = 15, joint2 then joint1) through the
graph -- and the comparison rollouts ``zn-pd`` (our ZN gains), ``mj-opd`` (the
tuned gains), ``zn-pd-paper`` and ``mj-opd-paper``, recording everything into
a bag; stops the graphs; evaluates the bag (:func:`mjopd_ros.evaluate.evaluate_bag`);
and prints Tables I-V. It leaves ``runs/<timestamp>/`` with

- ``bag/``: the rosbag2 bag of the run (``mjopd evaluate``, ``mjopd replay`` take it);
- ``report.md``, ``tables.csv``, ``tables.json``, ``fig4_cost.png`` ... ``fig9_torque.png``,
  ``cost_landscape.png``;
- ``mj_opd_gains.yaml``: the tuned gains, a ``--params-file`` for ``pd_controller``;
- ``nodes.log``: the output of the worker nodes;
- ``demo.json``: the ZN results, the gains and the wall time of every phase.

The tuner's progress lines (one per generation, with rollouts per second and
an ETA) appear on stderr while it runs. SIGINT stops the run; the bag is closed
as interrupted and still evaluated.
"""

import json
from pathlib import Path
import sys
import time

from mjopd_ros.core.robot import JOINT_NAMES

PROG = 'mjopd demo'


def demo_parser():
    """Return the argument parser of ``mjopd demo``."""
    from mjopd_ros.cli.args import ArgumentParser, population_int, positive_float, positive_int
    from mjopd_ros.params_file import worker_params_file

    parser = ArgumentParser(prog=PROG, description=__doc__.split('\n\n')[0].strip())
    parser.add_argument('--out', default='runs', metavar='DIR',
                        help='where the run directory <timestamp>/ is made, default runs')
    parser.add_argument('--workers', type=positive_int, default=2, metavar='N',
                        help='worker graphs, default 2')
    parser.add_argument('--params-file', metavar='FILE', type=worker_params_file,
                        help='parameters file of the worker nodes (default config/sim.yaml)')
    parser.add_argument('--seed', type=int, default=0, help='GA seed, default 0')
    parser.add_argument('--population', type=population_int, default=20, metavar='M',
                        help="population size, default 20 (the paper's)")
    parser.add_argument('--generations', type=positive_int, default=15, metavar='N',
                        help="generations, default 15 (the paper's)")
    parser.add_argument('--duration', type=positive_float, default=2.0, metavar='S',
                        help='trajectory duration (s), default 2')
    parser.add_argument('--record', choices=('best', 'all', 'none'), default='best',
                        help="rollout streams to record: each generation's best (default)")
    parser.add_argument('--rollout-timeout', type=positive_float, default=30.0, metavar='S',
                        help='wall seconds per rollout before the retry, default 30')
    return parser


def run_directory(out):
    """Create and return ``out/<timestamp>`` (``-2``, ``-3`` ... if it exists)."""
    base = Path(out) / time.strftime('%Y%m%d-%H%M%S')
    path = base
    n = 2
    while path.exists():
        path = base.with_name(f'{base.name}-{n}')
        n += 1
    path.mkdir(parents=True)
    return path


def tables_section(report_text):
    """Return the Tables I-V section of a report.md text."""
    start = report_text.find('## Tables I-V')
    if start < 0:
        return ''
    end = report_text.find('\n## ', start + 1)
    return report_text[start:end if end > 0 else None].strip()


def where_time_goes(info):
    """Return lines on the rollouts' time: step loop, per-rollout overhead, worker use."""
    timing = info.get('timing') or {}
    rollouts = info.get('rollouts') or 0
    samples = timing.get('samples') or 0
    if not rollouts or not samples:
        return []
    busy = timing['rollout_s']
    loop = timing['loop_s']
    phases = sum(info['timings'].get(f'tuner {name}', 0.0) for name in ('zn', 'ga', 'compare'))
    lines = [f'{rollouts} rollouts, {samples} control steps: {busy:.1f} worker-seconds in '
             f'rollouts, {busy / rollouts:.3f} s per rollout',
             f'plant step loop {loop:.1f} s: {1e3 * loop / samples:.3f} ms per control step '
             f'(plant -> controller -> plant over DDS)',
             f'outside the step loop (gains, reset, start and plan, executed_trajectory): '
             f'{(busy - loop) / rollouts * 1e3:.0f} ms per rollout (goal <= 20 ms, '
             f'`mjopd bench graph`)']
    if phases > 0:
        lines.append(f'workers busy {100 * busy / (phases * info["workers"]):.0f} % of the '
                     f'ZN, GA and comparison phases ({info["workers"]} workers, '
                     f'{phases:.1f} s)')
    return lines


def demo_section(info):
    """Return the Markdown section the demo appends to report.md."""
    timings = info['timings']
    lines = ['', '## The demo run', '',
             f'`mjopd demo`: {info["workers"]} worker graphs, seed {info["seed"]}, population '
             f'{info["population"]}, {info["generations"]} generations, record '
             f'{info["record"]}; {info["rollouts"]} rollouts through the graph '
             f'({info["retries"]} retried, {info["failed"]} failed).'
             + (' A retried rollout timed out or was aborted and ran again on another '
                'worker; `nodes.log` may then show "aborted: reset during the rollout" '
                'from a plant that was reset while the first attempt still ran.'
                if info['retries'] else ''), '',
             '| phase | wall time (s) |', '|---|---|']
    lines += [f'| {name} | {seconds:.1f} |' for name, seconds in timings.items()]
    breakdown = where_time_goes(info)
    if breakdown:
        lines += ['', 'Where the time of the rollouts goes:', ''] + [f'- {b}' for b in breakdown]
    if info.get('zn'):
        lines += ['', 'Our Ziegler-Nichols experiment through the graph:', '',
                  '| joint | Ku (N m/rad) | Tu (s) | Kp (N m/rad) | Kd (N m s/rad) |',
                  '|---|---|---|---|---|']
        lines += [f'| {j} | {r["ku"]:.6g} | {r["tu"]:.6g} | {r["kp"]:.6g} | {r["kd"]:.6g} |'
                  for j, r in info['zn'].items()]
    lines.append('')
    return '\n'.join(lines)


def demo_main(argv=None):
    """Run ``mjopd demo``; return the exit status."""
    from mjopd_ros.bag import BagError
    from mjopd_ros.evaluate import evaluate_bag
    from mjopd_ros.tuner.errors import TunerError
    from mjopd_ros.tuner.run import run_with_graphs
    from mjopd_ros.tuner.stop import RunStop

    args = demo_parser().parse_args(sys.argv[1:] if argv is None else list(argv))
    begin = time.monotonic()
    rundir = run_directory(args.out)
    bag = rundir / 'bag'
    gains_file = rundir / 'mj_opd_gains.yaml'
    parameters = {'mode': 'zn+ga', 'seed': args.seed, 'population': args.population,
                  'generations': args.generations, 'task.duration': args.duration,
                  'bag': str(bag), 'record': args.record, 'compare': True,
                  'output': str(gains_file), 'rollout_timeout': args.rollout_timeout}
    print(f'{PROG}: {rundir}: {args.workers} worker graphs; Ziegler-Nichols, then the GA '
          f'(M={args.population}, N={args.generations}, seed {args.seed}) through the graph, '
          f'the comparison rollouts, the bag and the report', flush=True)
    stop = RunStop()
    previous = stop.install()
    try:
        with open(rundir / 'nodes.log', 'w', encoding='utf-8') as log:
            status, node = run_with_graphs(parameters, workers=args.workers,
                                           params_file=args.params_file, stop=stop, log=log)
    except TunerError as error:
        print(f'{PROG}: error: {error}', file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f'{PROG}: interrupted', file=sys.stderr)
        return 130
    finally:
        RunStop.restore(previous)
    tuned_s = time.monotonic() - begin
    if node is None:
        print(f'{PROG}: stopped before the graphs were up', file=sys.stderr)
        return stop.exit_status if stop.reason else (status or 1)
    if status != 0 and not bag.exists():
        return status
    t_eval = time.monotonic()
    try:
        outdir, files, _, _ = evaluate_bag(bag, rundir)
    except (BagError, OSError) as error:
        print(f'{PROG}: error: evaluating {bag}: {error}', file=sys.stderr)
        return 2
    timings = {f'tuner {name}': seconds for name, seconds in node.timings.items()
               if seconds >= 0.05}
    timings['bring-up, tuner and shutdown'] = tuned_s
    timings['evaluation (report, figures)'] = time.monotonic() - t_eval
    timings['total'] = time.monotonic() - begin
    summary = node.summary or {}
    info = {'workers': args.workers, 'seed': args.seed, 'population': args.population,
            'generations': args.generations, 'record': args.record,
            'rollouts': node.stats['rollouts'], 'retries': node.stats['retries'],
            'failed': node.stats['failed'], 'stream_retries': node.stats['stream_retries'],
            'timings': timings,
            'timing': node.stats.get('timing'), 'zn': summary.get('zn'),
            'gains': summary.get('gains'), 'history': summary.get('history'),
            'status': 'completed' if status == 0 and stop.reason is None else 'interrupted'}
    (rundir / 'demo.json').write_text(json.dumps(info, indent=1) + '\n', 'utf-8')
    report = outdir / 'report.md'
    text = report.read_text('utf-8')
    report.write_text(text.rstrip('\n') + '\n' + demo_section(info), 'utf-8')
    print()
    print(tables_section(text))
    print()
    if summary.get('gains'):
        what = 'our GA through the graph' if info['status'] == 'completed' else \
            'the best so far: the run was interrupted'
        print(f'MJ-OPD gains ({what}): ' + '; '.join(
            f'{j} Kp={summary["gains"][j]["p"]:.6g} Kd={summary["gains"][j]["d"]:.6g}'
            for j in JOINT_NAMES))
    if summary.get('zn'):
        print('ZN-PD gains (our ZN through the graph): ' + '; '.join(
            f'{j} Ku={r["ku"]:.6g} Tu={r["tu"]:.6g} -> Kp={r["kp"]:.6g} Kd={r["kd"]:.6g}'
            for j, r in summary['zn'].items()))
    for line in where_time_goes(info):
        print(line)
    print(f'{PROG}: {info["status"]} in {timings["total"]:.0f} s '
          f'({node.stats["rollouts"]} rollouts); wrote {rundir}: bag/, '
          f'{", ".join(files)}, {gains_file.name}, demo.json, nodes.log')
    if stop.reason is not None:
        return stop.exit_status
    return status


if __name__ == '__main__':
    sys.exit(demo_main())
