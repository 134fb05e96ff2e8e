"""The rclpy-free parameter validators of mjopd_ros.config: every error message pinned."""

import math
import subprocess
import sys

from mjopd_ros.config import controller
from mjopd_ros.config import plant
from mjopd_ros.config import trajectory
from mjopd_ros.config import values
from mjopd_ros.config.values import ParameterError
import pytest


def test_config_imports_no_rclpy():
    code = ('import sys; import mjopd_ros.config.controller, mjopd_ros.config.plant, '
            'mjopd_ros.config.trajectory, mjopd_ros.params.files; '
            'print(sorted(m for m in sys.modules if m.split(".")[0] in '
            '("rclpy", "rcl_interfaces", "builtin_interfaces")))')
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == '[]'


@pytest.mark.parametrize('value, kwargs, match', [
    ('1', {}, r"^x must be a number, got '1'$"),
    (True, {}, r'^x must be a number, got True$'),
    (math.inf, {}, r'^x must be finite, got inf$'),
    (math.nan, {}, r'^x must be finite, got nan$'),
    (0, {'positive': True}, r'^x must be positive, got 0.0$'),
    (-1, {'nonnegative': True}, r'^x must be >= 0, got -1.0$'),
])
def test_to_float_errors(value, kwargs, match):
    with pytest.raises(ParameterError, match=match):
        values.to_float(value, 'x', **kwargs)


def test_to_float_accepts_integers():
    assert values.to_float(3, 'x') == 3.0 and isinstance(values.to_float(3, 'x'), float)


@pytest.mark.parametrize('value, kwargs, match', [
    ('ab', {}, r"^v must be a list of 2 numbers, got 'ab'$"),
    (5, {}, r'^v must be a list of 2 numbers, got 5$'),
    ([1, 2, 3], {}, r'^v needs 2 values, got 3$'),
    ([1, 'a'], {}, r"^v must be a number, got 'a'$"),
    ([1, -2], {'nonnegative': True}, r'^v must be >= 0, got -2.0$'),
])
def test_to_float_list_errors(value, kwargs, match):
    with pytest.raises(ParameterError, match=match):
        values.to_float_list(value, 'v', 2, **kwargs)


@pytest.mark.parametrize('value, kwargs, match', [
    (1.0, {}, r'^n must be an integer, got 1.0$'),
    (False, {}, r'^n must be an integer, got False$'),
    (0, {'minimum': 1}, r'^n must be >= 1, got 0$'),
])
def test_to_int_errors(value, kwargs, match):
    with pytest.raises(ParameterError, match=match):
        values.to_int(value, 'n', **kwargs)


def test_to_bool():
    assert values.to_bool(False, 'b') is False
    with pytest.raises(ParameterError, match=r'^b must be true or false, got 1$'):
        values.to_bool(1, 'b')


@pytest.mark.parametrize('value, match', [
    ('joint1', r"^joints must be a list of 2 joint names, got 'joint1'$"),
    (['a'], r"^joints needs 2 joint names \(the arm has 2 joints\), got 1: \['a'\]$"),
    (['a', ''], r"^joints must hold non-empty strings, got ''$"),
    (['a', 3], r'^joints must hold non-empty strings, got 3$'),
    (['a', 'a'], r"^joints must be distinct, got \['a', 'a'\]$"),
])
def test_to_joints_errors(value, match):
    with pytest.raises(ParameterError, match=match):
        values.to_joints(value)


def test_gain_checks():
    assert controller.gain_parameter_names(['a', 'b']) == {
        'gains.a.p': (0, 'p'), 'gains.a.d': (0, 'd'), 'gains.b.p': (1, 'p'),
        'gains.b.d': (1, 'd')}
    assert controller.check_gain_value(controller.PARAMETER_INTEGER, 5, 'g') == 5.0
    with pytest.raises(ParameterError, match=r"^g must be an integer or double, got '5'$"):
        controller.check_gain_value(controller.value_type('5'), '5', 'g')
    with pytest.raises(ParameterError, match=r'^g must be an integer or double, got True$'):
        controller.check_gain_value(controller.value_type(True), True, 'g')
    with pytest.raises(ParameterError, match=r'^g'):
        controller.check_gain_value(controller.PARAMETER_DOUBLE, -1.0, 'g')
    names = controller.gain_parameter_names(['joint1', 'joint2'])
    assert controller.gain_updates([('gains.joint1.p', 2, 7), ('use_sim_time', 1, True)],
                                   names) == {'gains.joint1.p': 7.0}


def test_parameter_type_numbers_are_rcl_interfaces():
    from rcl_interfaces.msg import ParameterType

    assert controller.PARAMETER_INTEGER == ParameterType.PARAMETER_INTEGER
    assert controller.PARAMETER_DOUBLE == ParameterType.PARAMETER_DOUBLE


def test_controller_defaults_and_validate():
    defaults = controller.defaults()
    assert list(defaults) == ['joints', 'gains.joint1.p', 'gains.joint1.d', 'gains.joint2.p',
                              'gains.joint2.d']
    controller.validate(defaults)
    # Beyond the defaults: the robot, the integral term and ros2_control's keys
    # (docs/design.md section 9).
    per_joint = {f'gains.{j}.{k}' for j in ('joint1', 'joint2')
                 for k in ('i', 'i_clamp_max', 'i_clamp_min', 'i_clamp', 'u_clamp_max',
                           'u_clamp_min', 'ff_velocity_scale')}
    assert controller.known_parameters(defaults) == set(defaults) | per_joint | {
        'robot', 'robot_description', 'command_interfaces', 'state_interfaces', 'type'}
    with pytest.raises(ParameterError, match=r'^gains.joint2.d must be an integer or double'):
        controller.validate(dict(defaults, **{'gains.joint2.d': 'x'}))


@pytest.mark.parametrize('name, value, match', [
    ('gains.joint1.i_clamp_min', 0.5, r'^gains.joint1.i_clamp_min must be <= 0 \(control_toolbox '
     r'requires i_clamp_min <= 0 <= i_clamp_max\), got 0.5$'),
    ('gains.joint2.i_clamp_max', -1, r'^gains.joint2.i_clamp_max must be >= 0 \(control_toolbox'),
    ('gains.joint1.i_clamp', -2.0, r'^gains.joint1.i_clamp must be >= 0 \(control_toolbox'),
    ('gains.joint1.u_clamp_max', 100.0, r'^gains.joint1.u_clamp_max must be >= 150 \(the '
     r"joint's torque limit in N m: the plant saturates there, a narrower output clamp is "
     r'not modelled\), got 100.0$'),
    ('gains.joint2.u_clamp_min', -14.0, r'^gains.joint2.u_clamp_min must be <= -15 \(the'),
    ('gains.joint2.u_clamp_min', float('nan'), r'^gains.joint2.u_clamp_min must be a number'),
    ('type', 'effort_controllers/JointGroupEffortController', r'^type must be '
     r'joint_trajectory_controller/JointTrajectoryController: pd_controller runs that '
     r"controller's effort law, got 'effort_controllers/JointGroupEffortController'$"),
])
def test_controller_validate_refuses_clamps_control_toolbox_refuses(name, value, match):
    """control_toolbox's side of 0 (issue 27), the output clamps outside the torque limit."""
    with pytest.raises(ParameterError, match=match):
        controller.validate(dict(controller.defaults(), **{name: value}))


def test_controller_validate_takes_a_jtc_files_keys():
    """The exported keys: +-inf output clamps (the JTC's defaults) and the torque limit."""
    values = dict(controller.defaults(), **{
        'type': controller.JTC_TYPE, 'gains.joint1.i_clamp': 150.0,
        'gains.joint1.u_clamp_max': 150.0, 'gains.joint1.u_clamp_min': -150.0,
        'gains.joint2.u_clamp_max': float('inf'), 'gains.joint2.u_clamp_min': -float('inf'),
        'gains.joint1.i_clamp_min': 0.0, 'gains.joint1.i_clamp_max': 0})
    controller.validate(values)


def test_plant_validate():
    plant.validate(plant.defaults())
    with pytest.raises(ParameterError, match=r'^lockstep must be true or false, got 1$'):
        plant.validate(dict(plant.defaults(), lockstep=1))
    with pytest.raises(ParameterError, match=r'^control_period must be at least 1 ns, got 1e-12$'):
        plant.validate(dict(plant.defaults(), control_period=1e-12))
    with pytest.raises(ParameterError, match=r'^clock_period must be a number'):
        plant.validate(dict(plant.defaults(), clock_period='g'))


def test_trajectory_validate_and_check_change():
    trajectory.validate(trajectory.defaults())
    with pytest.raises(ParameterError, match=r'^duration/control_period gives 20002 samples, '
                                             r'more than the 20001 a rollout may have$'):
        trajectory.validate(dict(trajectory.defaults(), duration=20.001))
    trajectory.check_change('t0', 1, 2)
    trajectory.check_change('not_a_task_parameter', 'x', 2)
    with pytest.raises(ParameterError, match=r'^goal_positions needs 2 values, got 1$'):
        trajectory.check_change('goal_positions', [1.0], 2)
    with pytest.raises(ParameterError, match=r"^t0 must be a number, got 'x'$"):
        trajectory.check_change('t0', 'x', 2)


def test_to_choice_and_to_string_name_the_parameter():
    from mjopd_ros.config.values import ParameterError, to_choice, to_string

    assert to_choice('zn', 'bounds', ('fixed', 'zn')) == 'zn'
    with pytest.raises(ParameterError,
                       match=r"bounds must be one of \['fixed', 'zn'\], got 'box'"):
        to_choice('box', 'bounds', ('fixed', 'zn'))
    with pytest.raises(ParameterError, match=r'bounds must be one of .*, got 3'):
        to_choice(3, 'bounds', ('fixed', 'zn'))
    assert to_string('', 'bag') == ''
    with pytest.raises(ParameterError, match=r'bag must be a string, got 1'):
        to_string(1, 'bag')
