"""
``mjopd bench core``: speed of the in-process backend.

Measures, in one run, the wall time of one rollout of a robot's default task
(median of many, after the one-off numba compilation) and of the whole paper
GA in-process (M = 20, N = 15 for every joint), and prints them beside the
goals (paper arm: <= 5 ms and <= 5 s; UR5e: <= 25 ms and <= 60 s; Panda
rollout <= 30 ms). A URDF robot's GA starts from our ZN gains and searches the
ZN intervals, as ``mjopd tune --robot NAME`` does (the ZN experiment is not timed).
``--ga-runs 0`` leaves the GA out. The margins of one set of gains (docs/design.md
section 10: every joint over the task's 21 configurations and payloads, on the robot's
hardware profile, as ``mjopd margins`` computes them) are timed too: median of
``--margins-runs``, goal <= 1 s for a 7-joint arm.
"""

import dataclasses
import json
import os
import statistics
import time

from mjopd_ros.core import ziegler_nichols
from mjopd_ros.core.bounds import zn_bounds, zn_gains_of
from mjopd_ros.core.joint_margins import task_margins
from mjopd_ros.core.paper import traits
from mjopd_ros.core.rollout import for_robot, simulate
from mjopd_ros.core.tuning import tune_inprocess, TuningSettings
from mjopd_ros.robots.catalog import SHIPPED
from mjopd_ros.robots.models import PAPER, robot_model
from mjopd_ros.robots.profiles import robot_profile

GOALS = {'paper_2dof': (5.0, 5.0), 'ur5e': (25.0, 60.0), 'panda': (30.0, None)}
"""Goals per shipped robot: (rollout ms, GA s); None where no goal is set."""
MARGINS_GOAL_MS = 1000.0
"""Goal of the margins of one set of gains (7 joints), ms."""


def time_margins(task, kp, kd, runs):
    """
    Return the median wall time (ms) of the margins of ``(kp, kd)`` over ``runs`` runs.

    On the robot's hardware profile (its control period and sensing): the analysis of
    ``mjopd margins`` (:func:`~mjopd_ros.core.joint_margins.task_margins`, its mass
    matrices included).
    """
    profile = robot_profile(task.robot.name)
    task = dataclasses.replace(task, control_period=profile.control_period,
                               sensing=profile.sensing)
    times = []
    for _ in range(runs):
        start = time.perf_counter()
        task_margins(task, kp, kd)
        times.append(time.perf_counter() - start)
    return statistics.median(times) * 1e3


def tuning_settings(task):
    """Return the GA settings of the benchmark: the paper's on its arm, else ZN-based."""
    if traits(task.robot).reference_preset is not None:
        return TuningSettings()
    results = {name: ziegler_nichols.run(task, j, simulate)
               for j, name in enumerate(task.joints)}
    kp, kd = zn_gains_of(results, task.joints)
    return TuningSettings(joints=task.joints, initial_kp=kp, initial_kd=kd,
                          bounds=zn_bounds(kp, kd, joints=task.joints))


def _robot(parser, args):
    """Return the robot of ``--robot`` / ``--urdf`` (one line and exit 2 if it is bad)."""
    if args.urdf is None:
        return robot_model(args.robot)
    try:
        with open(args.urdf, encoding='utf-8') as f:
            text = f.read()
    except (OSError, UnicodeDecodeError) as exc:
        parser.error(f'argument --urdf: cannot read {args.urdf} '
                     f'({getattr(exc, "strerror", None) or exc}); expected a URDF file')
    try:
        return robot_model(urdf=text, urdf_name=os.path.splitext(os.path.basename(args.urdf))[0])
    except ValueError as exc:
        parser.error(f'argument --urdf: {exc}')


def _goal(value, unit):
    return f' (goal <= {value:g} {unit})' if value is not None else ''


def bench_main(argv=None):
    """Run the benchmark; return the exit status."""
    from mjopd_ros.cli.args import ArgumentParser, choice, integer
    parser = ArgumentParser(prog='mjopd bench core', description=__doc__.split('\n\n')[0])
    parser.add_argument('--rollouts', type=integer(1, 100_000), default=200, metavar='N',
                        help='rollouts to time (1 to 100000), default 200')
    parser.add_argument('--ga-runs', type=integer(0, 100), default=3, metavar='N',
                        help='full GA runs to time (0 to 100; 0 leaves the GA out), default 3')
    parser.add_argument('--margins-runs', type=integer(1, 1000), default=20, metavar='N',
                        help='margins computations to time (1 to 1000), default 20')
    robot = parser.add_mutually_exclusive_group()
    robot.add_argument('--robot', type=choice('robot', SHIPPED), default=PAPER,
                       metavar='NAME', help=f'a shipped robot ({", ".join(SHIPPED)}), '
                                            f'default {PAPER}')
    robot.add_argument('--urdf', default=None, metavar='FILE',
                       help='instead of --robot: a serial arm as a URDF file')
    parser.add_argument('--json', action='store_true',
                        help='print {"robot", "joints", "rollout_ms", "ga_s", '
                             '"ga_evaluations", "margins_ms"} (ga_s, ga_evaluations null '
                             'with --ga-runs 0)')
    args = parser.parse_args(argv)
    task = for_robot(_robot(parser, args))
    kp, kd = ziegler_nichols.holding_gains(task)
    start = time.perf_counter()
    simulate(task, kp, kd)
    compile_s = time.perf_counter() - start
    times = []
    for _ in range(args.rollouts):
        start = time.perf_counter()
        simulate(task, kp, kd)
        times.append(time.perf_counter() - start)
    rollout_ms = statistics.median(times) * 1e3
    margins_ms = time_margins(task, kp, kd, args.margins_runs)
    ga_s, tuning = _time_ga(task, args.ga_runs)
    if args.json:
        print(json.dumps({'robot': task.robot.name, 'joints': list(task.joints),
                          'rollout_ms': rollout_ms, 'ga_s': ga_s,
                          'ga_evaluations': None if tuning is None else tuning.evaluations,
                          'margins_ms': margins_ms}))
        return 0
    rollout_goal, ga_goal = GOALS.get(task.robot.name, (None, None))
    n = len(task.joints)
    print(f'first call (numba compile or cache load): {compile_s:.3f} s')
    print(f'in-process rollout, {task.robot.name} default task: {rollout_ms:.3f} ms median of '
          f'{args.rollouts}{_goal(rollout_goal, "ms")}')
    if tuning is not None:
        print(f'in-process paper GA ({n} joints x 20 x 15, {tuning.evaluations} evaluations): '
              f'{ga_s:.3f} s median of {args.ga_runs}{_goal(ga_goal, "s")}')
    print(f'margins of one set of gains ({n} joints, on its hardware profile): '
          f'{margins_ms:.1f} ms median of {args.margins_runs}{_goal(MARGINS_GOAL_MS, "ms")}')
    return 0


def _time_ga(task, runs):
    """Return ``(median s, last TuningResult)`` of ``runs`` GA runs (None, None for 0)."""
    if runs == 0:
        return None, None
    settings = tuning_settings(task)
    ga_times = []
    for _ in range(runs):
        start = time.perf_counter()
        tuning = tune_inprocess(task, settings)
        ga_times.append(time.perf_counter() - start)
    return statistics.median(ga_times), tuning
