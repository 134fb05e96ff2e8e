"""
Layout ``mjopd-bag/2``: the version, topics, message types and record keys of a bag.

``mjopd-bag/2`` (this writer) differs from ``mjopd-bag/1`` (still read) in two
additive ways: the bag's log times are sim time plus the setting
``log_time_offset_ns`` (so viewers show the wall-clock date of the run, not
1970; message contents and every stamp mjopd reports stay sim time), and the
numeric candidate/progress values are also on Float64MultiArray topics.

Also :class:`BagError`. The stream table and the worker-namespace helpers are
wire names: they live in :mod:`mjopd_ros.interface.names` and are re-exported
here (``bag.STREAMS``, ``bag.stream_topic``, ...).
"""

from mjopd_ros.interface.names import CLOCK_TYPE as CLOCK  # noqa: F401 - bag.CLOCK
from mjopd_ros.interface.names import JOINT_STATE_TYPE as JOINT_STATE  # noqa: F401
from mjopd_ros.interface.names import namespace_name, NS_PER_S  # noqa: F401 - bag.X
from mjopd_ros.interface.names import split_stream_topic, stream_topic  # noqa: F401
from mjopd_ros.interface.names import STREAMS  # noqa: F401 - bag.STREAMS
from mjopd_ros.interface.names import TRAJECTORY_TYPE as TRAJECTORY  # noqa: F401

LAYOUT = 'mjopd-bag/2'
"""Layout version written into the settings and ``custom_data`` of every bag."""

LAYOUTS = ('mjopd-bag/1', LAYOUT)
"""Layout versions this mjopd reads."""

ROS_DISTRO = 'jazzy'
"""``ros_distro`` of metadata.yaml: the messages are those of the ROS 2 Jazzy typestore."""

OFFSET_KEY = 'log_time_offset_ns'
"""Setting: bag log time = sim time + this (ns; absent in ``mjopd-bag/1`` bags: 0)."""

BAG_VERSION = 9
"""rosbag2 metadata version."""

DEFAULT_CHUNK_SIZE = 1 << 20
"""Bytes of messages per MCAP chunk; each closed chunk is flushed to the file."""

STRING = 'std_msgs/msg/String'
STATUS = 'diagnostic_msgs/msg/DiagnosticStatus'
FLOAT64_ARRAY = 'std_msgs/msg/Float64MultiArray'

SETTINGS_TOPIC = '/mjopd/settings'
CANDIDATES_TOPIC = '/mjopd/candidates'
PROGRESS_TOPIC = '/mjopd/progress'
CHECKPOINT_TOPIC = '/mjopd/checkpoint'
ROLLOUTS_TOPIC = '/mjopd/rollouts'
STATUS_TOPIC = '/mjopd/status'
CANDIDATE_VALUES_TOPIC = '/mjopd/candidates_values'
PROGRESS_VALUES_TOPIC = '/mjopd/progress_values'
RUN_TOPICS = {SETTINGS_TOPIC: STRING, CANDIDATES_TOPIC: STATUS, PROGRESS_TOPIC: STATUS,
              CHECKPOINT_TOPIC: STRING, ROLLOUTS_TOPIC: STATUS, STATUS_TOPIC: STRING,
              CANDIDATE_VALUES_TOPIC: FLOAT64_ARRAY, PROGRESS_VALUES_TOPIC: FLOAT64_ARRAY}
"""Topics of the run itself and their types."""

CANDIDATE_KEYS = ('joint', 'generation', 'index', 'kp', 'kd', 'kp_joint1', 'kp_joint2',
                  'kd_joint1', 'kd_joint2', 'cost', 'status', 'diverged', 'raw_E', 'raw_J',
                  'raw_T', 'raw_dT', 'norm_E', 'norm_J', 'norm_T', 'norm_dT', 'worker')
PROGRESS_KEYS = ('joint', 'generation', 'best_cost', 'mean_cost', 'best_kp', 'best_kd',
                 'evaluations', 'rollouts_per_s', 'eta_s')
ROLLOUT_KEYS = ('label', 'namespace', 'start_ns', 'end_ns', 'samples', 'status', 'kp_joint1',
                'kp_joint2', 'kd_joint1', 'kd_joint2')
CANDIDATE_VALUE_KEYS = ('joint_index', 'generation', 'index', 'kp', 'kd', 'kp_joint1',
                        'kp_joint2', 'kd_joint1', 'kd_joint2', 'cost', 'diverged', 'raw_E',
                        'raw_J', 'raw_T', 'raw_dT', 'norm_E', 'norm_J', 'norm_T', 'norm_dT')
"""Labels of ``/mjopd/candidates_values`` data[0], data[1], ...; joint_index is 1 or 2
(0: the reference), diverged 1.0 or 0.0, a value a record lacks NaN."""
PROGRESS_VALUE_KEYS = ('joint_index', 'generation', 'best_cost', 'mean_cost', 'best_kp',
                       'best_kd', 'evaluations', 'rollouts_per_s', 'eta_s')
"""Labels of ``/mjopd/progress_values`` data[0], data[1], ..."""
VALUES_TOPICS = {CANDIDATES_TOPIC: (CANDIDATE_VALUES_TOPIC, CANDIDATE_VALUE_KEYS),
                 PROGRESS_TOPIC: (PROGRESS_VALUES_TOPIC, PROGRESS_VALUE_KEYS)}
"""Numeric twin topic and its labels of each DiagnosticStatus record topic."""
END_STATES = ('completed', 'interrupted', 'failed')


class BagError(Exception):
    """A bag cannot be written or read; the message is one line naming the bag."""
