"""
Unit tests of :mod:`mjopd_ros.core.ziegler_nichols`, the paper's baseline tuning.

The growth and period estimators are checked on synthetic sinusoids; the
bracket and bisection logic of
:class:`~mjopd_ros.core.ziegler_nichols.UltimateGainExperiment` on a fake
``simulate`` whose stability threshold is known (the error oscillates with
envelope ``exp(log(kp / 1234) t)``, so it grows iff kp > 1234); and the real
experiment on the default task against independent checks of stability
(peak-to-peak envelope) and period (spectrum peak).
"""

import math

from mjopd_ros.core import rollout, ziegler_nichols as zn
from mjopd_ros.core.gains import preset
from mjopd_ros.robots.models import paper_task
import numpy as np
import pytest

THRESHOLD = 1234.0
PERIOD = 0.04  # 40 samples of 1 ms: the extrema fall on samples.
T = np.arange(1001) * 0.001


class FakePlant:
    """A simulate function whose tested joint oscillates, growing iff kp > THRESHOLD."""

    def __init__(self, joint, diverge_above=math.inf, stable=False):
        self.joint = joint
        self.diverge_above = diverge_above
        self.stable = stable
        self.calls = []

    def __call__(self, task, kp, kd):
        """Return a record with the synthetic error on the tested joint."""
        self.calls.append((task, tuple(kp), tuple(kd)))
        traj = task.trajectory
        gain = kp[self.joint]
        rate = -1.0 if self.stable else math.log(gain / THRESHOLD)
        error = 0.001 * np.exp(rate * traj.t) * np.sin(2 * math.pi * traj.t / PERIOD)
        q = np.tile(np.asarray(task.start, dtype=float), (traj.n_samples, 1))
        q[:, self.joint] -= error
        zeros = np.zeros_like(q)
        if gain > self.diverge_above:
            return rollout.RolloutRecord.from_arrays(traj, q[:50], zeros[:50], zeros[:50],
                                                     status=rollout.DIVERGED)
        return rollout.RolloutRecord.from_arrays(traj, q, zeros, zeros)


def test_extrema_indices():
    """Check extrema() finds the interior local maxima and minima only."""
    np.testing.assert_array_equal(zn.extrema(np.array([0.0, 1.0, 0.0, -1.0, 0.0])), [1, 3])
    assert zn.extrema(np.arange(10.0)).size == 0
    assert zn.extrema(np.zeros(10)).size == 0


@pytest.mark.parametrize('rate', [-3.0, -0.5, 0.7, 2.0])
def test_growth_of_sampled_exponential_sinusoids(rate):
    """Check growth equals the envelope rate on damped and growing sinusoids."""
    error = np.exp(rate * T) * np.sin(2 * math.pi * T / PERIOD)
    growth, n_extrema = zn.oscillation_growth(T, error)
    assert n_extrema == 50
    assert growth == pytest.approx(rate, rel=1e-6)
    assert (growth > 0) == (rate > 0)


def test_growth_with_extrema_between_samples():
    """Check the growth sign and size when the period is not a multiple of the sample."""
    for rate in (-1.0, 1.0):
        error = np.exp(rate * T) * np.cos(2 * math.pi * T / 0.0337 + 0.3)
        growth, _ = zn.oscillation_growth(T, error)
        assert growth == pytest.approx(rate, rel=0.05)


def test_growth_of_steady_oscillation_is_zero():
    """Check a constant-amplitude oscillation has (numerically) zero growth."""
    growth, _ = zn.oscillation_growth(T, np.sin(2 * math.pi * T / PERIOD))
    assert abs(growth) < 1e-9


def test_growth_without_oscillation():
    """Check fewer than three extrema count as -inf growth (no oscillation)."""
    assert zn.oscillation_growth(T, np.exp(-T)) == (-math.inf, 0)
    growth, n_extrema = zn.oscillation_growth(T, np.sin(math.pi * T))
    assert growth == -math.inf and n_extrema == 1


def test_period_of_sinusoids():
    """Check the period from successive extrema on aligned and unaligned sinusoids."""
    assert zn.oscillation_period(T, np.exp(-T) * np.sin(2 * math.pi * T / PERIOD)) == \
        pytest.approx(PERIOD, abs=1e-12)
    assert zn.oscillation_period(T, np.cos(2 * math.pi * T / 0.0337 + 0.3)) == \
        pytest.approx(0.0337, rel=0.01)
    assert math.isnan(zn.oscillation_period(T, np.exp(-T)))


def test_bisection_finds_known_threshold():
    """Check Ku is within the tolerance of the fake's threshold 1234 and Tu its period."""
    plant = FakePlant(joint=1)
    result = zn.run(paper_task(), 1, plant)
    assert abs(result.ku / THRESHOLD - 1.0) < 1e-3
    assert result.tu == pytest.approx(PERIOD, abs=1e-9)
    assert result.kp == pytest.approx(0.8 * result.ku, rel=1e-15)
    assert result.kd == pytest.approx(result.kp * PERIOD / 8.0, rel=1e-9)
    assert result.joint == 1 and result.rollouts == len(plant.calls) == len(result.trials) + 1
    for kp, growth, unstable in result.trials:
        assert unstable == (kp > THRESHOLD)
        assert growth == pytest.approx(math.log(kp / THRESHOLD), rel=1e-6, abs=1e-9)
    # Doubling from the guess until unstable, then geometric bisection.
    kps = [trial[0] for trial in result.trials]
    assert kps[:3] == pytest.approx([1000.0, 2000.0, math.sqrt(2e6)])
    assert plant.calls[-1][1][1] == result.ku


def test_bracket_halves_from_an_unstable_guess():
    """Check a guess above the threshold is halved until stable, then bisected."""
    result = zn.run(paper_task(), 1, FakePlant(joint=1), kp_guess=1e5, tolerance=1e-4)
    kps = [trial[0] for trial in result.trials]
    assert kps[:8] == pytest.approx([1e5 / 2 ** i for i in range(8)])
    assert [trial[2] for trial in result.trials[:8]] == [True] * 7 + [False]
    assert abs(result.ku / THRESHOLD - 1.0) < 1e-4


def test_diverged_rollouts_count_as_unstable():
    """Check a diverged rollout is unstable (growth inf) while bracketing."""
    plant = FakePlant(joint=0, diverge_above=1.5 * THRESHOLD)
    result = zn.run(paper_task(), 0, plant, kp_guess=300.0)
    assert abs(result.ku / THRESHOLD - 1.0) < 1e-3
    diverged = [trial for trial in result.trials if trial[0] > 1.5 * THRESHOLD]
    assert diverged and all(g == math.inf and u for _, g, u in diverged)


def test_experiment_rollouts_use_step_setpoint_and_hold_gains():
    """Check every rollout: constant set point start + step, Kd = 0 on the tested joint."""
    plant = FakePlant(joint=1)
    base = paper_task(start=(0.2, -0.1), goal=(1.0, 1.0))
    hold = ((500.0, 50.0), (20.0, 2.0))
    zn.run(base, 1, plant, step=0.002, duration=0.5, hold_gains=hold)
    for task, kp, kd in plant.calls:
        assert task.start == task.goal == pytest.approx((0.2, -0.098))
        assert task.initial_positions == (0.2, -0.1) and task.duration == 0.5
        assert kp[0] == 500.0 and kd == (20.0, 0.0)
    default = zn.UltimateGainExperiment(paper_task(), 0)
    assert default.gains_for(42.0) == ((42.0, preset('zn-pd-paper')[0][1]),
                                       (0.0, preset('zn-pd-paper')[1][1]))


def test_no_ultimate_gain_raises():
    """Check a plant that never goes unstable stops at max_rollouts with a clear message."""
    with pytest.raises(RuntimeError, match=r'no ultimate gain found for joint2 within 12 '
                                           r'rollouts'):
        zn.run(paper_task(), 1, FakePlant(joint=1, stable=True), max_rollouts=12)


def test_no_oscillation_at_ku_raises_and_misuse():
    """Check a flat response at Ku raises, and ask/result misuse is refused."""
    experiment = zn.UltimateGainExperiment(paper_task(), 1)
    with pytest.raises(RuntimeError, match=r'the experiment is not done'):
        experiment.result()
    plant = FakePlant(joint=1)
    while not experiment._measuring:
        experiment.tell(plant(*experiment.ask()))
    task, _, _ = experiment.ask()
    flat = np.tile(np.asarray(task.start), (task.trajectory.n_samples, 1))
    record = rollout.RolloutRecord.from_arrays(task.trajectory, flat, flat, flat)
    with pytest.raises(RuntimeError, match=r'joint2 does not oscillate at Ku='):
        experiment.tell(record)


@pytest.mark.parametrize('kwargs, match', [
    ({'joint': 2}, r'joint must be an index from 0 to 1, got 2'),
    ({'step': 0.0}, r'step must be positive, got 0\.0'),
    ({'kp_guess': -1.0}, r'kp_guess must be positive, got -1\.0'),
    ({'kp_guess': math.inf}, r'kp_guess must be positive, got inf'),
    ({'tolerance': 1.0}, r'tolerance must be in \(0, 1\), got 1\.0'),
])
def test_invalid_options(kwargs, match):
    """Check invalid experiment options raise ValueError naming them."""
    options = {'joint': 1}
    options.update(kwargs)
    joint = options.pop('joint')
    with pytest.raises(ValueError, match=match):
        zn.UltimateGainExperiment(paper_task(), joint, **options)


def _envelope_ratio(experiment, kp):
    """Return the peak-to-peak error at the end over that at the start (after 0.1 s)."""
    kps, kds = experiment.gains_for(kp)
    record = rollout.simulate(experiment.task, kps, kds)
    assert record.ok
    error = experiment.error(record)
    return np.ptp(error[-200:]) / np.ptp(error[100:300]), record, error


@pytest.mark.parametrize('joint', [1, 0])
def test_real_run_on_default_task(joint):
    """Check the real experiment: Ku separates decay from growth, Tu is the oscillation period."""
    result = zn.run(paper_task(), joint, rollout.simulate)
    assert result.kp == pytest.approx(0.8 * result.ku, rel=1e-15)
    assert result.kd == pytest.approx(result.kp * result.tu / 8.0, rel=1e-15)
    assert result.ku > 0 and 0 < result.tu < 0.2
    stable = [kp for kp, _, unstable in result.trials if not unstable]
    unstable = [kp for kp, _, unstable in result.trials if unstable]
    assert max(stable) < result.ku < min(unstable)
    assert min(unstable) / max(stable) - 1.0 < 1e-3
    experiment = zn.UltimateGainExperiment(paper_task(), joint)
    below, _, _ = _envelope_ratio(experiment, 0.97 * result.ku)
    above, _, _ = _envelope_ratio(experiment, 1.03 * result.ku)
    assert below < 0.97 and above > 1.03
    _, record, error = _envelope_ratio(experiment, result.ku)
    n = error.size
    spectrum = np.abs(np.fft.rfft((error - error.mean()) * np.hanning(n), 16 * n))
    freqs = np.fft.rfftfreq(16 * n, record.dt)
    assert 1.0 / freqs[1 + np.argmax(spectrum[1:])] == pytest.approx(result.tu, rel=0.02)
    again = zn.run(paper_task(), joint, rollout.simulate)
    assert (again.ku, again.tu) == (result.ku, result.tu)
