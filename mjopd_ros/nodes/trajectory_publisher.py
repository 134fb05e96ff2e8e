"""
Minimum-jerk trajectory publisher node.

On ``~/start`` (std_srvs/Trigger) it plans with :func:`mjopd_ros.core.trajectory.plan`
from its current parameters, picks the rollout start T (the next whole sim
second after everything seen so far), publishes the plan on
``planned_trajectory`` (transient local) and, in lock-step mode, every desired
point at once on ``desired_joint_states`` (stamps T + k dt), so the controller
has each one before the plant needs it. Free-running, it publishes the desired
points on a timer a little ahead of the sim clock.
"""

import math
import re
import sys
import time

from diagnostic_msgs.msg import DiagnosticStatus
from mjopd_ros.core.trajectory import plan
from mjopd_ros.core.trajectory import sample_count
from mjopd_ros.nodes import params
from mjopd_ros.nodes.plant import ARMED
from mjopd_ros.nodes.plant import IDLE
from mjopd_ros.nodes.plant import reliable
from mjopd_ros.nodes.plant import RUNNING
from mjopd_ros.nodes.plant import TERMINAL
from mjopd_ros.nodes.plant import trajectory_point
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory

PARAMETERS = {
    'start_positions': [0.0, 0.0],
    'goal_positions': [math.pi / 4, math.pi / 8],
    'start_velocities': [0.0, 0.0],
    'goal_velocities': [0.0, 0.0],
    'start_accelerations': [0.0, 0.0],
    'goal_accelerations': [0.0, 0.0],
    't0': 0.0,
    'duration': 2.0,
    'control_period': 0.001,
}
"""Run-time parameters and their defaults (``joints`` and ``lockstep`` are read-only)."""

ACCEPT_TIMEOUT = 5.0
"""Wall seconds after a start within which the plant must report the rollout running."""

LOOKAHEAD_NS = 100_000_000
"""Free-running: desired points are published this far ahead of the sim clock."""

START_MESSAGE = re.compile(r'started rollout at t=(\d+)\.(\d{9}) s, (\d+) samples')
"""Parses the success message of ``~/start``."""

_VECTORS = [name for name, default in PARAMETERS.items() if isinstance(default, list)]


def plan_from_values(values, n_joints, max_samples=None):
    """
    Plan the trajectory described by {parameter name: value}.

    Parameters
    ----------
    values : dict
        A value for every name of :data:`PARAMETERS`.
    n_joints : int
        The number of joints.
    max_samples : int, optional
        The most samples the plan may have, checked before any is made.

    Returns
    -------
    SampledTrajectory
        From :func:`mjopd_ros.core.trajectory.plan`.

    Raises
    ------
    ValueError
        (ParameterError for a badly typed parameter) with the reason.

    """
    vectors = {name: params.to_float_list(values[name], name, n_joints) for name in _VECTORS}
    t0 = params.to_float(values['t0'], 't0')
    duration = params.to_float(values['duration'], 'duration', positive=True)
    period = params.to_float(values['control_period'], 'control_period', positive=True)
    if max_samples is not None:
        samples = sample_count(duration, period) + 1
        if samples > max_samples:
            raise params.ParameterError(
                f'duration/control_period gives {samples} samples, more than the '
                f'{max_samples} a rollout may have')
    return plan(vectors['start_positions'], vectors['goal_positions'], t0=t0,
                duration=duration, dt=period,
                start_velocities=vectors['start_velocities'],
                goal_velocities=vectors['goal_velocities'],
                start_accelerations=vectors['start_accelerations'],
                goal_accelerations=vectors['goal_accelerations'])


def parse_start_message(message):
    """Return (start_ns, samples) from a ``~/start`` success message, or None."""
    match = START_MESSAGE.search(message)
    if match is None:
        return None
    return int(match.group(1)) * params.NS_PER_S + int(match.group(2)), int(match.group(3))


class TrajectoryPublisher(Node):
    """The trajectory publisher of one worker graph."""

    NODE_NAME = 'trajectory_publisher'

    def __init__(self):
        super().__init__(self.NODE_NAME)
        self._ready = False
        self.add_on_set_parameters_callback(self.parameters_callback)
        self.joints = params.to_joints(
            params.declare(self, 'joints', list(params.DEFAULT_JOINTS), read_only=True))
        self.lockstep = params.to_bool(params.declare(self, 'lockstep', True, read_only=True),
                                       'lockstep')
        for name, default in PARAMETERS.items():
            params.declare(self, name, default)
        params.check_overrides(self)
        try:
            plan_from_values(self._parameter_values(), len(self.joints),
                             max_samples=params.BURST_DEPTH)
        except ValueError as error:  # The core's reason names the parameter.
            raise params.ParameterError(str(error)) from None
        self._ready = True

        self._outstanding = None  # (start_ns, wall time of the start) until it ends
        self._seen_running = False
        self._plant_running = None  # start_ns of a rollout the plant reports running
        self._plant_time_ns = 0
        self._previous_end_ns = 0
        self._free = None  # free-running: [trajectory lists, start_ns, dt_ns, next k]

        self._desired = JointState()
        self._desired.name = list(self.joints)
        self._desired.position = [0.0] * len(self.joints)
        self._desired.velocity = [0.0] * len(self.joints)

        burst = reliable(params.BURST_DEPTH)
        self._desired_pub = self.create_publisher(JointState, 'desired_joint_states', burst)
        self._plan_pub = self.create_publisher(JointTrajectory, 'planned_trajectory',
                                               reliable(1, transient_local=True))
        self.create_subscription(DiagnosticStatus, 'rollout_status', self.status_callback,
                                 reliable(10, transient_local=True))
        self.create_service(Trigger, '~/start', self.start_callback)
        if not self.lockstep:
            period = params.to_float(self.get_parameter('control_period').value,
                                     'control_period', positive=True)
            self.create_timer(period, self.free_run_callback)

    def _parameter_values(self):
        return {name: self.get_parameter(name).value for name in PARAMETERS}

    def parameters_callback(self, parameters):
        """Reject badly typed values; whether they make a valid plan is checked at start."""
        from rcl_interfaces.msg import SetParametersResult

        if not self._ready:
            return SetParametersResult(successful=True)  # Validated once all are declared.
        try:
            for parameter in parameters:
                if parameter.name in _VECTORS:
                    params.to_float_list(parameter.value, parameter.name, len(self.joints))
                elif parameter.name in PARAMETERS:
                    params.to_float(parameter.value, parameter.name)
        except params.ParameterError as error:
            return SetParametersResult(successful=False, reason=str(error))
        return SetParametersResult(successful=True)

    def status_callback(self, msg):
        """Follow the plant's rollout state (to refuse a start while one is running)."""
        values = {kv.key: kv.value for kv in msg.values}
        try:
            start_ns = int(values.get('start_ns', '-1'))
            self._plant_time_ns = max(self._plant_time_ns, int(values.get('time_ns', '0')))
        except ValueError:
            return
        self._plant_running = start_ns if msg.message == RUNNING else None
        if self._outstanding is not None:
            outstanding = self._outstanding[0]
            if start_ns == outstanding and msg.message == RUNNING:
                self._seen_running = True
            if (start_ns == outstanding and msg.message in TERMINAL) or start_ns > outstanding:
                self._outstanding = None
            elif msg.message in (ARMED, IDLE) and self._seen_running:
                # The plant ran it, and now is armed or idle: it was reset, or it died and
                # was restarted, in the middle of that rollout. Nothing runs any more.
                self._outstanding = None

    def _busy_reason(self):
        if self._outstanding is not None:
            start_ns, wall = self._outstanding
            if self._seen_running or time.monotonic() - wall < ACCEPT_TIMEOUT:
                return f'the rollout started at t={params.format_ns(start_ns)} s is still running'
            self._outstanding = None  # The plant never took that plan.
        if self._plant_running is not None:
            return (f'the plant is running the rollout started at '
                    f't={params.format_ns(self._plant_running)} s')
        return None

    def start_callback(self, request, response):
        """Plan from the current parameters and publish the rollout."""
        del request
        response.success = False
        busy = self._busy_reason()
        if busy is not None:
            response.message = f'rejected: {busy}'
            return response
        try:
            trajectory = plan_from_values(self._parameter_values(), len(self.joints),
                                          max_samples=params.BURST_DEPTH)
        except ValueError as error:
            response.message = f'rejected: invalid plan: {error}'
            return response
        if self.lockstep and self._desired_pub.get_subscription_count() == 0:
            response.message = 'rejected: no pd_controller subscribes desired_joint_states yet'
            return response
        period = float(self.get_parameter('control_period').value)
        dt_ns = int(round(period * params.NS_PER_S))
        now_ns = max(self.get_clock().now().nanoseconds, self._previous_end_ns,
                     self._plant_time_ns)
        start_ns = (now_ns // params.NS_PER_S + 1) * params.NS_PER_S
        samples = trajectory.n_samples
        self._previous_end_ns = start_ns + (samples - 1) * dt_ns
        self._outstanding = (start_ns, time.monotonic())
        self._seen_running = False

        position = trajectory.position.tolist()
        velocity = trajectory.velocity.tolist()
        acceleration = trajectory.acceleration.tolist()
        msg = JointTrajectory()
        params.set_stamp(msg.header.stamp, start_ns)
        msg.joint_names = list(self.joints)
        msg.points = [trajectory_point(position[k], velocity[k], None, k * dt_ns,
                                       accelerations=acceleration[k])
                      for k in range(samples)]
        self._plan_pub.publish(msg)
        if self.lockstep:
            for k in range(samples):
                self._publish_desired(start_ns + k * dt_ns, position[k], velocity[k])
        else:
            self._free = [position, velocity, start_ns, dt_ns, 0]
        response.success = True
        response.message = f'started rollout at t={params.format_ns(start_ns)} s, ' \
                           f'{samples} samples'
        return response

    def _publish_desired(self, stamp, position, velocity):
        desired = self._desired
        params.set_stamp(desired.header.stamp, stamp)
        out_position = desired.position
        out_velocity = desired.velocity
        for j in range(len(position)):
            out_position[j] = position[j]
            out_velocity[j] = velocity[j]
        self._desired_pub.publish(desired)

    def free_run_callback(self):
        """Free-running: publish the desired points up to LOOKAHEAD_NS past the sim clock."""
        if self._free is None:
            return
        position, velocity, start_ns, dt_ns, k = self._free
        horizon = self.get_clock().now().nanoseconds + LOOKAHEAD_NS
        while k < len(position) and start_ns + k * dt_ns <= horizon:
            self._publish_desired(start_ns + k * dt_ns, position[k], velocity[k])
            k += 1
        self._free[4] = k
        if k == len(position):
            self._free = None


def main(args=None):
    """Run the trajectory_publisher node; return the exit status."""
    return params.run_node(TrajectoryPublisher, args)


if __name__ == '__main__':
    sys.exit(main())
