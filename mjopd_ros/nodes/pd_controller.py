"""
Per-joint PD controller node (Eq. 13).

Subscribes ``joint_states`` and ``desired_joint_states``; for a state stamped
t it publishes ``joint_commands`` (effort = unsaturated torque, stamp t) as
soon as the desired point stamped t is there, with exactly the operations of
:func:`mjopd_ros.core.pd_law.pd_torques`. Gains ``gains.<joint>.p`` and
``gains.<joint>.d`` can be set at run time (integers accepted) and apply from
the next control step; invalid values are rejected with a reason.
"""

import math
import sys

from mjopd_ros.core import gains as core_gains
from mjopd_ros.nodes import params
from mjopd_ros.nodes.inline import InlineServer
from rclpy.node import Node
from rclpy.qos import HistoryPolicy
from rclpy.qos import QoSProfile
from rclpy.qos import ReliabilityPolicy
from sensor_msgs.msg import JointState

STATE_DEPTH = 10
DEFAULT_PRESET = 'zn-pd-paper'


class PdController(Node):
    """The PD controller of one worker graph."""

    NODE_NAME = 'pd_controller'

    def __init__(self):
        super().__init__(self.NODE_NAME)
        self._ready = False
        self._gain_names = {}
        self.kp = [0.0, 0.0]
        self.kd = [0.0, 0.0]
        self.add_on_set_parameters_callback(self.parameters_callback)
        self.joints = params.to_joints(
            params.declare(self, 'joints', list(params.DEFAULT_JOINTS), read_only=True))
        self._gain_names = params.gain_parameter_names(self.joints)
        kp0, kd0 = core_gains.preset(DEFAULT_PRESET)
        for index, joint in enumerate(self.joints):
            default_p = kp0[index] if index < len(kp0) else 0.0
            default_d = kd0[index] if index < len(kd0) else 0.0
            self.kp[index] = self._declare_gain(f'gains.{joint}.p', default_p)
            self.kd[index] = self._declare_gain(f'gains.{joint}.d', default_d)
        params.check_overrides(self)
        self._ready = True

        self._index = {joint: i for i, joint in enumerate(self.joints)}
        self._n = len(self.joints)
        self._desired = {}
        self._pending = None
        self._command = JointState()
        self._command.name = list(self.joints)
        self._command.effort = [0.0] * self._n
        self._effort = self._command.effort
        self._q = [0.0] * self._n
        self._qd = [0.0] * self._n

        reliable = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=STATE_DEPTH,
                              reliability=ReliabilityPolicy.RELIABLE)
        burst = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=params.BURST_DEPTH,
                           reliability=ReliabilityPolicy.RELIABLE)
        self._publisher = self.create_publisher(JointState, 'joint_commands', reliable)
        desired_sub = self.create_subscription(JointState, 'desired_joint_states',
                                               self.desired_callback, burst)
        state_sub = self.create_subscription(JointState, 'joint_states', self.state_callback,
                                             reliable)
        self._inline = InlineServer(self, [state_sub, desired_sub])

    def _declare_gain(self, name, default):
        value = params.declare(self, name, float(default))
        parameter = self.get_parameter(name)
        return params.check_gain_value(parameter.type_.value, value, name)

    def parameters_callback(self, parameters):
        """Validate gain changes; apply accepted gains from the next control step."""
        result, accepted = params.check_gain_parameters(parameters, self._gain_names)
        if result.successful and self._ready:
            for name, value in accepted.items():
                index, kind = self._gain_names[name]
                (self.kp if kind == 'p' else self.kd)[index] = value
        return result

    def _read(self, msg, what, need_velocity):
        """Map a JointState's position/velocity by name into self._q/_qd; False if bad."""
        names = msg.name
        position = msg.position
        velocity = msg.velocity
        n = self._n
        if len(names) != n or len(position) != n or (need_velocity and len(velocity) != n):
            self._warn(f'dropped {what}: need {n} names, positions and velocities, got '
                       f'{len(names)}, {len(position)}, {len(velocity)}')
            return False
        q = self._q
        qd = self._qd
        index = self._index
        for i in range(n):
            j = index.get(names[i])
            if j is None:
                self._warn(f'dropped {what}: unknown joint {names[i]!r} (joints: {self.joints})')
                return False
            p = position[i]
            v = velocity[i]
            if not (math.isfinite(p) and math.isfinite(v)):
                self._warn(f'dropped {what}: non-finite value for {names[i]}')
                return False
            q[j] = p
            qd[j] = v
        if len(set(names)) != n:
            self._warn(f'dropped {what}: repeated joint names {list(names)}')
            return False
        return True

    def _warn(self, text):
        self.get_logger().warning(text, throttle_duration_sec=1.0)

    def desired_callback(self, msg):
        """Store a desired point by stamp; answer a pending state that waited for it."""
        if not self._read(msg, 'desired point', True):
            return
        stamp = params.stamp_ns(msg.header.stamp)
        desired = self._desired
        desired[stamp] = (tuple(self._q), tuple(self._qd))
        if len(desired) > params.BURST_DEPTH:  # Bounded: forget the oldest rollout's points.
            del desired[next(iter(desired))]
        pending = self._pending
        if pending is not None and pending[0] == stamp:
            self._pending = None
            self._answer(stamp, pending[1], pending[2])
        self._inline.serve()

    def state_callback(self, msg):
        """Answer a state with the PD torque, or keep it pending until its desired point."""
        if not self._read(msg, 'joint state', True):
            return
        stamp = params.stamp_ns(msg.header.stamp)
        # No pruning or high-water mark by stamp: one stray future-stamped state must not
        # discard the desired points the plant still needs (the plant ignores off-time
        # commands).
        if stamp in self._desired:
            self._answer(stamp, self._q, self._qd)
        else:
            self._pending = (stamp, tuple(self._q), tuple(self._qd))
        self._inline.serve()

    def _answer(self, stamp, q, qd):
        q_des, qd_des = self._desired[stamp]
        kp = self.kp
        kd = self.kd
        effort = self._effort
        for j in range(self._n):
            effort[j] = kp[j] * (q_des[j] - q[j]) + kd[j] * (qd_des[j] - qd[j])
        command = self._command
        params.set_stamp(command.header.stamp, stamp)
        self._publisher.publish(command)


def main(args=None):
    """Run the pd_controller node; return the exit status."""
    return params.run_node(PdController, args)


if __name__ == '__main__':
    sys.exit(main())
