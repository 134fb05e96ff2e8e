"""
Per-joint PD controller node (Eq. 13).

Subscribes ``joint_states`` and ``desired_joint_states``; for a state stamped
t it publishes ``joint_commands`` (effort = unsaturated torque, stamp t) as
soon as the desired point stamped t is there (read from ``desired_joint_states``
or, all at once, from the points of ``planned_trajectory``), computed by the ``step`` of
a controller type of :mod:`mjopd_ros.core.control_law`, the in-process kernels' law.
Gains ``gains.<joint>.p`` and ``gains.<joint>.d`` can be set at run time (integers
accepted) and apply from the next control step; invalid values are rejected with a
reason. The type is :func:`mjopd_ros.core.control_law.select`'s: with
``gains.<joint>.i`` > 0 on any joint the PID of docs/design.md section 9 (the integral
state ``I = clip(I + Ki e dt, i_clamp_min, i_clamp_max)``; a type's state is reset at
the first sample of every rollout, dt the plan's sample period). The joints are the robot's (the
read-only ``robot`` / ``robot_description`` parameters, as the plant's); a
``joints`` parameter must name the same joints. A joint_trajectory_controller file loads
as it is (read-only ``type``: only the JTC's; read-only ``command_interfaces``: only
``[effort]``; ``state_interfaces``; ``gains.<joint>.ff_velocity_scale``: only 0.0; the
read-only, deprecated ``gains.<joint>.i_clamp``: plus and minus it are the defaults of
``i_clamp_max``/``i_clamp_min``, which take precedence as in the JTC from 4.33.1 on;
``gains.<joint>.u_clamp_max``/``u_clamp_min``: not inside the torque limit, where the plant
saturates, so they leave the law as it is; :mod:`mjopd_ros.config.controller`).

A controller never joins a rollout that was planned before it matched the
plan: it reads ``planned_trajectory`` VOLATILE, so a plan latched from before a
restart (whose gains were set on the controller that ran before) does not
reach it. The plant then waits, and whoever started the rollout times it out.
"""

from itertools import islice
import math
import sys

from mjopd_ros.config import controller
from mjopd_ros.config.schema import for_joint, GAINS, JTC
from mjopd_ros.config.values import ParameterError
from mjopd_ros.core import control_law
from mjopd_ros.core.joints import reorder_joints
from mjopd_ros.interface import cdr
from mjopd_ros.interface import names
from mjopd_ros.interface import qos
from mjopd_ros.ros import parameters
from mjopd_ros.ros.inline import InlineServer, local_publisher
from mjopd_ros.ros.runner import run_node
from mjopd_ros.ros.schema import declare, Guard
import numpy as np
from rclpy.node import Node
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory


MAX_PLANS = 2
"""Evenly spaced plans the controller keeps (the running rollout's and the next one's)."""
GAIN_KINDS = control_law.GAIN_ROWS + ('i_clamp', 'u_clamp_max', 'u_clamp_min')
"""The kinds of ``gains.<joint>.<kind>``: the control laws' gains, the legacy and output clamps."""


class PdController(Node):
    """The PD controller of one worker graph."""

    NODE_NAME = names.PD_CONTROLLER

    def __init__(self, **kwargs):
        super().__init__(self.NODE_NAME, **kwargs)
        self._ready = False
        self._gain_names = {}
        self.add_on_set_parameters_callback(self.parameters_callback)
        model, self.joints = parameters.declare_robot(self, 'pd_controller')
        n = self._n = len(self.joints)
        self.gains = {kind: [0.0] * n for kind in GAIN_KINDS}
        self._limits = controller.joint_torque_limits(model, self.joints)
        self._declare_parameters()
        self._ready = True
        self._use_law()
        self._law_state = control_law.new_state(n)  # the type's state (PID: the integrals)
        self._state_plan = None  # start_ns of the plan the law's state belongs to
        self._dt = 0.001
        self._found = None  # (plan start, k, dt_ns) of the latest point found in a plan

        self._index = {joint: i for i, joint in enumerate(self.joints)}
        self._desired = {}  # stamp -> (q, qd): points of desired_joint_states, irregular plans
        # (start, dt, end, q, qd) of the latest evenly spaced plans, q and qd flat lists of
        # floats (point k: items k n to k n + n), not thousands of small lists per rollout.
        self._plans = []
        self._pending = None
        # Serialized in and out (interface.cdr: the bytes of serialize_message); a message
        # in another layout (other joint order, a frame_id) is decoded the usual way.
        self._command = cdr.JointStateTemplate(self.joints, position=False, velocity=False)
        self._state_cdr = cdr.JointStateTemplate(self.joints)
        self._desired_cdr = cdr.JointStateTemplate(self.joints, effort=False)
        self._q = [0.0] * n
        self._qd = [0.0] * n
        self._open_topics()

    def _declare_parameters(self):
        """Declare the gains and a joint_trajectory_controller file's other parameters."""
        self._ff_names = controller.ff_parameter_names(self.joints)
        self._declare_gains()
        # A joint_trajectory_controller file as it is: its type, interfaces and feed-forward.
        for param in JTC:  # Typed, read-only, checked by the schema.
            declare(self, param, read_only=True)
        for name in self._ff_names:
            declare(self, self._params[name], 0.0, check=self._check_value)
        self._guard = Guard(self, self._params.values(), self._check_value)
        parameters.check_overrides(self)
        controller.check_clamps(self.gains['i_clamp_min'], self.gains['i_clamp_max'],
                                self.joints)

    def _use_law(self):
        """Take the controller type the gains ask for (:func:`control_law.select`)."""
        self._law = control_law.select(self.gains)
        self._law_gains = tuple(self.gains[name] for name in self._law.gains)
        self._stateless = self._law.state_size == 0

    def _open_topics(self):
        """Create the publisher of joint_commands and the subscriptions, served inline."""
        # A whole rollout deep, like joint_states: a reliable recorder in another process
        # (the tuner's capture, the evaluator) may lag behind by that much (issue 10).
        self._publisher = self.create_publisher(JointState, names.JOINT_COMMANDS, qos.burst())
        self._publish_bytes = local_publisher(self, self._publisher)
        desired_sub = self.create_subscription(JointState, names.DESIRED_JOINT_STATES,
                                               self.desired_callback, qos.burst(), raw=True)
        state_sub = self.create_subscription(JointState, names.JOINT_STATES,
                                             self.state_callback, qos.step(), raw=True)
        # The plan holds every desired point of the rollout in one message: no need to wait
        # for the 2001 desired_joint_states (still published, for the recorders).
        plan_sub = self.create_subscription(JointTrajectory, names.PLANNED_TRAJECTORY,
                                            self.plan_callback, qos.live(), raw=True)
        self._inline = InlineServer(self, [state_sub], rare=[desired_sub, plan_sub])

    def _declare_gains(self):
        """
        Declare every joint's gains and clamps into ``self.gains``.

        ``i_clamp`` (read only, default the torque limit) first: plus and minus it are the
        defaults of ``i_clamp_max``/``i_clamp_min``, as in joint_trajectory_controller
        4.33.1 and later (given clamps take precedence); the output clamps default +-inf.
        """
        joints = self.joints
        self._params = {p.name: p for p in (for_joint(g, joint) for joint in joints
                                            for g in GAINS)}
        legacy = controller.legacy_clamp_names(joints)
        output = controller.output_clamp_names(joints)
        self._gain_names = dict(controller.gain_parameter_names(joints),
                                **controller.pid_parameter_names(joints), **legacy, **output)
        for name, (index, kind) in legacy.items():
            self.gains[kind][index] = self._declare_gain(name, self._limits[index], kind,
                                                         read_only=True)
        defaults = dict(controller.default_gains(joints),
                        **controller.default_pid(joints, self.gains['i_clamp']),
                        **{name: math.inf if kind == 'u_clamp_max' else -math.inf
                           for name, (_, kind) in output.items()})
        for name, default in defaults.items():
            index, kind = self._gain_names[name]
            self.gains[kind][index] = self._declare_gain(name, default, kind)

    def _check_value(self, param, value):
        """Check one gain-like value as the set-parameters callback does (integers too)."""
        name = param.name
        if name in self._ff_names:
            return controller.check_ff_value(controller.value_type(value), value, name)
        return controller.gain_updates([(name, controller.value_type(value), value)],
                                       self._gain_names, self._limits)[name]

    def _declare_gain(self, name, default, kind, read_only=False):
        # Typed (a double; an integer override is taken), checked before rclpy sees it.
        value = declare(self, self._params[name], float(default), read_only=read_only,
                        check=self._check_value)
        parameter_type = self.get_parameter(name).type_.value
        index = self._gain_names[name][0]
        if kind in controller.OUTPUT_KINDS:
            return controller.check_output_clamp(parameter_type, value, name,
                                                 self._limits[index])
        check = controller.check_clamp_value if kind.startswith('i_clamp') \
            else controller.check_gain_value
        return check(parameter_type, value, name)

    def parameters_callback(self, changes):
        """Validate gain changes; apply accepted gains from the next control step."""
        refused = self._guard.verdict() if self._ready else None
        if refused is not None:  # The schema's reason, ahead of rclpy's type check.
            return refused
        result, accepted = parameters.check_gain_parameters(changes, self._gain_names,
                                                            getattr(self, '_limits', None))
        for change in changes:
            if result.successful and change.name in getattr(self, '_ff_names', ()):
                try:
                    controller.check_ff_value(change.type_.value, change.value, change.name)
                except ParameterError as error:
                    result.successful = False
                    result.reason = str(error)
        if result.successful and self._ready:
            low = list(self.gains['i_clamp_min'])
            high = list(self.gains['i_clamp_max'])
            for name, value in accepted.items():
                index, kind = self._gain_names[name]
                if kind == 'i_clamp_min':
                    low[index] = value
                elif kind == 'i_clamp_max':
                    high[index] = value
            try:
                controller.check_clamps(low, high, self.joints)
            except ParameterError as error:
                result.successful = False
                result.reason = str(error)
                return result
            for name, value in accepted.items():
                index, kind = self._gain_names[name]
                self.gains[kind][index] = value
            self._use_law()
        return result

    def _read_raw(self, data, template, what):
        """Return the stamp of a raw JointState read into self._q/_qd, or None if bad."""
        read = template.read(data)
        if read is not None:
            stamp, values = read
            n = self._n
            position = values[:n]
            velocity = values[n:2 * n]
            # A finite sum means every value is finite (NaN and infinities propagate); an
            # overflowing sum of finite values is checked one by one.
            if not math.isfinite(sum(position) + sum(velocity)):
                for i in range(n):
                    if not (math.isfinite(position[i]) and math.isfinite(velocity[i])):
                        self._warn(f'dropped {what}: non-finite value for {self.joints[i]}')
                        return None
            self._q[:] = position
            self._qd[:] = velocity
            return stamp
        msg = deserialize_message(data, JointState)
        if not self._read(msg, what, True):
            return None
        return names.stamp_ns(msg.header.stamp)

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

    def plan_callback(self, data):
        """Keep the desired points of a (raw) plan; answer a pending state."""
        try:
            start_ns, joints, arrays, times = cdr.trajectory_arrays(
                data, ('positions', 'velocities'))
        except cdr.CdrError:  # Irregular: the desired_joint_states points will serve.
            return
        if sorted(joints) != sorted(self.joints) or len(set(joints)) != self._n:
            return
        q, qd = arrays['positions'], arrays['velocities']
        if q.shape[1:] != (self._n,) or qd.shape != q.shape \
                or not (np.isfinite(q).all() and np.isfinite(qd).all()):
            return
        q, qd = reorder_joints(joints, q, self.joints), reorder_joints(joints, qd, self.joints)
        start_ns = int(start_ns)
        steps = np.diff(times)
        if len(times) and times[0] == 0 and (len(steps) == 0 or (
                steps[0] > 0 and (steps == steps[0]).all())):
            # Evenly spaced (as the trajectory_publisher plans): looked up by index, no
            # dict of thousands of points to build per rollout.
            dt_ns = int(steps[0]) if len(steps) else 1
            self._plans.append((start_ns, dt_ns, start_ns + int(times[-1]), q.ravel().tolist(),
                                qd.ravel().tolist()))
            del self._plans[:-MAX_PLANS]
        else:  # Each point with its place in the plan (the integral state needs it).
            stamps = (start_ns + times).tolist()
            periods = np.diff(times, prepend=times[0] - (steps[0] if len(steps) else 1))
            self._desired.update(
                (stamp, (tuple(a), tuple(b), (start_ns, k, int(period))))
                for k, (stamp, a, b, period) in enumerate(zip(stamps, q.tolist(), qd.tolist(),
                                                              periods.tolist())))
        self._trim_and_answer(None)

    def _lookup(self, stamp):
        """
        Return the desired point ``(q, qd)`` stamped ``stamp``, or None.

        The evenly spaced plans first: they also say where in its rollout the point is
        (``self._found``: start, index, period), which the integral state needs; then
        the points of irregular plans (their place kept with them) and of
        ``desired_joint_states`` (place unknown: ``self._found`` None).
        """
        self._found = None
        n = self._n
        for start_ns, dt_ns, end_ns, q, qd in reversed(self._plans):
            if start_ns <= stamp <= end_ns:
                k, off = divmod(stamp - start_ns, dt_ns)
                if off == 0:
                    self._found = (start_ns, k, dt_ns)
                    return q[k * n:k * n + n], qd[k * n:k * n + n]
        point = self._desired.get(stamp)
        if point is not None and len(point) == 3:
            self._found = point[2]
            return point[:2]
        return point

    def _usable(self, point):
        """
        Return True when ``point`` (from :meth:`_lookup`) can answer its state now.

        With a law that has a state (PID's integral), a point whose place in its plan is
        unknown (it came on ``desired_joint_states`` before the plan did) waits for the plan,
        so the state starts at 0 on the rollout's first sample; a controller that never got
        a plan (desired points alone) answers at once, its state never reset.
        """
        return point is not None and (self._found is not None or not self._plans
                                      or self._stateless)

    def desired_callback(self, data):
        """Store a (raw) desired point by stamp; answer a pending state that waited for it."""
        template = self._desired_cdr
        read = template.read(data)
        if read is not None and self._usable(self._lookup(read[0])):
            self._inline.serve()  # Known from the plan already.
            return
        stamp = self._read_raw(data, template, 'desired point')
        if stamp is None:
            return
        self._desired[stamp] = (tuple(self._q), tuple(self._qd))
        self._trim_and_answer(stamp)

    def _trim_and_answer(self, stamp):
        desired = self._desired
        excess = len(desired) - names.BURST_DEPTH
        if excess > 0:  # Bounded: forget the oldest points (in one pass, not one by one).
            self._desired = dict(islice(desired.items(), excess, None))
        pending = self._pending
        if pending is not None and (stamp is None or pending[0] == stamp):
            point = self._lookup(pending[0])
            if self._usable(point):
                self._pending = None
                self._answer(pending[0], point, pending[1], pending[2])
        self._inline.serve()

    def state_callback(self, data):
        """Answer a (raw) state with the PD torque, or keep it pending until its desired."""
        state = self._state_cdr.read(data)
        if state is not None and self._plans and self._stateless:
            # The control step: a stateless law's answer from the latest plan (what _lookup
            # finds first), _answer's computation.
            stamp, values = state
            start_ns, dt_ns, end_ns, q_des, qd_des = self._plans[-1]
            n = self._n
            if start_ns <= stamp <= end_ns and math.isfinite(sum(values[:2 * n])):
                k, off = divmod(stamp - start_ns, dt_ns)
                if off == 0:
                    i = k * n
                    self._publish_bytes(self._command.pack_values(stamp, self._law.step(
                        self._law_gains, self._law_state, q_des[i:i + n], values[:n],
                        qd_des[i:i + n], values[n:2 * n], self._dt)))
                    if stamp == end_ns:
                        self._inline.release()  # The plan's last sample: nothing more comes.
                    self._inline.serve()
                    return
        stamp = self._read_raw(data, self._state_cdr, 'joint state')
        if stamp is None:
            return
        # No pruning or high-water mark by stamp: one stray future-stamped state must not
        # discard the desired points the plant still needs (the plant ignores off-time
        # commands).
        point = self._lookup(stamp)
        if self._usable(point):
            self._answer(stamp, point, self._q, self._qd)
        else:
            self._pending = (stamp, tuple(self._q), tuple(self._qd))
        self._inline.serve()

    def _answer(self, stamp, point, q, qd):
        """Publish the command for the state ``(q, qd)`` stamped ``stamp`` at ``point``."""
        q_des, qd_des = point
        found = self._found
        if not self._stateless and found is not None:
            if found[1] == 0 or found[0] != self._state_plan:
                # The first sample of a rollout: the law's state starts at 0.
                self._state_plan = found[0]
                self._law_state = control_law.new_state(self._n)
            self._dt = found[2] / 1e9  # The plan's period (irregular: to this point).
        effort = self._law.step(self._law_gains, self._law_state, q_des, q, qd_des, qd, self._dt)
        self._publish_bytes(self._command.pack(stamp, effort=effort))


def main(args=None):
    """Run the pd_controller node; return the exit status."""
    return run_node(PdController, args)


if __name__ == '__main__':
    sys.exit(main())
