"""
``mjopd tune``: the paper's GA, one joint at a time from the tip to the base.

In-process (the core) by default; through the tuner node with ``--backend
graph``, ``--bag`` or ``--resume``.
"""

import argparse
from dataclasses import replace
import json
import os
import signal
import sys
import threading

from mjopd_ros.cli.args import add_compose_argument, bad, integer, new_directory, UsageError
from mjopd_ros.cli.args import writable_file
from mjopd_ros.cli.controller_options import add_integral_arguments, add_tuning_arguments
from mjopd_ros.cli.controller_options import integral_from_args
from mjopd_ros.cli.margin_options import add_margin_arguments, constraint_from_args
from mjopd_ros.cli.margin_options import DEFAULT_SWEEPS, margin_limits
from mjopd_ros.cli.options import add_ga_arguments, add_gains_arguments, add_task_arguments
from mjopd_ros.cli.options import bounds_parameters, gains_from_args, MAX_WORKERS
from mjopd_ros.cli.options import settings_from_args, task_from_args
from mjopd_ros.cli.options import workers_type
from mjopd_ros.cli.task_goal import add_task_goal_argument, write_task_goal_file
from mjopd_ros.cli.tune_final import detail_lines, lenient_zn, reference_of, warning_lines

from mjopd_ros.cli.zn import run_zn
from mjopd_ros.config import schema
from mjopd_ros.config.tuner_margins import margin_parameters
from mjopd_ros.core.bounds import zn_gains_of
from mjopd_ros.core.constraint import INFEASIBLE_COST
from mjopd_ros.core.final_check import final_fields, gain_set, next_sweep, tuning_check
from mjopd_ros.core.paper import traits
from mjopd_ros.core.parallel import auto_jobs, MAX_JOBS
from mjopd_ros.core.tuning import tune_inprocess
from mjopd_ros.core.ziegler_nichols import zn_pid_gains
from mjopd_ros.params.files import worker_params_file
from mjopd_ros.params.gains import write_gains
from mjopd_ros.params.ros2_control import check_controller_name, DEFAULT_CONTROLLER
from mjopd_ros.params.ros2_control import ExportError, NAME_RULE, task_context, write_jtc
from mjopd_ros.tuner.stop import RunStop

HELP = "the paper's GA, one joint at a time from the tip to the base"


def controller_name(text):
    """Parse ``--controller-name``: a ROS node name (the entry of the exported file)."""
    try:
        return check_controller_name(text)
    except ExportError as exc:
        raise bad(str(exc), NAME_RULE) from None


_JOBS = integer(1, MAX_JOBS)


def jobs_type(text):
    """Parse ``--jobs``: ``auto`` or an integer from 1 to :data:`MAX_JOBS`."""
    if text == 'auto':
        return text
    try:
        return _JOBS(text)
    except argparse.ArgumentTypeError as error:
        raise bad(str(error).split(';')[0], f'{_JOBS.allowed} or auto') from None


def add_arguments(parser):
    """Add the ``mjopd tune`` arguments."""
    p = parser
    own = schema.by_name(schema.TUNER_OWN)
    schema.add_argument(p, own['backend'])
    p.add_argument('--workers', type=workers_type, default=None, metavar='N',
                   help=f'worker graphs of --backend graph (1 to {MAX_WORKERS}), default 2 '
                        '(/w0, /w1); with --workers-from-graph: the least to wait for, '
                        'default 1')
    p.add_argument('--workers-from-graph', action='store_true',
                   help='with --backend graph: start no graphs, use every worker graph in '
                        'the domain (mjopd sim on this or other machines; workers: [auto])')
    p.add_argument('--params-file', metavar='FILE', type=worker_params_file,
                   help='parameters file of the worker nodes (default config/sim.yaml)')
    add_compose_argument(p)
    schema.add_argument(p, own['mode'])
    p.add_argument('--bag', metavar='DIR', type=new_directory,
                   help='record the run into a new bag DIR')
    p.add_argument('--resume', metavar='DIR',
                   help='continue the run recorded in the bag DIR (into DIR-resumed-N)')
    schema.add_arguments(p, schema.RUN)
    p.add_argument('--json', action='store_true', help='print JSON')
    p.add_argument('--quiet', action='store_true', help='no progress lines')
    p.add_argument('--jobs', type=jobs_type, default='auto', metavar='N',
                   help=f"in-process: processes to spread each generation's rollouts over (1 "
                        f'to {MAX_JOBS}, or auto: one per core with --robust-samples, else 1; '
                        f'the result is the same), default auto')
    p.add_argument('--out', metavar='FILE', type=writable_file,
                   help='write the tuned gains as a parameter file (pd_controller '
                        '--params-file; mjopd rollout --gains-file)')
    p.add_argument('--output', dest='out', type=writable_file, help=argparse.SUPPRESS)
    p.add_argument('--ros2-control', metavar='FILE', type=writable_file,
                   help='write the tuned gains of every joint as a ros2_control '
                        'joint_trajectory_controller parameter file (command_interfaces '
                        '[effort], gains.<joint>.p/i/d/i_clamp_max/i_clamp_min, '
                        'ff_velocity_scale 0; PD: i 0, clamps +-torque limit)')
    p.add_argument('--controller-name', metavar='NAME', type=controller_name, default=None,
                   help='the node name of the --ros2-control entry (letters, digits, '
                        f'underscores), default {DEFAULT_CONTROLLER}')
    add_task_goal_argument(p)
    add_gains_arguments(p, 'the initial gains (reference rollout, the joint not being tuned)',
                        aliases=('--initial-gains',))
    add_ga_arguments(p)
    add_tuning_arguments(p)
    add_margin_arguments(p)
    add_integral_arguments(p)
    add_task_arguments(p)


def options(values):
    """
    Return the ``mjopd tune`` configuration: ``values`` (typed, by dest) and the defaults.

    What ``mjopd demo`` passes for its graph run: a configuration, not an argv to re-parse.
    """
    from mjopd_ros.cli.args import ArgumentParser

    parser = ArgumentParser(prog='mjopd tune')
    add_arguments(parser)
    return parser.parse_args([], namespace=argparse.Namespace(**values))


def progress_line(tuning, results):
    """Return one progress line for a finished batch."""
    first = results[0].candidate
    if first.kind == 'reference':
        return 'reference rollout with the initial gains done'
    solver_result = tuning.results.get(first.joint)
    solver = tuning.solver if solver_result is None else None
    history = solver_result.history if solver_result is not None else solver.history
    best = history[-1]
    text = f'best cost {best:.6g} (unitless)' if best < INFEASIBLE_COST else \
        'no candidate meets the margin constraint yet'
    return (f'{first.joint} generation {first.generation}: {text}, '
            f'evaluations {tuning.evaluations}')


def print_gains(summary, warnings=True):
    """Print the tuned gains of a tuning ``summary``, one joint a line, and the evaluations."""
    for name, better in (summary.get('improved', {}) if warnings else {}).items():
        if better is False:
            print(f'{name}: warning: the GA ended no better than the initial gains (its best '
                  'cost is not below theirs); try more generations or --seed-initial')
    for name, g in summary['gains'].items():
        integral = (f', Ki={g["i"]:.6g} N m/(rad s) (clamp {g["i_clamp_min"]:g} to '
                    f'{g["i_clamp_max"]:g} N m)' if 'i' in g else '')
        print(f'{name}: Kp={g["p"]:.6g} N m/rad, Kd={g["d"]:.6g} N m s/rad{integral}')
    print(f'evaluations: {summary["evaluations"]}')


def tuner_parameters(args, task=None):
    """Return the tuner node parameters of the ``tune`` flags and their ``task``."""
    task = task_from_args(args) if task is None else task
    paper = traits(task.robot).reference_preset is not None  # The paper's presets apply.
    limits = margin_limits(args, task)
    ga = [p for p in schema.GA if p.name != 'joint_order']  # the robot's (below)
    parameters = {**schema.flag_values(ga, args),
                  'task.start_positions': list(task.start),
                  'task.goal_positions': list(task.goal), 'task.duration': task.duration,
                  'task.control_period': task.control_period, 'task.substeps': task.substeps,
                  'task.friction': args.friction or '',  # '': the robot's own model
                  'mode': args.mode, **bounds_parameters(args, paper, limits is not None),
                  **margin_parameters(limits),
                  **{f'sensing.{name}': value for name, value in task.sensing.as_dict().items()},
                  'sensing.seed': int(task.seed), **controller_parameters(args, task)}
    pid = parameters['controller'] == 'pid'
    if not paper:
        # The robot goes to the tuner by name or by file (the bag records its URDF text).
        parameters.update(robot=getattr(args, 'robot', None) or '',
                          urdf=getattr(args, 'urdf', None) or '')
        if getattr(args, 'joint_order', None):
            parameters['joint_order'] = list(args.joint_order)
        if args.kp is not None:  # Else the initial gains are our ZN gains, as in-process.
            kp, kd = gains_from_args(args, 'initial_gains', task=task)
            parameters.update(initial_kp=list(kp), initial_kd=list(kd))
        return parameters
    kp, kd = gains_from_args(args, 'initial_gains')
    preset = args.initial_gains or args.gains
    if pid:  # Without --kp/--kd the initial gains are our ZN-PID gains, as in-process.
        if args.gains is not None:
            parameters['zn_hold_gains'] = args.gains
        if args.kp is not None:
            parameters.update(initial_kp=list(kp), initial_kd=list(kd))
    elif preset is not None or args.kp is None:
        parameters['initial_gains'] = preset or args.gains_default
    else:
        parameters.update(initial_kp=list(kp), initial_kd=list(kd))
    return parameters


def controller_parameters(args, task):
    """Return the tuner parameters of the controller, robust and export flags."""
    parameters = schema.flag_values(schema.CONTROLLER, args)
    integral = integral_from_args(args, task)
    if args.controller == 'pid' and integral is not None:
        parameters['initial_ki'] = [float(v) for v in integral[0]]
    return parameters


def check_zn_source(args):
    """Refuse ``--bounds zn --zn-source ours`` without ``--mode zn+ga`` (UsageError)."""
    if args.bounds == 'zn' and (args.zn_source or 'paper') == 'ours' and args.mode != 'zn+ga':
        raise UsageError('argument --zn-source: ours takes the intervals from our ZN '
                         'experiment; expected --mode zn+ga')


def main_node(args):
    """Run ``tune`` through the tuner node: ``--backend graph``, ``--bag`` or ``--resume``."""
    parameters = node_parameters(args)
    log_level = None
    if args.quiet or args.json:
        from rclpy.logging import LoggingSeverity
        log_level = LoggingSeverity.WARN
    return run_node(args, parameters, log_level)


def node_parameters(args):
    """Return the tuner node's parameters of the flags (a resumed run: the bag's)."""
    from mjopd_ros.tuner.errors import TunerError
    from mjopd_ros.tuner.resume import resume_parameters

    if args.resume:
        if args.bag:
            raise UsageError('argument --bag: not allowed with --resume; expected one of them '
                             '(the resumed run goes to DIR-resumed-N)')
        try:
            parameters = resume_parameters(args.resume)
        except TunerError as exc:
            raise UsageError(f'argument --resume: {exc}; expected the bag directory of a '
                             'tune run') from None
        parameters.update(bag=args.resume, resume=True)
    else:
        task = task_from_args(args)  # Usage errors first.
        if traits(task.robot).reference_preset is not None:
            check_zn_source(args)
        if (args.sweeps or 1) > 1:
            raise UsageError(f'argument --sweeps: the tuner node runs one sweep; expected '
                             f'--sweeps 1 with --backend graph or --bag, or {args.sweeps} '
                             'sweeps in-process')
        parameters = tuner_parameters(args, task)
        parameters['bag'] = args.bag or ''
    parameters.update(record=args.record, output=args.out or '',
                      compare=bool(args.bag or args.resume))
    # The tuner node writes the joint_trajectory_controller file at the end (not a result
    # parameter: a resumed run may write it too).
    parameters.update(ros2_control_out=getattr(args, 'ros2_control', None) or '',
                      ros2_control_name=getattr(args, 'controller_name', None)
                      or DEFAULT_CONTROLLER)
    if args.rollout_timeout is not None:
        parameters['rollout_timeout'] = args.rollout_timeout
    if args.workers_from_graph:
        parameters.update(workers=['auto'], min_workers=args.workers or 1, backend='graph')
    return parameters


def run_node(args, parameters, log_level):
    """Run the tuner node with ``parameters`` on the flags' backend; return the exit status."""
    from mjopd_ros.tuner.errors import TunerError
    from mjopd_ros.tuner.run import run_tuner, run_with_graphs

    stop = RunStop()
    previous = stop.install()
    saved_stdout = None
    if args.json:  # DDS prints its warnings on stdout: keep stdout for the JSON.
        sys.stdout.flush()
        saved_stdout = os.dup(1)
        os.dup2(2, 1)
    try:
        if args.workers_from_graph:
            status, node = run_tuner(parameters, stop=stop, log_level=log_level)
        elif args.backend == 'graph':
            import subprocess
            status, node = run_with_graphs(parameters, workers=args.workers or 2,
                                           params_file=args.params_file, stop=stop,
                                           log=subprocess.DEVNULL, log_level=log_level,
                                           compose=args.compose)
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
    return node_output(args, status, node, stop)


def node_output(args, status, node, stop):
    """Print what a tuner node run ended with; return the exit status."""
    if stop.reason is not None:
        print(f'mjopd tune: interrupted by {stop.reason}'
              + (f'; bag {node.bag_path} closed' if node is not None and node.bag_path else ''),
              file=sys.stderr)
        return stop.exit_status
    summary = None if node is None else node.summary
    if node is not None and node.final is not None:
        summary = node.final
        passed = print_result(args, summary)
        if node.bag_path and not args.json:
            print(f'bag: {node.bag_path}')
        if not passed:
            return 1
    if status != 0 or node is None or summary is None:
        return status or 1
    if node.final is None:
        if args.json:
            print(json.dumps(summary))
        else:
            print_gains(summary)
            if node.bag_path:
                print(f'bag: {node.bag_path}')
    write_task_goal_file(args, node.task, args.controller_name)
    return 0


def print_result(args, summary):
    """Print a summary with its final check (JSON, or warnings first); return passed."""
    passed = summary['final']['status'] == 'passed'
    if args.json:
        print(json.dumps(summary))
        if not passed:
            print(warning_lines(summary)[0], file=sys.stderr)
        return passed
    for line in warning_lines(summary):
        print(line, file=sys.stderr if line.startswith('mjopd tune: error') else sys.stdout)
    print_gains(summary, warnings=False)
    print('\n'.join(detail_lines(summary)))
    return passed


def check_export_flags(args):
    """Refuse ``--controller-name`` without ``--ros2-control``."""
    if getattr(args, 'controller_name', None) is not None \
            and getattr(args, 'ros2_control', None) is None:
        raise UsageError('argument --controller-name: names the entry of the exported file; '
                         'expected --ros2-control FILE too')


def write_export(args, task, summary):
    """Write ``--out`` and ``--ros2-control`` of a finished in-process run."""
    if args.out:
        try:
            write_gains(args.out, gains=summary['gains'])
        except OSError as exc:
            raise UsageError(f'argument --out: cannot write {args.out} ({exc.strerror}); '
                             'expected a writable file') from None
    if getattr(args, 'ros2_control', None):
        try:
            write_jtc(args.ros2_control, summary['gains'], task.joints,
                      task.robot.torque_limits, args.controller_name or DEFAULT_CONTROLLER,
                      robot=task.robot.name, **task_context(task))
        except ExportError as exc:
            raise UsageError(f'argument --ros2-control: {exc}; expected finite gains of '
                             'every joint') from None
        except OSError as exc:
            raise UsageError(f'argument --ros2-control: cannot write {args.ros2_control} '
                             f'({exc.strerror}); expected a writable file') from None
    write_task_goal_file(args, task, args.controller_name)


def main(args):
    """Run the GA with the chosen backend."""
    if args.workers_from_graph and args.backend != 'graph':
        raise UsageError('argument --workers-from-graph: not allowed here; expected '
                         '--backend graph')
    check_export_flags(args)
    if args.backend == 'graph' or args.bag or args.resume:
        if args.jobs not in (1, 'auto'):
            raise UsageError('argument --jobs: spreads in-process rollouts; expected --workers '
                             'N with --backend graph, --bag or --resume')
        return main_node(args)
    if args.mode != 'ga':
        raise UsageError(f'argument --mode: {args.mode} needs the tuner node; expected --mode '
                         'ga in-process, or --bag DIR / --backend graph (or mjopd zn)')
    task = task_from_args(args)
    if traits(task.robot).reference_preset is not None:
        check_zn_source(args)
    constraint = constraint_from_args(args, task)
    settings, reference = initial_settings(args, task, constraint)

    stop = RunStop()

    def report(tuning, results):
        if stop.signum is not None:
            raise KeyboardInterrupt  # A Ctrl-C, taken at the generation's end.
        if not args.json and not args.quiet:
            print(progress_line(tuning, results), flush=True)

    jobs = auto_jobs(settings.robust_samples) if args.jobs == 'auto' else args.jobs
    # A Ctrl-C during the sweeps stops the tune at the end of the generation (a second one
    # at once), not wherever the interpreter would raise it: a pooled tune once ran on.
    main_thread = threading.current_thread() is threading.main_thread()
    previous = stop.install((signal.SIGINT,)) if main_thread else {}
    try:
        summary = run_sweeps(args, task, settings, constraint, reference, report, jobs)
    finally:
        RunStop.restore(previous)
    if stop.signum is not None:
        raise KeyboardInterrupt
    if summary['final']['status'] == 'passed':
        write_export(args, task, summary)
    return 0 if print_result(args, summary) else 1


def initial_settings(args, task, constraint):
    """Return ``(TuningSettings, ReferenceGains or None)``: the reference and the intervals."""
    zn_gains = zn_ki = reference = None
    pid = args.controller == 'pid'
    paper = traits(task.robot).reference_preset is not None  # The paper's presets apply.
    if constraint is not None and not paper and args.kp is None:
        results = lenient_zn(task, args)
        reference = reference_of(task, args, constraint, results)
        zn_gains = (reference.kp, reference.kd)
        if pid:  # A PD start (Ki = 0, feasible), Ki searched around our ZN-PID Ki.
            zn_ki = tuple(zn_pid_gains(results[j])[1] if results[j] is not None
                          else reference.kp[i] for i, j in enumerate(task.joints))
            settings = settings_from_args(args, zn_gains=zn_gains, task=task, zn_ki=zn_ki,
                                          constraint=constraint)
            if integral_from_args(args, task) is None:
                settings = replace(settings, initial_ki=(0.0,) * len(task.joints))
            return settings, reference
    elif (pid or not paper) and (args.kp is None or args.bounds != 'fixed'):
        # A URDF robot's (and PID's) initial gains and intervals: our own ZN experiment.
        results = run_zn(task, args)
        zn_gains = zn_gains_of(results, task.joints)
        if pid:
            table = [zn_pid_gains(results[j]) for j in task.joints]
            zn_gains = (tuple(g[0] for g in table), tuple(g[2] for g in table))
            zn_ki = tuple(g[1] for g in table)
    settings = settings_from_args(args, zn_gains=zn_gains, task=task, zn_ki=zn_ki,
                                  constraint=constraint)
    return settings, reference


def run_sweeps(args, task, settings, constraint, reference, report, jobs):
    """Tune up to ``--sweeps`` times until the final check passes; return the summary."""
    first = gain_set(settings, settings.initial_kp, settings.initial_kd, settings.initial_ki)
    sweeps = DEFAULT_SWEEPS if args.sweeps is None else args.sweeps
    for sweep in range(1, sweeps + 1):
        try:
            tuning = tune_inprocess(task, settings, callback=report, jobs=jobs,
                                    constraint=constraint)
        except ValueError as exc:  # The reference rollout of the initial gains diverged.
            raise UsageError(f'argument --kp: {exc}; expected initial gains (--kp/--kd, '
                             '--gains) that complete the task') from None
        check = tuning_check(task, tuning, constraint, first)
        if check['status'] == 'passed' or sweep == sweeps:
            break
        if not args.json and not args.quiet:
            print(f'sweep {sweep}: the final check failed ({"; ".join(check["reasons"])}); '
                  f'sweep {sweep + 1} starts from these gains', flush=True)
        settings = next_sweep(settings, tuning)
    return final_fields(tuning.summary(), check, task, reference, sweep)
