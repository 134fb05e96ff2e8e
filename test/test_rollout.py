"""
Unit tests of :mod:`mjopd_ros.core.rollout` against docs/design.md section 3.

The compiled rollout is compared with an independent pure-numpy reference
written here from the design: ``tau_k = sat(Kp (q_des,k - q_k) + Kd (qd_des,k -
qd_k))`` held over ``[t_k, t_k+1)`` and ``substeps`` classical RK4 steps of
:func:`paper_oracle.forward_dynamics` (the closed form, ``numpy.linalg.solve``); the
desired points are checked against the closed-form rest-to-rest MJ profile.

With the paper's MJ-OPD gains the elbow loop is unstable in the linear range
at 1 ms (``1 - Kd dt / M22`` is about -3.2) and chatters between the 15 N m
limits, so any two implementations that round differently part after about
0.15 s. That rollout is therefore compared sample by sample over its first
0.1 s, and over the full horizon one hold interval at a time from the
compiled states.
"""

from dataclasses import replace
import math

from mjopd_ros.core import rollout
from mjopd_ros.core.chain_rollout import chain_diverged
from mjopd_ros.core.gains import preset
from mjopd_ros.core.metrics import metrics
from mjopd_ros.core.objective import Objective
from mjopd_ros.robots.models import paper_robot, paper_task
import numpy as np
import paper_oracle as robot
from paper_oracle import chain_hold, oracle_of
import pytest
from scipy.integrate import solve_ivp

ZN = preset('zn-pd-paper')
MJ = preset('mj-opd-paper')
WORST = ((1e4, 1e4), (1e3, 1e3))
REF_TOL = 1e-9


@pytest.fixture(scope='module')
def task():
    """Return the paper's default task."""
    return paper_task()


def _desired(n, dt, start, goal, duration):
    """Return the rest-to-rest MJ position and velocity (closed form) for n samples."""
    t = np.arange(n) * dt
    s = np.minimum(t / duration, 1.0)[:, None]
    dq = np.asarray(goal) - np.asarray(start)
    q = np.asarray(start) + dq * (10 * s ** 3 - 15 * s ** 4 + 6 * s ** 5)
    qd = dq / duration * (30 * s ** 2 - 60 * s ** 3 + 30 * s ** 4)
    return q, qd


def _rk4_hold(model, q, v, tau, period, substeps):
    """Integrate one hold interval with classical RK4 on numpy arrays (any batch shape)."""
    model = oracle_of(model) if hasattr(model, 'arrays') else model
    h = period / substeps
    for _ in range(substeps):
        v1 = v
        a1 = robot.forward_dynamics(model, q, v1, tau)
        v2 = v + 0.5 * h * a1
        a2 = robot.forward_dynamics(model, q + 0.5 * h * v1, v2, tau)
        v3 = v + 0.5 * h * a2
        a3 = robot.forward_dynamics(model, q + 0.5 * h * v2, v3, tau)
        v4 = v + h * a3
        a4 = robot.forward_dynamics(model, q + h * v3, v4, tau)
        q = q + h / 6 * (v1 + 2 * v2 + 2 * v3 + v4)
        v = v + h / 6 * (a1 + 2 * a2 + 2 * a3 + a4)
    return q, v


def _reference_rollout(task, kp, kd, n=None):
    """
    Return (q, qd, tau) of the first n samples of a rollout, pure numpy from the design.

    The desired points are the task's MJ samples (checked against the closed form in
    the tests); a roundoff-level difference there would also part the MJ-OPD rollouts.
    """
    model = task.robot
    dt = task.control_period
    n_all = int(round(task.duration / dt)) + 1
    n = n_all if n is None else n
    q_des, qd_des = task.trajectory.position, task.trajectory.velocity
    limits = np.asarray(model.torque_limits)
    kp, kd = np.asarray(kp, float), np.asarray(kd, float)
    q, v = task.x0[:2].copy(), task.x0[2:].copy()
    qs, vs, taus = [], [], []
    for k in range(n):
        qs.append(q)
        vs.append(v)
        tau = np.clip(kp * (q_des[k] - q) + kd * (qd_des[k] - v), -limits, limits)
        taus.append(tau)
        if k + 1 < n_all:
            q, v = _rk4_hold(model, q, v, tau, dt, task.substeps)
    return np.array(qs), np.array(vs), np.array(taus)


def test_rk4_error_has_order_four():
    """Check halving the RK4 step divides the hold-interval error by about 16."""
    arm = paper_robot()
    model = oracle_of(arm)
    x0 = (0.4, -0.3, 1.0, -2.0)
    tau = (20.0, 3.0)
    period = 0.05

    def rhs(_, x):
        return np.concatenate([x[2:], robot.forward_dynamics(model, x[:2], x[2:], tau)])

    def hold(n):
        return np.concatenate(chain_hold(arm, x0[:2], x0[2:], tau, period, n))

    exact = solve_ivp(rhs, (0.0, period), x0, method='DOP853', rtol=1e-13,
                      atol=1e-14).y[:, -1]
    errors = [np.max(np.abs(hold(n) - exact)) for n in (1, 2, 4, 8)]
    ratios = [errors[i] / errors[i + 1] for i in range(3)]
    assert all(12.0 <= r <= 20.0 for r in ratios), ratios
    np.testing.assert_allclose(hold(512), exact, rtol=0, atol=1e-12)


def test_hold_interval_equals_numpy_rk4():
    """Check the compiled hold interval equals the numpy RK4 reference for several substeps."""
    arm = paper_robot('both')
    assert arm.coulomb == (7.17, 1.734)
    q, v = np.array([0.3, 1.1]), np.array([-0.5, 2.5])
    tau = np.array([-40.0, 7.0])
    for substeps in (1, 3, 16):
        want_q, want_v = _rk4_hold(arm, q, v, tau, 0.002, substeps)
        got = chain_hold(arm, q, v, tau, 0.002, substeps)
        np.testing.assert_allclose(np.concatenate(got), np.concatenate([want_q, want_v]),
                                   rtol=1e-12, atol=1e-12)


def test_zn_rollout_equals_reference(task):
    """Check the compiled rollout with the paper's ZN-PD gains equals the reference to 1e-9."""
    record = rollout.simulate(task, *ZN)
    assert record.status == rollout.COMPLETED and record.ok and not record.diverged
    assert record.q.shape == (2001, 2) and record.n_planned == 2001
    q, qd, tau = _reference_rollout(task, *ZN)
    np.testing.assert_allclose(record.q, q, rtol=0, atol=REF_TOL)
    np.testing.assert_allclose(record.qd, qd, rtol=0, atol=REF_TOL)
    np.testing.assert_allclose(record.tau, tau, rtol=0, atol=REF_TOL)
    np.testing.assert_allclose(record.q_des, _desired(2001, 0.001, task.start, task.goal,
                                                      2.0)[0], rtol=0, atol=1e-12)


def test_mj_opd_rollout_equals_reference_first_100ms(task):
    """Check the rollout with the paper's MJ-OPD gains equals the reference over 0.1 s."""
    record = rollout.simulate(task, *MJ)
    assert record.status == rollout.COMPLETED
    q, qd, tau = _reference_rollout(task, *MJ, n=101)
    np.testing.assert_allclose(record.q[:101], q, rtol=0, atol=REF_TOL)
    np.testing.assert_allclose(record.qd[:101], qd, rtol=0, atol=REF_TOL)
    np.testing.assert_allclose(record.tau[:101], tau, rtol=0, atol=REF_TOL)


@pytest.mark.parametrize('gains', [ZN, MJ], ids=['zn-pd', 'mj-opd'])
def test_each_hold_interval_is_zero_order_hold_rk4(task, gains):
    """Check every recorded step: tau_k from the state at t_k, held over one RK4 interval."""
    kp, kd = np.asarray(gains[0]), np.asarray(gains[1])
    record = rollout.simulate(task, kp, kd)
    limits = np.asarray(task.robot.torque_limits)
    tau = np.clip(kp * (record.q_des - record.q) + kd * (record.qd_des - record.qd),
                  -limits, limits)
    np.testing.assert_allclose(record.tau, tau, rtol=0, atol=1e-12)
    q_next, v_next = _rk4_hold(task.robot, record.q[:-1], record.qd[:-1], record.tau[:-1],
                               task.control_period, task.substeps)
    np.testing.assert_allclose(record.q[1:], q_next, rtol=0, atol=1e-12)
    np.testing.assert_allclose(record.qd[1:], v_next, rtol=0, atol=1e-11)
    # The check has power: re-evaluating the PD law at every substep would differ.
    h = task.control_period / task.substeps
    q, v = record.q[:-1], record.qd[:-1]
    for _ in range(task.substeps):
        live = np.clip(kp * (record.q_des[:-1] - q) + kd * (record.qd_des[:-1] - v),
                       -limits, limits)
        q, v = _rk4_hold(task.robot, q, v, live, h, 1)
    assert np.max(np.abs(v - record.qd[1:])) > 1e-6


def test_tau_n_recorded(task):
    """Check tau_N is computed from the last state and recorded (N + 1 torques)."""
    kp, kd = np.asarray(ZN[0]), np.asarray(ZN[1])
    record = rollout.simulate(task, kp, kd)
    assert record.tau.shape == (2001, 2) and record.t[-1] == pytest.approx(2.0)
    want = kp * (record.q_des[-1] - record.q[-1]) + kd * (record.qd_des[-1] - record.qd[-1])
    np.testing.assert_allclose(record.tau[-1], want, rtol=1e-12, atol=1e-12)
    assert np.all(np.abs(record.tau[-1]) > 1e-6)


def test_recorded_torque_is_saturated(task):
    """Check |tau| <= limits with the MJ-OPD gains, which push the elbow past 15 N m."""
    kp, kd = np.asarray(MJ[0]), np.asarray(MJ[1])
    record = rollout.simulate(task, kp, kd)
    assert np.all(np.abs(record.tau) <= np.array([150.0, 15.0]))
    raw = kp * (record.q_des - record.q) + kd * (record.qd_des - record.qd)
    clipped = np.abs(raw[:, 1]) > 15.0
    assert clipped.sum() > 100
    np.testing.assert_array_equal(np.abs(record.tau[clipped, 1]), 15.0)
    np.testing.assert_array_equal(np.sign(record.tau[clipped, 1]), np.sign(raw[clipped, 1]))


def test_plant_limits_apply_to_both_joints():
    """Check lower torque limits in the model clip the recorded torque of both joints."""
    task = rollout.Task(robot=replace(paper_robot(), torque_limits=(5.0, 0.5)))
    record = rollout.simulate(task, *ZN)
    np.testing.assert_array_equal(np.max(np.abs(record.tau), axis=0), [5.0, 0.5])
    q, qd, tau = _reference_rollout(task, *ZN, n=300)
    np.testing.assert_allclose(record.qd[:300], qd, rtol=0, atol=REF_TOL)


def test_worst_gains_diverge_without_limits():
    """Check Kp = 1e4, Kd = 1e3 without torque limits ends early as diverged, cost inf."""
    model = replace(paper_robot(), torque_limits=(1e9, 1e9))
    task = rollout.Task(robot=model)
    record = rollout.simulate(task, *WORST)
    assert record.status == 'diverged' and record.diverged and not record.ok
    k = record.q.shape[0]
    assert 2 <= k < 2001 and record.n_planned == 2001
    assert record.t.shape == (k,) and record.tau.shape == (k, 2)
    assert record.q_des.shape == (k, 2)
    # Every recorded sample is finite and within the velocity limit ...
    assert np.all(np.isfinite(record.q)) and np.all(np.isfinite(record.qd))
    assert np.all(np.abs(record.qd) <= 100.0)
    # ... and the next one, from the last state and torque, is not.
    nxt = chain_hold(task.robot, record.q[-1], record.qd[-1], record.tau[-1],
                     task.control_period, task.substeps)
    assert chain_diverged(*nxt)
    reference = rollout.simulate(task, *ZN)
    objective = Objective.from_reference_record(reference)
    for joint in (0, 1):
        evaluation = objective.evaluate(record, joint)
        assert evaluation.cost == math.inf and evaluation.status == 'diverged'
    assert set(metrics(record)) == {'joint1', 'joint2'}


def test_is_diverged_thresholds():
    """Check divergence on non-finite states and |qd| > 100 rad/s only."""
    def diverged(q1, q2, v1, v2):
        return chain_diverged(np.array([q1, q2]), np.array([v1, v2]))

    assert not diverged(1.0, -1.0, 100.0, -100.0)
    assert diverged(0.0, 0.0, 100.000001, 0.0)
    assert diverged(0.0, 0.0, 0.0, -100.000001)
    assert diverged(float('nan'), 0.0, 0.0, 0.0)
    assert diverged(0.0, float('inf'), 0.0, 0.0)
    assert diverged(0.0, 0.0, float('nan'), 0.0)
    assert not diverged(1e6, -1e6, 0.0, 0.0)


def test_initial_positions_and_repeatability():
    """Check the plant starts at initial_positions at rest and rollouts are repeatable."""
    task = paper_task(initial_positions=(0.1, -0.05))
    np.testing.assert_array_equal(task.x0, [0.1, -0.05, 0.0, 0.0])
    first = rollout.simulate(task, *ZN)
    second = rollout.simulate(task, *ZN)
    np.testing.assert_array_equal(first.q[0], [0.1, -0.05])
    np.testing.assert_array_equal(first.qd[0], [0.0, 0.0])
    np.testing.assert_array_equal(first.q, second.q)
    np.testing.assert_array_equal(first.tau, second.tau)
    q, qd, tau = _reference_rollout(task, *ZN, n=200)
    np.testing.assert_allclose(first.tau[:200], tau, rtol=0, atol=REF_TOL)


def test_simulate_many_equals_simulate(task):
    """Check simulate_many returns the records of simulate, in order."""
    records = rollout.simulate_many(task, [ZN[0], MJ[0]], [ZN[1], MJ[1]])
    assert len(records) == 2
    for record, gains in zip(records, (ZN, MJ)):
        np.testing.assert_array_equal(record.q, rollout.simulate(task, *gains).q)


def test_from_arrays_truncates_trajectory(task):
    """Check from_arrays uses the first K desired samples and keeps status and reason."""
    traj = task.trajectory
    q = np.zeros((5, 2))
    record = rollout.RolloutRecord.from_arrays(traj, q, q, q, status=rollout.FAILED,
                                               reason='timeout')
    assert record.t.shape == (5,) and record.q_des.shape == (5, 2)
    np.testing.assert_array_equal(record.jerk_des, traj.jerk[:5])
    assert record.n_planned == 2001 and record.dt == 0.001
    assert record.status == 'failed' and record.reason == 'timeout'
    assert not record.ok and not record.diverged


@pytest.mark.parametrize('kwargs, match', [
    ({'substeps': 0}, r'substeps must be a positive integer, got 0'),
    ({'substeps': True}, r'substeps must be a positive integer, got True'),
    ({'substeps': 2.0}, r'substeps must be a positive integer, got 2\.0'),
    ({'start': (0.0, 0.0, 0.0)}, r'start and goal need 2 values, got 3 and 2'),
    ({'initial_positions': (0.0,)}, r'initial_positions needs 2 values, got 1'),
    ({'duration': 0.0}, r'duration must be positive, got 0\.0'),
    ({'control_period': -0.001}, r'control period must be positive, got -0\.001'),
])
def test_task_rejects_bad_settings(kwargs, match):
    """Check Task raises ValueError naming the bad setting."""
    with pytest.raises(ValueError, match=match):
        paper_task(**kwargs)


@pytest.mark.parametrize('kp, kd, match', [
    ((1.0, 2.0, 3.0), (1.0, 1.0), r'kp needs 2 values \(joint1, joint2\), got 3'),
    ((1.0, 2.0), (1.0,), r'kd needs 2 values \(joint1, joint2\), got 1'),
    ((1.0, -2.0), (1.0, 1.0), r'kp must be finite and >= 0, got \[1\.0, -2\.0\]'),
    ((1.0, 2.0), (float('nan'), 1.0), r'kd must be finite and >= 0, got \[nan, 1\.0\]'),
])
def test_simulate_rejects_bad_gains(task, kp, kd, match):
    """Check simulate raises ValueError for gain vectors of the wrong size or sign."""
    with pytest.raises(ValueError, match=match):
        rollout.simulate(task, kp, kd)
