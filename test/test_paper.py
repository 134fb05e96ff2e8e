"""
Unit tests of :mod:`mjopd_ros.core.paper`: what is the paper's, keyed by the robot.

The paper's arm is a URDF robot like the others; these tests hold the module's numbers to
the paper's (Table I and Tables II-V agree with each other), to the shipped URDF (the
closed-form parameters of older bags, the plant's defaults) and its rules to the robot's
name only.
"""

import dataclasses
import math

from mjopd_ros.bag.settings import robot_from_settings
from mjopd_ros.config.schema import PAPER_ARM_DEFAULTS
from mjopd_ros.core import paper
from mjopd_ros.core.gains import preset
from mjopd_ros.robots.catalog import load_robot, shipped_text
from mjopd_ros.robots.models import paper_robot, paper_task, robot_model
import paper_oracle
import pytest


def test_table_one_is_the_presets_and_the_tables_kp_kd():
    for role, column in (('zn-pd-paper', 0), ('mj-opd-paper', 1)):
        kp, kd = preset(role)
        assert kp == tuple(paper.PAPER_TABLES['kp'][j][column] for j in paper.JOINT_NAMES)
        assert kd == tuple(paper.PAPER_TABLES['kd'][j][column] for j in paper.JOINT_NAMES)


def test_traits_are_keyed_by_the_robots_name_only():
    assert paper.traits(paper_robot()) is paper.PAPER_TRAITS
    assert paper.traits('paper_2dof') is paper.PAPER_TRAITS
    for other in (load_robot('ur5e'), 'panda', None, 'urdf'):
        assert paper.traits(other) is paper.OTHER_TRAITS
    # The paper arm's URDF under another name is a robot of the user's: no paper rules.
    text = shipped_text('paper_2dof').replace('name="paper_2dof"', 'name="my_arm"')
    renamed = robot_model(urdf=text)
    assert renamed.name == 'urdf' and paper.traits(renamed) is paper.OTHER_TRAITS
    assert renamed.coulomb == (7.17, 1.734)  # Its URDF's friction, both terms.


def test_the_paper_arm_is_its_urdf_with_the_papers_friction_model():
    arm = paper_robot()
    assert arm.name == 'paper_2dof' and arm.joints == paper.JOINT_NAMES
    assert arm.viscous == (2.288, 0.175) and arm.coulomb == (0.0, 0.0)
    assert paper_robot('coulomb').coulomb == paper_oracle.COULOMB_DEFAULT
    assert paper_robot('coulomb').viscous == (0.0, 0.0)
    # Its shipped URDF text, given as a description, is the same robot with the same rules.
    assert robot_model(urdf=shipped_text('paper_2dof')).name == 'paper_2dof'
    task = paper_task()
    assert (task.start, task.goal, task.duration, task.substeps) == (
        (0.0, 0.0), (math.pi / 4, math.pi / 8), 2.0, 4)


def test_the_legacy_entry_and_the_plant_defaults_are_the_urdfs():
    oracle = paper_oracle.RobotModel()
    for key, value in paper.LEGACY_ROBOT_ENTRY.items():
        assert getattr(oracle, key) == (tuple(value) if isinstance(value, list) else value)
    arm = paper_robot()
    assert PAPER_ARM_DEFAULTS == {'friction.viscous': list(arm.viscous),
                                  'friction.coulomb': list(arm.coulomb),
                                  'friction.coulomb_velocity': arm.coulomb_velocity,
                                  'torque_limits': list(arm.torque_limits)}


def test_an_older_bags_closed_form_entry_reads_as_the_paper_arm():
    entry = dict(dataclasses.asdict(paper_oracle.RobotModel()), coulomb=[1.0, 0.5],
                 torque_limits=[100.0, 10.0])
    robot = robot_from_settings(entry)
    assert robot.name == 'paper_2dof' and robot.coulomb == (1.0, 0.5)
    assert robot.torque_limits == (100.0, 10.0) and robot.viscous == (2.288, 0.175)
    assert robot_from_settings(None).name == 'paper_2dof'
    with pytest.raises(ValueError, match='robot parameter m2 = 5.0 differs from the paper '
                                         r'arm.s URDF \(3.88\)'):
        robot_from_settings(dict(entry, m2=5.0))
    with pytest.raises(ValueError, match='unknown robot parameter .l3.'):
        robot_from_settings(dict(entry, l3=1.0))


def test_the_papers_numbers_apply_to_its_joints_on_its_arm():
    assert paper.paper_numbers_apply(('joint1', 'joint2'))
    assert paper.paper_numbers_apply(('joint1', 'joint2'), 'paper_2dof')
    assert not paper.paper_numbers_apply(('joint1', 'joint2'), 'urdf')
    assert not paper.paper_numbers_apply(('shoulder', 'elbow'), 'paper_2dof')
