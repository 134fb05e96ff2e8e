"""
The plant's rollout state machine and its reports: begin, record, finish, status, result.

A mixin of :class:`mjopd_ros.nodes.plant.Plant` (it reads the plant's publishers,
configuration and arm state): a rollout is armed by a plan, records one sample per
control step and ends completed, diverged, failed or aborted; each change is published
on ``rollout_status`` (diagnostic_msgs/DiagnosticStatus, its values ``start_ns``,
``samples``, ``reason``, ``time_ns``, ``wall_ns``) and the whole rollout once on
``executed_trajectory`` (docs/design.md section 2).
"""

import time

from diagnostic_msgs.msg import DiagnosticStatus
from diagnostic_msgs.msg import KeyValue
from mjopd_ros.interface import cdr
from mjopd_ros.interface import names
from mjopd_ros.interface.names import ABORTED, DIVERGED, FAILED, RUNNING
import numpy as np
from rclpy.serialization import deserialize_message
from trajectory_msgs.msg import JointTrajectory


class RolloutRecording:
    """The rollout state machine of the plant node (a mixin)."""

    def _publish_status(self):
        level = {DIVERGED: DiagnosticStatus.WARN, FAILED: DiagnosticStatus.ERROR,
                 ABORTED: DiagnosticStatus.WARN}.get(self._status, DiagnosticStatus.OK)
        status = DiagnosticStatus(level=level, name=self.get_fully_qualified_name(),
                                  message=self._status, hardware_id='')
        status.values = [KeyValue(key='start_ns', value=str(self._start_ns)),
                         KeyValue(key='samples', value=str(self._recorded)),
                         KeyValue(key='reason', value=self._reason),
                         KeyValue(key='time_ns', value=str(self._time_ns)),
                         KeyValue(key='wall_ns', value=str(self._wall_ns))]
        self._status_pub.publish(status)

    def _publish_executed(self):
        count = self._recorded
        self._executed_pub.publish(cdr.joint_trajectory(
            self._start_ns, self.config.joints, self._dt_ns, self._record_q[:count],
            self._record_qd[:count], effort=self._record_tau[:count]))

    def _begin(self, start_ns, samples):
        """Start recording a rollout of ``samples`` samples at ``start_ns``."""
        self._start_ns = start_ns
        self._samples = samples
        self._last = samples - 1
        self._k = 0
        self._recorded = 0
        n = self._n
        # One array (q, qd, tau rows), three views.
        self._records = np.empty((3, samples, n))
        self._record_q, self._record_qd, self._record_tau = self._records
        if self._sensed and self.lockstep:  # Free-running: the stream goes on.
            self._begin_sensing()
        self._running = True
        self._status = RUNNING
        self._reason = ''
        self._wall_ns = 0
        self._publish_status()
        self._wall_start_ns = time.perf_counter_ns()

    def _finish(self, status, reason=''):
        self._wall_ns = time.perf_counter_ns() - self._wall_start_ns
        self._running = False
        self._inline.release()  # Nothing more comes inline: the executor's turn, at once.
        self._status = status
        self._reason = reason
        self._publish_executed()
        self._publish_clock()
        self._publish_status()
        if reason:
            self.get_logger().info(f'rollout at t={names.format_ns(self._start_ns)} s '
                                   f'{status}: {reason}')

    def _record(self, tau):
        k = self._recorded
        self._record_q[k] = self._qa
        self._record_qd[k] = self._va
        self._record_tau[k] = tau
        self._recorded = k + 1

    @staticmethod
    def _plan_summary(data):
        """Return (stamp ns, joint names, points, last time_from_start ns) of a raw plan."""
        try:
            return cdr.trajectory_summary(data)
        except cdr.CdrError:  # Points of different sizes: decode it the slow way.
            msg = deserialize_message(data, JointTrajectory)
            last = names.stamp_ns(msg.points[-1].time_from_start) if msg.points else 0
            return names.stamp_ns(msg.header.stamp), list(msg.joint_names), len(msg.points), last

    def _check_plan(self, summary):
        """Return (start_ns, samples) of a plan summary or raise ValueError with the reason."""
        start_ns, joint_names, points, last_ns = summary
        if points < 2:
            raise ValueError(f'planned_trajectory has {points} points, need at least 2')
        if sorted(joint_names) != sorted(self.config.joints):
            raise ValueError(f'planned_trajectory joints {list(joint_names)} differ '
                             f'from the plant joints {list(self.config.joints)}')
        if last_ns != (points - 1) * self._dt_ns:
            raise ValueError(f'planned_trajectory samples every {last_ns / (points - 1)}'
                             f' ns, the plant control_period is {self._dt_ns} ns')
        return start_ns, points
