"""Sensing and actuation stages (docs/design.md section 7) against their formulas."""

from dataclasses import replace
import math

from mjopd_ros.core import closed_loop
from mjopd_ros.core.gains import preset as gains_preset
from mjopd_ros.core.rollout import for_robot, simulate
from mjopd_ros.core.sensing import preset, Sensing
from mjopd_ros.core.ziegler_nichols import holding_gains
from mjopd_ros.robots.models import paper_task, robot_model
import numpy as np
import pytest

DT = 0.001


def measured(q, v, sensing, noise=None):
    """Run :func:`closed_loop.measure` over the samples of q, v; return (qm, vm) arrays."""
    q = np.atleast_2d(np.asarray(q, dtype=float).T).T
    v = np.atleast_2d(np.asarray(v, dtype=float).T).T
    n = q.shape[1]
    noise = np.zeros_like(q) if noise is None else noise
    state, _ = closed_loop.state(n, 0)
    mode = (closed_loop.DIFFERENCE_VELOCITY if sensing.velocity_estimate == 'difference'
            else closed_loop.EXACT_VELOCITY)
    qm, vm = np.empty_like(q), np.empty_like(q)
    for k in range(q.shape[0]):
        closed_loop.measure(k, q[k], v[k], noise[k], sensing.encoder_step(),
                            sensing.filter_coefficient(DT), mode, DT, state, qm[k], vm[k])
    return qm, vm


def applied(commands, limit, sensing):
    """Run :func:`closed_loop.actuate` over a command sequence (one joint)."""
    commands = np.asarray(commands, dtype=float)
    state, history = closed_loop.state(1, sensing.command_delay)
    out = np.empty(commands.size)
    u = np.empty(1)
    for k, c in enumerate(commands):
        closed_loop.actuate(k, np.array([c]), np.array([limit]),
                            sensing.torque_rate_limit * DT, sensing.command_delay, history,
                            state, u, np.zeros(1), np.zeros(1))
        out[k] = u[0]
    return out


def test_quantization_rounds_to_the_encoder_step():
    sensing = Sensing(encoder_counts=1000)
    step = 2 * math.pi / 1000
    q = np.array([0.0, 0.4 * step, 0.6 * step, 2.49 * step, -1.7 * step, 1e-3])
    qm, vm = measured(q, np.ones_like(q), sensing)
    assert np.array_equal(qm[:, 0], step * np.round(q / step))
    assert np.array_equal(vm[:, 0], np.ones_like(q))  # exact velocity unchanged


def test_difference_velocity_is_the_backward_difference_without_a_filter():
    sensing = Sensing(velocity_estimate='difference')
    q = np.cumsum(np.linspace(0.0, 1e-3, 50))
    _, vm = measured(q, np.zeros_like(q), sensing)
    assert vm[0, 0] == 0.0
    assert np.allclose(vm[1:, 0], np.diff(q) / DT, rtol=0, atol=1e-12)


def test_filter_step_response_is_first_order():
    f = 100.0
    sensing = Sensing(velocity_estimate='difference', velocity_filter_hz=f)
    a = 1 - math.exp(-2 * math.pi * f * DT)
    ramp = np.arange(200) * DT * 1.0  # a unit velocity step from k = 1 on
    _, vm = measured(ramp, np.zeros_like(ramp), sensing)
    k = np.arange(200)
    expected = np.where(k == 0, 0.0, 1.0 - (1.0 - a) ** k)
    assert np.allclose(vm[:, 0], expected, rtol=0, atol=1e-9)


def test_noise_is_added_to_the_measured_position():
    sensing = Sensing(position_noise=0.01)
    noise = np.random.default_rng(3).normal(0.0, 0.01, (5, 2))
    q = np.zeros((5, 2))
    qm, _ = measured(q, q, sensing, noise)
    assert np.array_equal(qm, noise)


def test_delay_shifts_the_commands_and_zero_before_the_first():
    commands = np.arange(1.0, 11.0)
    out = applied(commands, 100.0, Sensing(command_delay=3))
    assert np.array_equal(out, np.concatenate([np.zeros(3), commands[:-3]]))


def test_rate_limit_ramps_and_saturation_clips():
    out = applied(np.full(20, 50.0), 30.0, Sensing(torque_rate_limit=5000.0))
    ramp = np.minimum(5.0 * np.arange(1, 21), 30.0)
    assert np.allclose(out, ramp, rtol=0, atol=1e-12)
    down = applied(np.array([10.0, -10.0, -10.0]), 100.0, Sensing(torque_rate_limit=8000.0))
    assert np.allclose(down, [8.0, 0.0, -8.0], rtol=0, atol=1e-12)


@pytest.mark.parametrize('robot', ['paper_2dof', 'ur5e', 'panda'])
def test_everything_off_equals_the_plain_kernel_bit_for_bit(robot):
    task = for_robot(robot_model(robot), duration=0.5)
    gains = gains_preset('zn-pd-paper') if robot == 'paper_2dof' else holding_gains(task)
    plain = simulate(task, *gains)
    n = len(task.joints)
    full = np.stack([np.asarray(gains[0]), np.zeros(n), np.asarray(gains[1]),
                     -np.asarray(task.robot.torque_limits), np.asarray(task.robot.torque_limits)])
    count, q, qd, tau, qm, qdm, command = closed_loop.run_closed_loop(task, full, False)
    assert count == plain.q.shape[0]
    for a, b in ((plain.q, q), (plain.qd, qd), (plain.tau, tau), (plain.q, qm),
                 (plain.qd, qdm)):
        assert np.array_equal(a, b[:count])
    assert plain.qm is None and plain.command is None and plain.seed is None


def test_a_sensed_record_keeps_the_true_state_and_what_the_controller_saw():
    task = paper_task(sensing=preset('typical'), seed=7, duration=0.5)
    record = simulate(task, *gains_preset('zn-pd-paper'))
    assert record.ok and record.qm is not None and record.command is not None
    step = 2 * math.pi / 2 ** 17
    assert np.allclose(record.qm, step * np.round(record.q / step), rtol=0, atol=1e-15)
    assert np.array_equal(record.tau[0], [0.0, 0.0])  # one period of delay
    assert record.seed is None  # no position noise in the typical preset


def test_noise_is_seeded_per_rollout():
    task = paper_task(sensing=Sensing(position_noise=1e-4), seed=5, duration=0.2)
    a = simulate(task, *gains_preset('zn-pd-paper'))
    b = simulate(task, *gains_preset('zn-pd-paper'))
    c = simulate(replace(task, seed=6), *gains_preset('zn-pd-paper'))
    assert np.array_equal(a.qm, b.qm) and not np.array_equal(a.qm, c.qm)
    assert a.seed == 5
    noise = np.random.default_rng(5).normal(0.0, 1e-4, size=(a.t.size, 2))
    assert np.array_equal(a.qm, a.q + noise)


@pytest.mark.parametrize('kwargs, match', [
    ({'encoder_counts': -1}, r'encoder_counts must be an integer from 0'),
    ({'encoder_counts': 1.5}, r'encoder_counts must be an integer'),
    ({'position_noise': math.nan}, r'position_noise must be a number'),
    ({'velocity_estimate': 'kalman'}, r'velocity_estimate must be one of exact, difference'),
    ({'velocity_filter_hz': math.nan}, r'velocity_filter_hz must be a number'),
    ({'command_delay': -2}, r'command_delay must be an integer from 0'),
    ({'torque_rate_limit': -1.0}, r'torque_rate_limit must be a number from 0'),
])
def test_bad_settings_name_themselves(kwargs, match):
    with pytest.raises(ValueError, match=match):
        Sensing(**kwargs)


def test_a_delay_longer_than_the_rollout_is_refused():
    with pytest.raises(ValueError, match=r'command_delay 300 periods is not shorter than the '
                                         r'rollout \(201 samples\)'):
        paper_task(duration=0.2, sensing=Sensing(command_delay=300))
