"""The wire names of mjopd_ros.interface.names (no rclpy)."""

import subprocess
import sys

from mjopd_ros.core import paper
from mjopd_ros.core import rollout
from mjopd_ros.interface import names
import pytest


def test_names_import_no_rclpy():
    code = ('import sys; import mjopd_ros.interface.names; '
            'print(sorted(m for m in sys.modules if m.startswith(("rclpy", "numba"))))')
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == '[]'


def test_one_definition_of_the_joints_and_record_states():
    assert names.DEFAULT_JOINTS is paper.JOINT_NAMES
    assert (names.COMPLETED, names.DIVERGED, names.FAILED) == (
        rollout.COMPLETED, rollout.DIVERGED, rollout.FAILED)
    assert names.TERMINAL == ('completed', 'diverged', 'failed', 'aborted')
    assert set(names.STATES) == {'idle', 'armed', 'running', *names.TERMINAL}


def test_topics_and_streams():
    assert names.STREAMS == {
        'joint_states': 'sensor_msgs/msg/JointState',
        'desired_joint_states': 'sensor_msgs/msg/JointState',
        'joint_commands': 'sensor_msgs/msg/JointState',
        'planned_trajectory': 'trajectory_msgs/msg/JointTrajectory',
        'executed_trajectory': 'trajectory_msgs/msg/JointTrajectory',
        'clock': 'rosgraph_msgs/msg/Clock'}
    assert set(names.WORKER_TOPICS) == set(names.STREAMS) | {'rollout_status'}
    assert names.WORKER_NODES == ('plant', 'pd_controller', 'trajectory_publisher')
    assert names.BURST_DEPTH == 20001 and names.NS_PER_S == 10 ** 9


@pytest.mark.parametrize('namespace, expected', [
    ('', ''), (None, ''), ('/', ''), ('w0', '/w0'), ('/w0', '/w0'), ('/w0/', '/w0'),
    ('//w0', '/w0'), ('a/b', '/a/b'),
])
def test_namespace_name(namespace, expected):
    assert names.namespace_name(namespace) == expected


def test_topic_and_service_names():
    assert names.stream_topic('w0', names.JOINT_STATES) == '/w0/joint_states'
    assert names.stream_topic('', names.CLOCK) == '/clock'
    assert names.service_name('/w1/', names.PLANT, names.RESET) == '/w1/plant/reset'
    assert names.service_name('', names.TRAJECTORY_PUBLISHER, names.START) == \
        '/trajectory_publisher/start'
    assert names.split_stream_topic('/w0/joint_states') == ('/w0', 'joint_states')
    assert names.split_stream_topic('/clock') == ('', 'clock')
    assert names.split_stream_topic('/w0/rollout_status') is None
    assert names.split_stream_topic('/mjopd/clock') is None


class _Stamp:
    sec = 0
    nanosec = 0


def test_stamps():
    stamp = _Stamp()
    names.set_stamp(stamp, 3_000_000_007)
    assert (stamp.sec, stamp.nanosec) == (3, 7)
    assert names.stamp_ns(stamp) == 3_000_000_007
    assert names.format_ns(3_000_000_007) == '3.000000007'


def test_start_message_round_trip():
    message = names.start_message(3_000_000_000, 2001)
    assert message == 'started rollout at t=3.000000000 s, 2001 samples'
    assert names.parse_start_message(message) == (3_000_000_000, 2001)
    assert names.parse_start_message('rejected: busy') is None
