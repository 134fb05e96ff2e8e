"""The default RK4 substeps of each shipped URDF robot come from a convergence check."""

from dataclasses import replace

from mjopd_ros.core.rollout import for_robot, simulate
from mjopd_ros.core.ziegler_nichols import holding_gains
from mjopd_ros.robots.catalog import SHIPPED
from mjopd_ros.robots.models import robot_model
import numpy as np
import pytest

TOLERANCE = 1e-7
"""Largest position error (rad) against a 16-substep rollout of the default task."""
CANDIDATES = (1, 2, 4, 8)


def position_error(task, substeps, reference):
    """Return max |q - q_16| of the default task at ``substeps`` with the holding gains."""
    record = simulate(replace(task, substeps=substeps), *holding_gains(task))
    assert record.ok
    return float(np.max(np.abs(record.q - reference.q)))


@pytest.mark.parametrize('name', [n for n in SHIPPED if n != 'paper_2dof'])  # The paper's 4.
def test_default_substeps_is_the_fewest_that_converge(name):
    robot = robot_model(name)
    task = for_robot(robot)
    reference = simulate(replace(task, substeps=16), *holding_gains(task))
    assert reference.ok
    errors = {s: position_error(task, s, reference) for s in CANDIDATES}
    chosen = min(s for s in CANDIDATES if errors[s] < TOLERANCE)
    assert task.substeps == chosen, errors


def test_the_paper_arm_keeps_its_four_substeps():
    assert for_robot(robot_model('paper_2dof')).substeps == 4
    assert for_robot(robot_model('paper_2dof', urdf=None)).substeps == 4
