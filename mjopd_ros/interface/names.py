"""
Names and values both sides of a worker graph's wire agree on (no rclpy).

Topic and service names are relative (a worker graph runs under a namespace,
see docs/design.md section 2); :func:`stream_topic` makes the absolute name of a
stream in a worker namespace. Also here: the rollout states the plant reports
on ``rollout_status``, the ``~/start`` answer of the trajectory publisher, the
history depth of one rollout burst and the integer-nanosecond stamp helpers.
"""

import re

from mjopd_ros.core.paper import JOINT_NAMES

DEFAULT_JOINTS = JOINT_NAMES
"""Joint names (base, elbow): the core's :data:`~mjopd_ros.core.paper.JOINT_NAMES`."""

# -- nodes, topics and services of one worker graph ----------------------------------------
PLANT = 'plant'
PD_CONTROLLER = 'pd_controller'
TRAJECTORY_PUBLISHER = 'trajectory_publisher'
WORKER_NODES = (PLANT, PD_CONTROLLER, TRAJECTORY_PUBLISHER)
"""The nodes of one worker graph."""

SIM_TIME_NODES = (PD_CONTROLLER, TRAJECTORY_PUBLISHER)
"""The nodes of a worker that follow its clock (use_sim_time); the plant owns it."""

FREE_RUNNING_NODES = (PLANT, TRAJECTORY_PUBLISHER)
"""The nodes of a worker that take ``lockstep:=false`` (free-running)."""

WORKER = 'worker'
"""The process (and executable) that runs the three nodes of one worker together."""

JOINT_STATES = 'joint_states'
DESIRED_JOINT_STATES = 'desired_joint_states'
JOINT_COMMANDS = 'joint_commands'
PLANNED_TRAJECTORY = 'planned_trajectory'
EXECUTED_TRAJECTORY = 'executed_trajectory'
ROLLOUT_STATUS = 'rollout_status'
CLOCK = 'clock'

RESET = 'reset'
"""The plant's ``~/reset`` service (std_srvs/Trigger)."""

START = 'start'
"""The trajectory publisher's ``~/start`` service (std_srvs/Trigger)."""

METRICS = '~/metrics'
METRICS_JSON = '~/metrics_json'
METRICS_VALUES = '~/metrics_values'
"""The evaluator's outputs (DiagnosticStatus, String)."""

JOINT_STATE_TYPE = 'sensor_msgs/msg/JointState'
TRAJECTORY_TYPE = 'trajectory_msgs/msg/JointTrajectory'
CLOCK_TYPE = 'rosgraph_msgs/msg/Clock'

STREAMS = {JOINT_STATES: JOINT_STATE_TYPE, DESIRED_JOINT_STATES: JOINT_STATE_TYPE,
           JOINT_COMMANDS: JOINT_STATE_TYPE, PLANNED_TRAJECTORY: TRAJECTORY_TYPE,
           EXECUTED_TRAJECTORY: TRAJECTORY_TYPE, CLOCK: CLOCK_TYPE}
"""Rollout stream topics (relative to a worker namespace) and their types."""

WORKER_TOPICS = (JOINT_STATES, JOINT_COMMANDS, DESIRED_JOINT_STATES, PLANNED_TRAJECTORY,
                 EXECUTED_TRAJECTORY, ROLLOUT_STATUS, CLOCK)
"""Every topic of one worker graph."""

# -- rollout states (the message of the plant's rollout_status) ------------------------------
IDLE = 'idle'
ARMED = 'armed'
RUNNING = 'running'
COMPLETED = 'completed'
DIVERGED = 'diverged'
FAILED = 'failed'
ABORTED = 'aborted'
TERMINAL = (COMPLETED, DIVERGED, FAILED, ABORTED)
"""The states a rollout ends in. COMPLETED, DIVERGED and FAILED are spelled as the
record states of :mod:`mjopd_ros.core.rollout` (not imported from there: that loads
numba, which a node that needs no rollout, like the pd_controller, does without)."""

STATES = (IDLE, ARMED, RUNNING) + TERMINAL

# -- sizes and stamps -------------------------------------------------------------------------
BURST_DEPTH = 20001
"""History depth of ``desired_joint_states`` (publisher and subscriber): the most
samples one lock-step rollout may have (20 s at 1 kHz)."""

NS_PER_S = 1_000_000_000


def stamp_ns(stamp):
    """Return a builtin_interfaces/Time (or Duration) as integer nanoseconds."""
    return stamp.sec * NS_PER_S + stamp.nanosec


def set_stamp(stamp, ns):
    """Write integer nanoseconds into a builtin_interfaces/Time in place."""
    stamp.sec = ns // NS_PER_S
    stamp.nanosec = ns % NS_PER_S


def format_ns(ns):
    """Return integer nanoseconds as seconds with 9 decimals ('3.000000000')."""
    return f'{ns // NS_PER_S}.{ns % NS_PER_S:09d}'


# -- the trajectory publisher's ~/start answer ---------------------------------------------
START_MESSAGE = re.compile(r'started rollout at t=(\d+)\.(\d{9}) s, (\d+) samples')
"""Parses the success message of ``~/start``."""


NO_PLANT_TIME = 'no sim time from the free-running plant yet'
"""Why a free-running ``~/start`` is refused before the publisher has heard the plant's
clock or status (just after bring-up): a plan stamped from a clock still at 0 would start
in the plant's past and be ignored. Transient: a client retries it."""


def start_message(start_ns, samples):
    """Return the success message of ``~/start`` for a rollout at ``start_ns``."""
    return f'started rollout at t={format_ns(start_ns)} s, {samples} samples'


def parse_start_message(message):
    """Return (start_ns, samples) from a ``~/start`` success message, or None."""
    match = START_MESSAGE.search(message)
    if match is None:
        return None
    return int(match.group(1)) * NS_PER_S + int(match.group(2)), int(match.group(3))


# -- namespaces -------------------------------------------------------------------------------
def namespace_name(namespace):
    """Return a worker namespace as '' (root) or '/name' without a trailing slash."""
    namespace = (namespace or '').strip('/')
    return f'/{namespace}' if namespace else ''


NAMESPACE_PATTERN = re.compile(r'(/[A-Za-z_][A-Za-z0-9_]*)+')
"""A ROS namespace as :func:`namespace_name` gives it (tokens not starting with a digit)."""


def check_namespace(namespace):
    """
    Return ``namespace`` as :func:`namespace_name` gives it; ValueError if it is no ROS name.

    '' and '/' are the root namespace; 'hostA', '/hostA' and 'site1/hostA/' are fine;
    'a b', '1host', 'a//b' and 'a-b' are not.
    """
    if not isinstance(namespace, str):
        raise ValueError(f'{namespace!r} is not a valid ROS namespace')
    name = namespace_name(namespace)
    if name and (namespace.strip() != namespace or '//' in namespace
                 or not NAMESPACE_PATTERN.fullmatch(name)):
        raise ValueError(f'{namespace!r} is not a valid ROS namespace (tokens of letters, '
                         f'digits and _, not starting with a digit, separated by /)')
    return name


def stream_topic(namespace, name):
    """Return the absolute topic of stream (or topic) ``name`` in worker ``namespace``."""
    return f'{namespace_name(namespace)}/{name}'


def service_name(namespace, node, service):
    """Return the absolute name of ``node``'s service ``service`` in worker ``namespace``."""
    return f'{namespace_name(namespace)}/{node}/{service}'


def split_stream_topic(topic):
    """Return ``(namespace, stream name)`` of a stream topic, or None for other topics."""
    namespace, _, name = topic.rpartition('/')
    if name not in STREAMS or namespace.startswith('/mjopd'):
        return None
    return namespace, name
