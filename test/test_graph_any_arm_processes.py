"""
The UR5e through one process per node (``--no-compose``) equals the in-process core too.

The same checks as test/test_graph_any_arm.py's first ones, on a worker whose plant,
pd_controller and trajectory_publisher are three processes: a PD rollout and a PID
rollout with sensing on, each equal to :func:`mjopd_ros.core.rollout.simulate` to the bit.
"""

from dataclasses import replace
import subprocess

from graph_fixtures import RosTestNode
import pytest
from test_graph_any_arm import _assert_equal, _rollout, ROBOT, SENSING  # noqa: I100

from mjopd_ros.core.rollout import for_robot, simulate  # noqa: I100, I202
from mjopd_ros.core.ziegler_nichols import holding_gains
from mjopd_ros.graph.bringup import GraphBringup
from mjopd_ros.robots.models import robot_model

pytestmark = [pytest.mark.ros, pytest.mark.slow]


def test_ur5e_through_one_process_per_node_equals_inprocess(tmp_path):
    log = tmp_path / 'nodes.log'
    task = for_robot(robot_model(ROBOT), duration=0.3)
    sensed = replace(task, sensing=SENSING, seed=3)
    kp, kd = holding_gains(task)
    with open(log, 'w') as output:
        graph = GraphBringup(1, compose=False, node_parameters={'robot': ROBOT},
                             stdout=output, stderr=subprocess.STDOUT)
        graph.start()
        ros = None
        try:
            assert graph.wait_ready(120.0), log.read_text()[-2000:]
            ros = RosTestNode('mjopd_test_graph_any_arm_processes')
            client = ros.client('')
            assert client.wait_for_services(30.0)
            ros.wait(client.set_task_parameters_async(
                start=task.start, goal=task.goal, duration=task.duration,
                control_period=task.control_period))
            record = _rollout(ros, client, kp, kd)
            assert record.q.shape == (301, 6)
            _assert_equal(record, simulate(task, kp, kd))
            values = {f'sensing.{name}': value for name, value in SENSING.as_dict().items()}
            ros.wait(client.set_plant_parameters_async(dict(values, **{'sensing.seed': 3})))
            ki = [10.0 * p for p in kp]
            ros.wait(client.set_gains_async(kp, kd, task.joints, ki=ki))
            record = _rollout(ros, client, None, None)
            _assert_equal(record, simulate(sensed, kp, kd, ki=ki))
        finally:
            if ros is not None:
                ros.close()
            codes = graph.stop()
    assert all(code == 0 for code in codes.values()), (codes, log.read_text()[-3000:])
