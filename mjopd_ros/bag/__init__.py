"""
Rosbag2 recording and reading of MJ-OPD runs (layout ``mjopd-bag/2``; ``/1`` is read too).

A bag is a rosbag2 directory (MCAP storage, metadata version 9, ``ros_distro:
jazzy``) written with the ``rosbags`` library and its ROS 2 Jazzy typestore;
every message is serialized CDR. Message contents (header stamps) are sim time;
the bag's log times are sim time + the setting ``log_time_offset_ns`` (the
wall time the recording started, whole seconds), so viewers show the run's
date; this API takes and returns sim-time timestamps only. Topics:

============================  ================================  ================================
topic                         type                              what
============================  ================================  ================================
``/mjopd/settings``           std_msgs/String                   JSON settings, first message
``/mjopd/candidates``         diagnostic_msgs/DiagnosticStatus  one per evaluated candidate
``/mjopd/candidates_values``  std_msgs/Float64MultiArray        its numbers (dim labels)
``/mjopd/progress``           diagnostic_msgs/DiagnosticStatus  one per completed generation
``/mjopd/progress_values``    std_msgs/Float64MultiArray        its numbers (dim labels)
``/mjopd/checkpoint``         std_msgs/String                   JSON tuning state per generation
``/mjopd/rollouts``           diagnostic_msgs/DiagnosticStatus  one per recorded rollout
``<ns>/joint_states`` ...     as on the wire                    raw bytes, stamp = header
``/mjopd/status``             std_msgs/String                   JSON end state, last message
============================  ================================  ================================

:class:`BagRecorder` writes a bag, :func:`read_run` reads one back and rebuilds
each recorded rollout as a core :class:`~mjopd_ros.core.rollout.RolloutRecord`
the one way docs/design.md section 2 defines: q and qd from ``joint_states`` at each t_k, the
desired point from ``desired_joint_states`` (acceleration and jerk from the
core plan of the recorded task) and tau_k = ``joint_commands`` effort saturated
with the recorded torque limits. :func:`recover` makes an interrupted recording
(no ``metadata.yaml``, MCAP cut after the last flushed chunk) readable again.

Every problem with a bag raises :class:`BagError` with one line that starts
with the bag's path. This package does not import rclpy. Its modules:
:mod:`~mjopd_ros.bag.layout` (version, topics, keys, :class:`BagError`),
:mod:`~mjopd_ros.bag.codec` (typestore, CDR, KeyValue text),
:mod:`~mjopd_ros.bag.settings`, :mod:`~mjopd_ros.bag.writer`,
:mod:`~mjopd_ros.bag.reader` and :mod:`~mjopd_ros.bag.recovery`; the record
is rebuilt by :func:`mjopd_ros.core.record.build_record`. Import the package
(``from mjopd_ros import bag``) and use the names it exports.
"""

from mjopd_ros.bag.codec import deserialize, from_dict, json_ready, msgtype_name
from mjopd_ros.bag.codec import numbers_message, numbers_values, parse_value, serialize
from mjopd_ros.bag.codec import text, typestore
from mjopd_ros.bag.layout import BAG_VERSION, BagError, CANDIDATE_KEYS, CANDIDATE_VALUE_KEYS
from mjopd_ros.bag.layout import CANDIDATE_VALUES_TOPIC, CANDIDATES_TOPIC, CHECKPOINT_TOPIC
from mjopd_ros.bag.layout import CLOCK, DEFAULT_CHUNK_SIZE, END_STATES, FLOAT64_ARRAY
from mjopd_ros.bag.layout import JOINT_STATE, LAYOUT, LAYOUTS, namespace_name, NS_PER_S
from mjopd_ros.bag.layout import OFFSET_KEY, PROGRESS_KEYS, PROGRESS_TOPIC, PROGRESS_VALUE_KEYS
from mjopd_ros.bag.layout import PROGRESS_VALUES_TOPIC, ROLLOUT_KEYS, ROLLOUTS_TOPIC
from mjopd_ros.bag.layout import ROS_DISTRO, RUN_TOPICS, SETTINGS_TOPIC, split_stream_topic
from mjopd_ros.bag.layout import STATUS, STATUS_TOPIC, stream_topic, STREAMS, STRING
from mjopd_ros.bag.layout import TRAJECTORY, VALUES_TOPICS
from mjopd_ros.bag.reader import BagReader, read_run, Run
from mjopd_ros.bag.recovery import MCAP_MAGIC, recover
from mjopd_ros.bag.settings import dt_ns_of, run_settings, task_from_settings, task_settings
from mjopd_ros.bag.writer import BagRecorder, candidate_values
from mjopd_ros.core.record import build_record

__all__ = [
    'BAG_VERSION', 'BagError', 'BagReader', 'BagRecorder', 'build_record', 'CANDIDATE_KEYS',
    'CANDIDATE_VALUE_KEYS', 'CANDIDATE_VALUES_TOPIC', 'FLOAT64_ARRAY', 'LAYOUTS',
    'numbers_message', 'numbers_values', 'OFFSET_KEY', 'PROGRESS_VALUE_KEYS',
    'PROGRESS_VALUES_TOPIC', 'ROS_DISTRO', 'VALUES_TOPICS',
    'candidate_values', 'CANDIDATES_TOPIC', 'CHECKPOINT_TOPIC', 'CLOCK', 'DEFAULT_CHUNK_SIZE',
    'deserialize', 'dt_ns_of', 'END_STATES', 'from_dict', 'JOINT_STATE', 'json_ready', 'LAYOUT',
    'MCAP_MAGIC', 'msgtype_name', 'namespace_name', 'NS_PER_S', 'parse_value', 'PROGRESS_KEYS',
    'PROGRESS_TOPIC', 'read_run', 'recover', 'ROLLOUT_KEYS', 'ROLLOUTS_TOPIC', 'Run',
    'run_settings', 'RUN_TOPICS', 'serialize', 'SETTINGS_TOPIC', 'split_stream_topic', 'STATUS',
    'STATUS_TOPIC', 'stream_topic', 'STREAMS', 'STRING', 'task_from_settings', 'task_settings',
    'text', 'TRAJECTORY', 'typestore',
]
