"""
Simulated arm node: owns sim time, integrates the arm, records rollouts.

The arm is any URDF chain, the paper's 2-DOF arm the default (read-only parameters ``robot``,
a shipped name, or ``robot_description``, the URDF text; published on the latched
``robot_description`` topic, as robot_state_publisher does). With sensing on
(``sensing.*``, docs/design.md section 7) ``joint_states`` carries what a driver would
publish (the measured position and the velocity estimate) and the command is
delayed, rate-limited and saturated by the core's compiled stages
(:mod:`mjopd_ros.core.closed_loop`), so the graph equals the in-process rollout.

Lock-step (default): a ``planned_trajectory`` stamped T starts a rollout of
N+1 samples at T + k dt. The plant publishes ``joint_states`` at t_k, waits for
the ``joint_commands`` stamped t_k, saturates and records it, integrates the
hold interval with the compiled :func:`mjopd_ros.core.chain_rollout.chain_hold_interval`
(the same function the in-process rollout uses) and publishes t_k+1. At the
end it publishes the whole rollout once on ``executed_trajectory``. Its state
machine is reported on ``rollout_status`` (idle, armed, running, completed,
diverged, failed, aborted).

Free-running (``lockstep: false``): a wall timer steps the plant at the control period
with the latest command held, through the same sensing stages and kernels. Sample k of
the free-running stream (:class:`mjopd_ros.ros.arm.SimulatedArm`) is the state k periods
after the stream started at t_0: the plant's start, a reset, a return to the initial
state after a divergence, or a plan that brings changed ``sensing.*``, seed or period.
There the sensing state and command history are zero; the noise of sample k is row k of
``default_rng(seed)`` drawn one row of n per sample (equal to row k of a lock-step
rollout of that seed); the delay and rate limit carry on across steps. The start and a
reset publish sample 0 on ``joint_states``; each step applies ``actuate(k, latest
command)`` over [t_k, t_k+1), integrates and publishes the measured sample k + 1. A
recorded rollout (a plan stamped t_0 + m dt) keeps the true state and the applied torque
of stream samples m, m + 1, ..., as lock-step does.
"""

from functools import partial
import sys
import time

from diagnostic_msgs.msg import DiagnosticStatus
from mjopd_ros.config import robot as robot_config
from mjopd_ros.config.plant import PARAMETERS, plant_config, robot_defaults
from mjopd_ros.config.schema import check as schema_check
from mjopd_ros.config.schema import LOCKSTEP, PLANT, SENSING
from mjopd_ros.interface import cdr
from mjopd_ros.interface import names
from mjopd_ros.interface import qos
from mjopd_ros.interface.names import ABORTED, ARMED, COMPLETED, DIVERGED, FAILED, IDLE
from mjopd_ros.ros import parameters
from mjopd_ros.ros.arm import SimulatedArm
from mjopd_ros.ros.inline import InlineServer, local_publisher
from mjopd_ros.ros.rollout_recording import RolloutRecording
from mjopd_ros.ros.runner import run_node
from mjopd_ros.ros.schema import declare, Guard
import numpy as np
from rclpy.node import Node
from rclpy.serialization import deserialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory

WATCHDOG_PERIOD = 0.2
"""Wall seconds without a command before the plant re-sends the current state."""

ROBOT_DESCRIPTION = 'robot_description'
"""The latched topic (std_msgs/String, relative) with the robot's URDF."""


class Plant(RolloutRecording, SimulatedArm, Node):
    """The simulated arm of one worker graph."""

    NODE_NAME = names.PLANT

    def __init__(self, **kwargs):
        super().__init__(self.NODE_NAME, **kwargs)
        self._ready = False
        self.add_on_set_parameters_callback(self.parameters_callback)
        model = self._declare_parameters()
        self.config = plant_config(self._parameter_values())
        self._config_values = None  # the values self.config was applied from
        self._ready = True
        self._init_arm(len(self.config.joints))
        self._init_state()
        self._apply_config()
        self._set_initial_state()

        # The per-step messages go serialized (interface.cdr: the bytes of serialize_message;
        # subscribers still get sensor_msgs/JointState): no message objects on the hot path.
        self._state = cdr.JointStateTemplate(self.config.joints)
        self._command = cdr.JointStateTemplate(self.config.joints, position=False,
                                               velocity=False)
        self._init_interfaces(model)
        if self.lockstep:
            self.create_timer(WATCHDOG_PERIOD, self.watchdog_callback)
        else:
            self.create_timer(self.config.control_period, self.free_run_callback)
            self._start_stream()
            self._publish_state([0.0] * self._n)
        self._publish_status()

    def _declare_parameters(self):
        """Declare the robot (read-only) and every run-time parameter typed; return the robot."""
        self._robot_values = {name: parameters.declare(self, name, default, read_only=True)
                              for name, default in robot_config.ROBOT_PARAMETERS.items()}
        model = robot_config.node_robot(**{'robot': self._robot_values['robot'],
                                           'description':
                                           self._robot_values['robot_description']})
        joints = list(model.joints)
        parameters.declare(self, 'joints', joints, read_only=True)
        self.lockstep = declare(self, LOCKSTEP, read_only=True)
        size = len(joints)
        check = partial(schema_check, size=size)
        defaults = robot_defaults(model)
        for param in PLANT + SENSING:
            declare(self, param, defaults[param.name], check=check)
        self._guard = Guard(self, PLANT + SENSING, check)
        parameters.check_overrides(self)
        return model

    def _init_state(self):
        """Set the rollout state machine to idle, nothing recorded."""
        self._status = IDLE
        self._reason = ''
        self._time_ns = 0
        self._running = False
        self._start_ns = -1
        self._samples = 0
        self._k = 0
        self._recorded = 0
        n = self._n
        self._record_q = self._record_qd = self._record_tau = np.empty((0, n))
        self._next_clock_ns = 0
        self._watch_k = -1
        self._latest_command = [0.0] * n  # free-running: the latest command, as sent
        self._free_plan = None
        self._wall_start_ns = time.perf_counter_ns()
        self._wall_ns = 0

    def _init_interfaces(self, model):
        """Create the publishers, subscriptions and the reset service."""
        # Deep writer histories: a slow reliable reader (a recorder, ros2 topic echo) must
        # not lose samples of a rollout that runs faster than it can take them.
        self._state_pub = self.create_publisher(JointState, names.JOINT_STATES, qos.burst())
        self._publish_bytes = local_publisher(self, self._state_pub)
        self._clock_pub = self.create_publisher(Clock, names.CLOCK, qos.burst())
        self._publish_clock_bytes = self._clock_pub.handle.publish_raw
        self._executed_pub = self.create_publisher(JointTrajectory, names.EXECUTED_TRAJECTORY,
                                                   qos.latched())
        self._status_pub = self.create_publisher(DiagnosticStatus, names.ROLLOUT_STATUS,
                                                 qos.status())
        self._description_pub = self.create_publisher(String, ROBOT_DESCRIPTION,
                                                      qos.latched())
        self._description_pub.publish(String(data=robot_config.description_of(model)))
        self.create_subscription(JointTrajectory, names.PLANNED_TRAJECTORY, self.plan_callback,
                                 qos.latched(), raw=True)
        command_sub = self.create_subscription(JointState, names.JOINT_COMMANDS,
                                               self.command_callback, qos.step(), raw=True)
        self._inline = InlineServer(self, [command_sub])
        self._inline.enabled = self.lockstep
        self.create_service(Trigger, f'~/{names.RESET}', self.reset_callback)

    # -- parameters --------------------------------------------------------------------

    def _parameter_values(self, changes=()):
        values = {name: self.get_parameter(name).value for name in PARAMETERS}
        values['joints'] = self.get_parameter('joints').value
        values.update(self._robot_values)
        for parameter in changes:
            values[parameter.name] = parameter.value
        return values

    def parameters_callback(self, changes):
        """Accept a change only if the resulting plant configuration is valid."""
        if not self._ready:  # Validated once all are declared.
            return parameters.check_result(None)
        return self._guard.verdict() or parameters.check_result(
            plant_config, self._parameter_values(changes))

    def _apply_config(self):
        """Re-read the parameters (between rollouts only) into plain attributes."""
        values = self._parameter_values()
        if values == self._config_values:  # Unchanged since the last rollout: valid.
            return
        self._use_config(plant_config(values))
        self._config_values = values

    # -- publishing --------------------------------------------------------------------

    def _publish_state(self, tau):
        q, v = self._measured()
        self._publish_bytes(self._state.pack(self._time_ns, q, v, tau))

    def _publish_clock(self):
        self._publish_clock_bytes(cdr.clock(self._time_ns))

    # -- plans and commands ------------------------------------------------------------

    def plan_callback(self, data):
        """Start a lock-step rollout (or arm a free-running one) from a new (raw) plan."""
        summary = self._plan_summary(data)
        start_ns = summary[0]
        if start_ns <= self._time_ns:
            self.get_logger().debug(f'ignoring stale plan t={names.format_ns(start_ns)} s')
            return
        if self._running:
            self.get_logger().warning(f'ignoring plan t={names.format_ns(start_ns)} s: '
                                      f'a rollout is running')
            return
        if self.lockstep and self._status == IDLE:
            # Latched (transient local) from before this plant started, e.g. by a plant
            # that was killed and restarted: not meant for this one.
            self.get_logger().info(f'ignoring plan t={names.format_ns(start_ns)} s: the '
                                   f'plant was not reset since it started')
            return
        self._apply_config()
        if not self.lockstep:
            self._restart_stream_if_changed()
        try:
            start_ns, samples = self._check_plan(summary)
            self.config.sensing.check_task(samples)
        except ValueError as error:
            self._start_ns = start_ns
            self._recorded = 0
            self._finish(FAILED, str(error))
            return
        if not self.lockstep:
            self._free_plan = (start_ns, samples)
            return
        self._time_ns = start_ns
        self._begin(start_ns, samples)
        if self._diverged():
            self._finish(DIVERGED, 'initial state diverged')
            return
        self._publish_state([0.0] * self._n)
        self._publish_clock()
        self._next_clock_ns = start_ns + self.config.clock_period_ns
        self._inline.serve()

    def _fail_command(self, reason):
        self.get_logger().warning(f'rejected joint_commands: {reason}; the rollout fails',
                                  throttle_duration_sec=1.0)
        self._finish(FAILED, f'bad joint_commands at t={names.format_ns(self._time_ns)} s: '
                             f'{reason}')

    def command_callback(self, data):
        """Apply the (raw) command stamped at the current sample; step the lock-step plant."""
        command = self._command.read(data)  # Our joints in our order, efforts only: no decoding.
        if command is not None:
            t, torques = command
            total = sum(torques)  # Finite if every effort is (an overflow: checked one by one).
            if total - total != 0.0 and not all(e - e == 0.0 for e in torques):
                torques = f'non-finite effort {list(torques)}'
        else:
            msg = deserialize_message(data, JointState)
            t = names.stamp_ns(msg.header.stamp)
            torques = self._command_torques(msg)
        if not self.lockstep:
            if isinstance(torques, str):
                self.get_logger().warning(f'dropped joint_commands: {torques}',
                                          throttle_duration_sec=1.0)
                return
            self._latest_command[:] = torques
            return
        if not self._running:
            return
        if t != self._time_ns:
            if t < self._time_ns:
                self.get_logger().debug(f'ignoring stale joint_commands t={names.format_ns(t)}')
            else:
                self.get_logger().warning(
                    f'ignoring future joint_commands t={names.format_ns(t)} s (the plant is '
                    f'at t={names.format_ns(self._time_ns)} s)', throttle_duration_sec=1.0)
            return
        if isinstance(torques, str):
            self._fail_command(torques)
            return
        self._step(t, torques)

    def _step(self, t, torques):
        """Apply the command (finite efforts) stamped at the current sample; publish the next."""
        last = self._k == self._last  # Actuate, record, integrate, check: one compiled call.
        diverged = self._chain_command(torques, not last)
        if last:
            self._finish(COMPLETED)
            return
        tau = self._tau
        self._k += 1
        self._time_ns = t + self._dt_ns
        if diverged:
            self._finish(DIVERGED, f'state diverged at t={names.format_ns(self._time_ns)} s')
            return
        self._publish_state(tau)
        if self._time_ns >= self._next_clock_ns:
            self._publish_clock()
            self._next_clock_ns += self.config.clock_period_ns
        self._inline.serve()

    def watchdog_callback(self):
        """Re-send the current state if a running lock-step rollout made no progress."""
        if not self._running:
            self._watch_k = -1
            return
        if self._k == self._watch_k:
            k = self._k
            tau = self._record_tau[k - 1].tolist() if k > 0 else [0.0] * self._n
            self._publish_state(tau)
        self._watch_k = self._k

    def free_run_callback(self):
        """Step the free-running plant by one control period with the latest command."""
        time_ns = self._time_ns
        if self._free_plan is not None and not self._running and time_ns >= self._free_plan[0]:
            start_ns, samples = self._free_plan
            self._free_plan = None
            if (time_ns - start_ns) % self._dt_ns == 0 and time_ns == start_ns:
                self._begin(start_ns, samples)
            else:
                self._start_ns = start_ns
                self._recorded = 0
                self._finish(FAILED, f'plan start t={names.format_ns(start_ns)} s is not on '
                                     f'the free-running plant time grid')
        tau = self._stream_actuate(self._latest_command)
        if self._running:
            self._record(tau)
            if self._k == self._last:
                self._finish(COMPLETED)
            else:
                self._k += 1
        self._integrate(tau)
        self._time_ns = time_ns + self._dt_ns
        if self._diverged():
            if self._running:
                self._finish(DIVERGED, f'state diverged at t={names.format_ns(self._time_ns)}')
            self._set_initial_state()
            self._start_stream()
            self.get_logger().warning('free-running plant diverged; back to the initial state',
                                      throttle_duration_sec=1.0)
        else:
            self._stream_advance()
        self._publish_state(tau)
        self._publish_clock()

    def reset_callback(self, request, response):
        """Abort a running rollout, return to the initial positions at rest, arm."""
        del request
        aborted = ''
        if self._running:
            aborted = (f'aborted the running rollout started at '
                       f't={names.format_ns(self._start_ns)} s, ')
            self._finish(ABORTED, 'reset during the rollout')
        self._free_plan = None
        self._apply_config()
        self._set_initial_state()
        self._latest_command[:] = [0.0] * self._n
        self._status = ARMED
        self._reason = ''
        self._publish_status()
        self._publish_clock()
        if not self.lockstep:  # Sample 0 of a new stream: the state reset to.
            self._start_stream()
            self._publish_state([0.0] * self._n)
        response.success = True
        response.message = (f'{aborted}armed at '
                            f'q={list(self.config.initial_positions)}, '
                            f't={names.format_ns(self._time_ns)} s')
        return response


def main(args=None):
    """Run the plant node; return the exit status."""
    return run_node(Plant, args)


if __name__ == '__main__':
    sys.exit(main())
