"""
Unit tests of :mod:`mjopd_ros.core.control_law`, the controller types (issue 28, item 2).

The definitions (``law``: PD of Eq. 13, PID of docs/design.md section 9) on hand-computed
values; their compiled twins, the kernels' dispatch by code and the node's per-step
``step`` equal to the definitions bit for bit on random inputs; the table's rows, codes and
selection; and the in-process rollouts (paper arm, a URDF chain, the PID closed loop)
recording exactly the commands of the definitions.
"""

from mjopd_ros.core import closed_loop, control_law, rollout
from mjopd_ros.core.control_law import CONTROLLERS, GAIN_ROWS, PD, PID
from mjopd_ros.core.gains import preset
from mjopd_ros.core.rollout import for_robot
from mjopd_ros.core.ziegler_nichols import holding_gains
from mjopd_ros.robots.models import paper_task, robot_model
import numpy as np
import pytest


RNG_SEED = 28


def _bits(values):
    """Return the float64 bit patterns of ``values`` (equal bits, not just equal values)."""
    return np.asarray(values, dtype=np.float64).view(np.uint64)


def _random_case(rng, kind, n):
    """Return ``(gains matrix, state matrix, q_des, q, qd_des, qd, dt)`` of ``n`` joints."""
    gains = np.empty((len(GAIN_ROWS), n))
    gains[0] = rng.uniform(0.0, 1e4, n)
    gains[1] = rng.uniform(0.0, 1e3, n)
    gains[2] = rng.uniform(0.0, 1e3, n)
    gains[3] = -rng.uniform(0.0, 5.0, n)  # Small clamps: many samples clamp.
    gains[4] = rng.uniform(0.0, 5.0, n)
    state = rng.uniform(-5.0, 5.0, (control_law.MAX_STATE, n))
    q_des, q, qd_des, qd = rng.normal(0.0, 1.0, (4, n))
    return gains, state, q_des, q, qd_des, qd, float(rng.uniform(1e-4, 1e-2))


def test_pd_law_values():
    """Check Eq. 13 on hand-computed values; the state stays empty."""
    assert PD.law((2.0, 3.0), (), 1.0, 0.25, 0.5, 1.5, 0.001) == (-1.5, ())
    assert PD.law((0.0, 0.0), (), 1.0, 0.25, 0.5, 1.5, 0.001)[0] == 0.0
    assert PD.law((10.0, 0.0), (), 0.0, 0.1, 0.0, 7.0, 0.001)[0] == pytest.approx(-1.0)
    assert PD.law((0.0, 4.0), (), 9.0, -3.0, 2.0, 0.0, 0.001)[0] == 8.0


def test_pid_law_values_and_clamp():
    """Check the integral includes the current error, is clamped, and adds to the PD terms."""
    gains = (2.0, 100.0, 3.0, -1.0, 1.0)
    command, state = PID.law(gains, (0.5,), 1.0, 0.25, 0.5, 1.5, 0.002)
    assert state == (pytest.approx(0.5 + 100.0 * 0.75 * 0.002),)
    assert command == pytest.approx(2.0 * 0.75 + state[0] + 3.0 * -1.0)
    assert PID.law(gains, (0.9,), 1.0, 0.0, 0.0, 0.0, 0.01)[1] == (1.0,)  # clamped above
    assert PID.law(gains, (-0.9,), -1.0, 0.0, 0.0, 0.0, 0.01)[1] == (-1.0,)  # and below
    # Ki = 0 and a zero state: the PD law's command.
    assert PID.law((2.0, 0.0, 3.0, -1.0, 1.0), (0.0,), 1.0, 0.25, 0.5, 1.5, 0.001)[0] \
        == PD.law((2.0, 3.0), (), 1.0, 0.25, 0.5, 1.5, 0.001)[0]


@pytest.mark.parametrize('kind', list(CONTROLLERS.values()), ids=list(CONTROLLERS))
def test_compiled_twin_equals_the_definition_bit_for_bit(kind):
    """Check ``compiled`` and :func:`command_compiled` give the definition's bits."""
    rng = np.random.default_rng(RNG_SEED)
    for _ in range(200):
        gains, state, q_des, q, qd_des, qd, dt = _random_case(rng, kind, 6)
        compiled_state = state.copy()
        row = int(rng.integers(0, 3))  # The type's state from this row of a kernel's state.
        compiled_state = np.vstack([np.zeros((row, 6)), compiled_state])
        out = [control_law.command_compiled(kind.code, gains, compiled_state, row, j, q_des[j],
                                            q[j], qd_des[j], qd[j], dt) for j in range(6)]
        compiled_state = compiled_state[row:]
        for j in range(6):
            g = tuple(float(gains[row, j]) for row in kind.rows)
            s = tuple(float(v) for v in state[:kind.state_size, j])
            args = (float(q_des[j]), float(q[j]), float(qd_des[j]), float(qd[j]), dt)
            command, new = kind.law(g, s, *args)
            twin_command, twin_new = kind.compiled(g, s, *args)
            assert _bits(twin_command) == _bits(command)
            assert _bits(twin_new).tolist() == _bits(new).tolist()
            assert _bits(out[j]) == _bits(command)
            assert _bits(compiled_state[:kind.state_size, j]).tolist() == _bits(new).tolist()
        # State rows a type does not use stay as they were.
        np.testing.assert_array_equal(compiled_state[kind.state_size:],
                                      state[kind.state_size:])


@pytest.mark.parametrize('kind', list(CONTROLLERS.values()), ids=list(CONTROLLERS))
def test_node_step_equals_the_definition_bit_for_bit(kind):
    """Check ``step`` (plain lists, the node's path) over steps gives the definition's bits."""
    rng = np.random.default_rng(RNG_SEED + 1)
    n = 3
    gains, state, *_ = _random_case(rng, kind, n)
    rows = tuple(gains[row].tolist() for row in kind.rows)
    step_state = control_law.new_state(n)
    law_state = [tuple(0.0 for _ in range(kind.state_size)) for _ in range(n)]
    for _ in range(50):
        _, _, q_des, q, qd_des, qd, dt = _random_case(rng, kind, n)
        got = kind.step(rows, step_state, q_des.tolist(), q.tolist(), qd_des.tolist(),
                        qd.tolist(), dt)
        assert isinstance(got, list) and all(isinstance(v, float) for v in got)
        for j in range(n):
            g = tuple(row[j] for row in rows)
            command, law_state[j] = kind.law(g, law_state[j], float(q_des[j]), float(q[j]),
                                             float(qd_des[j]), float(qd[j]), dt)
            assert _bits(got[j]) == _bits(command)
            assert [_bits(step_state[r][j]) for r in range(kind.state_size)] \
                == [_bits(v) for v in law_state[j]]


def test_the_table():
    """Check names, codes (positions in the table), gain rows, state sizes and selection."""
    assert list(CONTROLLERS) == ['pd', 'pid']
    assert [kind.code for kind in CONTROLLERS.values()] == list(range(len(CONTROLLERS)))
    assert PD.rows == (0, 2) and PID.rows == (0, 1, 2, 3, 4)
    assert GAIN_ROWS == ('p', 'i', 'd', 'i_clamp_min', 'i_clamp_max')
    assert (PD.state_size, PID.state_size, control_law.MAX_STATE) == (0, 1, 1)
    assert control_law.controller('pid') is PID
    with pytest.raises(ValueError, match=r"^controller must be one of pd, pid, got 'p-i-d'$"):
        control_law.controller('p-i-d')
    gains = {'p': [1.0, 2.0], 'i': [0.0, 0.0], 'd': [3.0, 4.0], 'i_clamp_min': [-1.0, -1.0],
             'i_clamp_max': [1.0, 1.0]}
    assert control_law.select(gains) is PD
    gains['i'][1] = 0.5
    assert control_law.select(gains) is PID
    assert control_law.new_state(2) == [[0.0, 0.0]]


def test_paper_rollout_records_the_pd_law():
    """Check the paper arm's kernel recorded exactly PD's commands (nothing saturated)."""
    kp, kd = preset('zn-pd-paper')
    record = rollout.simulate(paper_task(), kp, kd)
    assert np.all(np.abs(record.tau) < np.array([150.0, 15.0]))
    law = [PD.step((list(kp), list(kd)), [], record.q_des[k].tolist(), record.q[k].tolist(),
                   record.qd_des[k].tolist(), record.qd[k].tolist(), 0.001)
           for k in range(record.q.shape[0])]
    assert _bits(law).tolist() == _bits(record.tau).tolist()


def test_chain_rollout_records_the_pd_law():
    """Check a URDF chain's kernel recorded PD's commands, saturated at the effort limits."""
    task = for_robot(robot_model('ur5e'))
    kp, kd = holding_gains(task)
    record = rollout.simulate(task, kp, kd)
    limits = np.asarray(task.robot.torque_limits, dtype=float)
    law = np.array([PD.step((list(kp), list(kd)), [], record.q_des[k].tolist(),
                            record.q[k].tolist(), record.qd_des[k].tolist(),
                            record.qd[k].tolist(), 0.001)
                    for k in range(record.q.shape[0])])
    assert _bits(np.minimum(np.maximum(law, -limits), limits)).tolist() \
        == _bits(record.tau).tolist()


def test_closed_loop_pid_records_the_pid_law():
    """Check the closed loop's PID commands are the definition's, step after step."""
    task = paper_task()
    kp, kd = preset('zn-pd-paper')
    ki = [300.0, 20.0]
    gains = rollout.pid_gains(task, kp, kd, ki, [-2.0, -0.5], [2.0, 0.5])
    count, q, qd, _, qm, qdm, command = closed_loop.run_closed_loop(task, gains, 'pid')
    assert count == task.trajectory.n_samples
    assert np.array_equal(qm, q) and np.array_equal(qdm, qd)  # Ideal sensing.
    rows = tuple(gains[row].tolist() for row in PID.rows)
    state = control_law.new_state(2)
    traj = task.trajectory
    law, integrals = [], []
    for k in range(count):
        law.append(PID.step(rows, state, traj.position[k].tolist(), q[k].tolist(),
                            traj.velocity[k].tolist(), qd[k].tolist(), task.control_period))
        integrals.append(list(state[0]))
    assert _bits(law).tolist() == _bits(command).tolist()
    assert np.any(np.asarray(integrals) != 0.0)  # The integral term is at work.
    # True and False mean PID and PD; PD and PID with Ki = 0 record the same torques.
    assert np.array_equal(closed_loop.run_closed_loop(task, gains, True)[6], command)
    pd_gains = rollout.pid_gains(task, kp, kd, None, None, None)
    pd = closed_loop.run_closed_loop(task, pd_gains, False)
    np.testing.assert_array_equal(pd[3], rollout.simulate(task, kp, kd).tau)
