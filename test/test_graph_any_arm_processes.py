"""
The UR5e through one process per node (``--no-compose``) equals the in-process core too.

The same checks as test/test_graph_any_arm.py's first ones, on a worker whose plant,
pd_controller and trajectory_publisher are three processes: a PD rollout and a PID
rollout with sensing on, each equal to :func:`mjopd_ros.core.rollout.simulate` to the bit.
"""

from dataclasses import replace

import pytest
from test_graph_any_arm import _assert_equal, _rollout, SENSING, ur5e_worker  # noqa: I100

from mjopd_ros.core.rollout import simulate  # noqa: I100, I202
from mjopd_ros.core.ziegler_nichols import holding_gains

pytestmark = [pytest.mark.ros, pytest.mark.slow]


def test_ur5e_through_one_process_per_node_equals_inprocess(tmp_path):
    with ur5e_worker(tmp_path / 'nodes.log', False,
                     'mjopd_test_graph_any_arm_processes') as (ros, client, task):
        kp, kd = holding_gains(task)
        record = _rollout(ros, client, kp, kd)
        assert record.q.shape == (301, 6)
        _assert_equal(record, simulate(task, kp, kd))
        values = {f'sensing.{name}': value for name, value in SENSING.as_dict().items()}
        ros.wait(client.set_plant_parameters_async(dict(values, **{'sensing.seed': 3})))
        ki = [10.0 * p for p in kp]
        ros.wait(client.set_gains_async(kp, kd, task.joints, ki=ki))
        record = _rollout(ros, client, None, None)
        _assert_equal(record, simulate(replace(task, sensing=SENSING, seed=3), kp, kd, ki=ki))
