"""
The pd_controller's commands do not depend on the order its inputs arrive in.

A recorder makes the trajectory_publisher send ``desired_joint_states`` beside the plan;
a desired point may then reach the controller before the plan does. With an integral
term the command of a rollout's first sample must still start the integral state at 0
(a re-run that carried the last rollout's integral over was found by recording a PID
run through the graph: every recorded best "differs from the original record").
The node's callbacks are called by hand here, its publisher captured: no DDS traffic.
"""

from builtin_interfaces.msg import Duration
from mjopd_ros.core.closed_loop import controller_command
from mjopd_ros.core.control_law import PID
from mjopd_ros.interface import names
import numpy as np
import pytest
import rclpy
from rclpy.serialization import deserialize_message, serialize_message
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory
from trajectory_msgs.msg import JointTrajectoryPoint

pytestmark = pytest.mark.ros

JOINTS = ['joint1', 'joint2']
DT_NS = 1_000_000
KP, KI, KD = (400.0, 30.0), (2000.0, 500.0), (20.0, 2.0)
CLAMP = (150.0, 15.0)
GAINS = [f'gains.{j}.{kind}:={value}' for kind, values in
         (('p', KP), ('i', KI), ('d', KD), ('i_clamp_max', CLAMP),
          ('i_clamp_min', tuple(-c for c in CLAMP))) for j, value in zip(JOINTS, values)]


class Captured:
    """A stand-in publisher that keeps what the node publishes."""

    def __init__(self):
        self.sent = []

    def publish(self, data):
        msg = deserialize_message(data, JointState) if isinstance(data, bytes) else data
        self.sent.append((names.stamp_ns(msg.header.stamp), tuple(msg.effort)))


@pytest.fixture
def controller():
    from mjopd_ros.nodes.pd_controller import PdController

    context = rclpy.Context()
    args = ['pd_controller', '--ros-args', *[a for g in GAINS for a in ('-p', g)]]
    rclpy.init(args=args, context=context, signal_handler_options=SignalHandlerOptions.NO)
    node = PdController(context=context)
    node._publisher = Captured()
    node._publish_bytes = node._publisher.publish  # (the per-step publish)
    try:
        yield node
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=context)


def joint_state(stamp_ns, q, qd):
    msg = JointState(name=JOINTS, position=[float(v) for v in q],
                     velocity=[float(v) for v in qd])
    names.set_stamp(msg.header.stamp, stamp_ns)
    return serialize_message(msg)


def plan(start_ns, q_des, qd_des, times_ns=None):
    msg = JointTrajectory(joint_names=JOINTS)
    names.set_stamp(msg.header.stamp, start_ns)
    times_ns = range(0, len(q_des) * DT_NS, DT_NS) if times_ns is None else times_ns
    msg.points = [JointTrajectoryPoint(
        positions=[float(v) for v in q], velocities=[float(v) for v in qd],
        time_from_start=Duration(sec=t // names.NS_PER_S, nanosec=t % names.NS_PER_S))
        for q, qd, t in zip(q_des, qd_des, times_ns)]
    return serialize_message(msg)


def expected(q_des, qd_des, q, qd, dt):
    """Return the commands of core.closed_loop.controller_command (PID), the integral from 0."""
    gains = np.array([KP, KI, KD, [-c for c in CLAMP], CLAMP])
    state = np.zeros((4, 2))
    command = np.empty(2)
    out = []
    for k in range(len(q)):
        controller_command(PID.code, gains, np.asarray(q_des[k]), np.asarray(qd_des[k]),
                           np.asarray(q[k]), np.asarray(qd[k]), dt, state, command)
        out.append(tuple(command))
    return out


RNG = np.random.default_rng(5)
Q_DES, QD_DES = RNG.normal(size=(6, 2)), RNG.normal(size=(6, 2))
Q, QD = RNG.normal(size=(6, 2)), RNG.normal(size=(6, 2))


def run(node, start_ns, desired_first):
    """Send one rollout (plan, desired points, states); return its commands."""
    node._publisher.sent.clear()
    stamps = [start_ns + k * DT_NS for k in range(len(Q))]
    if desired_first:  # The desired point and the state come first; the plan later.
        node.desired_callback(joint_state(stamps[0], Q_DES[0], QD_DES[0]))
        node.state_callback(joint_state(stamps[0], Q[0], QD[0]))
        node.plan_callback(plan(start_ns, Q_DES, QD_DES))
    else:
        node.plan_callback(plan(start_ns, Q_DES, QD_DES))
        node.desired_callback(joint_state(stamps[0], Q_DES[0], QD_DES[0]))
        node.state_callback(joint_state(stamps[0], Q[0], QD[0]))
    for k in range(1, len(Q)):
        node.desired_callback(joint_state(stamps[k], Q_DES[k], QD_DES[k]))
        node.state_callback(joint_state(stamps[k], Q[k], QD[k]))
    return node._publisher.sent


@pytest.mark.parametrize('desired_first', [False, True])
def test_every_rollout_starts_its_integral_at_zero_whatever_arrives_first(controller,
                                                                          desired_first):
    want = expected(Q_DES, QD_DES, Q, QD, DT_NS / 1e9)
    for rollout in range(3):  # Each after another: nothing carried over.
        start_ns = (rollout + 1) * names.NS_PER_S
        sent = run(controller, start_ns, desired_first and rollout > 0)
        assert [s for s, _ in sent] == [start_ns + k * DT_NS for k in range(len(Q))]
        assert [e for _, e in sent] == want


def test_an_irregular_plan_keeps_each_points_place_and_period(controller):
    times = [0, 1_000_000, 3_000_000, 4_000_000, 7_000_000, 8_000_000]
    start_ns = names.NS_PER_S
    controller.plan_callback(plan(start_ns, Q_DES, QD_DES, times))
    gains = np.array([KP, KI, KD, [-c for c in CLAMP], CLAMP])
    state = np.zeros((4, 2))
    command = np.empty(2)
    previous = times[0] - times[1]
    for k, t in enumerate(times):
        controller.state_callback(joint_state(start_ns + t, Q[k], QD[k]))
        controller_command(PID.code, gains, Q_DES[k], QD_DES[k], Q[k], QD[k],
                           (t - previous) / 1e9, state, command)
        previous = t
        assert controller._publisher.sent[-1] == (start_ns + t, tuple(command))
