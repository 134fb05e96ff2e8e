"""
The main job: ``mjopd demo [--out runs] [--workers 2]`` (what ``make demo`` runs).

In one command: runs a small in-process reproduction study
(:mod:`mjopd_ros.study.demo`: 2 seeds over 1, 0.5 and 0.2 ms, every kind of
search interval, both normalizations) and picks the reading where the most of
the paper's claims hold, if the graph can tune it within 6 minutes (else the
best at 1 ms); brings up the worker graphs (as ``mjopd sim``), runs the tuner
node on them with ``mode: zn+ga`` -- our Ziegler-Nichols experiment through the
graph, then the paper's GA (M = 20, N = 15, joint2 then joint1) through the
graph -- and the comparison rollouts ``zn-pd`` (our ZN gains), ``mj-opd`` (the
tuned gains), ``zn-pd-paper`` and ``mj-opd-paper``, recording everything into
a bag; stops the graphs; evaluates the bag (:func:`mjopd_ros.report.evaluate.evaluate_bag`);
and prints Tables I-V. It leaves ``runs/<timestamp>/`` with

- ``bag/``: the rosbag2 bag of the run (``mjopd evaluate``, ``mjopd replay`` take it);
- ``report.md``, ``tables.csv``, ``tables.json``, ``fig4_cost.png`` ... ``fig9_torque.png``,
  ``cost_landscape.png``, ``motion.png``;
- ``mj_opd_gains.yaml``: the tuned gains, a ``--params-file`` for ``pd_controller``;
- ``study/``: the study's ``study.md``, ``study.json`` and figures (report.md's
  "Reproduction" section has its table, the reading used and why claims fail);
- ``nodes.log``: the output of the worker nodes (not written when they print nothing);
- ``demo.json``: the ZN results, the gains and the wall time of every phase.

``mjopd demo --robot NAME | --urdf FILE`` runs the same main job on that arm: our ZN
and the GA (the flags of ``mjopd tune --backend graph --robot NAME --mode zn+ga``: the
robot's task, search intervals from our ZN) through the worker graphs, the comparison
rollouts ``zn-pd`` and ``mj-opd`` (the paper's gains are its arm's: no paper columns),
the bag and the report. The reproduction study is the paper arm's and does not run.

The tuner's progress lines (one per generation, with rollouts per second and
an ETA) appear on stderr while it runs. SIGINT stops the run; the bag is closed
as interrupted and still evaluated.
"""

import argparse
import json
from pathlib import Path
import sys
import time

from mjopd_ros.core.paper import JOINT_NAMES, PAPER, traits
from mjopd_ros.report.demo_run import demo_section, where_time_goes

PROG = 'mjopd demo'


def demo_parser():
    """Return the argument parser of ``mjopd demo`` (its shared flags: the schema's)."""
    from mjopd_ros.cli.args import ArgumentParser

    parser = ArgumentParser(prog=PROG, description=__doc__.split('\n\n')[0].strip())
    _add_run_arguments(parser)
    _add_reading_arguments(parser)
    _add_study_arguments(parser)
    return parser


def _add_run_arguments(parser):
    """Add the graph run's flags: where, how many workers, which robot, the GA, the bag."""
    from mjopd_ros.cli import options
    from mjopd_ros.cli.args import add_compose_argument, choice, writable_directory
    from mjopd_ros.config import schema
    from mjopd_ros.params.files import worker_params_file
    from mjopd_ros.robots.catalog import SHIPPED

    parser.add_argument('--out', default='runs', metavar='DIR', type=writable_directory,
                        help='where the run directory <timestamp>/ is made, default runs')
    parser.add_argument('--workers', type=options.workers_type, default=2, metavar='N',
                        help=f'worker graphs (1 to {options.MAX_WORKERS}), default 2')
    parser.add_argument('--params-file', metavar='FILE', type=worker_params_file,
                        help='parameters file of the worker nodes (default config/sim.yaml)')
    add_compose_argument(parser)
    robot = parser.add_mutually_exclusive_group()
    robot.add_argument('--robot', type=choice('robot', SHIPPED), default=None, metavar='NAME',
                       help=f'the arm ({", ".join(SHIPPED)}; mjopd robots lists them), '
                            f"default {PAPER} (the paper's; any other: no study, no paper "
                            'columns)')
    robot.add_argument('--urdf', default=None, metavar='FILE',
                       help='instead of --robot: your own serial arm as a URDF file')
    ga = schema.by_name(schema.GA)
    schema.add_arguments(parser, [ga['seed'], ga['population'], ga['generations']])
    schema.add_argument(parser, schema.by_name(schema.TASK)['task.duration'],
                        help=f'trajectory duration (s, > 0 and <= {schema.MAX_DURATION:g}), '
                             "default 2 (another robot: its task's)")
    schema.add_arguments(parser, schema.RUN, **{'--rollout-timeout': {'default': 30.0}})
    parser.add_argument('--json', action='store_true',
                        help='print demo.json (ZN results, gains, timings) and the written '
                             'files as JSON instead of the tables')


def _add_reading_arguments(parser):
    """Add the flags of the graph run's reading (control period, intervals, normalization)."""
    from mjopd_ros.config import schema

    reading = parser.add_argument_group(
        'reading of the graph run (default: from the study; any of these sets it)')
    schema.add_argument(reading, schema.by_name(schema.TASK)['task.control_period'],
                        help='control period (s, > 0 and <= 0.1); default of a given '
                             'reading 0.001')
    search = schema.by_name(schema.SEARCH)
    schema.add_argument(reading, search['bounds'],
                        help='search intervals: fixed box or zn (multiples of ZN gains); '
                             'default of a given reading fixed')
    schema.add_argument(reading, schema.by_name(schema.GA)['normalization'], default=None,
                        help='Eq. 14 normalization; default of a given reading reference')
    schema.add_argument(reading, search['zn_source'],
                        help="ZN gains of --bounds zn: the paper's or our ZN phase's, "
                             'default paper (another robot: ours, the only choice)')
    schema.add_arguments(reading, [search['kp_factors'], search['kd_factors']])


def _add_study_arguments(parser):
    """Add the reproduction study's flags."""
    from mjopd_ros.study.grid import parse_seeds

    def seeds(text):
        try:
            return parse_seeds(text)
        except ValueError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None

    study = parser.add_argument_group('reproduction study (in-process, before the graph run)')
    study.add_argument('--study-seeds', type=seeds, default=(0, 1), metavar='S,...',
                       help='GA seeds of every reading of the study, default 0,1')
    study.add_argument('--no-study', action='store_true',
                       help='skip the study (the reading is the flags, else 1 ms/fixed/'
                            'reference)')


def given_reading(args):
    """Return the reading the flags give (None when none of them is given)."""
    from mjopd_ros.study.grid import substeps_for

    if args.control_period is None and args.bounds is None and args.normalization is None:
        return None
    dt = 0.001 if args.control_period is None else args.control_period
    return {'control_period': dt, 'substeps': substeps_for(dt),
            'bounds': args.bounds or 'fixed', 'normalization': args.normalization or 'reference'}


def run_study(args, rundir):
    """
    Run the demo's study and choose the graph's reading; return what the report needs.

    Returns
    -------
    dict
        ``data``, ``details``, ``reading``, ``choice`` (text), ``seconds``,
        ``files``, ``mechanism`` (the mechanism result) and ``estimate``.

    """
    from mjopd_ros.cli.study import write_outputs
    from mjopd_ros.robots.models import paper_task
    from mjopd_ros.study import demo as study_demo
    from mjopd_ros.study import mechanism
    from mjopd_ros.study.run import run_study as run_grid

    def estimate(dt):
        return study_demo.graph_tuning_seconds(
            dt, duration=args.duration, population=args.population,
            generations=args.generations, workers=args.workers, compose=args.compose)

    given = given_reading(args)
    out = {'data': None, 'details': None, 'mechanism': None, 'files': [], 'seconds': None,
           'estimate': estimate}
    if args.no_study:
        reading = given or {'control_period': 0.001, 'substeps': 4, 'bounds': 'fixed',
                            'normalization': 'reference'}
        out.update(reading=reading, choice=f'the graph GA runs at {_label(reading)} '
                   f'({"the flags" if given else "the default reading"}; no study ran)')
        return out
    task = paper_task(duration=args.duration)
    grid = study_demo.demo_grid()
    print(f'{PROG}: reproduction study in-process: {len(grid)} readings x '
          f'{len(args.study_seeds)} seeds', flush=True)
    began = time.monotonic()
    data, details = run_grid(task, grid, args.study_seeds, kp_factors=args.kp_factors,
                             kd_factors=args.kd_factors)
    if given is not None:
        reading = given
        choice = (f'the graph GA runs at {_label(given)}, as the flags give (estimated graph '
                  f'tuning time {estimate(given["control_period"]):.0f} s)')
    else:
        reading, _, _, choice = study_demo.choose_reading(data, estimate)
    index = next((i for i, r in enumerate(data['readings'])
                  if reading is not None and all(r[k] == reading[k] for k in
                                                 ('control_period', 'bounds',
                                                  'normalization'))), None)
    result = mechanism.explain(task, data, details, index)
    study_dir = rundir / 'study'
    study_dir.mkdir()
    write_outputs(str(study_dir), data, details, result)
    out.update(data=data, details=details, mechanism=result, reading=reading, choice=choice,
               seconds=time.monotonic() - began,
               files=sorted(p.name for p in study_dir.iterdir()))
    print(f'{PROG}: study done in {out["seconds"]:.0f} s; {choice}', flush=True)
    return out


def _label(reading):
    return (f'{reading["control_period"] * 1e3:g} ms, {reading["bounds"]}, '
            f'{reading["normalization"]}')


def reading_parameters(args, reading):
    """Return the tuner parameters of the graph run's reading."""
    from mjopd_ros.study.demo import tuner_parameters

    return dict(tuner_parameters(reading, args.kp_factors, args.kd_factors),
                zn_source=args.zn_source or 'paper')


def other_robot(args):
    """Return True when the flags name an arm the paper's study does not apply to."""
    return args.urdf is not None or not traits(args.robot or PAPER).paper_tables


def robot_run(args):
    """
    Return ``(tuner parameters, reading, robot name)`` of another arm's graph run.

    The parameters are those ``mjopd tune --backend graph --mode zn+ga`` gives for the
    same robot and flags (:func:`mjopd_ros.cli.tune.tuner_parameters`), so the GA equals
    the in-process ``mjopd tune --mode zn+ga`` of that robot.

    Raises
    ------
    mjopd_ros.cli.args.UsageError
        For flags the robot refuses (a bad URDF, ``--zn-source paper``, ...).

    """
    from mjopd_ros.cli import tune as tune_cli
    from mjopd_ros.cli.margin_options import margin_limits
    from mjopd_ros.cli.options import bounds_choice, task_from_args

    tune_args = tune_cli.options(tune_values(args))
    task = task_from_args(tune_args)
    bounds, _ = bounds_choice(tune_args, paper=False,
                              constrained=margin_limits(tune_args, task) is not None)
    reading = {'control_period': task.control_period, 'substeps': task.substeps,
               'bounds': bounds, 'normalization': tune_args.normalization}
    return tune_cli.tuner_parameters(tune_args, task), reading, task.robot.name


def tune_values(args):
    """
    Return the ``mjopd tune --backend graph --mode zn+ga`` values (by dest) of the demo's flags.

    Typed values, as the demo parsed them (the schema's types): the configuration
    :func:`mjopd_ros.cli.tune.options` completes with tune's defaults, no argv re-parsed.
    """
    values = {'robot': args.robot, 'urdf': args.urdf, 'mode': 'zn+ga', 'seed': args.seed,
              'population': args.population, 'generations': args.generations,
              'kp_factors': args.kp_factors, 'kd_factors': args.kd_factors}
    for dest in ('duration', 'control_period', 'bounds', 'normalization', 'zn_source'):
        if getattr(args, dest) is not None:
            values[dest] = getattr(args, dest)
    return values


def append_reproduction(report, rundir, study):
    """Append the Reproduction section to ``report`` (tables.json gives the graph run)."""
    from mjopd_ros.study import demo as study_demo
    from mjopd_ros.study import mechanism

    try:
        tables = json.loads((report.parent / 'tables.json').read_text('utf-8'))
    except (OSError, ValueError):
        tables = None
    section = study_demo.reproduction_section(
        study['data'], mechanism.markdown(study['mechanism']), study['choice'],
        study_demo.graph_ratios(tables), study['seconds'], study['files'])
    report.write_text(report.read_text('utf-8').rstrip('\n') + '\n' + section, 'utf-8')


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


def quiet_log(path):
    """Remove the log file ``path`` if the nodes wrote nothing; return ``[name]`` or ``[]``."""
    try:
        if path.stat().st_size == 0:
            path.unlink()
            return []
    except OSError:
        return []
    return [path.name]


class DemoExit(Exception):
    """Ends :func:`demo_main` with an exit status (the message is printed already)."""

    def __init__(self, status):
        super().__init__(status)
        self.status = status


def _fail(message, status=2):
    """Print ``mjopd demo: message`` on stderr and raise DemoExit(status)."""
    print(f'{PROG}: {message}', file=sys.stderr)
    raise DemoExit(status)


def demo_main(argv=None):
    """Run ``mjopd demo``; return the exit status."""
    args = demo_parser().parse_args(sys.argv[1:] if argv is None else list(argv))
    try:
        return _demo(args)
    except DemoExit as done:
        return done.status


def _demo(args):
    """Run the demo of the parsed flags ``args``; return the exit status (or DemoExit)."""
    begin = time.monotonic()
    robot, robot_parameters, study, rundir = _prepare(args)
    t_study = time.monotonic() - begin
    parameters, estimate = _run_parameters(args, rundir, study, robot_parameters)
    say = sys.stderr if args.json else sys.stdout
    print(f'{PROG}: {rundir}: {args.workers} worker graphs of {robot}; Ziegler-Nichols, then '
          f'the GA (M={args.population}, N={args.generations}, seed {args.seed}) at '
          f'{_label(study["reading"])} through the graph, the comparison rollouts, the bag '
          f'and the report' + ('' if estimate is None else
                               f' (estimated graph tuning {estimate:.0f} s)'), file=say,
          flush=True)
    status, node, stop, nodes_log = _run_graphs(args, parameters, rundir)
    tuned_s = time.monotonic() - begin - t_study
    if status != 0 and not (rundir / 'bag').exists():
        return status
    t_eval = time.monotonic()
    outdir, files, _, _ = evaluate(rundir)
    timings = {f'tuner {name}': seconds for name, seconds in node.timings.items()
               if seconds >= 0.05}
    if study['seconds'] is not None:
        timings['reproduction study (in-process)'] = study['seconds']
    timings['bring-up, tuner and shutdown'] = tuned_s
    timings['evaluation (report, figures)'] = time.monotonic() - t_eval
    timings['total'] = time.monotonic() - begin
    info = run_info(args, robot, node, study, estimate, timings,
                    'completed' if status == 0 and stop.reason is None else 'interrupted')
    text = write_report(rundir, outdir, info, study if robot_parameters is None else None)
    written = [*files, 'mj_opd_gains.yaml', 'demo.json', *nodes_log]
    if args.json:
        print(json.dumps({'rundir': str(rundir), 'files': ['bag', *written], **info}))
    else:
        print_summary(text, info, robot, study, say)
        print(f'{PROG}: {info["status"]} in {timings["total"]:.0f} s '
              f'({node.stats["rollouts"]} rollouts); wrote {rundir}: bag/, '
              f'{", ".join(written)}')
    return stop.exit_status if stop.reason is not None else status


def _prepare(args):
    """Return ``(robot, its tune parameters or None, study, run directory)``: before the graphs."""
    from mjopd_ros.cli.args import UsageError

    robot, robot_parameters, reading = PAPER, None, None
    if other_robot(args):
        try:
            robot_parameters, reading, robot = robot_run(args)
        except UsageError as error:
            _fail(f'error: {error}')
    elif args.duration is None:
        args.duration = 2.0
    try:
        rundir = run_directory(args.out)
    except OSError as error:
        _fail(f'error: argument --out: cannot create a directory in {args.out} '
              f'({error.strerror}); expected a directory that exists or can be created')
    try:
        study = run_study(args, rundir) if robot_parameters is None else {
            'data': None, 'seconds': None, 'reading': reading, 'estimate': None,
            'choice': f'the graph GA runs {robot} at {_label(reading)} (the study is the '
                      f"paper arm's: not run for {robot})"}
    except KeyboardInterrupt:
        _fail('interrupted', 130)
    if study['reading'] is None:
        _fail(f'error: {study["choice"]}', 1)
    return robot, robot_parameters, study, rundir


def _run_parameters(args, rundir, study, robot_parameters):
    """Return ``(tuner parameters, estimated tuning seconds or None)`` of the graph run."""
    common = {'bag': str(rundir / 'bag'), 'record': args.record, 'compare': True,
              'output': str(rundir / 'mj_opd_gains.yaml'),
              'rollout_timeout': args.rollout_timeout}
    if robot_parameters is not None:
        return dict(robot_parameters, **common), None
    parameters = {'mode': 'zn+ga', 'seed': args.seed, 'population': args.population,
                  'generations': args.generations, 'task.duration': args.duration,
                  **common, **reading_parameters(args, study['reading'])}
    return parameters, study['estimate'](study['reading']['control_period'])


def _run_graphs(args, parameters, rundir):
    """Run the tuner on the worker graphs; return ``(status, node, stop, [nodes.log])``."""
    from mjopd_ros.tuner.errors import TunerError
    from mjopd_ros.tuner.run import run_with_graphs
    from mjopd_ros.tuner.stop import RunStop

    stop = RunStop()
    previous = stop.install()
    try:
        with open(rundir / 'nodes.log', 'w', encoding='utf-8') as log:
            status, node = run_with_graphs(parameters, workers=args.workers,
                                           params_file=args.params_file, stop=stop, log=log,
                                           compose=args.compose)
    except TunerError as error:
        _fail(f'error: {error}', 1)
    except KeyboardInterrupt:
        _fail('interrupted', 130)
    finally:
        RunStop.restore(previous)
        nodes_log = quiet_log(rundir / 'nodes.log')
    if node is None:
        _fail('stopped before the graphs were up', stop.exit_status if stop.reason
              else (status or 1))
    return status, node, stop, nodes_log


def evaluate(rundir):
    """Evaluate the run's bag into ``rundir``; return what evaluate_bag returns."""
    from mjopd_ros.bag import BagError
    from mjopd_ros.report.evaluate import evaluate_bag

    bag = rundir / 'bag'
    try:
        return evaluate_bag(bag, rundir)
    except (BagError, OSError) as error:
        _fail(f'error: evaluating {bag}: {error}')


def run_info(args, robot, node, study, estimate, timings, status):
    """Return demo.json's content."""
    summary = node.summary or {}
    return {'robot': robot, 'workers': args.workers, 'seed': args.seed,
            'population': args.population,
            'generations': args.generations, 'record': args.record,
            'rollouts': node.stats['rollouts'], 'retries': node.stats['retries'],
            'failed': node.stats['failed'], 'stream_retries': node.stats['stream_retries'],
            'timings': timings,
            'timing': node.stats.get('timing'), 'zn': summary.get('zn'),
            'reading': study['reading'], 'reading_choice': study['choice'],
            'estimated_tuning_s': estimate,
            'gains': summary.get('gains'), 'history': summary.get('history'),
            'at_bound': summary.get('at_bound'), 'status': status}


def write_report(rundir, outdir, info, study=None):
    """Write demo.json and the demo's report sections; return report.md's text before them."""
    (rundir / 'demo.json').write_text(json.dumps(info, indent=1) + '\n', 'utf-8')
    report = outdir / 'report.md'
    text = report.read_text('utf-8')
    report.write_text(text.rstrip('\n') + '\n' + demo_section(info), 'utf-8')
    if study is not None:  # The study is the paper arm's.
        append_reproduction(report, rundir, study)
    return text


def print_summary(text, info, robot, study, say):
    """Print Tables I-V, the gains, the ZN results and where the time went."""
    print()
    print(tables_section(text))
    print()
    gains, zn = info.get('gains'), info.get('zn')
    if gains:
        what = 'our GA through the graph' if info['status'] == 'completed' else \
            'the best so far: the run was interrupted'
        print(f'MJ-OPD gains ({what}): ' + '; '.join(
            f'{j} Kp={gains[j]["p"]:.6g} N m/rad, Kd={gains[j]["d"]:.6g} N m s/rad'
            for j in (JOINT_NAMES if robot == PAPER else gains)))
    if zn:
        print('ZN-PD gains (our ZN through the graph): ' + '; '.join(
            f'{j} Ku={r["ku"]:.6g} N m/rad, Tu={r["tu"]:.6g} s -> Kp={r["kp"]:.6g} N m/rad, '
            f'Kd={r["kd"]:.6g} N m s/rad' for j, r in zn.items()))
    for line in where_time_goes(info):
        print(line)
    print(f'reproduction: {study["choice"]}', file=say)


if __name__ == '__main__':
    sys.exit(demo_main())
