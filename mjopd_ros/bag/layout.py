"""
Layout ``mjopd-bag/1``: the version, topics, message types and record keys of a bag.

Also :class:`BagError` and the worker-namespace helpers. ``NS_PER_S``,
``STREAMS``, :func:`namespace_name`, :func:`stream_topic` and
:func:`split_stream_topic` are wire names; they are defined here until the
interface module takes them.
"""

LAYOUT = 'mjopd-bag/1'
"""Layout version written into the settings and ``custom_data`` of every bag."""

BAG_VERSION = 9
"""rosbag2 metadata version."""

DEFAULT_CHUNK_SIZE = 1 << 20
"""Bytes of messages per MCAP chunk; each closed chunk is flushed to the file."""

STRING = 'std_msgs/msg/String'
STATUS = 'diagnostic_msgs/msg/DiagnosticStatus'
JOINT_STATE = 'sensor_msgs/msg/JointState'
TRAJECTORY = 'trajectory_msgs/msg/JointTrajectory'
CLOCK = 'rosgraph_msgs/msg/Clock'

SETTINGS_TOPIC = '/mjopd/settings'
CANDIDATES_TOPIC = '/mjopd/candidates'
PROGRESS_TOPIC = '/mjopd/progress'
CHECKPOINT_TOPIC = '/mjopd/checkpoint'
ROLLOUTS_TOPIC = '/mjopd/rollouts'
STATUS_TOPIC = '/mjopd/status'
RUN_TOPICS = {SETTINGS_TOPIC: STRING, CANDIDATES_TOPIC: STATUS, PROGRESS_TOPIC: STATUS,
              CHECKPOINT_TOPIC: STRING, ROLLOUTS_TOPIC: STATUS, STATUS_TOPIC: STRING}
"""Topics of the run itself and their types."""

STREAMS = {'joint_states': JOINT_STATE, 'desired_joint_states': JOINT_STATE,
           'joint_commands': JOINT_STATE, 'planned_trajectory': TRAJECTORY,
           'executed_trajectory': TRAJECTORY, 'clock': CLOCK}
"""Rollout stream topics (relative to a worker namespace) and their types."""

CANDIDATE_KEYS = ('joint', 'generation', 'index', 'kp', 'kd', 'kp_joint1', 'kp_joint2',
                  'kd_joint1', 'kd_joint2', 'cost', 'status', 'diverged', 'raw_E', 'raw_J',
                  'raw_T', 'raw_dT', 'norm_E', 'norm_J', 'norm_T', 'norm_dT', 'worker')
PROGRESS_KEYS = ('joint', 'generation', 'best_cost', 'mean_cost', 'best_kp', 'best_kd',
                 'evaluations', 'rollouts_per_s', 'eta_s')
ROLLOUT_KEYS = ('label', 'namespace', 'start_ns', 'end_ns', 'samples', 'status', 'kp_joint1',
                'kp_joint2', 'kd_joint1', 'kd_joint2')
END_STATES = ('completed', 'interrupted', 'failed')

NS_PER_S = 1_000_000_000


class BagError(Exception):
    """A bag cannot be written or read; the message is one line naming the bag."""


def namespace_name(namespace):
    """Return a worker namespace as '' (root) or '/name' without a trailing slash."""
    namespace = (namespace or '').strip('/')
    return f'/{namespace}' if namespace else ''


def stream_topic(namespace, name):
    """Return the absolute topic of stream ``name`` in worker ``namespace``."""
    return f'{namespace_name(namespace)}/{name}'


def split_stream_topic(topic):
    """Return ``(namespace, stream name)`` of a stream topic, or None for other topics."""
    namespace, _, name = topic.rpartition('/')
    if name not in STREAMS or namespace.startswith('/mjopd'):
        return None
    return namespace, name
