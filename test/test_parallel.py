"""A tuning batch spread over worker processes gives the serial run's result bit for bit."""

from mjopd_ros.core.parallel import RolloutPool
from mjopd_ros.core.rollout import for_robot, simulate, Task
from mjopd_ros.core.sensing import preset
from mjopd_ros.core.tuning import tune_inprocess, TuningSettings
from mjopd_ros.core.ziegler_nichols import holding_gains
from mjopd_ros.robots.models import robot_model
import numpy as np
import pytest


def test_robust_pid_tuning_with_two_jobs_equals_the_serial_run():
    task = Task(duration=0.3, sensing=preset('typical'))
    settings = TuningSettings(population=4, generations=2, robust_samples=3,
                              controller='pid', i_clamp=(150.0, 15.0),
                              bounds=None)
    serial = tune_inprocess(task, settings).summary()
    parallel = tune_inprocess(task, settings, jobs=2).summary()
    assert parallel == serial


def test_pool_records_equal_simulate_for_a_urdf_arm():
    task = for_robot(robot_model('ur5e'), duration=0.2)
    kp, kd = holding_gains(task)
    with RolloutPool([task], 2) as pool:
        records = pool.run([(0, kp, kd, None), (0, tuple(2 * p for p in kp), kd, None)])
    for record, gains in zip(records, ((kp, kd), (tuple(2 * p for p in kp), kd))):
        reference = simulate(task, *gains)
        assert record.joints == reference.joints and record.status == reference.status
        for name in ('t', 'q', 'qd', 'tau', 'q_des', 'qd_des', 'qdd_des', 'jerk_des'):
            assert np.array_equal(getattr(record, name), getattr(reference, name)), name


@pytest.mark.parametrize('jobs', [0, 1, 33, True, 2.0])
def test_bad_job_counts_name_themselves(jobs):
    with pytest.raises(ValueError, match=r'jobs must be an integer from 2 to 32'):
        RolloutPool([Task()], jobs)
