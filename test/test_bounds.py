"""
Unit tests of :mod:`mjopd_ros.core.bounds`: search intervals and bound hits.

ZN-based intervals are multiples of given ZN gains; a bound hit is a gain
within 1 % of its interval's width from an edge. The per-joint bounds of
:class:`~mjopd_ros.core.tuning.TuningSettings` reach the GA of each joint, and
the fixed box given as per-joint bounds gives the same run as the default.
"""

from mjopd_ros.core import bounds, tuning
from mjopd_ros.core.ziegler_nichols import ZNResult
from mjopd_ros.robots.models import paper_task
import pytest

SMALL = {'population': 4, 'generations': 2}


def test_fixed_bounds_default_is_the_paper_box():
    """Check the default box is Eq. 15's for both joints."""
    b = bounds.fixed_bounds()
    assert b.kp == ((0.0, 1e4), (0.0, 1e4)) and b.kd == ((0.0, 1e3), (0.0, 1e3))
    assert b.for_joint('joint2') == ((0.0, 1e4), (0.0, 1e3)) == b.for_joint(1)
    assert b.as_dict()['joint1'] == {'p': [0.0, 1e4], 'd': [0.0, 1e3]}
    assert b.kind == 'fixed'


def test_zn_bounds_from_given_zn_gains():
    """Check each joint's interval is its ZN gain times the factors."""
    b = bounds.zn_bounds((100.0, 20.0), (10.0, 2.0), kp_factors=(0.5, 4), kd_factors=(1, 3))
    assert b.kind == 'zn'
    assert b.kp == ((50.0, 400.0), (10.0, 80.0))
    assert b.kd == ((10.0, 30.0), (2.0, 6.0))


def test_zn_bounds_default_uses_the_paper_zn_gains():
    """Check the default ZN gains are the paper's ZN-PD preset and the default factors."""
    b = bounds.zn_bounds()
    assert b.kp == ((855.0, 85500.0), (16.0, 1600.0))
    assert b.kd == ((41.5, 12450.0), (1.5, 450.0))
    # The paper's own MJ-OPD gains (Table I) lie inside the default ZN intervals.
    for j, (kp, kd) in enumerate(zip((5611.43, 1495.46), (969.85, 424.93))):
        assert b.kp[j][0] < kp < b.kp[j][1] and b.kd[j][0] < kd < b.kd[j][1]


def test_zn_gains_of_our_experiment():
    """Check ZN results of the experiment become (kp, kd) for zn_bounds."""
    results = {'joint1': ZNResult(0, 10.0, 0.1, 8.0, 0.1, 5, []),
               'joint2': ZNResult(1, 5.0, 0.2, 4.0, 0.1, 5, [])}
    kp, kd = bounds.zn_gains_of(results)
    assert kp == (8.0, 4.0) and kd == (0.1, 0.1)
    assert bounds.zn_bounds(kp, kd, (1, 2), (1, 2)).kp == ((8.0, 16.0), (4.0, 8.0))
    with pytest.raises(ValueError, match=r"missing \['joint2'\]"):
        bounds.zn_gains_of({'joint1': results['joint1']})


@pytest.mark.parametrize('call, match', [
    (lambda: bounds.fixed_bounds((10.0, 1.0)), r'kp_bounds needs low < high, got \[10.0, 1.0\]'),
    (lambda: bounds.fixed_bounds((-1.0, 1.0)), r'kp_bounds low must be >= 0 .*got -1.0'),
    (lambda: bounds.fixed_bounds((0.0, 1.0), (0.0,)), r'kd_bounds needs 2 numbers'),
    (lambda: bounds.fixed_bounds((0.0, float('inf'))), r'kp_bounds needs finite numbers'),
    (lambda: bounds.fixed_bounds(('a', 1.0)), r'kp_bounds needs numbers, got str'),
    (lambda: bounds.zn_bounds(kp_factors=(2, 1)), r'kp_factors needs low < high'),
    (lambda: bounds.zn_bounds(kd_factors=(-1, 1)), r'kd_factors low must be >= 0'),
    (lambda: bounds.zn_bounds((0.0, 1.0)), r'ZN kp of joint1 must be a finite number > 0'),
    (lambda: bounds.zn_bounds((1.0,)), r'ZN kp needs one value per joint'),
    (lambda: bounds.SearchBounds(kind='box'),
     r"bounds kind must be one of \['fixed', 'zn', 'margins'\]"),
    (lambda: bounds.SearchBounds(kp=((0, 1),)), r'kp bounds need one interval per joint'),
    (lambda: bounds.SearchBounds(kd=((0, 1), (3, 2))), r'joint2 kd bounds needs low < high'),
    (lambda: bounds.bound_hits({}, bounds.fixed_bounds(), 0.5), r'tolerance must be .*0.5'),
])
def test_validation_names_the_bad_value(call, match):
    """Check every bad interval, factor or gain is refused with what is allowed."""
    with pytest.raises(ValueError, match=match):
        call()


def test_bound_hits_at_both_edges():
    """Check hits within 1 % of the width at each edge, and none just outside."""
    b = bounds.SearchBounds(kp=((0.0, 1000.0), (100.0, 200.0)),
                            kd=((0.0, 100.0), (10.0, 20.0)))
    gains = {'joint1': {'p': 1000.0, 'd': 0.0},          # upper p, lower d (exact edges)
             'joint2': {'p': 101.0, 'd': 19.95}}         # lower p (1 %), upper d (0.5 %)
    assert bounds.bound_hits(gains, b) == [
        {'joint': 'joint1', 'gain': 'p', 'bound': 'upper'},
        {'joint': 'joint1', 'gain': 'd', 'bound': 'lower'},
        {'joint': 'joint2', 'gain': 'p', 'bound': 'lower'},
        {'joint': 'joint2', 'gain': 'd', 'bound': 'upper'},
    ]
    inside = {'joint1': {'p': 989.0, 'd': 1.1}, 'joint2': {'p': 101.2, 'd': 19.8}}
    assert bounds.bound_hits(inside, b) == []
    assert bounds.bound_hits({'joint2': {'p': 101.2, 'd': 15.0}}, b, tolerance=0.02) == [
        {'joint': 'joint2', 'gain': 'p', 'bound': 'lower'}]


def test_per_joint_bounds_reach_each_joints_ga():
    """Check each joint's candidates stay in that joint's intervals."""
    b = bounds.SearchBounds(kp=((5000.0, 6000.0), (100.0, 200.0)),
                            kd=((400.0, 500.0), (10.0, 20.0)))
    settings = tuning.TuningSettings(seed=3, bounds=b, **SMALL)
    assert settings.joint_bounds('joint1') == ((5000.0, 6000.0), (400.0, 500.0))
    seen = {'joint1': [], 'joint2': []}
    tuning.tune_inprocess(paper_task(), settings, callback=lambda tun, results: [
        seen[r.candidate.joint].append(r.candidate) for r in results if r.candidate.joint])
    for c in seen['joint1']:
        assert 5000 <= c.kp[0] <= 6000 and 400 <= c.kd[0] <= 500
    for c in seen['joint2']:
        assert 100 <= c.kp[1] <= 200 and 10 <= c.kd[1] <= 20
    assert all(seen.values())


def test_fixed_box_as_per_joint_bounds_gives_the_same_run():
    """Check bounds=fixed_bounds() equals the default settings exactly."""
    task = paper_task()
    default = tuning.tune_inprocess(task, tuning.TuningSettings(seed=5, **SMALL))
    explicit = tuning.tune_inprocess(task, tuning.TuningSettings(
        seed=5, bounds=bounds.fixed_bounds(), **SMALL))
    assert default.summary() == explicit.summary()
    assert default.at_bound() == explicit.at_bound()


def test_tuning_at_bound_reports_hits():
    """Check SequentialTuning.at_bound is bound_hits of the tuned gains and intervals."""
    b = bounds.SearchBounds(kp=((0.0, 1e4), (0.0, 1e4)), kd=((0.0, 1e3), (0.0, 1.0)))
    tun = tuning.tune_inprocess(paper_task(), tuning.TuningSettings(seed=0, bounds=b,
                                                                    **SMALL))
    gains = tun.summary()['gains']
    assert tun.at_bound() == bounds.bound_hits(gains, b)
    assert tun.at_bound(tolerance=0.4999) == bounds.bound_hits(gains, b, 0.4999)


def test_settings_refuse_a_non_bounds_object():
    """Check TuningSettings(bounds=...) must be a SearchBounds."""
    with pytest.raises(ValueError, match='bounds must be a SearchBounds or None, got tuple'):
        tuning.TuningSettings(bounds=((0, 1), (0, 1)))
