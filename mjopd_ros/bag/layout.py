"""
Layout ``mjopd-bag/1``: the version, topics, message types and record keys of a bag.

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

LAYOUT = 'mjopd-bag/1'
"""Layout version written into the settings and ``custom_data`` of every bag."""

BAG_VERSION = 9
"""rosbag2 metadata version."""

DEFAULT_CHUNK_SIZE = 1 << 20
"""Bytes of messages per MCAP chunk; each closed chunk is flushed to the file."""

STRING = 'std_msgs/msg/String'
STATUS = 'diagnostic_msgs/msg/DiagnosticStatus'

SETTINGS_TOPIC = '/mjopd/settings'
CANDIDATES_TOPIC = '/mjopd/candidates'
PROGRESS_TOPIC = '/mjopd/progress'
CHECKPOINT_TOPIC = '/mjopd/checkpoint'
ROLLOUTS_TOPIC = '/mjopd/rollouts'
STATUS_TOPIC = '/mjopd/status'
RUN_TOPICS = {SETTINGS_TOPIC: STRING, CANDIDATES_TOPIC: STATUS, PROGRESS_TOPIC: STATUS,
              CHECKPOINT_TOPIC: STRING, ROLLOUTS_TOPIC: STATUS, STATUS_TOPIC: STRING}
"""Topics of the run itself and their types."""

CANDIDATE_KEYS = ('joint', 'generation', 'index', 'kp', 'kd', 'kp_joint1', 'kp_joint2',
                  'kd_joint1', 'kd_joint2', 'cost', 'status', 'diverged', 'raw_E', 'raw_J',
                  'raw_T', 'raw_dT', 'norm_E', 'norm_J', 'norm_T', 'norm_dT', 'worker')
PROGRESS_KEYS = ('joint', 'generation', 'best_cost', 'mean_cost', 'best_kp', 'best_kd',
                 'evaluations', 'rollouts_per_s', 'eta_s')
ROLLOUT_KEYS = ('label', 'namespace', 'start_ns', 'end_ns', 'samples', 'status', 'kp_joint1',
                'kp_joint2', 'kd_joint1', 'kd_joint2')
END_STATES = ('completed', 'interrupted', 'failed')


class BagError(Exception):
    """A bag cannot be written or read; the message is one line naming the bag."""
