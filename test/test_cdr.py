"""The raw CDR bytes of mjopd_ros.interface.cdr equal rclpy's serialize_message (padding aside)."""

from builtin_interfaces.msg import Duration
from mjopd_ros.interface import cdr
import numpy as np
import pytest
from rclpy.serialization import deserialize_message
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory
from trajectory_msgs.msg import JointTrajectoryPoint

NS = 1_000_000_000


def assert_same_bytes(ours, msg):
    """Every byte equals serialize_message's, except alignment padding rmw leaves unset."""
    ref = serialize_message(msg)
    # rmw sizes its buffer by an estimate: the message ends where ours ends.
    assert len(ref) >= len(ours)
    assert deserialize_message(ours, type(msg)) == msg
    for index in range(len(ours)):
        if ours[index] != ref[index]:
            assert ours[index] == 0
            patched = bytearray(ours)
            patched[index] = ref[index]
            # A padding byte: the message is the same whatever it holds.
            assert deserialize_message(bytes(patched), type(msg)) == msg, index


def stamp(msg, ns):
    msg.header.stamp.sec = ns // NS
    msg.header.stamp.nanosec = ns % NS
    return msg


@pytest.mark.parametrize('names', [['joint1', 'joint2'], ['a', 'bcdefgh', 'ij'], []])
def test_joint_state_bytes(names):
    rng = np.random.default_rng(len(names))
    n = len(names)
    values = [rng.normal(size=n).tolist() for _ in range(3)]
    for ns in (0, 3 * NS + 7, 2**31 * NS - 1):
        msg = stamp(JointState(name=names, position=values[0], velocity=values[1],
                               effort=values[2]), ns)
        ours = cdr.joint_state(ns, names, *values)
        assert_same_bytes(ours, msg)
        template = cdr.JointStateTemplate(names)
        packed = template.pack(ns, *values)
        assert packed == ours
        assert template.matches(packed)
        assert template.read(packed) == (ns, tuple(values[0] + values[1] + values[2]))
    effort_only = cdr.JointStateTemplate(names, position=False, velocity=False)
    msg = stamp(JointState(name=names, effort=values[2]), 5)
    assert_same_bytes(effort_only.pack(5, effort=values[2]), msg)
    assert not effort_only.matches(ours) or n == 0


@pytest.mark.parametrize('ns', [0, 7, 3 * NS + 999_999_999, 2**31 * NS - 1])
def test_clock_bytes(ns):
    msg = Clock()
    msg.clock.sec, msg.clock.nanosec = divmod(ns, NS)
    assert cdr.clock(ns) == serialize_message(msg)


def test_joint_state_template_rejects_other_layouts():
    template = cdr.JointStateTemplate(['joint1', 'joint2'])
    other = serialize_message(JointState(name=['joint2', 'joint1'], position=[0.0, 0.0],
                                         velocity=[0.0, 0.0], effort=[0.0, 0.0]))
    assert not template.matches(other[:template.size])
    framed = JointState(name=['joint1', 'joint2'], position=[0.0, 0.0], velocity=[0.0, 0.0],
                        effort=[0.0, 0.0])
    framed.header.frame_id = 'x'
    assert not template.matches(cdr.joint_state(0, ['joint1', 'joint2'], *([0.0, 0.0],) * 3,
                                                frame_id='x'))


def trajectory(ns, names, dt_ns, q, qd, acc=None, effort=None):
    msg = stamp(JointTrajectory(joint_names=names), ns)
    for k in range(q.shape[0]):
        point = JointTrajectoryPoint(positions=q[k].tolist(), velocities=qd[k].tolist())
        if acc is not None:
            point.accelerations = acc[k].tolist()
        if effort is not None:
            point.effort = effort[k].tolist()
        offset = k * dt_ns
        point.time_from_start = Duration(sec=offset // NS, nanosec=offset % NS)
        msg.points.append(point)
    return msg


@pytest.mark.parametrize('samples', [0, 1, 2, 3, 7, 2001])
@pytest.mark.parametrize('kind', ['plan', 'executed'])
def test_joint_trajectory_bytes_and_decoding(samples, kind):
    rng = np.random.default_rng(samples)
    names = ['joint1', 'joint2']
    q, qd, extra = (rng.normal(size=(samples, 2)) for _ in range(3))
    acc, effort = (extra, None) if kind == 'plan' else (None, extra)
    ns, dt_ns = 12 * NS, 1_000_000 if samples < 2001 else 200_000
    ours = cdr.joint_trajectory(ns, names, dt_ns, q, qd, accelerations=acc, effort=effort)
    msg = trajectory(ns, names, dt_ns, q, qd, acc, effort)
    if samples <= 7:
        assert_same_bytes(ours, msg)
    else:
        assert deserialize_message(ours, JointTrajectory) == msg
    assert cdr.trajectory_summary(ours) == (ns, names, samples, max(samples - 1, 0) * dt_ns)
    got_ns, got_names, arrays, times = cdr.trajectory_arrays(ours)
    assert (got_ns, got_names) == (ns, names)
    # (Without points, the width is unknown: 0.)
    assert np.array_equal(arrays['positions'].reshape(q.shape), q)
    assert np.array_equal(arrays['velocities'].reshape(q.shape), qd)
    assert np.array_equal(arrays['accelerations' if kind == 'plan' else 'effort']
                          .reshape(q.shape), extra)
    assert np.array_equal(times, np.arange(samples) * dt_ns)
    # The same bytes from rclpy (padding aside) decode the same way.
    decoded = cdr.trajectory_arrays(serialize_message(msg))[2]['positions']
    assert np.array_equal(decoded.reshape(q.shape), q)


def test_irregular_trajectory_is_refused():
    msg = trajectory(NS, ['joint1', 'joint2'], 1000, np.zeros((3, 2)), np.zeros((3, 2)))
    msg.points[1].effort = [1.0, 2.0]
    with pytest.raises(cdr.CdrError):
        cdr.trajectory_arrays(serialize_message(msg))
    with pytest.raises(cdr.CdrError):
        cdr.trajectory_summary(b'\x00\x01\x00\x00\x01')
