"""
``mjopd bench core``: speed of the in-process backend.

Measures, in one run, the wall time of one rollout of the default task
(median of many, after the one-off numba compilation) and of the whole paper
GA in-process (2 joints x 20 x 15), and prints them beside the goals
(<= 5 ms and <= 5 s).
"""

import statistics
import time

from mjopd_ros.core.gains import preset
from mjopd_ros.core.rollout import simulate, Task
from mjopd_ros.core.tuning import tune_inprocess


def bench_main(argv=None):
    """Run the benchmark; return the exit status."""
    from mjopd_ros.cli.args import ArgumentParser, integer
    parser = ArgumentParser(prog='mjopd bench core', description=__doc__.split('\n\n')[0])
    parser.add_argument('--rollouts', type=integer(1, 100_000), default=200, metavar='N',
                        help='rollouts to time (1 to 100000), default 200')
    parser.add_argument('--ga-runs', type=integer(1, 100), default=3, metavar='N',
                        help='full GA runs to time (1 to 100), default 3')
    args = parser.parse_args(argv)
    task = Task()
    kp, kd = preset('zn-pd-paper')
    start = time.perf_counter()
    simulate(task, kp, kd)
    compile_s = time.perf_counter() - start
    times = []
    for _ in range(args.rollouts):
        start = time.perf_counter()
        simulate(task, kp, kd)
        times.append(time.perf_counter() - start)
    rollout_ms = statistics.median(times) * 1e3
    ga_times = []
    for _ in range(args.ga_runs):
        start = time.perf_counter()
        tuning = tune_inprocess(task)
        ga_times.append(time.perf_counter() - start)
    ga_s = statistics.median(ga_times)
    print(f'first call (numba compile or cache load): {compile_s:.3f} s')
    print(f'in-process rollout, default task: {rollout_ms:.3f} ms median of {args.rollouts} '
          f'(goal <= 5 ms)')
    print(f'in-process paper GA (2 joints x 20 x 15, {tuning.evaluations} evaluations): '
          f'{ga_s:.3f} s median of {args.ga_runs} (goal <= 5 s)')
    return 0
