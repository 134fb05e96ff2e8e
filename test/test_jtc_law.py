"""
Our controller against joint_trajectory_controller's own effort law (issue 20, item 4).

The law is written here from ros2_controllers and control_toolbox, branch jazzy, as a
separate small function (:func:`jtc_effort`), and applied to the samples of recorded
in-process rollouts: sample by sample, its command before saturation, saturated with the
plant's limits, is the torque our controller recorded. Then the integral of docs/design.md
section 9 on constructed errors (a constant set point the arm sags from, both clamps),
and ``i = 0`` giving today's PD records byte for byte.
"""

import math

from mjopd_ros.core.rollout import for_robot, simulate
from mjopd_ros.core.ziegler_nichols import holding_gains
from mjopd_ros.robots.models import paper_task, robot_model
import numpy as np
import pytest


class JtcPid:
    """
    control_toolbox's ``Pid`` as joint_trajectory_controller (jazzy) configures it.

    Sources (branch jazzy): ros2_controllers
    ``joint_trajectory_controller/src/joint_trajectory_controller.cpp``
    (``update()``: ``tmp_command_ = command_next_.velocities * ff_velocity_scale_ +
    pids_[i]->compute_command(state_error_.positions, state_error_.velocities, period)``,
    the effort feed-forward of the trajectory point added when it has one; ``update_pids()``:
    ``Pid(p, i, d, u_clamp_max, u_clamp_min, AntiWindupStrategy{i_max = i_clamp_max,
    i_min = i_clamp_min, error_deadband, type = antiwindup_strategy})``;
    ``compute_error_for_joint()``: error = desired - current for position and velocity)
    and ``joint_trajectory_controller/src/joint_trajectory_controller_parameters.yaml``
    (``gains.__map_joints``: p, i, d 0; i_clamp_max/min +-inf; u_clamp_max/min +-inf;
    ff_velocity_scale 0; error_deadband 0; antiwindup_strategy ``legacy``, read only);
    control_toolbox ``control_toolbox/src/pid.cpp`` (``Pid::compute_command(error,
    error_dot, dt)``) and ``control_toolbox/include/control_toolbox/pid.hpp``
    (``AntiWindupStrategy``: ``legacy_antiwindup`` false by default; ``is_zero``).
    """

    def __init__(self, p, i, d, i_clamp_max, i_clamp_min, error_deadband=0.0):
        self.p, self.i, self.d = p, i, d
        self.i_max, self.i_min = i_clamp_max, i_clamp_min
        self.deadband = error_deadband
        self.i_term = 0.0  # Pid::reset()
        self.cmd = 0.0

    def compute_command(self, error, error_dot, dt):
        """Return the command of one ``Pid::compute_command`` call (e, e_dot, dt in s)."""
        if abs(dt) <= np.finfo(float).eps:  # is_zero(dt_s): don't update anything
            return self.cmd
        p_term = self.p * error
        d_term = self.d * error_dot
        in_deadband = abs(error) <= self.deadband
        if not in_deadband:  # LEGACY with legacy_antiwindup false: integrate, clamp below
            self.i_term += self.i * dt * error
        cmd_unsat = p_term + min(max(self.i_term, self.i_min), self.i_max) + d_term
        self.cmd = cmd_unsat  # u_clamp_max/min +-inf: no output clamp
        self.i_term = min(max(self.i_term, self.i_min), self.i_max)
        return self.cmd


def jtc_effort(pids, position_error, velocity_error, dt, v_des_next=None,
               ff_velocity_scale=0.0):
    """
    Return the effort command of every joint: ``ff_velocity_scale * v_des + PID(e, e_dot)``.

    ``v_des_next`` is the next point's velocity (``command_next_``); with
    ``ff_velocity_scale`` 0, as exported, that term is 0.
    """
    v = np.zeros(len(pids)) if v_des_next is None else v_des_next
    return np.array([v[j] * ff_velocity_scale + pid.compute_command(
        position_error[j], velocity_error[j], dt) for j, pid in enumerate(pids)])


def jtc_commands(record, kp, kd, ki=None, i_clamp_min=None, i_clamp_max=None, limits=None):
    """Return the JTC law's unsaturated commands on a record's q, qd, q_des, qd_des."""
    n = record.q.shape[1]
    ki = np.zeros(n) if ki is None else ki
    high = np.asarray(limits, dtype=float) if i_clamp_max is None else i_clamp_max
    low = -np.asarray(limits, dtype=float) if i_clamp_min is None else i_clamp_min
    pids = [JtcPid(kp[j], ki[j], kd[j], high[j], low[j]) for j in range(n)]
    return np.array([jtc_effort(pids, record.q_des[k] - record.q[k],
                                record.qd_des[k] - record.qd[k], record.dt)
                     for k in range(record.q.shape[0])])


def _check_same(record, commands, limits, exact):
    limits = np.asarray(limits, dtype=float)
    assert record.status == 'completed'
    saturated = np.clip(commands, -limits, limits)
    inside = np.abs(commands) < limits
    assert inside.mean() > 0.5  # Most samples test the law itself, not the saturation.
    if exact:
        np.testing.assert_array_equal(saturated, record.tau)
    else:
        # control_toolbox multiplies i * dt * e, ours Ki * e * dt: the last bit may differ.
        np.testing.assert_allclose(saturated, record.tau, rtol=1e-12, atol=1e-9)


def test_the_paper_arms_pd_is_the_jtc_law_sample_by_sample():
    task = paper_task()
    kp, kd = (5611.43, 1495.46), (969.85, 424.93)
    record = simulate(task, kp, kd)
    commands = jtc_commands(record, kp, kd, limits=task.robot.torque_limits)
    _check_same(record, commands, task.robot.torque_limits, exact=True)


@pytest.mark.parametrize('robot', ['paper', 'ur5e'])
def test_pid_is_the_jtc_law_sample_by_sample(robot):
    if robot == 'paper':
        task = paper_task()
        kp, kd = np.array([5611.43, 1495.46]), np.array([969.85, 424.93])
        ki = np.array([20000.0, 4000.0])
        low, high = np.array([-20.0, -1.0]), np.array([25.0, 2.0])
    else:
        task = for_robot(robot_model('ur5e'))
        kp, kd = (np.array(g) for g in holding_gains(task))  # 10 Hz, critically damped
        ki = 5.0 * kp
        low, high = -0.2 * np.asarray(task.robot.torque_limits), \
            0.3 * np.asarray(task.robot.torque_limits)
    record = simulate(task, kp, kd, ki, low, high)
    commands = jtc_commands(record, kp, kd, ki, low, high)
    _check_same(record, commands, task.robot.torque_limits, exact=False)
    # The integral did something: the PD law alone is not the record.
    pd = jtc_commands(record, kp, kd, limits=task.robot.torque_limits)
    assert np.max(np.abs(np.clip(pd, -np.asarray(task.robot.torque_limits),
                                 task.robot.torque_limits) - record.tau)) > 1e-3


# -- the integral on constructed errors ---------------------------------------------------------
def _integral_formula(errors, ki, dt, low, high):
    """Return docs/design.md section 9's I_k = clip(I_{k-1} + Ki e_k dt, min, max), I_{-1} = 0."""
    out = np.empty_like(errors)
    state = np.zeros(errors.shape[1])
    for k, e in enumerate(errors):
        state = np.minimum(np.maximum(state + ki * e * dt, low), high)
        out[k] = state
    return out


@pytest.mark.parametrize('sign, clamp', [(1.0, 'max'), (-1.0, 'min')])
def test_integral_accumulates_and_stops_at_each_clamp(sign, clamp):
    """A constant set point the arm sags from under gravity: e keeps one sign."""
    point = (sign * math.pi / 4, sign * math.pi / 8)
    task = paper_task(start=point, goal=point)
    kp, kd = np.array([1000.0, 100.0]), np.array([50.0, 5.0])
    ki = np.array([500.0, 100.0])
    low, high = np.array([-3.0, -0.4]), np.array([3.0, 0.4])
    record = simulate(task, kp, kd, ki, low, high)
    assert record.status == 'completed'
    np.testing.assert_array_equal(record.q_des, np.tile(point, (record.q.shape[0], 1)))
    e = record.q_des - record.q
    ed = record.qd_des - record.qd
    assert np.all(sign * e[-1] > 0)  # Gravity pulls the arm towards q = 0.
    formula = _integral_formula(e, ki, record.dt, low, high)
    recovered = record.tau - kp * e - kd * ed  # tau = Kp e + I + Kd ed, never saturated here
    assert np.all(np.abs(record.tau) < task.robot.torque_limits)
    np.testing.assert_allclose(recovered, formula, rtol=0, atol=1e-9)
    assert formula[0].tolist() == [0.0, 0.0]  # I_0 = clip(Ki e_0 dt): e_0 = 0 at rest.
    bound = high if clamp == 'max' else low
    for j in range(2):
        hit = np.flatnonzero(formula[:, j] == bound[j])
        assert hit.size and hit[0] > 10  # It accumulated first, then reached the clamp ...
        assert np.all(formula[hit[0]:, j] == bound[j])  # ... and stays there.
        before = hit[0] - 1
        np.testing.assert_allclose(formula[before, j], np.sum(ki[j] * e[:before + 1, j]
                                                              * record.dt), rtol=1e-9)
    # The JTC's Pid gives the same integral (and so the same commands).
    commands = jtc_commands(record, kp, kd, ki, low, high)
    np.testing.assert_allclose(commands, record.tau, rtol=1e-12, atol=1e-9)


def test_jtc_pid_clamps_on_a_constructed_error_sequence():
    pid = JtcPid(p=0.0, i=10.0, d=0.0, i_clamp_max=0.25, i_clamp_min=-0.1)
    errors = [1.0] * 30 + [-1.0] * 60 + [0.0] * 3
    out = [pid.compute_command(e, 0.0, 0.001) for e in errors]
    expected = _integral_formula(np.array(errors)[:, None], np.array([10.0]), 0.001,
                                 np.array([-0.1]), np.array([0.25]))[:, 0]
    np.testing.assert_allclose(out, expected, rtol=0, atol=1e-15)
    assert out[24] == pytest.approx(0.25) and out[29] == 0.25  # upper clamp after 25 steps
    assert out[89] == -0.1 and out[-1] == -0.1  # lower clamp; e = 0 holds the state
    assert pid.compute_command(5.0, 1.0, 0.0) == -0.1  # dt 0: the last command, no update


# -- i = 0 is today's PD ---------------------------------------------------------------------
@pytest.mark.parametrize('robot', ['paper', 'ur5e'])
def test_zero_ki_gives_todays_records_byte_for_byte(robot):
    task = paper_task() if robot == 'paper' else for_robot(robot_model('ur5e'))
    n = len(task.joints)
    kp, kd = ((5611.43, 1495.46), (969.85, 424.93)) if robot == 'paper' \
        else holding_gains(task)
    pd = simulate(task, kp, kd)
    pid = simulate(task, kp, kd, ki=np.zeros(n))
    for name in ('q', 'qd', 'tau'):
        assert getattr(pid, name).tobytes() == getattr(pd, name).tobytes(), name
    assert pid.status == pd.status
