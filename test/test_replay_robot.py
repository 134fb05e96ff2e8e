"""
``mjopd replay`` republishes the robot: ``robot_description`` beside the recorded topics.

std_msgs/String, transient local, the relative name (``/robot_description`` for the node
in the root namespace), as robot_state_publisher: the bag's ``/robot_description``, else
the URDF of its settings (the paper arm: its shipped URDF).
"""

import os
import subprocess
import sys
import time

from mjopd_ros import bag  # noqa: I100
from mjopd_ros.bag import tf
from mjopd_ros.core.rollout import for_robot
from mjopd_ros.replay import robot_description
from mjopd_ros.robots.catalog import load_robot, shipped_text
from mjopd_ros.robots.kinematics import Kinematics
from mjopd_ros.robots.models import paper_robot
import pytest
from test_bag import write_run_bag


def _bag(path, robot, with_topic):
    task = for_robot(robot, duration=0.3)
    recorder = bag.BagRecorder(path, {'task': task})
    urdf = robot.urdf
    if with_topic:
        joints = task.joints
        tf.write_robot(recorder, Kinematics(urdf, joints), urdf, 0)
    recorder.close()
    return urdf


@pytest.mark.parametrize('name, with_topic', [('ur5e', True), ('ur5e', False),
                                              ('paper_2dof', False), ('panda', True)])
def test_the_description_comes_from_the_bag_or_its_settings(tmp_path, name, with_topic):
    robot = paper_robot() if name == 'paper_2dof' else load_robot(name)
    urdf = _bag(tmp_path / 'bag', robot, with_topic)
    with bag.BagReader(tmp_path / 'bag') as reader:
        assert (tf.ROBOT_DESCRIPTION_TOPIC in reader.topics) == with_topic
        assert robot_description(reader) == urdf


class Listener:
    """A transient-local subscriber of /robot_description in its own rclpy context."""

    def __init__(self):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
        from std_msgs.msg import String

        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node('description_listener', context=self.context)
        profile = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.received = []
        self.node.create_subscription(String, '/robot_description',
                                      lambda m: self.received.append(m.data), profile)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def wait_for(self, count, timeout):
        deadline = time.monotonic() + timeout
        while len(self.received) < count and time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.1)
        return self.received

    def close(self):
        self.executor.shutdown()
        self.node.destroy_node()
        self.context.try_shutdown()


@pytest.mark.ros
def test_replay_republishes_robot_description(tmp_path):
    """A paper-arm bag of two rollouts in /w0 (no /robot_description): the shipped URDF."""
    from sensor_msgs.msg import JointState
    from trajectory_msgs.msg import JointTrajectory

    write_run_bag(tmp_path / 'bag', tune=False)
    listener = Listener()
    streams = [(JointState, f'/w0/{name}') for name in
               ('joint_states', 'desired_joint_states', 'joint_commands')]
    streams.append((JointTrajectory, '/w0/planned_trajectory'))
    for kind, topic in streams:  # So that --wait-subscribers 1 lets the replay go.
        listener.node.create_subscription(kind, topic, lambda m: None, 10)
    try:
        done = subprocess.run([sys.executable, '-m', 'mjopd_ros.cli', 'replay',
                               str(tmp_path / 'bag'), '--wait-subscribers', '1',
                               '--wait-timeout', '30'], capture_output=True, text=True,
                              timeout=90, env=dict(os.environ))
        assert done.returncode == 0, done.stderr
        received = listener.wait_for(1, timeout=20)
    finally:
        listener.close()
    # A transient-local request matches only a transient-local publisher: it is latched.
    assert received == [shipped_text('paper_2dof')]
    assert 'of 2 rollouts' in done.stderr
