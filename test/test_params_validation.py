"""
Parameter validation of the graph's nodes.

The pure validators (no rclpy.init), and nodes started with a bad parameter
(exit status 1, one line on stderr naming the parameter).
"""

import math
import subprocess

from graph_fixtures import node_command
import pytest

from rclpy.parameter import Parameter  # noqa: I100
from std_msgs.msg import Header

from mjopd_ros.config import controller  # noqa: I100
from mjopd_ros.config import plant
from mjopd_ros.config import trajectory as trajectory_publisher
from mjopd_ros.config import values
from mjopd_ros.graph import bringup
from mjopd_ros.interface import names
from mjopd_ros.robots.models import paper_robot
from mjopd_ros.ros import parameters


@pytest.mark.parametrize('value, kwargs, expected', [
    (1, {}, 1.0),
    (2.5, {'positive': True}, 2.5),
    (0.0, {'nonnegative': True}, 0.0),
])
def test_to_float_accepts(value, kwargs, expected):
    result = values.to_float(value, 'x', **kwargs)
    assert result == expected and isinstance(result, float)


@pytest.mark.parametrize('value, kwargs, match', [
    (True, {}, 'x must be a number'),
    ('1.0', {}, 'x must be a number'),
    ([1.0], {}, 'x must be a number'),
    (math.nan, {}, 'x must be finite'),
    (math.inf, {}, 'x must be finite'),
    (0.0, {'positive': True}, 'x must be positive'),
    (-1, {'nonnegative': True}, 'x must be >= 0'),
])
def test_to_float_rejects(value, kwargs, match):
    with pytest.raises(values.ParameterError, match=match):
        values.to_float(value, 'x', **kwargs)


def test_to_float_list_and_joints():
    assert values.to_float_list([0, 1.5], 'v', 2) == [0.0, 1.5]
    with pytest.raises(values.ParameterError, match='v needs 2 values, got 3'):
        values.to_float_list([0, 1, 2], 'v', 2)
    with pytest.raises(values.ParameterError, match='v must be a list'):
        values.to_float_list('ab', 'v', 2)
    assert values.to_joints(['a', 'b']) == ['a', 'b']
    for bad, match in ((['a'], 'needs 2 joint names'), (['a', 'a'], 'distinct'),
                       (['a', ''], 'non-empty'), ('ab', 'list of 2')):
        with pytest.raises(values.ParameterError, match=match):
            values.to_joints(bad)


@pytest.mark.parametrize('parameter, ok', [
    (Parameter('gains.joint1.p', Parameter.Type.DOUBLE, 5000.0), True),
    (Parameter('gains.joint1.p', Parameter.Type.INTEGER, 5000), True),
    (Parameter('gains.joint2.d', Parameter.Type.DOUBLE, 0.0), True),
    (Parameter('gains.joint1.p', Parameter.Type.DOUBLE, -1.0), False),
    (Parameter('gains.joint1.p', Parameter.Type.DOUBLE, math.nan), False),
    (Parameter('gains.joint1.p', Parameter.Type.DOUBLE, -math.inf), False),
    (Parameter('gains.joint1.p', Parameter.Type.STRING, '1'), False),
    (Parameter('gains.joint1.p', Parameter.Type.BOOL, True), False),
    (Parameter('gains.joint1.p', Parameter.Type.DOUBLE_ARRAY, [1.0]), False),
    (Parameter('use_sim_time', Parameter.Type.BOOL, True), True),  # Not a gain.
])
def test_check_gain_parameters(parameter, ok):
    names = controller.gain_parameter_names(['joint1', 'joint2'])
    result, accepted = parameters.check_gain_parameters([parameter], names)
    assert result.successful == ok
    if ok:
        assert all(isinstance(v, float) for v in accepted.values())
    else:
        assert parameter.name in result.reason and accepted == {}


def _plant_values(**changes):
    values = dict(plant.PARAMETERS, joints=['joint1', 'joint2'])
    values.update(changes)
    return values


def test_plant_config_defaults_pack_the_core_model():
    config = plant.plant_config(_plant_values())
    assert config.dt_ns == 1_000_000 and config.substeps == 4
    assert plant.robot_signature(config) == plant.robot_signature(
        plant.PlantConfig((), (), 0.0, 0, 1, 1, paper_robot()))


@pytest.mark.parametrize('name, value, match', [
    ('friction.coulomb_velocity', 0.0, 'friction.coulomb_velocity must be positive'),
    ('payload_kg', -1.0, 'payload_kg must be >= 0'),
    ('control_period', 0.0, 'control_period must be positive'),
    ('control_period', 1e-12, 'control_period must be at least 1 ns'),
    ('substeps', 0, 'substeps must be >= 1'),
    ('substeps', 2.0, 'substeps must be an integer'),
    ('friction.viscous', [1.0], 'friction.viscous needs 2 values'),
    ('torque_limits', [150.0, -1.0], 'torque_limits must be >= 0'),
    ('initial_positions', [0.0, math.nan], 'initial_positions must be finite'),
    ('joints', ['joint1'], 'joints needs 2 joint names'),
])
def test_plant_config_names_the_bad_parameter(name, value, match):
    with pytest.raises(values.ParameterError, match=match):
        plant.plant_config(_plant_values(**{name: value}))


def test_plan_from_values():
    values = dict(trajectory_publisher.PARAMETERS)
    assert trajectory_publisher.plan_from_values(values, 2).n_samples == 2001
    for name, value, match in (('duration', -1.0, 'duration must be positive'),
                               ('goal_positions', [1.0], 'goal_positions needs 2'),
                               ('control_period', 5.0, 'shorter than one control period')):
        with pytest.raises(ValueError, match=match):
            trajectory_publisher.plan_from_values(dict(values, **{name: value}), 2)


def test_stamps_and_start_message():
    header = Header()
    names.set_stamp(header.stamp, 3_000_000_007)
    assert (header.stamp.sec, header.stamp.nanosec) == (3, 7)
    assert names.stamp_ns(header.stamp) == 3_000_000_007
    assert names.format_ns(3_000_000_000) == '3.000000000'
    message = 'started rollout at t=3.000000000 s, 2001 samples'
    assert names.parse_start_message(message) == (3_000_000_000, 2001)
    assert names.parse_start_message('rejected: busy') is None


BAD_STARTS = [
    ('plant', ['-p', 'friction.coulomb_velocity:=-1.0'], 'friction.coulomb_velocity'),
    ('plant', ['-p', 'control_period:=0.0'], 'control_period'),
    ('plant', ['-p', 'joints:=[joint1]'], 'joints'),
    ('plant', ['-p', 'link.m1:=1.0'], 'link.m1'),
    ('plant', ['-p', 'substeps:=two'], 'substeps'),
    ('pd_controller', ['-p', 'gains.joint1.p:=-5.0'], 'gains.joint1.p'),
    ('pd_controller', ['-p', 'gains.joint3.p:=5.0'], 'gains.joint3.p'),
    ('pd_controller', ['-p', 'gains.joint2.d:=abc'], 'gains.joint2.d'),
    ('pd_controller', ['-p', 'joints:=[a,b,c]'], 'joints'),
    # control_toolbox's i_clamp_min <= 0 <= i_clamp_max; the JTC file's other keys (issue 27).
    ('pd_controller', ['-p', 'gains.joint1.i_clamp_min:=0.5'],
     'gains.joint1.i_clamp_min must be <= 0 (control_toolbox requires i_clamp_min <= 0 <= '
     'i_clamp_max), got 0.5'),
    ('pd_controller', ['-p', 'gains.joint2.i_clamp_max:=-1.0'],
     'gains.joint2.i_clamp_max must be >= 0 (control_toolbox requires'),
    ('pd_controller', ['-p', 'gains.joint2.i_clamp:=-1.0'], 'gains.joint2.i_clamp must be >= 0'),
    ('pd_controller', ['-p', 'gains.joint1.u_clamp_max:=10.0'],
     'gains.joint1.u_clamp_max must be >= 150 (the joint'),
    ('pd_controller', ['-p', 'type:=effort_controllers/JointGroupEffortController'],
     'type must be joint_trajectory_controller/JointTrajectoryController'),
    ('trajectory_publisher', ['-p', 'duration:=-1.0'], 'duration'),
    ('trajectory_publisher', ['-p', 'goal_positions:=[1.0]'], 'goal_positions'),
    ('trajectory_publisher', ['-p', 'duration:=100.0'], 'samples'),
]


def test_bad_parameter_exits_1_with_one_line():
    processes = [(module, args, name, subprocess.Popen(
        node_command(module, *args), env=bringup.child_environment(), stdout=subprocess.PIPE,
        stderr=subprocess.PIPE, text=True)) for module, args, name in BAD_STARTS]
    failures = []
    for module, args, name, process in processes:
        try:
            _, err = process.communicate(timeout=60)
        except subprocess.TimeoutExpired:
            process.kill()
            process.communicate()
            failures.append(f'{module} {args}: still running')
            continue
        lines = err.strip().splitlines()
        if process.returncode != 1 or len(lines) != 1 or name not in lines[0] \
                or 'Traceback' in err:
            failures.append(f'{module} {args}: status {process.returncode}, stderr {err!r}')
    assert not failures, '\n'.join(failures)
