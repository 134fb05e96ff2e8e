"""
Stability margins (docs/design.md section 10) against computations made another way.

The references here share no code with :mod:`mjopd_ros.core.margins`: the plant is
discretized by ``scipy.signal.cont2discrete``, the closed loop is stepped from its
difference equations (the state matrix built column by column from unit vectors), the
frequency response comes from transfer-function polynomials (``scipy.signal.ss2tf``).
GM: the gain factor k on the whole controller at which the closed loop's eigenvalues
leave the unit circle (bisection), ``20 log10 k``. PM: a unit-gain all-pass
``H(z) = (1 - p z) / (z - p)`` in the loop adds phase lag and no gain; the p at which
the closed loop goes unstable (bisection) gives the lag at the crossover that the PM
must equal.
"""

import math

from mjopd_ros.core import margins as mg
from mjopd_ros.core.margins import Controller, loop_margins
import numpy as np
import pytest
from scipy.linalg import expm
from scipy.signal import cont2discrete, ss2tf


def reference_plant(inertia, damping, dt):
    a = np.array([[0.0, 1.0], [0.0, -damping / inertia]])
    b = np.array([[0.0], [1.0 / inertia]])
    ad, bd, _, _, _ = cont2discrete((a, b, np.eye(2), np.zeros((2, 1))), dt, method='zoh')
    return ad, bd[:, 0]


def step_matrix(loop, gain=1.0, allpass=None):
    """
    Return the closed loop's state matrix, built by stepping each unit state once.

    ``loop`` = (J, b, dt, kp, kd, ki, d, estimate, a); ``gain`` scales the controller;
    ``allpass`` p puts ``(1 - p z) / (z - p)`` between the delayed command and the plant.
    """
    inertia, damping, dt, kp, kd, ki, d, estimate, a = loop
    ad, bd = reference_plant(inertia, damping, dt)
    diff = estimate == 'difference'
    n = 2 + d + 2 * diff + (ki > 0) + (allpass is not None)

    def step(s):
        s = list(s)
        q, qd = s[0], s[1]
        line = s[2:2 + d]  # c_{k-1} ... c_{k-d}
        rest = s[2 + d:]
        qprev, vprev = (rest.pop(0), rest.pop(0)) if diff else (0.0, 0.0)
        i_prev = rest.pop(0) if ki > 0 else 0.0
        h = rest.pop(0) if allpass is not None else 0.0
        integral = i_prev + gain * ki * dt * q
        v = vprev + a * ((q - qprev) / dt - vprev) if diff else qd
        c = -(gain * kp * q + gain * kd * v + integral)
        u = line[-1] if d else c
        if allpass is not None:
            u, h = -allpass * u + (1.0 - allpass ** 2) * h, allpass * h + u
        x = ad @ np.array([q, qd]) + bd * u
        out = [x[0], x[1]] + ([c] + line[:-1] if d else [])
        out += [q, v] if diff else []
        out += [integral] if ki > 0 else []
        out += [h] if allpass is not None else []
        return out

    return np.column_stack([step(e) for e in np.eye(n)])


def stable(loop, gain=1.0, allpass=None):
    return np.max(np.abs(np.linalg.eigvals(step_matrix(loop, gain, allpass)))) < 1.0


def polynomial_response(loop, w):
    """Return L(exp(i w dt)) from transfer-function polynomials of the plant."""
    inertia, damping, dt, kp, kd, ki, d, estimate, a = loop
    ad, bd = reference_plant(inertia, damping, dt)
    z = np.exp(1j * np.asarray(w) * dt)
    num_q, den = ss2tf(ad, bd[:, None], np.array([[1.0, 0.0]]), np.zeros((1, 1)))
    num_v, _ = ss2tf(ad, bd[:, None], np.array([[0.0, 1.0]]), np.zeros((1, 1)))
    gq = np.polyval(num_q[0], z) / np.polyval(den, z)
    if estimate == 'exact':
        gv = np.polyval(num_v[0], z) / np.polyval(den, z)
    else:
        gv = a / (1.0 - (1.0 - a) / z) * (1.0 - 1.0 / z) / dt * gq
    return z ** -d * (kp * gq + kd * gv + ki * dt / (1.0 - 1.0 / z) * gq)


def bisect(inside, lo, hi, steps=60, geometric=False):
    """Return the boundary between ``inside(lo)`` True and ``inside(hi)`` False."""
    for _ in range(steps):
        mid = math.sqrt(lo * hi) if geometric else 0.5 * (lo + hi)
        lo, hi = (mid, hi) if inside(mid) else (lo, mid)
    return 0.5 * (lo + hi)


def random_loops(delay, estimate, integral, count, seed):
    """Return ``count`` stable loops (J, b, dt, kp, kd, ki, d, estimate, a) of one kind."""
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < count:
        inertia = 10 ** rng.uniform(-2, 1)
        damping = 0.0 if rng.uniform() < 0.3 else 10 ** rng.uniform(-3, 0.5) * inertia
        dt = float(rng.choice([5e-4, 1e-3, 2e-3, 8e-3]))
        f = float(rng.choice([0.0, rng.uniform(0.05, 0.4) / dt]))
        a = 1.0 - math.exp(-2 * math.pi * f * dt) if f else 1.0
        w0 = rng.uniform(0.01, 0.2) / dt / (1 + delay)
        kp = inertia * w0 ** 2
        kd = 2 * rng.uniform(0.4, 1.5) * inertia * w0
        ki = kp * w0 / rng.uniform(4, 20) if integral else 0.0
        loop = (inertia, damping, dt, kp, kd, ki, delay, estimate, a)
        if stable(loop):
            out.append(loop)
    return out


KINDS = [(d, e, i) for d in (0, 1, 3) for e in ('exact', 'difference') for i in (False, True)]


def margins_of(loop):
    inertia, damping, dt, kp, kd, ki, d, estimate, a = loop
    return loop_margins(inertia, damping, dt, kp, kd, ki, d, estimate, a)


@pytest.mark.parametrize('kind', KINDS, ids=[f'd{d}-{e}-{"pid" if i else "pd"}'
                                             for d, e, i in KINDS])
def test_margins_against_eigenvalues_of_scaled_and_phase_lagged_loops(kind):
    for n, loop in enumerate(random_loops(*kind, count=3, seed=KINDS.index(kind))):
        m = margins_of(loop)
        assert m.stable
        # GM: the controller gain factor at which the closed loop goes unstable.
        if m.gm_db is None:
            assert stable(loop, gain=1e3), loop
        else:
            k_crit = bisect(lambda k: stable(loop, gain=k), 1.0, 10 ** (m.gm_db / 20) * 4,
                            geometric=True)
            assert 20 * math.log10(k_crit) == pytest.approx(m.gm_db, abs=0.005), (n, loop)
        # PM: the all-pass lag at the crossover when the loop goes unstable.
        assert m.pm_deg is not None and m.pm_deg > 0
        p_crit = bisect(lambda p: stable(loop, allpass=p), -1 + 1e-12, 1 - 1e-12)
        z = np.exp(2j * math.pi * m.crossover_hz * loop[2])
        lag = -math.degrees(np.angle((1 - p_crit * z) / (z - p_crit)))
        assert lag == pytest.approx(m.pm_deg, abs=0.005), (n, loop)
        # The frequency response from polynomials, and |L| = 1 at the crossover.
        ctrl = Controller(*loop[2:6], loop[6], loop[7], loop[8])
        w = np.geomspace(0.1, 0.9 * math.pi / loop[2], 50)
        np.testing.assert_allclose(mg.loop_response(loop[0], loop[1], ctrl, w),
                                   polynomial_response(loop, w), rtol=1e-7)
        wc = 2 * math.pi * m.crossover_hz
        assert abs(polynomial_response(loop, [wc])[0]) == pytest.approx(1.0, abs=1e-7)


def test_closed_loop_matrix_has_the_eigenvalues_of_the_stepped_loop():
    for kind in KINDS:
        for loop in random_loops(*kind, count=2, seed=7):
            ctrl = Controller(*loop[2:6], loop[6], loop[7], loop[8])
            ours = np.sort_complex(np.linalg.eigvals(mg.closed_loop_matrix(loop[0], loop[1],
                                                                           ctrl)))
            theirs = np.sort_complex(np.linalg.eigvals(step_matrix(loop)))
            np.testing.assert_allclose(ours, theirs, atol=1e-8)


def test_continuous_time_limit_of_a_pd_on_j_s2():
    inertia, kp, kd = 2.0, 400.0, 30.0
    wc = math.sqrt((kd ** 2 + math.sqrt(kd ** 4 + 4 * inertia ** 2 * kp ** 2))
                   / (2 * inertia ** 2))
    assert abs(complex(kp, kd * wc)) == pytest.approx(inertia * wc ** 2)
    m = loop_margins(inertia, 0.0, 1e-6, kp, kd)
    assert m.pm_deg == pytest.approx(math.degrees(math.atan(kd * wc / kp)), abs=0.01)
    assert m.crossover_hz == pytest.approx(wc / (2 * math.pi), rel=1e-6)
    assert m.stable


def test_the_nyquist_frequency_is_a_phase_crossover_when_l_is_negative_there():
    # Exact velocity, no delay, J s^2: L(-1) = -Kd dt / (2 J), the GM is there.
    inertia, dt, kd = 0.5, 1e-3, 20.0
    m = loop_margins(inertia, 0.0, dt, 300.0, kd)
    assert m.gm_db == pytest.approx(20 * math.log10(2 * inertia / (kd * dt)), abs=1e-9)
    assert m.gm_hz == pytest.approx(0.5 / dt)
    # Differenced velocity: the ZOH zero of J s^2 at z = -1 makes L(-1) = 0, no crossover
    # there; the GM is the delay's phase crossover, and the loop's gain limit.
    loop = (inertia, 0.0, dt, 300.0, kd, 0.0, 1, 'difference', 1.0)
    m = margins_of(loop)
    assert m.gm_hz < 0.45 / dt
    k_crit = bisect(lambda k: stable(loop, gain=k), 1.0, 100.0, geometric=True)
    assert 20 * math.log10(k_crit) == pytest.approx(m.gm_db, abs=0.005)


def test_gains_past_the_gain_margin_are_unstable_with_a_negative_phase_margin():
    stable = loop_margins(1.0, 0.0, 1e-3, 100.0, 20.0, delay=2)
    assert stable.stable and stable.pm_deg > 45 and stable.gm_db > 6
    scale = 2 * 10 ** (stable.gm_db / 20)  # twice the gain the margin allows
    m = loop_margins(1.0, 0.0, 1e-3, 100.0 * scale, 20.0 * scale, delay=2)
    assert not m.stable and m.spectral_radius > 1
    assert m.pm_deg < 0


def test_no_crossover_is_none():
    m = loop_margins(1.0, 1e4, 1e-3, 1e-3, 0.0)  # |L| < 1 everywhere, phase above -180
    assert (m.pm_deg, m.crossover_hz) == (None, None)
    assert m.as_dict() == {'pm_deg': None, 'gm_db': m.gm_db, 'crossover_hz': None,
                           'stable': True}


@pytest.mark.parametrize('inertia, damping, dt', [
    (1.0, 0.0, 1e-3), (0.01, 0.003, 1e-3), (2.0, 5.0, 1e-2), (1e-3, 3.0, 1e-2),
    (1.0, 1e-9, 1e-3), (0.1, 7.0, 0.1)])
def test_discretize_equals_the_matrix_exponential(inertia, damping, dt):
    m = np.zeros((3, 3))
    m[0, 1], m[1, 1], m[1, 2] = 1.0, -damping / inertia, 1.0 / inertia
    e = expm(m * dt)
    ad, bd = mg.discretize(inertia, damping, dt)
    np.testing.assert_allclose(ad, e[:2, :2], rtol=1e-13, atol=1e-300)
    np.testing.assert_allclose(bd, e[:2, 2], rtol=1e-13)


def test_a_batch_equals_its_loops_one_by_one():
    ctrl = Controller(1e-3, 900.0, 40.0, 2000.0, 1, 'difference', 0.4)
    inertias = [0.2, 0.5, 1.3]
    batch = mg.batch_margins(inertias, 0.1, ctrl)
    for inertia, m in zip(inertias, batch):
        assert m == loop_margins(inertia, 0.1, 1e-3, 900.0, 40.0, 2000.0, 1, 'difference',
                                 0.4)
    per_loop = mg.batch_margins(inertias, 0.1, ctrl, kp=[900.0, 100.0, 900.0])
    assert per_loop[0] == batch[0] and per_loop[2] == batch[2]
    assert per_loop[1] == loop_margins(0.5, 0.1, 1e-3, 100.0, 40.0, 2000.0, 1,
                                       'difference', 0.4)


@pytest.mark.parametrize('kwargs, match', [
    ({'dt': 0.0}, 'dt must be finite and > 0'),
    ({'kp': -1.0}, 'kp must be finite and >= 0'),
    ({'delay': 1.5}, 'delay must be an integer >= 0'),
    ({'velocity_estimate': 'kalman'}, 'velocity_estimate must be one of exact, difference'),
    ({'filter_coefficient': 1.5}, r'filter_coefficient must be in \(0, 1\]'),
])
def test_bad_loop_values_are_refused(kwargs, match):
    values = {'dt': 1e-3, 'kp': 1.0, 'kd': 1.0}
    values.update(kwargs)
    with pytest.raises(ValueError, match=match):
        Controller(**values)
    with pytest.raises(ValueError, match='inertia must be finite and > 0'):
        loop_margins(0.0, 0.0, 1e-3, 1.0, 1.0)
