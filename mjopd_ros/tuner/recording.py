"""
The tuner's bag: its stamps, the recorded rollouts, the generations' best windows, closing.

One :class:`RunRecording` per run, with or without a bag (parameter ``bag``): without
one it still keeps the stamps and the windows (the in-process backend's clock, the
``best/...`` aliases) so that the run is the same either way.
"""

import json

from mjopd_ros import bag
from mjopd_ros.config.tuner import ZN_TOPIC
from mjopd_ros.tuner import pool


class RunRecording:
    """
    The bag of one tuner run (:class:`mjopd_ros.bag.BagRecorder`, None until opened).

    Parameters
    ----------
    log : rclpy.impl.rcutils_logger.RcutilsLogger
        The tuner's logger.

    """

    def __init__(self, log):
        self.log = log
        self.recorder = None
        self.path = None
        self.stamp_ns = 0
        self.best_window = {}
        self.last_checkpoint = None
        self._kinematics = None

    @property
    def on(self):
        """Return True while a bag is open."""
        return self.recorder is not None

    def start(self, path, settings, record):
        """Start the bag at ``path`` with the run's ``settings``."""
        path.parent.mkdir(parents=True, exist_ok=True)
        self.recorder = bag.BagRecorder(path, settings)
        self.path = path
        self.log.info(f'recording to {path} (record: {record})')

    def next_stamp(self):
        """Return a stamp after every one written so far (ns)."""
        self.stamp_ns += 1
        return self.stamp_ns

    def seen(self, end_ns):
        """Note a stamp written by a recorded stream (the next stamps come after it)."""
        self.stamp_ns = max(self.stamp_ns, int(end_ns))

    def store(self, job, namespace, record, messages, start_ns, *, seed, task, dt_ns):
        """
        Write a recorded rollout's streams and its index entry; keep its window in ``job``.

        ``seed`` is its position noise seed (None: no noise), ``task`` the run's task (its
        robot for /tf), ``dt_ns`` the control period. Returns True if written to a bag.
        """
        samples = record.q.shape[0]
        end_ns = start_ns + max(samples - 1, 0) * dt_ns
        window = pool.Window(namespace, start_ns, end_ns, samples, record.status, ki=job.ki,
                             plant=job.plant, seed=seed)
        job.window = window
        if self.recorder is None:
            return False
        for topic, msgtype, data, stamp in messages:
            self.recorder.write_raw(topic, msgtype, data, stamp)
        self.recorder.rollout(job.label, namespace, start_ns, end_ns, samples, record.status,
                              job.kp, job.kd, ki=window.ki, plant=window.plant,
                              seed=window.seed)
        self._write_tf(record, start_ns, task, dt_ns)
        return True

    def _write_tf(self, record, start_ns, task, dt_ns):
        """Write the robot (once) and one /tf per sample of a recorded rollout."""
        from mjopd_ros.bag import tf
        from mjopd_ros.config.robot import description_of
        from mjopd_ros.robots.kinematics import Kinematics

        if self._kinematics is None:
            urdf = description_of(task.robot)
            self._kinematics = Kinematics(urdf, task.joints)
            tf.write_robot(self.recorder, self._kinematics, urdf, self.next_stamp())
        tf.write_tf(self.recorder, self._kinematics, record.q, start_ns, dt_ns)

    def index_alias(self, alias):
        """Index an earlier recorded window again under ``alias.label``."""
        window = alias.window
        if self.recorder is not None and window is not None:
            self.recorder.rollout(alias.label, window.namespace, window.start_ns, window.end_ns,
                                  window.samples, window.status, alias.kp, alias.kd,
                                  ki=window.ki, plant=window.plant, seed=window.seed)

    def write_zn(self, zn, state):
        """Write the ZN results on ``/mjopd/zn`` and a checkpoint ``state`` holding them."""
        if self.recorder is None:
            return
        self.recorder.write(ZN_TOPIC, bag.STRING, {'data': json.dumps(zn)}, self.next_stamp())
        self.recorder.checkpoint(dict(state, zn=zn), self.next_stamp())
        self.last_checkpoint = {'joint': 'zn', 'generation': 0}

    def candidates(self, jobs, results, joints):
        """Write the evaluated candidates of a batch: each with the job of its first plant."""
        if self.recorder is None:
            return
        for job, result in zip(jobs, results):
            self.recorder.candidate(bag.candidate_values(result, worker=job.worker,
                                                         joints=joints), self.next_stamp())

    def generation(self, pending, generations):
        """Write a generation's progress entry and checkpoint (after its best is recorded)."""
        if self.recorder is None:
            return
        if pending.progress is not None:
            self.recorder.progress(pending.progress, self.next_stamp())
        self.recorder.checkpoint(pending.state, self.next_stamp())
        self.last_checkpoint = pending.progress or {'joint': 'reference', 'generation': 0}
        entry = pending.progress
        after = 'the reference rollout' if entry is None else \
            f'{entry["joint"]} generation {entry["generation"]}/{generations}'
        self.log.info(f'checkpoint saved after {after} (a resume restarts here)')

    def close(self, state, reason, extra):
        """Close the bag (once) with its final ``state``, ``reason`` and status ``extra()``."""
        recorder, self.recorder = self.recorder, None
        if recorder is None:
            return
        try:
            recorder.close(state, reason, extra())
            self.log.info(f'bag {self.path} closed: {state}')
        except bag.BagError as error:
            self.log.error(str(error))
