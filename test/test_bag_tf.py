"""
The robot in a bag: ``/robot_description``, ``/tf_static`` and ``/tf`` by forward kinematics.

A UR5e tuning run recorded with ``mjopd tune --bag`` (the tuner node, in-process
backend: the same recorder as through the graph) is read back with rosbags; for one
rollout the tool frame composed from ``/tf_static`` + ``/tf`` at every sample equals
Pinocchio's forward kinematics of the recorded joint positions to 1e-9 m.
"""

import json
import subprocess
import sys

import numpy as np
import pinocchio
import pytest
from rosbags.rosbag2 import Reader

from mjopd_ros.bag import read_run  # noqa: I100
from mjopd_ros.bag.codec import deserialize
from mjopd_ros.bag.tf import TF_STATIC_TOPIC, TF_TOPIC
from mjopd_ros.robots.kinematics import compose

pytestmark = [pytest.mark.ros]


@pytest.fixture(scope='module')
def ur5e_bag(tmp_path_factory):
    """Return the path of a small recorded UR5e tuning run."""
    path = tmp_path_factory.mktemp('bag') / 'bag'
    argv = [sys.executable, '-m', 'mjopd_ros.cli', 'tune', '--robot', 'ur5e', '--duration',
            '0.3', '--population', '4', '--generations', '2', '--bag', str(path), '--json']
    done = subprocess.run(argv, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    json.loads(done.stdout)
    return path


def _messages(path, topic):
    with Reader(path) as reader:
        connections = [c for c in reader.connections if c.topic == topic]
        return [(stamp, deserialize(c.msgtype, data))
                for c, stamp, data in reader.messages(connections=connections)]


def test_bag_records_the_urdf_and_the_tool_frame_from_tf(ur5e_bag):
    run = read_run(ur5e_bag)
    robot = run.task.robot
    assert run.settings['task']['robot']['urdf'] == robot.urdf
    assert run.task.joints == robot.joints
    descriptions = _messages(ur5e_bag, '/robot_description')
    assert len(descriptions) == 1 and descriptions[0][1].data == robot.urdf
    static = {}
    for _, msg in _messages(ur5e_bag, TF_STATIC_TOPIC):
        for t in msg.transforms:
            static[t.child_frame_id] = t
    moving = {}
    for _, msg in _messages(ur5e_bag, TF_TOPIC):
        stamp = msg.transforms[0].header.stamp
        moving[stamp.sec * 10 ** 9 + stamp.nanosec] = msg
    rollout = next(r for r in run.rollouts if r['label'] == 'mj-opd')
    record = rollout['record']
    dt_ns = int(round(run.task.control_period * 1e9))
    model = pinocchio.buildModelFromXML(robot.urdf)
    data = model.createData()
    tool = model.getFrameId(robot.tool_link)
    base = model.getFrameId('base_link')
    worst = 0.0
    for k, q in enumerate(record.q):
        msg = moving[rollout['start_ns'] + k * dt_ns]
        frames = {}
        for t in list(static.values()) + list(msg.transforms):
            r, p = t.transform.rotation, t.transform.translation
            frames[t.child_frame_id] = (t.header.frame_id, (p.x, p.y, p.z),
                                        (r.x, r.y, r.z, r.w))
        got = compose(frames, 'base_link', robot.tool_link)
        pinocchio.framesForwardKinematics(model, data, np.asarray(q, dtype=float))
        expected = data.oMf[base].actInv(data.oMf[tool]).translation
        worst = max(worst, float(np.max(np.abs(got - expected))))
    assert worst < 1e-9, worst
    # The whole task at the UR5e's 500 Hz (its profile): duration / 2 ms + 1 samples.
    assert record.q.shape == (int(round(run.task.duration / 0.002)) + 1, 6)
    assert run.task.control_period == 0.002
    assert {t.header.frame_id for t in msg.transforms} <= set(frames)
