"""
The joint_trajectory_controller export: ``mjopd tune --ros2-control FILE``.

The file parsed back by rclpy and by our loader, every key and type against the
jazzy joint_trajectory_controller's parameter definition, the clamps control_toolbox
refuses, the same rollout through ``--gains-file`` (``rollout`` and ``compare``, PD and
PID, and in-process), and every bad value of the new flags one line and exit 2
(``pd_controller --params-file``: test_ros2_control_node.py).
"""

import json
import math

from mjopd_ros.core.joint_margins import task_margins
from mjopd_ros.core.paper import JOINT_NAMES
from mjopd_ros.core.rollout import for_robot, simulate
from mjopd_ros.params.gains import GainsFileError, read_gains_by_joint
from mjopd_ros.params.ros2_control import check_controller_name, DEFAULT_CONTROLLER
from mjopd_ros.params.ros2_control import ExportError, jtc_yaml, KEYS, task_context
from mjopd_ros.params.ros2_control import write_jtc
from mjopd_ros.robots.models import robot_model
import numpy as np
import pytest
from test_bad_input import run_cli
import yaml

PD = {'joint1': {'p': 5611.43, 'd': 969.85}, 'joint2': {'p': 1495.46, 'd': 424.93}}
PID = {'joint1': {'p': 5611.43, 'd': 969.85, 'i': 1000.0, 'i_clamp_max': 5.0,
                  'i_clamp_min': -4.0},
       'joint2': {'p': 1495.46, 'd': 424.93, 'i': 250.5, 'i_clamp_max': 1.0,
                  'i_clamp_min': -1.5}}
LIMITS = (150.0, 15.0)
SMALL_GA = ['--population', '4', '--generations', '2', '--quiet']


def _tune(tmp_path, capsys, *extra):
    """Run a small in-process tune with the export; return (summary, file path)."""
    path = tmp_path / 'jtc.yaml'
    status, out, err = run_cli(['tune', *SMALL_GA, '--json', '--ros2-control', str(path),
                                *extra], capsys)
    assert status == 0, err
    return json.loads(out), path


def _rollout(argv, capsys):
    status, out, err = run_cli(['rollout', '--json', *argv], capsys)
    assert status == 0, err
    return json.loads(out)


def _rcl_values(path, node=DEFAULT_CONTROLLER):
    from rclpy.parameter import parameter_dict_from_yaml_file, parameter_value_to_python

    params = parameter_dict_from_yaml_file(str(path), target_nodes=[node])
    return ({name: parameter_value_to_python(p.value) for name, p in params.items()},
            {name: p.value.type for name, p in params.items()})


# -- the file --------------------------------------------------------------------------------
def test_the_file_is_section_9s_with_type_and_every_clamp():
    text = jtc_yaml(PD, JOINT_NAMES, LIMITS, robot='paper_2dof')
    data = yaml.safe_load(text)
    assert list(data) == [DEFAULT_CONTROLLER]
    params = data[DEFAULT_CONTROLLER]['ros__parameters']
    assert params['type'] == 'joint_trajectory_controller/JointTrajectoryController'
    assert params['joints'] == ['joint1', 'joint2']
    assert params['command_interfaces'] == ['effort']
    assert params['state_interfaces'] == ['position', 'velocity']
    assert params['gains'] == {
        'joint1': {'p': 5611.43, 'i': 0.0, 'd': 969.85, 'i_clamp_max': 150.0,
                   'i_clamp_min': -150.0, 'i_clamp': 150.0, 'u_clamp_max': 150.0,
                   'u_clamp_min': -150.0, 'ff_velocity_scale': 0.0},
        'joint2': {'p': 1495.46, 'i': 0.0, 'd': 424.93, 'i_clamp_max': 15.0,
                   'i_clamp_min': -15.0, 'i_clamp': 15.0, 'u_clamp_max': 15.0,
                   'u_clamp_min': -15.0, 'ff_velocity_scale': 0.0}}
    assert all(list(g) == list(KEYS) for g in params['gains'].values())
    comment = ' '.join(line[1:].strip() for line in text.splitlines() if line.startswith('#'))
    # The comment says where a PD file's clamps come from, and what the PID needs.
    assert "i = 0; the integral clamps are the joint's torque limit, +-150, +-15 N m" in comment
    assert 'Needs ros2_controllers >= 4.33.1 (4.27.0 to 4.33.0 read only i_clamp' in comment
    assert '4.26.0 and older Pid(p, i, d, i_clamp, -i_clamp)) and control_toolbox >= 4.9.0' \
        in comment
    assert 'spawner NAME --param-file FILE (it takes type from here)' in comment
    assert all(len(line) <= 99 for line in text.splitlines() if line.startswith('#'))


def test_the_header_names_the_profile_task_and_margins():
    task = for_robot(robot_model('paper_2dof'))
    kp, kd = (5611.43, 1495.46), (969.85, 424.93)
    text = jtc_yaml(PD, JOINT_NAMES, LIMITS, **task_context(task))
    comment = ' '.join(line[1:].strip() for line in text.splitlines() if line.startswith('#'))
    assert 'Hardware profile: control_period 0.001 s, sensing (encoder_counts 0,' in comment
    assert 'Task: start [0, 0] rad, goal [0.7853981634, 0.3926990817] rad, duration 2 s.' \
        in comment

    def shown(value, unit):  # As the comment writes a value: None without its unit.
        return 'none' if value is None else f'{value:.10g} {unit}'

    for joint, m in task_margins(task, kp, kd).items():
        assert f'Margins of {joint}: pm_deg {shown(m.pm_deg, "deg")}, gm_db ' \
            f'{shown(m.gm_db, "dB")}, crossover_hz {shown(m.crossover_hz, "Hz")}, stable ' \
            f'{str(m.stable).lower()}, worst_sample {m.worst_sample}, worst_payload_kg ' \
            f'{m.worst_payload_kg:g} kg.' in comment
    assert 'Margins: configurations 21.' in comment
    assert yaml.safe_load(text) == yaml.safe_load(jtc_yaml(PD, JOINT_NAMES, LIMITS))


def test_pid_gains_keep_their_clamps_and_a_joint_without_gains_is_refused():
    params = yaml.safe_load(jtc_yaml(PID, JOINT_NAMES, LIMITS, 'arm_controller'))
    gains = params['arm_controller']['ros__parameters']['gains']
    # i_clamp: the larger of |i_clamp_max| and |i_clamp_min| (read by 4.27.0 to 4.33.0).
    assert gains['joint1'] == dict(PID['joint1'], i_clamp=5.0, u_clamp_max=150.0,
                                   u_clamp_min=-150.0, ff_velocity_scale=0.0)
    assert gains['joint2']['i_clamp_min'] == -1.5 and gains['joint2']['i_clamp'] == 1.5
    with pytest.raises(ExportError, match='no gains for joint2'):
        jtc_yaml({'joint1': PD['joint1']}, JOINT_NAMES, LIMITS)
    with pytest.raises(ExportError, match='joint1 p must be a finite number'):
        jtc_yaml({'joint1': {'p': float('nan'), 'd': 1.0}, 'joint2': PD['joint2']},
                 JOINT_NAMES, LIMITS)
    with pytest.raises(ExportError, match='i_clamp_min 2.0 is above i_clamp_max 1.0'):
        jtc_yaml({'joint1': dict(PID['joint1'], i_clamp_min=2.0, i_clamp_max=1.0),
                  'joint2': PD['joint2']}, JOINT_NAMES, LIMITS)
    with pytest.raises(ExportError, match=r'^joint1 i_clamp_min must be <= 0 \(control_toolbox '
                       r'requires i_clamp_min <= 0 <= i_clamp_max\), got 0.5$'):
        jtc_yaml({'joint1': dict(PID['joint1'], i_clamp_min=0.5), 'joint2': PD['joint2']},
                 JOINT_NAMES, LIMITS)
    with pytest.raises(ExportError, match=r'^joint2 i_clamp_max must be >= 0'):
        jtc_yaml({'joint1': PD['joint1'], 'joint2': dict(PID['joint2'], i_clamp_max=-0.5,
                                                         i_clamp_min=-1.0)},
                 JOINT_NAMES, LIMITS)
    with pytest.raises(ExportError, match=r'^the torque limit of joint2 must be above 0'):
        jtc_yaml(PD, JOINT_NAMES, (150.0, 0.0))


# The jazzy joint_trajectory_controller's parameters the file sets, written from
# ros2_controllers 4.42.1 (branch jazzy), joint_trajectory_controller/src/
# joint_trajectory_controller_parameters.yaml (generate_parameter_library: its ``type``
# and, for string arrays, the ``subset_of<>`` validation; ``gains.__map_joints``: one map
# per name in ``joints``). ``type`` is the controller manager's own ``<name>.type``
# (ros2_control, controller_manager.cpp, ``load_controller``; the spawner's
# ``--param-file`` reads it from the controller's ros__parameters).
JTC_PARAMETERS = {
    'type': ('string', None),
    'joints': ('string_array', None),
    'command_interfaces': ('string_array', {'position', 'velocity', 'acceleration', 'effort'}),
    'state_interfaces': ('string_array', {'position', 'velocity', 'acceleration'}),
}
JTC_GAINS = {  # gains.__map_joints.<key>: (type, default)
    'p': ('double', 0.0), 'i': ('double', 0.0), 'd': ('double', 0.0),
    'i_clamp': ('double', math.inf),  # "[Deprecated, use i_clamp_max/i_clamp_min]"
    'i_clamp_max': ('double', math.inf), 'i_clamp_min': ('double', -math.inf),
    'ff_velocity_scale': ('double', 0.0),
    'u_clamp_max': ('double', math.inf), 'u_clamp_min': ('double', -math.inf),
    'antiwindup_strategy': ('string', 'legacy'),  # read_only
    'tracking_time_constant': ('double', 0.0), 'error_deadband': ('double', 0.0),
}
RCL_TYPES = {'string': 4, 'double': 3, 'string_array': 9}
"""rcl_interfaces/ParameterType of generate_parameter_library's types."""


@pytest.mark.ros
@pytest.mark.parametrize('gains', [PD, PID], ids=['pd', 'pid'])
def test_every_key_and_type_is_the_jazzy_jtcs(tmp_path, gains):
    path = tmp_path / 'jtc.yaml'
    write_jtc(path, gains, JOINT_NAMES, LIMITS)
    values, types = _rcl_values(path)
    for name, value in values.items():
        parts = name.split('.')
        if parts[0] == 'gains':
            assert len(parts) == 3 and parts[1] in values['joints'], name
            kind, _ = JTC_GAINS[parts[2]]
        else:
            kind, subset = JTC_PARAMETERS[name]
            if subset is not None:
                assert set(value) <= subset and len(set(value)) == len(value), name
        # Every gain a double: the generated parameters refuse an integer for a double.
        assert types[name] == RCL_TYPES[kind], name
    assert values['type'] == 'joint_trajectory_controller/JointTrajectoryController'
    # Every joint has every key the PID needs, on control_toolbox's side of 0.
    for joint in values['joints']:
        keys = {name.split('.')[2] for name in values if name.startswith(f'gains.{joint}.')}
        assert keys == set(KEYS)
        assert values[f'gains.{joint}.i_clamp_min'] <= 0.0 <= values[f'gains.{joint}.i_clamp_max']
        assert values[f'gains.{joint}.u_clamp_min'] < values[f'gains.{joint}.u_clamp_max']


@pytest.mark.parametrize('name', ['joint_trajectory_controller', 'arm_controller', '_x',
                                  'A1', 'x' * 255])
def test_node_names_accepted(name):
    assert check_controller_name(name) == name


@pytest.mark.parametrize('name', ['', '1arm', 'arm-controller', 'arm controller', '/ns/arm',
                                  'arm.controller', 'x' * 256, 'ä'])
def test_node_names_refused(name):
    with pytest.raises(ExportError):
        check_controller_name(name)


@pytest.mark.ros
@pytest.mark.parametrize('gains', [PD, PID], ids=['pd', 'pid'])
def test_rclpy_and_our_loader_read_it_back(tmp_path, gains):
    path = tmp_path / 'jtc.yaml'
    write_jtc(path, gains, JOINT_NAMES, LIMITS, **task_context(for_robot(robot_model(
        'paper_2dof'))))
    values, _ = _rcl_values(path)
    written = yaml.safe_load(jtc_yaml(gains, JOINT_NAMES, LIMITS))
    written = written[DEFAULT_CONTROLLER]['ros__parameters']
    assert values['type'] == written['type']
    assert values['joints'] == ['joint1', 'joint2']
    assert values['command_interfaces'] == ['effort']
    assert values['state_interfaces'] == ['position', 'velocity']
    for joint in JOINT_NAMES:
        assert {k: values[f'gains.{joint}.{k}'] for k in KEYS} == written['gains'][joint]
    # Our loader: the PID's keys (i_clamp and the output clamps checked, not returned).
    limits = dict(zip(JOINT_NAMES, LIMITS))
    assert read_gains_by_joint(path, limits) == read_gains_by_joint(path) == {
        j: {k: v for k, v in g.items() if k in ('p', 'i', 'd', 'i_clamp_max', 'i_clamp_min')}
        for j, g in written['gains'].items()}


@pytest.mark.parametrize('edit, message', [
    ({'i_clamp_min': 0.25}, r'gains.joint1.i_clamp_min must be <= 0 \(control_toolbox requires '
     r'i_clamp_min <= 0 <= i_clamp_max\), got 0.25$'),
    ({'i_clamp_max': -0.25, 'i_clamp_min': -1.0}, r'gains.joint1.i_clamp_max must be >= 0'),
    ({'i_clamp': -3.0}, r'gains.joint1.i_clamp must be >= 0 \(control_toolbox'),
    ({'u_clamp_max': 149.0}, r"gains.joint1.u_clamp_max must be >= 150 \(the joint's torque "
     r'limit in N m: the plant saturates there, a narrower output clamp is not modelled\), '
     r'got 149.0$'),
    ({'u_clamp_min': -10.0}, r'gains.joint1.u_clamp_min must be <= -150 \('),
    ({'u_clamp_min': 'nan'}, r'gains.joint1.u_clamp_min must be a number \(inf allowed\)'),
])
def test_our_loader_refuses_clamps_the_controller_refuses(tmp_path, edit, message):
    path = tmp_path / 'jtc.yaml'
    write_jtc(path, PID, JOINT_NAMES, LIMITS)
    data = yaml.safe_load(path.read_text())
    data[DEFAULT_CONTROLLER]['ros__parameters']['gains']['joint1'].update(
        {k: float(v) for k, v in edit.items()})
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(GainsFileError, match=f'^{path}: {message}'):
        read_gains_by_joint(path, dict(zip(JOINT_NAMES, LIMITS)))


def test_our_loader_applies_i_clamp_as_the_jtc_does(tmp_path):
    """From 4.33.1 a side given wins; a side not given is +-i_clamp (its .inf default)."""
    path = tmp_path / 'legacy.yaml'
    path.write_text('arm_controller:\n  ros__parameters:\n    gains:\n'
                    '      joint1: {p: 100.0, d: 10.0, i: 5.0, i_clamp: 2.0}\n'
                    '      joint2: {p: 50.0, d: 5.0, i: 1.0, i_clamp: 2.0, i_clamp_min: -0.5,'
                    ' u_clamp_max: .inf, u_clamp_min: -.inf}\n')
    assert read_gains_by_joint(path, dict(zip(JOINT_NAMES, LIMITS))) == {
        'joint1': {'p': 100.0, 'd': 10.0, 'i': 5.0, 'i_clamp_max': 2.0, 'i_clamp_min': -2.0},
        'joint2': {'p': 50.0, 'd': 5.0, 'i': 1.0, 'i_clamp_max': 2.0, 'i_clamp_min': -0.5}}


# -- the same rollout through --gains-file -----------------------------------------------------
def _assert_file_rolls_out_the_tuned_gains(path, gains):
    """Check the file through our loader, rolled out in-process: the tuned gains' rollout."""
    task = for_robot(robot_model('paper_2dof'))
    loaded = read_gains_by_joint(path, dict(zip(task.joints, task.robot.torque_limits)))

    def rollout(g):
        kp, kd = [g[j]['p'] for j in task.joints], [g[j]['d'] for j in task.joints]
        if 'i' not in g[task.joints[0]]:
            return simulate(task, kp, kd)
        return simulate(task, kp, kd, *([g[j][k] for j in task.joints]
                                        for k in ('i', 'i_clamp_min', 'i_clamp_max')))

    by_file, tuned = rollout(loaded), rollout(gains)
    assert by_file.status == tuned.status == 'completed'
    for field in ('q', 'qd', 'tau', 'q_des', 'qd_des'):
        assert np.array_equal(getattr(by_file, field), getattr(tuned, field)), field


def test_tune_export_gives_the_tuned_rollout_pd(tmp_path, capsys):
    summary, path = _tune(tmp_path, capsys, '--controller-name', 'arm_controller')
    assert list(yaml.safe_load(path.read_text())) == ['arm_controller']
    gains = summary['gains']
    kp = ','.join(repr(gains[j]['p']) for j in JOINT_NAMES)
    kd = ','.join(repr(gains[j]['d']) for j in JOINT_NAMES)
    by_file = _rollout(['--gains-file', str(path)], capsys)
    by_flags = _rollout(['--kp', kp, '--kd', kd], capsys)
    assert by_file == by_flags
    assert by_file['gains'] == {j: {'p': gains[j]['p'], 'd': gains[j]['d']} for j in gains}
    _assert_file_rolls_out_the_tuned_gains(path, gains)


def test_tune_export_gives_the_tuned_rollout_pid(tmp_path, capsys):
    summary, path = _tune(tmp_path, capsys, '--controller', 'pid')
    gains = summary['gains']
    assert all(gains[j]['i'] > 0 for j in JOINT_NAMES)
    flags = {key: ','.join(repr(gains[j][key]) for j in JOINT_NAMES)
             for key in ('p', 'd', 'i', 'i_clamp_max', 'i_clamp_min')}
    by_file = _rollout(['--gains-file', str(path)], capsys)
    by_flags = _rollout(['--kp', flags['p'], '--kd', flags['d'], '--ki', flags['i'],
                         f'--i-clamp-max={flags["i_clamp_max"]}',
                         f'--i-clamp-min={flags["i_clamp_min"]}'], capsys)
    assert by_file == by_flags
    assert by_file['gains'] == gains
    _assert_file_rolls_out_the_tuned_gains(path, gains)
    # And compare's tuned column is that rollout.
    status, out, err = run_cli(['compare', '--json', '--gains-file', str(path)], capsys)
    assert status == 0, err
    data = json.loads(out)
    tuned = [c for c in data['columns'] if c['role'] == 'mj-opd']
    assert len(tuned) == 1 and tuned[0]['metrics'] == by_file['metrics']
    assert data['integral']['ours: MJ-OPD (tuned)'] == {
        j: {k: gains[j][k] for k in ('i', 'i_clamp_max', 'i_clamp_min')} for j in JOINT_NAMES}


def test_compare_takes_a_pd_export(tmp_path, capsys):
    path = tmp_path / 'jtc.yaml'
    write_jtc(path, PD, JOINT_NAMES, LIMITS)
    status, out, err = run_cli(['compare', '--json', '--gains-file', str(path)], capsys)
    assert status == 0, err
    tuned = [c for c in json.loads(out)['columns'] if c['role'] == 'mj-opd'][0]
    paper = [c for c in json.loads(out)['columns'] if c['role'] == 'mj-opd-paper'][0]
    assert tuned['metrics'] == paper['metrics']  # PD, i = 0: the paper's MJ-OPD rollout.


# -- bad input ---------------------------------------------------------------------------------
@pytest.mark.parametrize('argv, message', [
    (['tune', '--ros2-control', '{tmp}/jtc.yaml', '--controller-name', '1arm'],
     "argument --controller-name: '1arm' is not a ROS node name; expected a ROS node name: "
     'letters, digits and underscores, not starting with a digit, 1 to 255 characters'),
    (['tune', '--ros2-control', '{tmp}/jtc.yaml', '--controller-name', 'arm-1'],
     "argument --controller-name: 'arm-1' is not a ROS node name; expected a ROS node name"),
    (['tune', '--ros2-control', '{tmp}/jtc.yaml', '--controller-name', ''],
     'argument --controller-name: an empty name is not a ROS node name; expected'),
    (['tune', '--ros2-control', '{tmp}/jtc.yaml', '--controller-name', 'x' * 256],
     'argument --controller-name: a name of 256 characters is too long; expected'),
    (['tune', '--controller-name', 'arm'],
     'argument --controller-name: names the entry of the exported file; expected '
     '--ros2-control FILE too'),
    (['tune', '--ros2-control', '{tmp}/no/jtc.yaml'],
     'argument --ros2-control: no directory {tmp}/no; expected a file in an existing, '
     'writable directory'),
    (['tune', '--ros2-control', '{tmp}'],
     'argument --ros2-control: {tmp} is a directory; expected a file'),
    (['rollout', '--gains-file', '{tmp}/pid.yaml', '--ki', '1,2'],
     'argument --ki: not allowed with {tmp}/pid.yaml, whose gains have i; expected the '
     'integral gains of one source'),
    (['rollout', '--gains-file', '{tmp}/pid.yaml', '--kp', '1,2', '--kd', '1,2'],
     'argument --gains-file: not allowed with --gains/--kp/--kd; expected one source'),
    (['rollout', '--robot', 'ur5e', '--gains-file', '{tmp}/pid.yaml'],
     'argument --gains-file: {tmp}/pid.yaml has no gains for shoulder_pan_joint'),
    # control_toolbox's i_clamp_min <= 0 <= i_clamp_max (issue 27).
    (['tune', '--controller', 'pid', '--ki', '1,1', '--i-clamp-min=0.5,-1', '--ros2-control',
      '{tmp}/jtc.yaml'],
     'argument --i-clamp-min: the clamp of joint1 must be <= 0 (control_toolbox requires '
     'i_clamp_min <= 0 <= i_clamp_max), got 0.5'),
    (['rollout', '--ki', '1,1', '--i-clamp-max=1,-1'],
     'argument --i-clamp-max: the clamp of joint2 must be >= 0 (control_toolbox requires '
     'i_clamp_min <= 0 <= i_clamp_max), got -1.0'),
    (['compare', '--controller', 'pid', '--ki', '1,1', '--i-clamp-min=-1,0.25'],
     'argument --i-clamp-min: the clamp of joint2 must be <= 0 (control_toolbox requires'),
    (['rollout', '--gains-file', '{tmp}/bad_u.yaml'],
     'argument --gains-file: {tmp}/bad_u.yaml: gains.joint1.u_clamp_max must be >= 150 (the '
     "joint's torque limit in N m: the plant saturates there, a narrower output clamp is not "
     'modelled), got 100.0; expected a gains parameter file or tune JSON'),
    (['rollout', '--gains-file', '{tmp}/bad_i.yaml'],
     'argument --gains-file: {tmp}/bad_i.yaml: gains.joint2.i_clamp_min must be <= 0 '
     '(control_toolbox requires i_clamp_min <= 0 <= i_clamp_max), got 0.5; expected'),
])
def test_bad_values_are_one_line_and_exit_2(argv, message, tmp_path, capsys):
    text = write_jtc(tmp_path / 'pid.yaml', PID, JOINT_NAMES, LIMITS)
    (tmp_path / 'bad_u.yaml').write_text(text.replace('u_clamp_max: 150.0', 'u_clamp_max: 100.0'))
    (tmp_path / 'bad_i.yaml').write_text(text.replace('i_clamp_min: -1.5', 'i_clamp_min: 0.5'))
    argv = [a.format(tmp=tmp_path) for a in argv]
    status, out, err = run_cli(argv, capsys)
    assert status == 2 and out == ''
    assert err.count('\n') == 1
    assert err.startswith(f'mjopd {argv[0]}: error: {message.format(tmp=tmp_path)}'), err
    assert not (tmp_path / 'jtc.yaml').exists()
