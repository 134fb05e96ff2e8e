"""
Unit tests of :mod:`mjopd_ros.core.trajectory` (Eqs. 3-10, docs/design.md section 3).

Boundary states are checked on the sampled trajectory (representation
independent) and with :mod:`numpy.polynomial` on the coefficients; minimality
of the squared-jerk integral is checked against admissible perturbations
``c (t - t0)^3 (t - tf)^3 p(t)``, which keep every boundary state.
"""

import math

from mjopd_ros.core import trajectory
import numpy as np
from numpy.polynomial import polynomial as npoly
import pytest

BOUNDARY_TOL = 1e-12


def _random_boundary(rng, n_joints, low=-2.0, high=2.0):
    """Return a dict of random boundary states for ``n_joints`` joints."""
    return {name: rng.uniform(low, high, n_joints)
            for name in ('start', 'goal', 'start_velocities', 'goal_velocities',
                         'start_accelerations', 'goal_accelerations')}


def _sampled_boundary_errors(t0, duration, bc):
    """Return the largest boundary-state error of the samples k = 0 and k = N."""
    traj = trajectory.plan(bc['start'], bc['goal'], t0=t0, duration=duration,
                           dt=duration / 1000.0,
                           start_velocities=bc['start_velocities'],
                           goal_velocities=bc['goal_velocities'],
                           start_accelerations=bc['start_accelerations'],
                           goal_accelerations=bc['goal_accelerations'])
    assert traj.n_samples == 1001
    errors = [traj.position[0] - bc['start'], traj.velocity[0] - bc['start_velocities'],
              traj.acceleration[0] - bc['start_accelerations'],
              traj.position[-1] - bc['goal'], traj.velocity[-1] - bc['goal_velocities'],
              traj.acceleration[-1] - bc['goal_accelerations']]
    return float(np.max(np.abs(errors)))


@pytest.mark.parametrize('n_joints', [1, 2, 3, 4, 5])
def test_boundary_conditions_from_t0_zero(n_joints):
    """Check the sampled boundary states to 1e-12 for t0 = 0 and random tf and states."""
    rng = np.random.default_rng(100 + n_joints)
    for _ in range(40):
        duration = rng.uniform(0.5, 5.0)
        bc = _random_boundary(rng, n_joints)
        assert _sampled_boundary_errors(0.0, duration, bc) < BOUNDARY_TOL


@pytest.mark.parametrize('n_joints', [1, 2, 3, 4, 5])
def test_boundary_conditions_random_t0(n_joints):
    """Check the sampled boundary states to 1e-12 for random t0 in [-10, 10] and tf."""
    rng = np.random.default_rng(200 + n_joints)
    worst = 0.0
    for _ in range(40):
        t0 = rng.uniform(-10.0, 10.0)
        duration = rng.uniform(0.5, 3.0)
        bc = _random_boundary(rng, n_joints, -1.0, 1.0)
        worst = max(worst, _sampled_boundary_errors(t0, duration, bc))
    assert worst < BOUNDARY_TOL


def test_coefficients_satisfy_eq10_with_numpy_polynomial():
    """Check the coefficients reproduce all six boundary states (numpy.polynomial)."""
    rng = np.random.default_rng(7)
    for _ in range(50):
        t0 = rng.uniform(0.0, 1.0)
        tf = t0 + rng.uniform(0.5, 3.0)
        q0, qf, v0, vf, a0, af = rng.uniform(-1.0, 1.0, 6)
        c = trajectory.quintic_coefficients(t0, tf, q0, qf, v0, vf, a0, af)
        assert c.shape == (6,)
        got = [npoly.polyval(t0, c), npoly.polyval(t0, npoly.polyder(c)),
               npoly.polyval(t0, npoly.polyder(c, 2)), npoly.polyval(tf, c),
               npoly.polyval(tf, npoly.polyder(c)), npoly.polyval(tf, npoly.polyder(c, 2))]
        np.testing.assert_allclose(got, [q0, v0, a0, qf, vf, af], rtol=0, atol=1e-11)


def test_boundary_matrix_rows():
    """Check D of Eq. 9 row by row at t0 = 1, tf = 2."""
    d = trajectory.boundary_matrix(1.0, 2.0)
    np.testing.assert_array_equal(d[0], [1, 1, 1, 1, 1, 1])
    np.testing.assert_array_equal(d[1], [0, 1, 2, 3, 4, 5])
    np.testing.assert_array_equal(d[2], [0, 0, 2, 6, 12, 20])
    np.testing.assert_array_equal(d[3], [1, 2, 4, 8, 16, 32])
    np.testing.assert_array_equal(d[4], [0, 1, 4, 12, 32, 80])
    np.testing.assert_array_equal(d[5], [0, 0, 2, 12, 48, 160])


def test_rest_to_rest_matches_closed_form():
    """Check the rest-to-rest MJ profile q0 + D (10 s^3 - 15 s^4 + 6 s^5) and its jerk."""
    q0, qf, t0, duration = 0.2, 1.1, 0.0, 2.0
    traj = trajectory.plan([q0], [qf], t0=t0, duration=duration, dt=0.001)
    s = (traj.t - t0) / duration
    dq = qf - q0
    np.testing.assert_allclose(traj.position[:, 0],
                               q0 + dq * (10 * s ** 3 - 15 * s ** 4 + 6 * s ** 5),
                               rtol=0, atol=1e-12)
    np.testing.assert_allclose(traj.velocity[:, 0],
                               dq / duration * (30 * s ** 2 - 60 * s ** 3 + 30 * s ** 4),
                               rtol=0, atol=1e-12)
    np.testing.assert_allclose(traj.jerk[:, 0],
                               dq / duration ** 3 * (60 - 360 * s + 360 * s ** 2),
                               rtol=0, atol=1e-10)
    # Peak velocity of the MJ profile is 15/8 of the mean velocity, at the midpoint.
    assert traj.velocity[1000, 0] == pytest.approx(1.875 * dq / duration, abs=1e-12)


def test_jerk_and_acceleration_are_exact_derivatives():
    """Check jerk and acceleration equal numpy.polynomial derivatives at every sample."""
    rng = np.random.default_rng(3)
    bc = _random_boundary(rng, 3, -1.0, 1.0)
    traj = trajectory.plan(bc['start'], bc['goal'], t0=0.0, duration=1.5, dt=0.01,
                           start_velocities=bc['start_velocities'],
                           goal_velocities=bc['goal_velocities'],
                           start_accelerations=bc['start_accelerations'],
                           goal_accelerations=bc['goal_accelerations'])
    assert traj.position.shape == (151, 3) and traj.jerk.shape == (151, 3)
    for j in range(3):
        c = traj.coefficients[j]
        for order, signal in enumerate([traj.position, traj.velocity, traj.acceleration,
                                        traj.jerk]):
            np.testing.assert_allclose(signal[:, j],
                                       npoly.polyval(traj.t, npoly.polyder(c, order)),
                                       rtol=1e-12, atol=1e-11)


def test_squared_jerk_integral_known_values():
    """Check the integral of squared jerk on t^3, t^4 and the MJ closed form 720 D^2 / T^5."""
    assert trajectory.squared_jerk_integral([0, 0, 0, 1], 0.0, 2.0) == pytest.approx(72.0)
    assert trajectory.squared_jerk_integral([0, 0, 0, 0, 1], 1.0, 2.0) == \
        pytest.approx(1344.0)
    for t0, duration, dq in [(0.0, 2.0, math.pi / 4), (0.5, 1.3, -0.7)]:
        c = trajectory.quintic_coefficients(t0, t0 + duration, 0.3, 0.3 + dq)
        assert trajectory.squared_jerk_integral(c, t0, t0 + duration) == \
            pytest.approx(720.0 * dq ** 2 / duration ** 5, rel=1e-9)


@pytest.mark.parametrize('coeffs', [[1.0, 2.0, 3.0], [4.0, -1.0], [2.5]])
def test_squared_jerk_integral_of_low_degree_is_zero(coeffs):
    """Check a polynomial of degree < 3 ("any degree" in the docstring) has zero jerk integral."""
    assert trajectory.squared_jerk_integral(coeffs, 0.0, 5.0) == 0.0


def _perturbation(t0, tf, poly):
    """Return the coefficients of (t - t0)^3 (t - tf)^3 poly(t)."""
    base = npoly.polymul(npoly.polypow([-t0, 1.0], 3), npoly.polypow([-tf, 1.0], 3))
    return npoly.polymul(base, poly)


def _padded_sum(a, b):
    """Return the coefficient sum of two polynomials of any degrees."""
    out = np.zeros(max(len(a), len(b)))
    out[:len(a)] += a
    out[:len(b)] += b
    return out


def test_minimum_jerk_is_minimal_among_admissible_interpolants():
    """Check every perturbation that keeps the boundary states increases the jerk integral."""
    rng = np.random.default_rng(11)
    for _ in range(30):
        t0 = rng.uniform(0.0, 1.0)
        tf = t0 + rng.uniform(1.0, 3.0)
        q0, qf, v0, vf, a0, af = rng.uniform(-1.0, 1.0, 6)
        c = trajectory.quintic_coefficients(t0, tf, q0, qf, v0, vf, a0, af)
        j0 = trajectory.squared_jerk_integral(c, t0, tf)
        direction = _perturbation(t0, tf, rng.normal(size=rng.integers(1, 4)))
        scale = np.max(np.abs(npoly.polyval(np.linspace(t0, tf, 50), direction)))
        for amplitude in (1e-3, 1e-2, 1e-1):
            bump = direction * amplitude / scale
            plus = _padded_sum(c, bump)
            minus = _padded_sum(c, -bump)
            # The perturbed interpolant keeps every boundary state.
            for t, want in ((t0, (q0, v0, a0)), (tf, (qf, vf, af))):
                got = [npoly.polyval(t, npoly.polyder(plus, m)) for m in range(3)]
                np.testing.assert_allclose(got, want, rtol=0, atol=1e-9)
            j_plus = trajectory.squared_jerk_integral(plus, t0, tf)
            j_minus = trajectory.squared_jerk_integral(minus, t0, tf)
            assert j_plus > j0 and j_minus > j0
            # Zero first variation: the increase is quadratic, the same both ways.
            assert j_plus - j0 == pytest.approx(j_minus - j0, rel=1e-6, abs=1e-9 * j0)


def test_samples_are_t0_plus_k_dt():
    """Check t_k = t0 + k dt for k = 0..N with N = round(duration / dt)."""
    traj = trajectory.plan([0.0, 1.0], [1.0, 0.0], t0=0.3, duration=2.0, dt=0.001)
    assert traj.n_samples == 2001
    assert traj.dt == 0.001
    np.testing.assert_allclose(traj.t, 0.3 + 0.001 * np.arange(2001), rtol=0, atol=1e-15)
    assert trajectory.sample_count(1.0004, 0.001) == 1000
    assert trajectory.sample_count(0.9996, 0.001) == 1000
    assert trajectory.sample_count(0.0006, 0.001) == 1
    assert trajectory.plan([0.0], [1.0], duration=1.0004, dt=0.001).t[-1] == \
        pytest.approx(1.0, abs=1e-15)


def test_final_state_held_past_tf():
    """Check a sample past tf (N dt > duration) holds the final state, not the polynomial."""
    traj = trajectory.plan([0.0], [1.0], t0=0.0, duration=0.9996, dt=0.001,
                           goal_velocities=[0.5], goal_accelerations=[2.0])
    assert traj.t[-1] == pytest.approx(1.0)
    assert traj.position[-1, 0] == pytest.approx(1.0, abs=1e-12)
    assert traj.velocity[-1, 0] == pytest.approx(0.5, abs=1e-12)
    assert traj.acceleration[-1, 0] == pytest.approx(2.0, abs=1e-12)
    jerk_at_tf = npoly.polyval(0.9996, npoly.polyder(traj.coefficients[0], 3))
    assert traj.jerk[-1, 0] == pytest.approx(jerk_at_tf, rel=1e-9)
    # The polynomial itself, 0.4 ms past tf, would have moved on.
    assert abs(npoly.polyval(1.0, npoly.polyder(traj.coefficients[0])) - 0.5) > 1e-4


@pytest.mark.parametrize('kwargs, match', [
    ({'duration': 0.0}, r'duration must be positive, got 0\.0'),
    ({'duration': -1.0}, r'duration must be positive, got -1\.0'),
    ({'duration': float('nan')}, r'duration must be positive, got nan'),
    ({'duration': float('inf')}, r'duration must be positive, got inf'),
    ({'dt': 0.0}, r'control period must be positive, got 0\.0'),
    ({'dt': -0.001}, r'control period must be positive, got -0\.001'),
    ({'dt': float('nan')}, r'control period must be positive, got nan'),
    ({'duration': 0.0004, 'dt': 0.001},
     r'duration 0\.0004 is shorter than one control period 0\.001'),
    ({'goal': [1.0, 2.0, 3.0]}, r'goal has 3 values, start has 2'),
    ({'start_velocities': [0.0]}, r'start_velocities has 1 values, expected 2'),
    ({'goal_velocities': [0.0, 0.0, 0.0]}, r'goal_velocities has 3 values, expected 2'),
    ({'start_accelerations': [0.0]}, r'start_accelerations has 1 values, expected 2'),
    ({'goal_accelerations': [0.0]}, r'goal_accelerations has 1 values, expected 2'),
])
def test_plan_rejects_bad_inputs(kwargs, match):
    """Check plan() raises ValueError with the pinned message for each bad input."""
    args = {'start': [0.0, 0.0], 'goal': [1.0, 0.5]}
    args.update(kwargs)
    start, goal = args.pop('start'), args.pop('goal')
    with pytest.raises(ValueError, match=match):
        trajectory.plan(start, goal, **args)


@pytest.mark.parametrize('t0, tf', [(1.0, 1.0), (2.0, 1.0), (0.0, float('nan'))])
def test_quintic_coefficients_rejects_tf_not_after_t0(t0, tf):
    """Check quintic_coefficients raises when tf is not greater than t0."""
    with pytest.raises(ValueError, match=r'tf must be greater than t0, got t0='):
        trajectory.quintic_coefficients(t0, tf, 0.0, 1.0)
