"""
core.reference: the reference gains when ZN cannot serve (docs/design.md section 10).

Our ZN gains where they meet the margins; the bandwidth rule's where the experiment
found no oscillation or its gains miss the margins, with the reason; on the Panda
(libfranka's 1 kHz profile) the bandwidth gains are not stable with all joints
together, and the reference is the largest scale of them that is and that completes
the task.
"""

from types import SimpleNamespace

from mjopd_ros.core.constraint import MarginConstraint
from mjopd_ros.core.hardware_profile import typical
from mjopd_ros.core.reference import NoReferenceError, reference_gains, SCALES
from mjopd_ros.core.rollout import for_robot, simulate
from mjopd_ros.robots.models import robot_model
from mjopd_ros.robots.profiles import robot_profile
import pytest


def _task(name, duration=0.4):
    profile = robot_profile(name) if name == 'panda' else typical(0.002)
    return for_robot(robot_model(name), control_period=profile.control_period,
                     sensing=profile.sensing, duration=duration)


def test_zn_gains_that_meet_the_margins_stay_and_the_others_get_the_bandwidth_rule():
    task = _task('ur5e')
    constraint = MarginConstraint(task)
    safe = {j: SimpleNamespace(kp=0.2 * constraint.bandwidth(j).kp,
                               kd=0.5 * constraint.bandwidth(j).kd) for j in task.joints}
    first, second = task.joints[:2]
    zn = dict(safe, **{first: None, second: {'kp': 1e6, 'kd': 1.0}})
    ref = reference_gains(task, constraint, zn)
    third = task.joints[2]
    if constraint.check_set(ref.kp, ref.kd)[0] and ref.source[third] == 'zn':
        assert ref.kp[2] == safe[third].kp and ref.scale == 1.0 and third not in ref.reasons
    else:  # Not stable together with the ZN gains: every joint has the bandwidth rule's.
        assert ref.reasons[third].startswith('the reference gains are not stable')
    assert ref.source[first] == ref.source[second] == 'bandwidth'
    assert ref.reasons[first] == 'the ZN experiment found no sustained oscillation'
    assert ref.reasons[second].startswith('the ZN gains miss the margins PM >= 45 deg')
    assert constraint.check_set(ref.kp, ref.kd)[0]
    assert not simulate(task, ref.kp, ref.kd).diverged
    as_dict = ref.as_dict()
    assert as_dict[first]['source'] == 'bandwidth' and 'reason' in as_dict[first]


def test_the_pandas_bandwidth_gains_are_scaled_until_stable_together():
    task = _task('panda', duration=2.0)
    constraint = MarginConstraint(task)
    bandwidth = [(constraint.bandwidth(j).kp, constraint.bandwidth(j).kd) for j in task.joints]
    assert not constraint.check_set(*zip(*bandwidth))[0]
    ref = reference_gains(task, constraint, {})
    assert ref.scale in SCALES and set(ref.source.values()) == {'bandwidth'}
    assert ref.kp == pytest.approx([kp * ref.scale ** 2 for kp, _ in bandwidth])
    assert ref.kd == pytest.approx([kd * ref.scale for _, kd in bandwidth])
    assert constraint.check_set(ref.kp, ref.kd)[0]
    assert all(constraint.check(j, ref.kp[i], ref.kd[i])[0] for i, j in enumerate(task.joints))
    record = simulate(task, ref.kp, ref.kd)
    assert not record.diverged
    larger = SCALES[SCALES.index(ref.scale) - 1] if ref.scale != SCALES[0] else 1.0
    assert not constraint.check_set([kp * larger ** 2 for kp, _ in bandwidth],
                                    [kd * larger for _, kd in bandwidth])[0] or \
        simulate(task, [kp * larger ** 2 for kp, _ in bandwidth],
                 [kd * larger for _, kd in bandwidth]).diverged


def test_margins_no_gains_can_meet_are_a_named_error():
    task = _task('ur5e')
    message = r'no gains of the bandwidth rule give shoulder_pan_joint the margins PM >= 89'
    with pytest.raises(NoReferenceError, match=message):
        reference_gains(task, MarginConstraint(task, 89.0, 39.0), {})
