"""
Minimum-jerk trajectory publisher node.

On ``~/start`` (std_srvs/Trigger) it plans with :func:`mjopd_ros.core.trajectory.plan`
from its current parameters, picks the rollout start T (the next whole sim
second after everything seen so far), publishes the plan on
``planned_trajectory`` (transient local; the controller takes every desired
point from it) and, in lock-step mode, every desired point at once on
``desired_joint_states`` (stamps T + k dt) for the recorders: when anyone but
the worker's own pd_controller subscribes it (the tuner's capture, the
evaluator, ``ros2 bag record``, ``ros2 topic echo``). Free-running, it publishes
the desired points on a timer a little ahead of the sim clock, plans only once it
has heard the plant's time (before that ``~/start`` is refused as
:data:`~mjopd_ros.interface.names.NO_PLANT_TIME`, which clients retry) and starts
on the first whole second :data:`FREE_START_MARGIN_NS` past it.
"""

import sys
import time

from diagnostic_msgs.msg import DiagnosticStatus
from mjopd_ros.client.futures import Yield
from mjopd_ros.config import trajectory as task
from mjopd_ros.config.schema import LOCKSTEP, TRAJECTORY
from mjopd_ros.config.values import ParameterError, to_float
from mjopd_ros.interface import cdr
from mjopd_ros.interface import names
from mjopd_ros.interface import qos
from mjopd_ros.interface.names import ARMED, IDLE, RUNNING, TERMINAL
from mjopd_ros.ros import parameters
from mjopd_ros.ros.runner import run_node
from mjopd_ros.ros.schema import declare, Guard
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory

ACCEPT_TIMEOUT = 5.0
"""Wall seconds after a start within which the plant must report the rollout running."""

LOOKAHEAD_NS = 100_000_000
"""Free-running: desired points are published this far ahead of the sim clock."""

POINTS_CHUNK = 500
"""Desired points published per executor turn (a 20 s plan has 20001 of them)."""

FREE_START_MARGIN_NS = 200_000_000
"""Free-running: a rollout starts on the first whole second at least this far ahead."""


class TrajectoryPublisher(Node):
    """The trajectory publisher of one worker graph."""

    NODE_NAME = names.TRAJECTORY_PUBLISHER

    def __init__(self, **kwargs):
        super().__init__(self.NODE_NAME, **kwargs)
        self._ready = False
        self.add_on_set_parameters_callback(self.parameters_callback)
        model, self.joints = parameters.declare_robot(self, 'trajectory_publisher')
        self.lockstep = declare(self, LOCKSTEP, read_only=True)
        # Typed, from the schema; their types are checked at once, the plan at start.
        check = self._check_change
        for param in TRAJECTORY:
            declare(self, param, task.robot_defaults(model, self.joints)[param.name],
                    check=check)
        self._guard = Guard(self, TRAJECTORY, check)
        parameters.check_overrides(self)
        try:
            task.plan_from_values(self._parameter_values(), len(self.joints),
                                  max_samples=names.BURST_DEPTH)
        except ValueError as error:  # The core's reason names the parameter.
            raise ParameterError(str(error)) from None
        self._ready = True

        self._outstanding = None  # (start_ns, wall time of the start) until it ends
        self._seen_running = False
        self._plant_running = None  # start_ns of a rollout the plant reports running
        self._plant_time_ns = 0
        self._previous_end_ns = 0
        self._free = None  # free-running: [trajectory lists, start_ns, dt_ns, next k]

        # Serialized JointState (position, velocity) with the stamp and values patched in.
        self._desired = cdr.JointStateTemplate(self.joints, effort=False)

        self._desired_pub = self.create_publisher(JointState, names.DESIRED_JOINT_STATES,
                                                  qos.burst())
        self._plan_pub = self.create_publisher(JointTrajectory, names.PLANNED_TRAJECTORY,
                                               qos.latched())
        self.create_subscription(DiagnosticStatus, names.ROLLOUT_STATUS, self.status_callback,
                                 qos.status())
        self.create_service(Trigger, f'~/{names.START}', self.start_callback)
        if not self.lockstep:
            period = to_float(self.get_parameter('control_period').value, 'control_period',
                              positive=True)
            self.create_timer(period, self.free_run_callback)

    def _parameter_values(self):
        return {name: self.get_parameter(name).value for name in task.PARAMETERS}

    def _check_change(self, param, value):
        task.check_change(param.name, value, len(self.joints))

    def parameters_callback(self, changes):
        """Reject badly typed values; whether they make a valid plan is checked at start."""
        del changes  # The guard checked their types (schema messages).
        if not self._ready:  # Validated once all are declared.
            return parameters.check_result(None)
        return self._guard.verdict() or parameters.check_result(None)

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
                return f'the rollout started at t={names.format_ns(start_ns)} s is still running'
            self._outstanding = None  # The plant never took that plan.
        if self._plant_running is not None:
            return (f'the plant is running the rollout started at '
                    f't={names.format_ns(self._plant_running)} s')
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
            trajectory = task.plan_from_values(self._parameter_values(), len(self.joints),
                                               max_samples=names.BURST_DEPTH)
        except ValueError as error:
            response.message = f'rejected: invalid plan: {error}'
            return response
        if self.lockstep and self._desired_pub.get_subscription_count() == 0:
            response.message = 'rejected: no pd_controller subscribes desired_joint_states yet'
            return response
        period = float(self.get_parameter('control_period').value)
        dt_ns = int(round(period * names.NS_PER_S))
        plant_ns = max(self.get_clock().now().nanoseconds, self._plant_time_ns)
        now_ns = max(plant_ns, self._previous_end_ns)
        if not self.lockstep:
            # The plant's time runs on by itself: plan only from a time heard from it, and
            # leave a margin for a clock a few messages behind, so that the plan's start is
            # never in the plant's past (it would ignore the plan and the rollout never run).
            if plant_ns == 0:
                response.message = f'rejected: {names.NO_PLANT_TIME}'
                return response
            now_ns += FREE_START_MARGIN_NS
        start_ns = (now_ns // names.NS_PER_S + 1) * names.NS_PER_S
        samples = trajectory.n_samples
        self._previous_end_ns = start_ns + (samples - 1) * dt_ns
        self._outstanding = (start_ns, time.monotonic())
        self._seen_running = False

        # Published serialized (interface.cdr: the bytes of serialize_message): building
        # and converting thousands of message objects cost most of the rollout overhead.
        self._plan_pub.publish(cdr.joint_trajectory(
            start_ns, self.joints, dt_ns, trajectory.position, trajectory.velocity,
            accelerations=trajectory.acceleration))
        if not self.lockstep:
            self._free = [trajectory.position.tolist(), trajectory.velocity.tolist(),
                          start_ns, dt_ns, 0]
        elif self._recorders_listening():
            position = trajectory.position.tolist()
            velocity = trajectory.velocity.tolist()
            # The controller reads the desired points from the plan: publish them for the
            # recorders once the start is answered (the rollout runs meanwhile).
            executor = self.executor
            if executor is None:
                self._publish_points(start_ns, dt_ns, position, velocity, 0, len(position))
            else:
                executor.create_task(self._points_task, start_ns, dt_ns, position, velocity)
        response.success = True
        response.message = names.start_message(start_ns, samples)
        return response

    def _recorders_listening(self):
        """
        Return True if anyone but this worker's pd_controller subscribes desired_joint_states.

        The controller takes every desired point from the plan; the points are for the
        recorders (the tuner's capture, the evaluator, ``ros2 bag record``, ``ros2 topic
        echo``). Counted on the DDS writer, which knows a new reader at once; a reader
        whose node is not known yet counts as a recorder.
        """
        matched = self._desired_pub.get_subscription_count()
        namespace = self.get_namespace()
        controllers = sum(
            1 for info in self.get_subscriptions_info_by_topic(self._desired_pub.topic_name)
            if info.node_name == names.PD_CONTROLLER and info.node_namespace == namespace)
        return matched > controllers

    def _publish_points(self, start_ns, dt_ns, position, velocity, first, count):
        pack = self._desired.pack
        publish = self._desired_pub.publish
        for k in range(first, min(first + count, len(position))):
            publish(pack(start_ns + k * dt_ns, position[k], velocity[k]))

    async def _points_task(self, start_ns, dt_ns, position, velocity):
        # In chunks, the executor's turn between them: the worker's services (a reset, the
        # next start) are not kept waiting by a long plan's points.
        for first in range(0, len(position), POINTS_CHUNK):
            self._publish_points(start_ns, dt_ns, position, velocity, first, POINTS_CHUNK)
            await Yield()

    def _publish_desired(self, stamp, position, velocity):
        self._desired_pub.publish(self._desired.pack(stamp, position, velocity))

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
    return run_node(TrajectoryPublisher, args)


if __name__ == '__main__':
    sys.exit(main())
