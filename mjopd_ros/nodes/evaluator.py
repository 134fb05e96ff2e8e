"""
Evaluator node: Tables II-V metrics of every rollout, live or from a bag.

Live (``bag`` parameter empty, the default) it subscribes to the worker's
``planned_trajectory``, ``desired_joint_states``, ``joint_states``,
``joint_commands`` and ``rollout_status`` (relative names, so it follows the
node's namespace). A rollout is keyed by its plan's stamp T and its N+1
samples; when every sample's state, desired point and command is in (or the
plant's terminal ``rollout_status`` says how many samples there were), the
record is rebuilt exactly as the bag reader does
(:func:`mjopd_ros.core.record.build_record`), measured with
:func:`mjopd_ros.core.metrics.metrics`, published on ``~/metrics``
(diagnostic_msgs/DiagnosticStatus, values ``<joint>.<metric>`` and
``<joint>.cost.<term>`` in full precision), ``~/metrics_json``
(std_msgs/String) and ``~/metrics_values`` (std_msgs/Float64MultiArray for
plotting tools: ``layout.dim[i].label`` names ``data[i]``, the labels of
:func:`mjopd_ros.interface.messages.metrics_labels`; NaN for metrics a
too-short rollout lacks), and logged in one line.

The robot is the worker's, taken as its other nodes take it: the read-only ``robot``
(a shipped name) and ``robot_description`` (URDF text) parameters
(:func:`mjopd_ros.ros.parameters.declare_robot`; '' and '': the paper arm), with
``joints`` defaulting to the robot's. The desired acceleration and jerk come from the
core plan of the node's trajectory parameters (same names as ``trajectory_publisher``,
the robot's task as their defaults); ``torque_limits`` (default: the robot's, in the
order of ``joints``) must match the plant's. Metrics are labelled per joint, one set for
each of the robot's joints. ``count`` > 0 makes the node exit after that many rollouts.

With sensing on (the plant's ``sensing.*`` parameters, same names, defaults and
validation: :func:`mjopd_ros.config.plant.sensing_of`; give the evaluator the
plant's values) ``joint_states`` carries what the controller saw, and the true state
and the applied torque come from the plant's ``executed_trajectory`` (also
subscribed, kept only for sensed rollouts): the record is the bag reader's, so the
metrics are those of the true state, as in-process. The sensing of a rollout is read
when its plan arrives, as the plant applies its parameters between rollouts.

Offline (``-p bag:=DIR``, optionally ``-p out:=OUTDIR``) it does what
``mjopd evaluate DIR`` does and exits.
"""

import json
import sys
import time

from diagnostic_msgs.msg import DiagnosticStatus
from diagnostic_msgs.msg import KeyValue
from mjopd_ros import bag
from mjopd_ros.bag.executed import executed_arrays
from mjopd_ros.config import robot as robot_config
from mjopd_ros.config import trajectory as task
from mjopd_ros.config.plant import sensing_of, SENSING_PARAMETERS
from mjopd_ros.config.schema import by_name, EVALUATOR, SENSING, TRAJECTORY
from mjopd_ros.config.schema import check as schema_check
from mjopd_ros.config.values import ParameterError
from mjopd_ros.core.joints import reorder_joints
from mjopd_ros.core.metrics import metrics
from mjopd_ros.core.record import build_record
from mjopd_ros.interface import cdr
from mjopd_ros.interface import names
from mjopd_ros.interface import qos
from mjopd_ros.interface.messages import metrics_pairs, metrics_values
from mjopd_ros.interface.names import TERMINAL
from mjopd_ros.ros import shutdown
from mjopd_ros.ros.parameters import check_overrides, check_result, declare_robot
from mjopd_ros.ros.runner import RCLPY, run_node
from mjopd_ros.ros.schema import declare, Guard
import numpy as np
from rclpy.node import Node
from rclpy.serialization import deserialize_message
from rclpy.task import Future
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_msgs.msg import String
from trajectory_msgs.msg import JointTrajectory

STATUS_GRACE = 5.0
"""Wall seconds without a new sample, after a terminal rollout_status, before a rollout
is finished with the samples that arrived. Longer than Fast DDS's default heartbeat
period (3 s): samples a slow reader dropped are re-sent only after the next heartbeat."""

PLAN_TOLERANCE = 1e-9
"""Largest |planned - parameter plan| position difference (rad) accepted silently."""


class Pending:
    """A rollout being collected: its window, what has arrived, how it ended."""

    def __init__(self, start_ns, samples, dt_ns, now, sensing=None, seed=0):
        self.start_ns = start_ns
        self.samples = samples
        self.end_ns = start_ns + (samples - 1) * dt_ns
        self.counts = {'state': 0, 'desired': 0, 'command': 0}
        self.expected = None  # Samples reported by a terminal rollout_status.
        self.status = None
        self.last_activity = now
        self.sensing = sensing  # None: ideal (joint_states is the true state)
        self.seed = seed


class Evaluator(Node):
    """Measure every rollout of one worker graph (or of a bag, offline)."""

    NODE_NAME = 'evaluator'

    def __init__(self):
        super().__init__(self.NODE_NAME)
        self._ready = False
        self.add_on_set_parameters_callback(self.parameters_callback)
        self._declare_parameters()
        self._ready = True
        check_overrides(self)
        self.finished = Future()  # Done after ``count`` rollouts (never when count is 0).
        self.evaluated = 0
        if self.bag:
            return  # Offline: main() runs the evaluation.
        self._live()

    # -- parameters --------------------------------------------------------------------
    def _declare_parameters(self):
        """Declare every parameter typed (the schema's), the task planned, the sensing checked."""
        own = by_name(EVALUATOR)
        self.bag = declare(self, own['bag'], read_only=True)
        self.out = declare(self, own['out'], read_only=True)
        self.count = declare(self, own['count'])
        self.timeout = declare(self, own['timeout'])
        model, self.joints = declare_robot(self, self.NODE_NAME)
        self.robot = robot_config.robot_name(model)
        # The record's joint names, as the bag reader gives them (None: the paper arm's).
        self._record_joints = tuple(self.joints)
        defaults = task.robot_defaults(model, self.joints)
        values = {p.name: declare(self, p, defaults[p.name], check=self._check)
                  for p in TRAJECTORY}
        try:
            self.trajectory = task.plan_from_values(values, len(self.joints))
        except ValueError as error:
            raise ParameterError(str(error)) from None
        self.dt_ns = int(round(self.trajectory.dt * names.NS_PER_S))
        limits = robot_config.joint_values(model, self.joints, model.torque_limits)
        self.limits = tuple(declare(self, own['torque_limits'], limits, check=self._check))
        for param in SENSING:
            declare(self, param)
        sensing_of(self._sensing_values())  # ParameterError naming a bad one
        self._guard = Guard(self, EVALUATOR + TRAJECTORY + SENSING, self._check)

    def _check(self, param, value):
        """Check one value as the schema says (the task's types only: planned at start)."""
        if param in TRAJECTORY:
            return task.check_change(param.name, value, len(self.joints))
        return schema_check(param, value, size=len(self.joints))

    def _live(self):
        """Subscribe to the worker's streams and advertise the metrics (live evaluation)."""
        self._index = {joint: i for i, joint in enumerate(self.joints)}
        self._states = {}
        self._desired = {}
        self._commands = {}
        self._executed = {}  # start_ns -> raw executed_trajectory (sensed rollouts)
        self._pending = {}
        self._terminal = {}  # start_ns -> (status, samples) seen before the plan
        self._warned = set()
        self.create_subscription(JointTrajectory, names.PLANNED_TRAJECTORY, self.plan_callback,
                                 qos.reliable(100))
        self.create_subscription(JointState, names.DESIRED_JOINT_STATES, self.desired_callback,
                                 qos.burst())
        self.create_subscription(JointState, names.JOINT_STATES, self.state_callback,
                                 qos.burst())
        self.create_subscription(JointState, names.JOINT_COMMANDS, self.command_callback,
                                 qos.burst())
        self.create_subscription(JointTrajectory, names.EXECUTED_TRAJECTORY,
                                 self.executed_callback, qos.latched(100), raw=True)
        self.create_subscription(DiagnosticStatus, names.ROLLOUT_STATUS, self.status_callback,
                                 qos.reliable(100))
        self._metrics_pub = self.create_publisher(DiagnosticStatus, names.METRICS,
                                                  qos.latched(100))
        self._json_pub = self.create_publisher(String, names.METRICS_JSON, qos.latched(100))
        self._values_pub = self.create_publisher(Float64MultiArray, names.METRICS_VALUES,
                                                 qos.latched(100))
        self.create_timer(0.5, self.timer_callback)

    def _sensing_values(self, changes=()):
        values = {name: self.get_parameter(name).value for name in SENSING_PARAMETERS}
        values.update((p.name, p.value) for p in changes if p.name in SENSING_PARAMETERS)
        return values

    def parameters_callback(self, changes):
        """Accept a change the schema accepts, and a sensing change the plant would accept."""
        if not self._ready:
            return check_result(None)
        refused = self._guard.verdict()
        if refused is not None or not any(p.name in SENSING_PARAMETERS for p in changes):
            return refused or check_result(None)
        return check_result(sensing_of, self._sensing_values(changes))

    # -- helpers -----------------------------------------------------------------------
    def _warn_once(self, key, text):
        if key not in self._warned:
            self._warned.add(key)
            self.get_logger().warning(text)

    def _ordered(self, names, values):
        """Return the message's values in the node's joint order, or None."""
        n = len(self.joints)
        if len(values) != n:
            self._warn_once(('size', len(values)),
                            f'dropping messages with {len(values)} values per field; this '
                            f'evaluator has {n} joints {self.joints} (robot {self.robot}: '
                            f"give it the plant's robot / robot_description)")
            return None
        if not names:
            return tuple(values)
        try:
            return tuple(reorder_joints(names, values, self.joints))
        except ValueError:
            self._warn_once(('names', tuple(names)),
                            f'dropping messages naming joints {list(names)}; this evaluator '
                            f'has {self.joints}')
            return None

    def _store(self, buffer, kind, stamp, value):
        if value is None or stamp in buffer:
            return
        buffer[stamp] = value
        for pending in self._pending.values():
            if pending.start_ns <= stamp <= pending.end_ns \
                    and (stamp - pending.start_ns) % self.dt_ns == 0:
                pending.counts[kind] += 1
                pending.last_activity = time.monotonic()
                self._try_finish(pending)
                return

    # -- callbacks ---------------------------------------------------------------------
    def plan_callback(self, msg):
        """Start collecting the rollout a plan announces."""
        start_ns = names.stamp_ns(msg.header.stamp)
        samples = len(msg.points)
        if start_ns in self._pending or samples < 2:
            return
        last_ns = names.stamp_ns(msg.points[-1].time_from_start)
        if last_ns != (samples - 1) * self.dt_ns:
            self._warn_once(('period', start_ns),
                            f'ignoring plan t={names.format_ns(start_ns)} s: it samples every '
                            f'{last_ns / (samples - 1):.0f} ns, control_period is '
                            f'{self.dt_ns} ns')
            return
        if samples > self.trajectory.n_samples:
            self._warn_once(('size', start_ns),
                            f'ignoring plan t={names.format_ns(start_ns)} s: {samples} '
                            f'samples, the trajectory parameters give '
                            f'{self.trajectory.n_samples}')
            return
        planned = np.array([self._ordered(msg.joint_names, p.positions)
                            or (np.nan,) * len(self.joints) for p in msg.points])
        gap = float(np.max(np.abs(planned - self.trajectory.position[:samples])))
        if not gap <= PLAN_TOLERANCE:
            self._warn_once('plan', f'planned_trajectory differs from the trajectory '
                                    f'parameters by {gap:.3g} rad: desired acceleration and '
                                    f'jerk come from the parameters')
        sensing, seed = sensing_of(self._sensing_values())
        pending = Pending(start_ns, samples, self.dt_ns, time.monotonic(),
                          None if sensing.ideal else sensing, seed)
        for kind, buffer in (('state', self._states), ('desired', self._desired),
                             ('command', self._commands)):
            pending.counts[kind] = sum(
                1 for k in range(samples) if start_ns + k * self.dt_ns in buffer)
        self._pending[start_ns] = pending
        if start_ns in self._terminal:
            self._set_terminal(pending, *self._terminal.pop(start_ns))
        self._try_finish(pending)

    def desired_callback(self, msg):
        """Store a desired point."""
        self._store(self._desired, 'desired', names.stamp_ns(msg.header.stamp),
                    self._pair(msg.name, msg.position, msg.velocity))

    def state_callback(self, msg):
        """Store a measured state."""
        self._store(self._states, 'state', names.stamp_ns(msg.header.stamp),
                    self._pair(msg.name, msg.position, msg.velocity))

    def command_callback(self, msg):
        """Store a commanded (unsaturated) torque."""
        self._store(self._commands, 'command', names.stamp_ns(msg.header.stamp),
                    self._ordered(msg.name, msg.effort))

    def executed_callback(self, data):
        """Keep the (raw) executed_trajectory of a sensed rollout: its true state."""
        try:
            start_ns = cdr.header_stamp(data)
        except Exception:  # noqa: B902 - too short for a header: not a plant's message
            return
        pending = self._pending.get(start_ns)
        if pending is not None and pending.sensing is None:
            return  # Ideal: joint_states is the true state.
        self._executed[start_ns] = data
        if pending is not None:
            pending.last_activity = time.monotonic()
            self._try_finish(pending)

    def _pair(self, names, position, velocity):
        p = self._ordered(names, position)
        v = self._ordered(names, velocity)
        return None if p is None or v is None else (p, v)

    def status_callback(self, msg):
        """Note how a rollout ended (the plant's terminal rollout_status)."""
        if msg.message not in TERMINAL:
            return
        values = {kv.key: kv.value for kv in msg.values}
        try:
            start_ns = int(values['start_ns'])
            samples = int(values['samples'])
        except (KeyError, ValueError):
            return
        pending = self._pending.get(start_ns)
        if pending is None:
            self._terminal[start_ns] = (msg.message, samples)
            return
        self._set_terminal(pending, msg.message, samples)
        self._try_finish(pending)

    def _set_terminal(self, pending, status, samples):
        pending.status = status
        pending.expected = min(samples, pending.samples)
        pending.last_activity = time.monotonic()

    def timer_callback(self):
        """Finish rollouts whose last samples will not come."""
        now = time.monotonic()
        for pending in list(self._pending.values()):
            idle = now - pending.last_activity
            if pending.expected is not None and idle > STATUS_GRACE:
                self._finish(pending, force=True)
            elif idle > self.timeout:
                self._finish(pending, force=True,
                             reason=f'no samples for {self.timeout:g} s')

    # -- evaluation --------------------------------------------------------------------
    def _try_finish(self, pending):
        counts = pending.counts
        target = pending.samples if pending.expected is None else pending.expected
        if counts['state'] >= target and counts['command'] >= target \
                and counts['desired'] >= target \
                and (pending.sensing is None or pending.start_ns in self._executed):
            self._finish(pending)

    def _true_state(self, pending):
        """Return ``(q, qd, tau)`` of a sensed rollout's executed_trajectory, or why not."""
        data = self._executed.get(pending.start_ns)
        if data is None:
            return 'sensing is on and executed_trajectory (the true state) did not arrive'
        try:
            return executed_arrays(deserialize_message(data, JointTrajectory), self.joints)
        except Exception as error:  # noqa: B902 - any decoding failure: no true state
            return f'bad executed_trajectory: {error}'.splitlines()[0]

    def _finish(self, pending, force=False, reason=''):
        del self._pending[pending.start_ns]
        start = pending.start_ns
        dt_ns = self.dt_ns
        limit = pending.samples if pending.expected is None else pending.expected
        truth = None if pending.sensing is None else self._true_state(pending)
        if isinstance(truth, tuple):
            limit = min(limit, truth[0].shape[0])
        count = 0
        while count < limit:
            t = start + count * dt_ns
            if t not in self._states or t not in self._desired or t not in self._commands:
                break
            count += 1
        status = pending.status
        if status is None:
            status = 'completed' if count == pending.samples else 'failed'
        if force and count < limit:
            reason = reason or f'{count} of {limit} samples arrived'
            status = 'failed'
        if isinstance(truth, str):
            reason = f'{reason}; {truth}' if reason else truth
            status = 'failed'
        stamps = [start + k * dt_ns for k in range(count)]
        q = [self._states[s][0] for s in stamps]
        qd = [self._states[s][1] for s in stamps]
        q_des = [self._desired[s][0] for s in stamps]
        qd_des = [self._desired[s][1] for s in stamps]
        command = [self._commands[s] for s in stamps]
        values = None
        if count >= 2 and not isinstance(truth, str):
            executed = None if truth is None else tuple(a[:count] for a in truth)
            record = build_record(self.trajectory, self.limits, q, qd, q_des, qd_des, command,
                                  status, self._record_joints, sensing=pending.sensing,
                                  seed=pending.seed, executed=executed)
            values = metrics(record)
        self._publish(start, count, pending.samples, status, values, reason)
        self._prune(pending.end_ns)
        self.evaluated += 1
        if self.count and self.evaluated >= self.count and not self.finished.done():
            self.finished.set_result(self.evaluated)

    def _prune(self, end_ns):
        """Drop buffered samples up to ``end_ns`` that no pending rollout needs."""
        windows = [(p.start_ns, p.end_ns) for p in self._pending.values()]
        for buffer in (self._states, self._desired, self._commands, self._executed):
            for stamp in [s for s in buffer if s <= end_ns]:
                if not any(a <= stamp <= b for a, b in windows):
                    del buffer[stamp]

    def _publish(self, start_ns, count, planned, status, values, reason):
        level = {'completed': DiagnosticStatus.OK, 'diverged': DiagnosticStatus.WARN}.get(
            status, DiagnosticStatus.ERROR)
        summary = (f'rollout t={names.format_ns(start_ns)} s {status}: {count} of '
                   f'{planned} samples')
        msg = DiagnosticStatus(level=level, name=self.get_fully_qualified_name(),
                               message=summary, hardware_id='')
        pairs = [('start_ns', str(start_ns)), ('samples', str(count)),
                 ('planned', str(planned)), ('status', status), ('reason', reason)]
        if values is not None:
            pairs += [(label, repr(value)) for label, value in metrics_pairs(self.joints, values)]
        msg.values = [KeyValue(key=k, value=v) for k, v in pairs]
        self._metrics_pub.publish(msg)
        document = {'start_ns': start_ns, 'samples': count, 'planned': planned,
                    'status': status, 'reason': reason, 'namespace': self.get_namespace(),
                    'metrics': values}
        self._json_pub.publish(String(data=json.dumps(document)))
        self._values_pub.publish(metrics_values(self.joints, start_ns, count, planned, level,
                                                values))
        if values is None:
            self.get_logger().warning(f'{summary}: too few samples for metrics'
                                      f'{": " + reason if reason else ""}')
            return
        jerk = ', '.join(f'{values[j]["jerk_max"]:.4g}' for j in self.joints)
        torque = ', '.join(f'{values[j]["torque_max"]:.4g}' for j in self.joints)
        error = ', '.join(f'{values[j]["pos_err_rms"]:.3g}' for j in self.joints)
        self.get_logger().info(f'{summary}; jerk max {jerk} rad/s^3, torque max {torque} '
                               f'N m, position RMS error {error} rad')

    def flush(self, timeout=2.0):
        """Wait (up to ``timeout`` s) until subscribers acknowledged the metrics."""
        from rclpy.duration import Duration

        if self.bag:
            return
        for publisher in (self._metrics_pub, self._json_pub, self._values_pub):
            publisher.wait_for_all_acked(Duration(seconds=timeout))


def offline(node):
    """Run the offline evaluation of ``node.bag``; return the exit status."""
    from mjopd_ros.report.evaluate import evaluate_bag

    try:
        outdir, files, result, _ = evaluate_bag(node.bag, node.out or None)
    except bag.BagError as error:
        print(f'{Evaluator.NODE_NAME}: error: {error}', file=sys.stderr)
        return 2
    except OSError as error:
        print(f'{Evaluator.NODE_NAME}: error: cannot write the report: {error}',
              file=sys.stderr)
        return 2
    logger = node.get_logger()
    for entry in result['rollouts']:
        logger.info(f'{entry["label"]}: {entry["status"]}, {entry["samples"]} samples')
    logger.info(f'wrote {len(files)} files to {outdir}')
    return 0


def _work(node, stop, executor):
    """Evaluate the bag (offline), or spin until ``count`` rollouts were evaluated."""
    if node.bag:
        return offline(node)
    shutdown.spin(node, stop, executor, until=node.finished)
    if node.finished.done():
        node.flush()
    return 0


def main(args=None):
    """Run the evaluator node; return the exit status."""
    return run_node(Evaluator, args, work=_work, signals=RCLPY)


if __name__ == '__main__':
    sys.exit(main())
