"""
Minimum-jerk (quintic) joint trajectories, Eqs. 3-10 of the paper.

Per joint the coefficients solve ``D a = s`` (Eq. 9, 10) with
``s = [q0, qd0, qdd0, qf, qdf, qddf]``; samples are ``t_k = t0 + k dt`` for
``k = 0..N`` with ``N = round(duration / dt)``, and past ``tf`` the final state
is held (the polynomial is evaluated at ``tf``).
"""

from dataclasses import dataclass

import numpy as np


def boundary_matrix(t0, tf):
    """
    Return the matrix D of Eq. 9 for the boundary instants t0 and tf.

    Parameters
    ----------
    t0, tf : float
        Initial and final instants of the movement.

    Returns
    -------
    numpy.ndarray
        The 6x6 matrix mapping coefficients to boundary states.

    """
    rows = []
    for t in (t0, tf):
        rows.append([1.0, t, t ** 2, t ** 3, t ** 4, t ** 5])
        rows.append([0.0, 1.0, 2 * t, 3 * t ** 2, 4 * t ** 3, 5 * t ** 4])
        rows.append([0.0, 0.0, 2.0, 6 * t, 12 * t ** 2, 20 * t ** 3])
    return np.array(rows)


def quintic_coefficients(t0, tf, start, goal, v0=0.0, vf=0.0, a0=0.0, af=0.0):
    """
    Solve Eq. 10 for one joint (a linear solve, never an inverse).

    Parameters
    ----------
    t0, tf : float
        Boundary instants, ``tf > t0``.
    start, goal : float
        Boundary positions.
    v0, vf, a0, af : float
        Boundary velocities and accelerations.

    Returns
    -------
    numpy.ndarray
        Coefficients ``a0..a5`` (lowest power first).

    """
    if not tf > t0:
        raise ValueError(f'tf must be greater than t0, got t0={t0}, tf={tf}')
    s = np.array([start, v0, a0, goal, vf, af], dtype=float)
    return np.linalg.solve(boundary_matrix(t0, tf), s)


def _polyval(coeffs, t):
    """Evaluate a polynomial with coefficients lowest power first (Horner)."""
    out = np.zeros_like(t, dtype=float)
    for c in coeffs[::-1]:
        out = out * t + c
    return out


def derivative_coefficients(coeffs):
    """Return the coefficients of the derivative polynomial (lowest power first)."""
    coeffs = np.asarray(coeffs, dtype=float)
    return coeffs[1:] * np.arange(1, coeffs.size)


@dataclass(frozen=True)
class SampledTrajectory:
    """
    A trajectory sampled at ``t_k = t0 + k dt``, arrays of shape (N+1, n_joints).

    Attributes
    ----------
    t : numpy.ndarray
        Sample instants, shape (N+1,).
    position, velocity, acceleration, jerk : numpy.ndarray
        Desired signals, exact from the polynomial.
    coefficients : numpy.ndarray
        Shape (n_joints, 6), lowest power first, in local time ``tau = t - t0``.
    dt : float
        Sample period.

    """

    t: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    jerk: np.ndarray
    coefficients: np.ndarray
    dt: float

    @property
    def n_samples(self):
        """Return the number of samples N+1."""
        return self.t.size


def sample_count(duration, dt):
    """
    Return N = round(duration / dt), validating both.

    Raises
    ------
    ValueError
        If the duration or period is not positive and finite, or N < 1.

    """
    if not (np.isfinite(duration) and duration > 0):
        raise ValueError(f'duration must be positive, got {duration}')
    if not (np.isfinite(dt) and dt > 0):
        raise ValueError(f'control period must be positive, got {dt}')
    n = int(round(duration / dt))
    if n < 1:
        raise ValueError(f'duration {duration} is shorter than one control period {dt}')
    return n


def plan(start, goal, *, t0=0.0, duration=2.0, dt=0.001,
         start_velocities=None, goal_velocities=None,
         start_accelerations=None, goal_accelerations=None):
    """
    Plan and sample a minimum-jerk trajectory for any number of joints.

    Parameters
    ----------
    start, goal : sequence of float
        Boundary positions per joint.
    t0 : float
        Initial instant.
    duration : float
        ``tf - t0``.
    dt : float
        Sample (control) period.
    start_velocities, goal_velocities, start_accelerations, goal_accelerations : sequence
        Boundary derivatives per joint (zeros when omitted).

    Returns
    -------
    SampledTrajectory
        Samples ``k = 0..round(duration/dt)``.

    """
    start = np.atleast_1d(np.asarray(start, dtype=float))
    goal = np.atleast_1d(np.asarray(goal, dtype=float))
    n_joints = start.size
    if goal.size != n_joints:
        raise ValueError(f'goal has {goal.size} values, start has {n_joints}')

    def _vec(values, name):
        if values is None:
            return np.zeros(n_joints)
        values = np.atleast_1d(np.asarray(values, dtype=float))
        if values.size != n_joints:
            raise ValueError(f'{name} has {values.size} values, expected {n_joints}')
        return values

    v0 = _vec(start_velocities, 'start_velocities')
    vf = _vec(goal_velocities, 'goal_velocities')
    a0 = _vec(start_accelerations, 'start_accelerations')
    af = _vec(goal_accelerations, 'goal_accelerations')
    n = sample_count(duration, dt)
    tf = t0 + duration
    t = t0 + np.arange(n + 1) * dt
    tc = np.minimum(t, tf)
    # Solve in local time tau = t - t0 (D at 0 and duration): the same polynomial as
    # Eq. 9 at (t0, tf), shifted, and well conditioned whatever t0 is.
    coeffs = np.array([
        quintic_coefficients(0.0, duration, start[j], goal[j], v0[j], vf[j], a0[j], af[j])
        for j in range(n_joints)])
    signals = []
    for order in range(4):
        cols = []
        for j in range(n_joints):
            c = coeffs[j]
            for _ in range(order):
                c = derivative_coefficients(c)
            cols.append(_polyval(c, tc - t0))
        signals.append(np.stack(cols, axis=1))
    return SampledTrajectory(t=t, position=signals[0], velocity=signals[1],
                             acceleration=signals[2], jerk=signals[3],
                             coefficients=coeffs, dt=float(dt))


def squared_jerk_integral(coeffs, t0, tf):
    """
    Return the exact integral of the squared jerk, Eq. 2 without the 1/2 factor.

    Parameters
    ----------
    coeffs : sequence of float
        Polynomial coefficients, lowest power first (any degree).
    t0, tf : float
        Integration bounds.

    Returns
    -------
    float
        ``integral_t0^tf (d^3 q / dt^3)^2 dt``.

    """
    c = np.asarray(coeffs, dtype=float)
    for _ in range(3):
        c = derivative_coefficients(c)
    if c.size == 0:
        return 0.0
    sq = np.polynomial.polynomial.polymul(c, c)
    integ = np.polynomial.polynomial.polyint(sq)
    return float(np.polynomial.polynomial.polyval(tf, integ)
                 - np.polynomial.polynomial.polyval(t0, integ))
