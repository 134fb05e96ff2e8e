"""
The worker graph for any arm: a composed UR5e worker against the in-process core.

Rollouts of the UR5e (a URDF chain of 6 joints) through plant, pd_controller and
trajectory_publisher equal :func:`mjopd_ros.core.rollout.simulate` to the bit: PD, with
sensing on (encoder, noise, difference velocity with its filter, delay, rate limit) and
with the PID law. Gains set as INTEGER parameters (``ros2 param set`` sends 5000 as one),
the PID refusals, the ``robot_description`` topic, and a start that names joints the
URDF does not have.
"""

import contextlib
from dataclasses import replace
import subprocess
import sys

from graph_fixtures import RosTestNode
import numpy as np
import pytest

from rclpy.parameter import Parameter  # noqa: I100
from std_msgs.msg import String

from mjopd_ros.core.rollout import for_robot, simulate  # noqa: I100
from mjopd_ros.core.sensing import Sensing
from mjopd_ros.core.ziegler_nichols import holding_gains
from mjopd_ros.graph import bringup
from mjopd_ros.graph.bringup import GraphBringup
from mjopd_ros.interface import qos
from mjopd_ros.robots.models import robot_model

pytestmark = [pytest.mark.ros, pytest.mark.slow]

ROBOT = 'ur5e'
SENSING = Sensing(encoder_counts=2 ** 17, position_noise=1e-5, velocity_estimate='difference',
                  velocity_filter_hz=100.0, command_delay=1, torque_rate_limit=1000.0)


@contextlib.contextmanager
def ur5e_worker(log, compose, name):
    """Yield ``(ros, client, task)``: one UR5e worker in the root namespace, then stop it."""
    task = for_robot(robot_model(ROBOT), duration=0.3)
    with open(log, 'w') as output:
        graph = GraphBringup(1, compose=compose, node_parameters={'robot': ROBOT},
                             stdout=output, stderr=subprocess.STDOUT)
        graph.start()
        ros = None
        try:
            assert graph.wait_ready(120.0), log.read_text()[-2000:]
            ros = RosTestNode(name)
            client = ros.client('')
            assert client.wait_for_services(30.0)
            ros.wait(client.set_task_parameters_async(
                start=task.start, goal=task.goal, duration=task.duration,
                control_period=task.control_period))
            yield ros, client, task
        finally:
            if ros is not None:
                ros.close()
            codes = graph.stop()
    assert all(code == 0 for code in codes.values()), (codes, log.read_text()[-3000:])


@pytest.fixture(scope='module')
def ur5e_graph(tmp_path_factory):
    """Yield ``(ros, client, task)``: one composed UR5e worker in the root namespace."""
    log = tmp_path_factory.mktemp('graph') / 'nodes.log'
    with ur5e_worker(log, True, 'mjopd_test_graph_any_arm') as graph:
        yield graph


def _rollout(ros, client, kp, kd):
    return ros.wait(client.rollout_async(kp, kd, timeout=60.0), 70.0)


def _assert_equal(record, reference):
    assert record.status == reference.status
    assert record.joints == reference.joints
    assert np.array_equal(record.q, reference.q)
    assert np.array_equal(record.qd, reference.qd)
    assert np.array_equal(record.tau, reference.tau)


def test_ur5e_rollout_equals_inprocess(ur5e_graph):
    ros, client, task = ur5e_graph
    kp, kd = holding_gains(task)
    record = _rollout(ros, client, kp, kd)
    assert record.q.shape == (301, 6)
    _assert_equal(record, simulate(task, kp, kd))


def test_robot_description_topic_holds_the_urdf(ur5e_graph):
    ros, _, task = ur5e_graph
    got = []
    sub = ros.node.create_subscription(String, '/robot_description', got.append,
                                       qos.latched())
    try:
        assert ros.spin_until(lambda: got, 20.0)
        assert got[0].data == task.robot.urdf
    finally:
        ros.node.destroy_subscription(sub)


def test_integer_gains_on_a_six_joint_controller(ur5e_graph):
    ros, client, task = ur5e_graph
    kp = [4000, 6000, 3000, 300, 200, 20]
    kd = [80, 120, 60, 6, 4, 1]
    parameters = []
    for joint, p, d in zip(task.joints, kp, kd):
        parameters.append(Parameter(f'gains.{joint}.p', Parameter.Type.INTEGER, p))
        parameters.append(Parameter(f'gains.{joint}.d', Parameter.Type.INTEGER, d))
    ros.wait(client.set_parameters_async(client.controller_parameters, parameters,
                                         'pd_controller'))
    record = ros.wait(client.rollout_async(timeout=60.0), 70.0)  # The gains just set.
    _assert_equal(record, simulate(task, [float(v) for v in kp], [float(v) for v in kd]))


def test_sensing_equals_inprocess(ur5e_graph):
    ros, client, task = ur5e_graph
    kp, kd = holding_gains(task)
    values = {f'sensing.{name}': value for name, value in SENSING.as_dict().items()}
    try:
        for seed in (3, 11):
            ros.wait(client.set_plant_parameters_async(dict(values, **{'sensing.seed': seed})))
            record = _rollout(ros, client, kp, kd)
            _assert_equal(record, simulate(replace(task, sensing=SENSING, seed=seed), kp, kd))
    finally:
        off = {f'sensing.{name}': value for name, value in Sensing().as_dict().items()}
        ros.wait(client.set_plant_parameters_async(dict(off, **{'sensing.seed': 0})))


def test_pid_equals_inprocess(ur5e_graph):
    ros, client, task = ur5e_graph
    kp, kd = holding_gains(task)
    ki = [10.0 * p for p in kp]
    low = [-5.0] * 6
    high = [4.0, 5.0, 6.0, 1.0, 1.0, 0.5]
    try:
        ros.wait(client.set_gains_async(kp, kd, task.joints, ki=ki, i_clamp_min=low,
                                        i_clamp_max=high))
        record = _rollout(ros, client, None, None)
        reference = simulate(task, kp, kd, ki=ki, i_clamp_min=low, i_clamp_max=high)
        _assert_equal(record, reference)
        assert not np.array_equal(reference.tau, simulate(task, kp, kd).tau)
        # The integral state starts again at 0 with the next rollout: the same record.
        _assert_equal(_rollout(ros, client, None, None), reference)
    finally:
        ros.wait(client.set_gains_async(kp, kd, task.joints, ki=[0.0] * 6))


@pytest.mark.parametrize('kind, value, reason', [
    ('i', -1.0, 'must be >= 0'),
    ('i', float('nan'), 'finite'),
    ('i_clamp_max', float('inf'), 'finite'),
    ('i_clamp_min', 1000.0, 'i_clamp_min must be <='),
])
def test_pid_refusals_are_reasons(ur5e_graph, kind, value, reason):
    ros, client, task = ur5e_graph
    joint = task.joints[2]
    future = client.controller_parameters.set_parameters(
        [Parameter(f'gains.{joint}.{kind}', Parameter.Type.DOUBLE, value)])
    response = ros.wait(future)
    assert not response.results[0].successful
    assert reason in response.results[0].reason, response.results[0].reason


def test_joints_the_urdf_does_not_name_fail_at_start_with_one_line():
    joints = '[shoulder_pan_joint,shoulder_lift_joint,elbow_joint,wrist_1_joint,' \
             'wrist_2_joint,gripper_joint]'
    commands = {node: [sys.executable, '-m', f'mjopd_ros.nodes.{node}', '--ros-args', '-p',
                       f'robot:={ROBOT}', '-p', f'joints:={joints}']
                for node in ('pd_controller', 'plant', 'trajectory_publisher')}
    processes = {node: subprocess.Popen(argv, env=bringup.child_environment(),
                                        stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                        text=True) for node, argv in commands.items()}
    for node, process in processes.items():
        _, err = process.communicate(timeout=60)
        lines = err.strip().splitlines()
        assert process.returncode == 1 and len(lines) == 1, (node, err)
        assert 'wrist_3_joint' in lines[0] and 'gripper_joint' in lines[0], lines[0]
        assert 'Traceback' not in err
