"""
Stability margins of one joint's linear loop (docs/design.md section 10).

The plant of joint j at one configuration is ``J qdd = u - b qd``: state ``x = (q, qd)``,
``xdot = (qd, (u - b qd) / J)``, discretized exactly with a zero-order hold at the
control period ``dt`` (:func:`discretize`, ``scipy.linalg.expm`` of the augmented
matrix ``[[A, B], [0, 0]] dt``), outputs ``q_k`` and ``qd_k``. The controller in
feedback form is ``u_k = -(Kp q_k + Kd v_k + I_k)``, applied ``d`` samples late
(``command_delay``), with ``I_k = I_{k-1} + Ki dt q_k`` (the current error included,
clamps ignored) and ``v_k = qd_k`` (``exact``) or section 7's estimate
``v_k = v_{k-1} + a ((q_k - q_{k-1}) / dt - v_{k-1})``.

Loop gain at the plant input, evaluated from the state-space form (a 2 x 2 solve by
Cramer's rule, vectorized over frequency; ``z - 1`` and ``1 - 1/z`` by ``expm1``)::

    L(z) = z^-d [Kp G_q + Kd G_v + Ki dt / (1 - 1/z) G_q],   G = C (zI - A_d)^-1 B_d,
    G_v = G_qd (exact) or F(z) (1 - 1/z) / dt G_q,   F(z) = a / (1 - (1 - a) / z).

Margins on ``w`` from :data:`W_MIN` to ``pi / dt`` (:func:`frequency_grid`: a geometric
grid plus a linear one dense enough for the delay's phase, refined where the phase
moves more than :data:`MAX_PHASE_STEP` between points; the phase unwrapped along w):

- PM = the minimum over gain crossovers (``|L| = 1``) of ``180 + angle L`` in degrees,
  taken into (-180, 180]; ``crossover_hz`` is that crossover's frequency;
- GM = the minimum over phase crossovers (unwrapped phase ``= -180 + 360 m``) where
  ``|L| < 1`` of ``-20 log10 |L|`` dB; the Nyquist frequency counts as one when
  ``L(-1)`` (evaluated at ``z = -1`` exactly) is negative. ``L(-1)`` smaller than
  :data:`ZERO_TOLERANCE` times its terms is zero (the ZOH zero of ``J s^2`` at
  ``z = -1``: no crossover there);
- every crossover is refined by bisection on the exact ``L`` between its grid points
  (:data:`BISECTIONS` halvings: far below 0.01 deg and 0.01 dB); no crossover gives None.

``stable``: every eigenvalue of the closed loop's state matrix
(:func:`closed_loop_matrix`) strictly inside the unit circle.
"""

from dataclasses import dataclass
import math
from typing import NamedTuple

import numpy as np

VELOCITY_ESTIMATES = ('exact', 'difference')
W_MIN = 1e-3
"""Lowest frequency of the analysis (rad/s)."""
GEOMETRIC_POINTS = 400
"""Points of the geometric part of the frequency grid."""
LINEAR_POINTS = 32
"""Points of the linear part of the grid per sample of delay (plus one)."""
MAX_PHASE_STEP = 0.4
"""Largest phase change between grid points (rad) before the interval is refined."""
REFINE_ROUNDS = 6
BISECTIONS = 56
NYQUIST_GAP = 1e-9
"""The grid ends at ``(1 - NYQUIST_GAP) pi / dt``; the Nyquist point is evaluated apart."""
ZERO_TOLERANCE = 1e-12
"""``L(-1)`` within this fraction of its terms' magnitude is zero (cancellation)."""


@dataclass(frozen=True)
class LoopMargins:
    """
    Margins of one loop.

    Attributes
    ----------
    pm_deg : float or None
        Phase margin (deg, in (-180, 180]); None without a gain crossover.
    gm_db : float or None
        Gain margin (dB); None without a phase crossover where ``|L| < 1``.
    crossover_hz : float or None
        Frequency of the gain crossover that sets the PM (Hz).
    stable : bool
        Every closed-loop eigenvalue strictly inside the unit circle.
    gm_hz : float or None
        Frequency of the phase crossover that sets the GM (Hz).
    spectral_radius : float
        The largest closed-loop eigenvalue modulus.

    """

    pm_deg: object
    gm_db: object
    crossover_hz: object
    stable: bool
    gm_hz: object = None
    spectral_radius: float = math.nan

    def as_dict(self):
        """Return ``{pm_deg, gm_db, crossover_hz, stable}`` (None for no crossover)."""
        return {'pm_deg': self.pm_deg, 'gm_db': self.gm_db,
                'crossover_hz': self.crossover_hz, 'stable': self.stable}


def _check(value, name, low, low_open=False):
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise ValueError(f'{name} must be a number, got {value!r}')
    value = float(value)
    if not math.isfinite(value) or value < low or (low_open and value == low):
        relation = '>' if low_open else '>='
        raise ValueError(f'{name} must be finite and {relation} {low:g}, got {value!r}')
    return value


@dataclass(frozen=True)
class Controller:
    """
    The controller of a loop and what it measures (shared by a batch of plants).

    Attributes
    ----------
    dt : float
        Control period (s).
    kp, kd, ki : float
        Gains (N m/rad, N m s/rad, N m/(rad s)); ``ki = 0`` is PD (no integral state).
    delay : int
        ``command_delay`` d (samples).
    velocity_estimate : str
        'exact' or 'difference'.
    filter_coefficient : float
        The low-pass coefficient ``a`` in (0, 1] (1 = no filter; unused when exact).

    """

    dt: float
    kp: float
    kd: float
    ki: float = 0.0
    delay: int = 0
    velocity_estimate: str = 'exact'
    filter_coefficient: float = 1.0

    def __post_init__(self):
        """Validate every value (ValueError naming it)."""
        set_ = object.__setattr__
        set_(self, 'dt', _check(self.dt, 'dt', 0.0, low_open=True))
        if math.pi / self.dt <= W_MIN:
            raise ValueError(f'dt must be below {math.pi / W_MIN:g} s, got {self.dt!r}')
        for name in ('kp', 'kd', 'ki'):
            set_(self, name, _check(getattr(self, name), name, 0.0))
        if isinstance(self.delay, bool) or not isinstance(self.delay, (int, np.integer)) \
                or self.delay < 0:
            raise ValueError(f'delay must be an integer >= 0, got {self.delay!r}')
        set_(self, 'delay', int(self.delay))
        if self.velocity_estimate not in VELOCITY_ESTIMATES:
            raise ValueError(f'velocity_estimate must be one of '
                             f'{", ".join(VELOCITY_ESTIMATES)}, got {self.velocity_estimate!r}')
        a = _check(self.filter_coefficient, 'filter_coefficient', 0.0, low_open=True)
        if a > 1.0:
            raise ValueError(f'filter_coefficient must be in (0, 1], got {a!r}')
        set_(self, 'filter_coefficient', a)

    @property
    def exact(self):
        """Return True for the exact velocity."""
        return self.velocity_estimate == 'exact'

    def scaled(self, factor):
        """Return the controller with Kp, Kd and Ki multiplied by ``factor``."""
        return Controller(self.dt, self.kp * factor, self.kd * factor, self.ki * factor,
                          self.delay, self.velocity_estimate, self.filter_coefficient)


def _phi2(x):
    """Return ``(exp(-x) - 1 + x) / x^2`` (a series below 0.01, no cancellation)."""
    small = np.abs(x) < 1e-2
    safe = np.where(small, 1.0, x)
    direct = (np.expm1(-safe) + safe) / safe ** 2
    series = 0.5 - x / 6.0 + x ** 2 / 24.0 - x ** 3 / 120.0 + x ** 4 / 720.0 - x ** 5 / 5040.0
    return np.where(small, series, direct)


def discretize(inertia, damping, dt):
    """
    Return ``(A_d, B_d)`` of the zero-order-hold plant, shapes (..., 2, 2) and (..., 2).

    ``expm([[0, 1, 0], [0, -b/J, 1/J], [0, 0, 0]] dt)`` in closed form (exact, and far
    faster than ``scipy.linalg.expm`` for a batch; the tests compare the two): with
    ``x = b dt / J``, ``A_d = [[1, dt phi1], [0, exp(-x)]]``,
    ``B_d = [dt^2 / J phi2, dt / J phi1]``, ``phi1 = (1 - exp(-x)) / x``,
    ``phi2 = (exp(-x) - 1 + x) / x^2``. ``inertia`` and ``damping`` broadcast.
    """
    inertia, damping = np.broadcast_arrays(np.asarray(inertia, dtype=float),
                                           np.asarray(damping, dtype=float))
    x = damping * dt / inertia
    safe = np.where(x == 0, 1.0, x)
    phi1 = np.where(x == 0, 1.0, -np.expm1(-safe) / safe)
    ad = np.zeros(inertia.shape + (2, 2))
    ad[..., 0, 0] = 1.0
    ad[..., 0, 1] = dt * phi1
    ad[..., 1, 1] = np.exp(-x)
    bd = np.stack([dt ** 2 / inertia * _phi2(x), dt / inertia * phi1], axis=-1)
    return ad, bd


class _Loops(NamedTuple):
    """A batch of loops: plant ``ad`` (L, 2, 2), ``bd`` (L, 2); gains ``kp``, ``kd`` (L,)."""

    ad: np.ndarray
    bd: np.ndarray
    kp: np.ndarray
    kd: np.ndarray

    def take(self, rows):
        """Return the loops ``rows`` (an index array), one per element."""
        return _Loops(self.ad[rows], self.bd[rows], self.kp[rows], self.kd[rows])

    def column(self):
        """Return the batch shaped to broadcast against a frequency axis."""
        return _Loops(self.ad[:, None], self.bd[:, None], self.kp[:, None], self.kd[:, None])


def _plant_terms(ad, bd, z1):
    """Return ``(G_q, G_qd)`` of ``C (zI - A_d)^-1 B_d`` given ``z1 = z - 1`` (Cramer)."""
    p = z1 + (1.0 - ad[..., 0, 0])
    s = z1 + (1.0 - ad[..., 1, 1])
    det = p * s - ad[..., 0, 1] * ad[..., 1, 0]
    gq = (s * bd[..., 0] + ad[..., 0, 1] * bd[..., 1]) / det
    gqd = (ad[..., 1, 0] * bd[..., 0] + p * bd[..., 1]) / det
    return gq, gqd


def _response(loops, ctrl, theta):
    """Return ``L(exp(i theta))``, ``theta = w dt`` broadcast with the batch."""
    z1 = np.expm1(1j * theta)
    back = -np.expm1(-1j * theta)  # 1 - 1/z
    gq, gqd = _plant_terms(loops.ad, loops.bd, z1)
    if ctrl.exact:
        gv = gqd
    else:
        a = ctrl.filter_coefficient
        gv = a / (1.0 - (1.0 - a) * np.exp(-1j * theta)) * back / ctrl.dt * gq
    total = loops.kp * gq + loops.kd * gv
    if ctrl.ki > 0:
        total = total + ctrl.ki * ctrl.dt / back * gq
    if ctrl.delay:
        total = total * np.exp(-1j * ctrl.delay * theta)
    return total


def _cancelled(value, terms):
    """Return ``value`` with exact zeros where it is round-off of its ``terms``."""
    return np.where(np.abs(value) <= ZERO_TOLERANCE * sum(np.abs(t) for t in terms), 0.0,
                    value)


def _nyquist(loops, ctrl):
    """Return ``L(-1)`` (real, per loop), exact zeros where the terms cancel."""
    ad, bd = loops.ad, loops.bd
    p = -1.0 - ad[..., 0, 0]
    s = -1.0 - ad[..., 1, 1]
    det = p * s - ad[..., 0, 1] * ad[..., 1, 0]
    terms = (s * bd[..., 0], ad[..., 0, 1] * bd[..., 1])
    gq = _cancelled(terms[0] + terms[1], terms) / det
    gqd = (ad[..., 1, 0] * bd[..., 0] + p * bd[..., 1]) / det
    if ctrl.exact:
        gv = gqd
    else:
        a = ctrl.filter_coefficient
        gv = a / (2.0 - a) * 2.0 / ctrl.dt * gq
    terms = [loops.kp * gq, loops.kd * gv]
    if ctrl.ki > 0:
        terms.append(ctrl.ki * ctrl.dt / 2.0 * gq)
    return _cancelled(sum(terms), terms) * (-1.0) ** ctrl.delay


def frequency_grid(dt, delay=0):
    """Return the base grid (rad/s): geometric from W_MIN, plus linear for the delay."""
    w_end = math.pi / dt * (1.0 - NYQUIST_GAP)
    n_linear = LINEAR_POINTS * (int(delay) + 1)
    grid = np.concatenate([np.geomspace(W_MIN, w_end, GEOMETRIC_POINTS),
                           np.linspace(w_end / n_linear, w_end, n_linear)])
    return np.unique(grid[grid >= W_MIN])


def _refined_response(loops, ctrl):
    """Return ``(w, L)`` on the grid refined until no phase step exceeds MAX_PHASE_STEP."""
    w = frequency_grid(ctrl.dt, ctrl.delay)
    wide = loops.column()
    response = _response(wide, ctrl, w * ctrl.dt)
    for _ in range(REFINE_ROUNDS):
        step = np.abs(np.angle(response[:, 1:] * np.conj(response[:, :-1])))
        coarse = np.flatnonzero(np.any(~(step <= MAX_PHASE_STEP), axis=0))
        if coarse.size == 0:
            break
        fractions = np.linspace(0.0, 1.0, 9)[1:-1]
        extra = (w[coarse, None] + (w[coarse + 1] - w[coarse])[:, None] * fractions).ravel()
        w_new = np.concatenate([w, extra])
        order = np.argsort(w_new, kind='stable')
        w = w_new[order]
        response = np.concatenate([response, _response(wide, ctrl, extra * ctrl.dt)],
                                  axis=1)[:, order]
    return w, response


def _bisect(loops, ctrl, lo, hi, side, phase=None):
    """
    Return the frequencies where ``side`` changes, by bisection between ``lo`` and ``hi``.

    ``side(L, unwrapped phase)`` returns booleans, different at ``lo`` and at ``hi``; with
    ``phase`` (the unwrapped phase at ``lo``) the phase is carried along.
    """
    side_lo = side(_response(loops, ctrl, lo * ctrl.dt), phase)
    for _ in range(BISECTIONS):
        mid = 0.5 * (lo + hi)
        response = _response(loops, ctrl, mid * ctrl.dt)
        mid_phase = None if phase is None else \
            phase + np.angle(response * np.exp(-1j * phase))
        at_lo = side(response, mid_phase) == side_lo
        lo = np.where(at_lo, mid, lo)
        hi = np.where(at_lo, hi, mid)
        if phase is not None:
            phase = np.where(at_lo, mid_phase, phase)
    return 0.5 * (lo + hi)


def _gain_crossovers(loops, ctrl, w, response):
    """Return ``(loop index, frequency, PM deg)`` arrays of every gain crossover."""
    above = np.abs(response) > 1.0
    rows, cols = np.nonzero(above[:, 1:] != above[:, :-1])
    if rows.size == 0:
        return rows, np.zeros(0), np.zeros(0)
    some = loops.take(rows)
    wc = _bisect(some, ctrl, w[cols], w[cols + 1], lambda r, _: np.abs(r) > 1.0)
    pm = 180.0 + np.degrees(np.angle(_response(some, ctrl, wc * ctrl.dt)))
    return rows, wc, np.where(pm > 180.0, pm - 360.0, pm)


def _phase_crossovers(loops, ctrl, w, response):
    """Return ``(loop index, frequency, |L|)`` of every phase crossover on the grid."""
    phase = np.unwrap(np.angle(response), axis=1)
    level = np.floor((phase + math.pi) / (2.0 * math.pi))
    rows, cols = np.nonzero(level[:, 1:] != level[:, :-1])
    if rows.size == 0:
        return rows, np.zeros(0), np.zeros(0)
    target = -math.pi + 2.0 * math.pi * np.maximum(level[rows, cols], level[rows, cols + 1])
    some = loops.take(rows)
    wp = _bisect(some, ctrl, w[cols], w[cols + 1], lambda r, ph: ph >= target,
                 phase=phase[rows, cols])
    return rows, wp, np.abs(_response(some, ctrl, wp * ctrl.dt))


def _closed_loop_matrices(loops, ctrl):
    """Return the closed-loop state matrices, shape (L, n, n) (see closed_loop_matrix)."""
    d = ctrl.delay
    diff = not ctrl.exact
    integral = ctrl.ki > 0
    n = 2 + d + (2 if diff else 0) + (1 if integral else 0)
    count = loops.kp.shape[0]
    prev_q, prev_v, i_state = 2 + d, 3 + d, n - 1
    v_row = np.zeros(n)
    if diff:
        a = ctrl.filter_coefficient
        v_row[0], v_row[prev_q], v_row[prev_v] = a / ctrl.dt, -a / ctrl.dt, 1.0 - a
    else:
        v_row[1] = 1.0
    i_row = np.zeros(n)
    if integral:
        i_row[0], i_row[i_state] = ctrl.ki * ctrl.dt, 1.0
    command = -loops.kd[:, None] * v_row - i_row
    command[:, 0] -= loops.kp
    applied = command if d == 0 else np.broadcast_to(np.eye(n)[2 + d - 1], (count, n))
    t = np.zeros((count, n, n))
    t[:, 0:2, 0:2] = loops.ad
    t[:, 0:2, :] += loops.bd[:, :, None] * applied[:, None, :]
    if d:
        t[:, 2, :] = command
        for i in range(1, d):
            t[:, 2 + i, 2 + i - 1] = 1.0
    if diff:
        t[:, prev_q, 0] = 1.0
        t[:, prev_v, :] = v_row
    if integral:
        t[:, i_state, :] = i_row
    return t


def _batch(inertias, damping, ctrl, kp=None, kd=None):
    """Return the :class:`_Loops` of the inputs of :func:`batch_margins` (validated)."""
    inertias = np.atleast_1d(np.asarray(inertias, dtype=float))
    if inertias.ndim != 1 or not np.all(np.isfinite(inertias) & (inertias > 0)):
        raise ValueError(f'inertia must be finite and > 0, got {inertias.tolist()!r}')
    damping = np.broadcast_to(np.asarray(damping, dtype=float), inertias.shape)
    if not np.all(np.isfinite(damping) & (damping >= 0)):
        raise ValueError(f'damping must be finite and >= 0, got {damping.tolist()!r}')
    gains = []
    for name, value, default in (('kp', kp, ctrl.kp), ('kd', kd, ctrl.kd)):
        value = np.broadcast_to(np.asarray(default if value is None else value, dtype=float),
                                inertias.shape)
        if not np.all(np.isfinite(value) & (value >= 0)):
            raise ValueError(f'{name} must be finite and >= 0, got {value.tolist()!r}')
        gains.append(value)
    ad, bd = discretize(inertias, damping, ctrl.dt)
    return _Loops(ad, bd, *gains)


def _lowest(rows, values, count):
    """Return, per loop, the index into ``values`` of its lowest one (-1 for none)."""
    best = np.full(count, -1)
    if rows.size:
        order = np.lexsort((values, rows))
        first = np.unique(rows[order], return_index=True)
        best[first[0]] = order[first[1]]
    return best


def batch_margins(inertias, damping, ctrl, kp=None, kd=None):
    """
    Return a :class:`LoopMargins` per loop of a batch sharing period, delay and estimate.

    Parameters
    ----------
    inertias : array_like
        ``J`` of each loop (kg m^2, > 0), shape (loops,).
    damping : float or array_like
        ``b`` (N m s/rad, >= 0), one or per loop.
    ctrl : Controller
        Period, delay, velocity estimate, Ki and (unless given here) Kp and Kd.
    kp, kd : array_like, optional
        Per-loop Kp and Kd instead of the controller's.

    """
    loops = _batch(inertias, damping, ctrl, kp, kd)
    count = loops.kp.shape[0]
    w, response = _refined_response(loops, ctrl)
    g_rows, wc, pm = _gain_crossovers(loops, ctrl, w, response)
    p_rows, wp, magnitude = _phase_crossovers(loops, ctrl, w, response)
    keep = (magnitude > 0.0) & (magnitude < 1.0)
    nyquist = _nyquist(loops, ctrl)
    at_nyquist = np.flatnonzero((nyquist > -1.0) & (nyquist < 0.0))
    p_rows = np.concatenate([p_rows[keep], at_nyquist])
    wp = np.concatenate([wp[keep], np.full(at_nyquist.size, math.pi / ctrl.dt)])
    gm = -20.0 * np.log10(np.concatenate([magnitude[keep], -nyquist[at_nyquist]]))
    radius = np.max(np.abs(np.linalg.eigvals(_closed_loop_matrices(loops, ctrl))), axis=1)
    best_pm, best_gm = _lowest(g_rows, pm, count), _lowest(p_rows, gm, count)
    out = []
    for i in range(count):
        g, p = best_pm[i], best_gm[i]
        out.append(LoopMargins(
            None if g < 0 else float(pm[g]), None if p < 0 else float(gm[p]),
            None if g < 0 else float(wc[g] / (2.0 * math.pi)), bool(radius[i] < 1.0),
            None if p < 0 else float(wp[p] / (2.0 * math.pi)), float(radius[i])))
    return out


def closed_loop_matrix(inertia, damping, ctrl):
    """
    Return the closed loop's state matrix T: ``s_{k+1} = T s_k``.

    The state ``s_k = (q_k, qd_k, c_{k-1}, ..., c_{k-d}, q_{k-1}, v_{k-1}, I_{k-1})``:
    the plant, the delay line of the last d commands (none when d = 0), the estimator's
    previous position and filtered velocity (``difference`` only) and the integral
    state (``Ki > 0`` only). One step: ``I_k = I_{k-1} + Ki dt q_k``, ``v_k`` of the
    estimate, ``c_k = -(Kp q_k + Kd v_k + I_k)``, ``x_{k+1} = A_d x_k + B_d c_{k-d}``.
    """
    return _closed_loop_matrices(_batch([inertia], damping, ctrl), ctrl)[0]


def loop_margins(inertia, damping, dt, kp, kd, ki=0.0, delay=0, velocity_estimate='exact',
                 filter_coefficient=1.0):
    """
    Return the :class:`LoopMargins` of one loop (see the module text).

    Parameters
    ----------
    inertia, damping : float
        ``J = M(q)_jj`` (kg m^2) and the viscous damping ``b`` (N m s/rad).
    dt : float
        Control period (s).
    kp, kd, ki : float
        Gains; ``ki = 0`` is PD.
    delay : int
        Command delay d (samples).
    velocity_estimate : str
        'exact' or 'difference'.
    filter_coefficient : float
        ``a = 1 - exp(-2 pi f dt)`` (1 without a filter), as
        :meth:`mjopd_ros.core.sensing.Sensing.filter_coefficient`.

    """
    ctrl = Controller(dt, kp, kd, ki, delay, velocity_estimate, filter_coefficient)
    return batch_margins([inertia], damping, ctrl)[0]


def loop_response(inertia, damping, ctrl, w):
    """Return ``L(exp(i w dt))`` of one loop at the frequencies ``w`` (rad/s)."""
    loops = _batch([inertia], damping, ctrl)
    return _response(loops.take(0), ctrl, np.asarray(w, dtype=float) * ctrl.dt)
