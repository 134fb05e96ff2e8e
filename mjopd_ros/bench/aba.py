"""
Benchmark of the compiled articulated-body algorithm (:func:`mjopd_ros.core.chain.aba`).

``python -m mjopd_ros.bench.aba`` prints JSON: per shipped robot the time of one call
from compiled code (the median of several runs of 32,000 calls, the count of one 2 s
rollout at 1 ms with 4 RK4 substeps), and of one ``pinocchio.aba`` call from Python.
"""

import json
import time

from mjopd_ros.core.chain import aba, make_work
from mjopd_ros.robots.catalog import load_robot, SHIPPED
from numba import njit
import numpy as np

CALLS = 32000


@njit(cache=True)
def _loop(arrays, q, v, tau, qdd, work, calls):
    total = 0.0
    for k in range(calls):
        q[0] = 1e-6 * k
        aba(arrays, q, v, tau, qdd, work)
        total += qdd[0]
    return total


def measure(name, repeats=7):
    """Return ``{robot, joints, aba_us, pinocchio_python_us}`` for one shipped robot."""
    import pinocchio

    robot = load_robot(name)
    n = robot.n_joints
    rng = np.random.default_rng(0)
    q = np.array(robot.default_start, dtype=float)
    v = rng.normal(0.0, 1.0, n)
    tau = rng.normal(0.0, 1.0, n)
    qdd = np.empty(n)
    work = make_work(n)
    _loop(robot.arrays, q, v, tau, qdd, work, 10)
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        _loop(robot.arrays, q, v, tau, qdd, work, CALLS)
        times.append((time.perf_counter() - start) / CALLS)
    model = pinocchio.buildModelFromXML(robot.urdf)
    data = model.createData()
    pq = np.array([x for joint, angle in zip(model.joints[1:], q) for x in (
        (np.cos(angle), np.sin(angle)) if joint.nq == 2 else (angle,))])
    start = time.perf_counter()
    for _ in range(2000):
        pinocchio.aba(model, data, pq, v, tau)
    python_us = (time.perf_counter() - start) / 2000 * 1e6
    return {'robot': name, 'joints': n, 'aba_us': round(float(np.median(times)) * 1e6, 4),
            'aba_us_min': round(min(times) * 1e6, 4),
            'rollout_aba_ms': round(float(np.median(times)) * CALLS * 1e3, 2),
            'pinocchio_python_us': round(python_us, 3)}


def main():
    """Print the benchmark of every shipped robot as JSON."""
    print(json.dumps([measure(name) for name in SHIPPED], indent=2))


if __name__ == '__main__':
    main()
