"""
Unit tests of the paper arm's closed form (test/paper_oracle.py, docs/design.md section 3).

The dynamics are checked against independent physics: kinetic energy from the
links' centre-of-mass velocities, gravity as the gradient of the potential
energy, the Lagrangian identity for the Coriolis torque, skew symmetry of
dM/dt - 2C, and conservation of energy without friction and torque. The
package's compiled chain dynamics of robots/paper_2dof.urdf
(:func:`mjopd_ros.core.chain_rollout.chain_accelerations`) is compared with the
vectorized closed form, and its integrator conserves the closed form's energy.
"""

import math

from mjopd_ros.core.chain import make_work
from mjopd_ros.core.chain_rollout import chain_accelerations
from mjopd_ros.robots.models import paper_robot
import numpy as np
import paper_oracle as robot
from paper_oracle import chain_hold
import pytest


@pytest.fixture
def model():
    """Return the default arm."""
    return robot.RobotModel()


def _random_states(rng, shape):
    """Return random (q, qd, tau) batches of ``shape + (2,)``."""
    q = rng.uniform(-math.pi, math.pi, shape + (2,))
    qd = rng.uniform(-5.0, 5.0, shape + (2,))
    tau = rng.uniform(-1.0, 1.0, shape + (2,)) * np.array([150.0, 15.0])
    return q, qd, tau


def _kinetic_energy_from_links(m, q, qd):
    """Return the kinetic energy summed over both links (COM velocities and spin)."""
    q1, q2 = q[..., 0], q[..., 1]
    w1, w2 = qd[..., 0], qd[..., 0] + qd[..., 1]
    v1 = (m.lc1 * w1)[..., None] * np.stack([np.cos(q1), np.sin(q1)], axis=-1)
    v2 = (m.l1 * w1)[..., None] * np.stack([np.cos(q1), np.sin(q1)], axis=-1) \
        + (m.lc2 * w2)[..., None] * np.stack([np.cos(q1 + q2), np.sin(q1 + q2)], axis=-1)
    return 0.5 * (m.m1 * np.sum(v1 ** 2, axis=-1) + m.i1 * w1 ** 2
                  + m.m2 * np.sum(v2 ** 2, axis=-1) + m.i2 * w2 ** 2)


def test_default_parameters_match_design(model):
    """Check the default arm has the parameters of docs/design.md section 3."""
    assert (model.l1, model.lc1, model.lc2) == (0.45, 0.091, 0.048)
    assert (model.m1, model.m2, model.i1, model.i2) == (23.902, 3.880, 1.266, 0.093)
    assert model.gravity == 9.81
    assert model.viscous == (2.288, 0.175)
    assert model.coulomb == (0.0, 0.0)
    assert model.torque_limits == (150.0, 15.0)
    assert robot.COULOMB_DEFAULT == (7.17, 1.734)


def test_mass_matrix_symmetric_positive_definite(model):
    """Check M(q) is symmetric positive definite over random batches of q."""
    rng = np.random.default_rng(0)
    for shape in [(200,), (4, 5)]:
        q = rng.uniform(-10.0, 10.0, shape + (2,))
        mm = robot.mass_matrix(model, q)
        assert mm.shape == shape + (2, 2)
        np.testing.assert_array_equal(mm, np.swapaxes(mm, -1, -2))
        assert np.all(np.linalg.eigvalsh(mm) > 0.0)
    # The smallest eigenvalue over a fine sweep of q2 stays clear of zero.
    q = np.stack([np.zeros(721), np.linspace(-math.pi, math.pi, 721)], axis=-1)
    assert np.min(np.linalg.eigvalsh(robot.mass_matrix(model, q))) > 0.05


def test_mass_matrix_values_at_q2_zero(model):
    """Check M at q2 = 0 against the formulas written out by hand."""
    mm = robot.mass_matrix(model, [0.3, 0.0])
    m11 = 23.902 * 0.091 ** 2 + 3.88 * (0.45 + 0.048) ** 2 + 1.266 + 0.093
    m12 = 3.88 * (0.048 ** 2 + 0.45 * 0.048) + 0.093
    m22 = 3.88 * 0.048 ** 2 + 0.093
    np.testing.assert_allclose(mm, [[m11, m12], [m12, m22]], rtol=1e-14)


def test_kinetic_energy_matches_link_velocities(model):
    """Check 0.5 qd^T M qd equals the kinetic energy of the two links computed directly."""
    rng = np.random.default_rng(1)
    q, qd, _ = _random_states(rng, (100,))
    np.testing.assert_allclose(robot.kinetic_energy(model, q, qd),
                               _kinetic_energy_from_links(model, q, qd), rtol=1e-12)


def test_potential_energy_from_heights(model):
    """Check the potential energy is zero hanging down and m g h at other poses."""
    assert robot.potential_energy(model, [0.0, 0.0]) == pytest.approx(0.0, abs=1e-15)
    g = model.gravity
    # Link 1 horizontal (its COM rises lc1), link 2 hanging from the elbow (rises l1).
    assert robot.potential_energy(model, [math.pi / 2, -math.pi / 2]) == \
        pytest.approx(g * (model.m1 * model.lc1 + model.m2 * model.l1), rel=1e-12)
    # Straight up: every centre of mass twice its hanging depth higher.
    upright = g * (model.m1 * 2 * model.lc1 + model.m2 * 2 * (model.l1 + model.lc2))
    assert robot.potential_energy(model, [math.pi, 0.0]) == pytest.approx(upright, rel=1e-12)
    assert robot.potential_energy(model, [0.0, math.pi]) == \
        pytest.approx(model.m2 * g * 2 * model.lc2, rel=1e-12)


def test_gravity_is_gradient_of_potential_energy(model):
    """Check g(q) equals the finite-difference gradient of the potential energy."""
    rng = np.random.default_rng(2)
    q = rng.uniform(-math.pi, math.pi, (50, 2))
    eps = 1e-6
    grad = np.empty_like(q)
    for i in range(2):
        step = np.zeros(2)
        step[i] = eps
        grad[:, i] = (robot.potential_energy(model, q + step)
                      - robot.potential_energy(model, q - step)) / (2 * eps)
    np.testing.assert_allclose(robot.gravity_torque(model, q), grad, rtol=1e-7, atol=1e-7)


def _mass_matrix_rate(m, q, qd, eps=1e-6):
    """Return dM/dt along qd by central differences."""
    return (robot.mass_matrix(m, q + eps * qd) - robot.mass_matrix(m, q - eps * qd)) / (2 * eps)


def test_mdot_minus_two_c_is_skew_symmetric(model):
    """Check dM/dt - 2C(q, qd) is skew-symmetric (dM/dt by finite differences)."""
    rng = np.random.default_rng(3)
    q, qd, _ = _random_states(rng, (100,))
    n = _mass_matrix_rate(model, q, qd) - 2 * robot.coriolis_matrix(model, q, qd)
    np.testing.assert_allclose(n + np.swapaxes(n, -1, -2), 0.0, atol=1e-7)
    # Not trivially zero: the skew part is there.
    assert np.max(np.abs(n)) > 0.1


def test_coriolis_torque_matches_matrix_and_lagrangian(model):
    """Check C qd equals coriolis_matrix @ qd and dM/dt qd - 0.5 d(qd^T M qd)/dq."""
    rng = np.random.default_rng(4)
    q, qd, _ = _random_states(rng, (100,))
    ct = robot.coriolis_torque(model, q, qd)
    np.testing.assert_allclose(ct, np.einsum('...ij,...j->...i',
                                             robot.coriolis_matrix(model, q, qd), qd),
                               rtol=1e-12, atol=1e-12)
    eps = 1e-6
    dkdq = np.empty_like(q)
    for i in range(2):
        step = np.zeros(2)
        step[i] = eps
        dkdq[:, i] = (robot.kinetic_energy(model, q + step, qd)
                      - robot.kinetic_energy(model, q - step, qd)) / (2 * eps)
    lagrangian = np.einsum('...ij,...j->...i', _mass_matrix_rate(model, q, qd), qd) - dkdq
    np.testing.assert_allclose(ct, lagrangian, rtol=1e-6, atol=1e-6)


def test_friction_torque(model):
    """Check viscous friction fv qd and the tanh-smoothed Coulomb term."""
    qd = np.array([[1.0, -2.0], [0.0, 0.0]])
    np.testing.assert_allclose(robot.friction_torque(model, qd),
                               [[2.288, -0.35], [0.0, 0.0]], rtol=1e-15)
    both = model.with_friction('both')
    np.testing.assert_allclose(robot.friction_torque(both, [1.0, -1.0]),
                               [2.288 + 7.17, -0.175 - 1.734], rtol=1e-12)
    np.testing.assert_allclose(robot.friction_torque(both, [0.01, 0.0]),
                               [2.288 * 0.01 + 7.17 * math.tanh(1.0), 0.0], rtol=1e-12)


@pytest.mark.parametrize('mode, viscous, coulomb', [
    ('viscous', (2.288, 0.175), (0.0, 0.0)),
    ('none', (0.0, 0.0), (0.0, 0.0)),
    ('coulomb', (0.0, 0.0), (7.17, 1.734)),
    ('both', (2.288, 0.175), (7.17, 1.734)),
])
def test_with_friction_modes(model, mode, viscous, coulomb):
    """Check each friction mode sets the viscous and Coulomb coefficients."""
    m = model.with_friction(mode)
    assert m.viscous == viscous and m.coulomb == coulomb
    assert m.m1 == model.m1 and m.torque_limits == model.torque_limits


def test_with_friction_rejects_unknown_mode(model):
    """Check an unknown friction mode raises with the valid modes in the message."""
    with pytest.raises(ValueError, match=r"friction must be one of \['both', 'coulomb', "
                                         r"'none', 'viscous'\], got 'dry'"):
        model.with_friction('dry')


@pytest.mark.parametrize('kwargs, match', [
    ({'viscous': (1.0,)}, r'viscous needs 2 values, got 1'),
    ({'torque_limits': (1.0, 2.0, 3.0)}, r'torque_limits needs 2 values, got 3'),
    ({'m1': -1.0}, r'm1 must be finite and >= 0, got -1\.0'),
    ({'gravity': float('nan')}, r'gravity must be finite and >= 0, got nan'),
    ({'viscous': (1.0, float('inf'))}, r'viscous must be finite and >= 0, got \(1\.0, inf\)'),
    ({'m2': 0.0}, r'm2 must be positive, got 0\.0'),
    ({'coulomb_velocity': 0.0}, r'coulomb_velocity must be positive, got 0\.0'),
])
def test_robot_model_rejects_bad_parameters(kwargs, match):
    """Check RobotModel raises ValueError naming the bad parameter."""
    with pytest.raises(ValueError, match=match):
        robot.RobotModel(**kwargs)


def test_forward_dynamics_solves_equation_of_motion(model):
    """Check M qdd + C qd + g + f = tau for the returned qdd."""
    rng = np.random.default_rng(5)
    q, qd, tau = _random_states(rng, (100,))
    for m in (model, model.with_friction('both')):
        qdd = robot.forward_dynamics(m, q, qd, tau)
        lhs = np.einsum('...ij,...j->...i', robot.mass_matrix(m, q), qdd) \
            + robot.coriolis_torque(m, q, qd) + robot.gravity_torque(m, q) \
            + robot.friction_torque(m, qd)
        np.testing.assert_allclose(lhs, tau, rtol=1e-10, atol=1e-10)


def test_forward_dynamics_static_equilibrium_and_restoring(model):
    """Check gravity-compensating torque holds the arm still and gravity restores q = 0."""
    q = np.array([0.7, -0.4])
    qdd = robot.forward_dynamics(model, q, [0.0, 0.0], robot.gravity_torque(model, q))
    np.testing.assert_allclose(qdd, 0.0, atol=1e-12)
    qdd = robot.forward_dynamics(model, [0.1, 0.0], [0.0, 0.0], [0.0, 0.0])
    assert qdd[0] < 0.0


def test_forward_dynamics_batch_equals_per_sample(model):
    """Check forward_dynamics over a (6, 7) batch equals the per-sample results."""
    rng = np.random.default_rng(6)
    q, qd, tau = _random_states(rng, (6, 7))
    batch = robot.forward_dynamics(model, q, qd, tau)
    assert batch.shape == (6, 7, 2)
    for i in range(6):
        for j in range(7):
            np.testing.assert_allclose(batch[i, j],
                                       robot.forward_dynamics(model, q[i, j], qd[i, j],
                                                              tau[i, j]),
                                       rtol=1e-13, atol=1e-13)


@pytest.mark.parametrize('friction', ['viscous', 'none', 'both'])
def test_compiled_accelerations_equal_forward_dynamics(model, friction):
    """Check the chain's compiled accelerations of the paper URDF equal the closed form."""
    m = model.with_friction(friction)
    arm = paper_robot(friction)
    assert arm.viscous == m.viscous and arm.coulomb == m.coulomb
    rng = np.random.default_rng(7)
    q, qd, tau = _random_states(rng, (200,))
    expected = robot.forward_dynamics(m, q, qd, tau)
    got = np.empty(2)
    work, te = make_work(2), np.empty(2)
    for i in range(200):
        chain_accelerations(arm.arrays, np.asarray(arm.viscous), np.asarray(arm.coulomb),
                            arm.coulomb_velocity, q[i], qd[i], tau[i], got, te, work)
        np.testing.assert_allclose(got, expected[i], rtol=1e-11, atol=1e-11)


def _total_energy(m, x):
    """Return kinetic plus potential energy of state x = (q1, q2, qd1, qd2)."""
    return float(robot.kinetic_energy(m, x[:2], x[2:]) + robot.potential_energy(m, x[:2]))


def test_energy_conserved_without_friction_and_torque():
    """Check energy stays within 1e-6 relative over 2 s with no friction and no torque."""
    m = robot.RobotModel(viscous=(0.0, 0.0))
    arm = paper_robot('none')
    x = (1.0, -0.7, 0.5, 2.0)
    e0 = _total_energy(m, x)
    worst = 0.0
    moved = 0.0
    for _ in range(2000):
        x = np.concatenate(chain_hold(arm, x[:2], x[2:], (0.0, 0.0), 0.001, 4))
        worst = max(worst, abs(_total_energy(m, x) - e0) / e0)
        moved = max(moved, abs(x[0] - 1.0))
    assert worst < 1e-6
    assert moved > 0.5  # The arm really swung (energy moved between its forms).


def test_viscous_friction_dissipates_energy(model):
    """Check energy decreases monotonically with viscous friction and no torque."""
    arm = paper_robot()
    x = (1.0, -0.7, 0.5, 2.0)
    energies = [_total_energy(model, x)]
    for _ in range(500):
        x = np.concatenate(chain_hold(arm, x[:2], x[2:], (0.0, 0.0), 0.001, 4))
        energies.append(_total_energy(model, x))
    assert np.all(np.diff(energies) < 0.0)
