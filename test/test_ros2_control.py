"""
The joint_trajectory_controller export: ``mjopd tune --ros2-control FILE``.

The file parsed back by rclpy and by our loader, the same rollout through
``--gains-file`` (``rollout`` and ``compare``, PD and PID), ``pd_controller
--params-file`` with the controller name remapped or matched by ``/**``, and
every bad value of the new flags one line and exit 2.
"""

import json

from mjopd_ros.core.robot import JOINT_NAMES
from mjopd_ros.params.gains import read_gains_by_joint
from mjopd_ros.params.ros2_control import check_controller_name, DEFAULT_CONTROLLER
from mjopd_ros.params.ros2_control import ExportError, jtc_yaml, KEYS, write_jtc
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
def test_the_file_is_section_9s_with_explicit_clamps():
    text = jtc_yaml(PD, JOINT_NAMES, LIMITS, robot='paper_2dof')
    data = yaml.safe_load(text)
    assert list(data) == [DEFAULT_CONTROLLER]
    params = data[DEFAULT_CONTROLLER]['ros__parameters']
    assert params['joints'] == ['joint1', 'joint2']
    assert params['command_interfaces'] == ['effort']
    assert params['state_interfaces'] == ['position', 'velocity']
    assert params['gains'] == {
        'joint1': {'p': 5611.43, 'i': 0.0, 'd': 969.85, 'i_clamp_max': 150.0,
                   'i_clamp_min': -150.0, 'ff_velocity_scale': 0.0},
        'joint2': {'p': 1495.46, 'i': 0.0, 'd': 424.93, 'i_clamp_max': 15.0,
                   'i_clamp_min': -15.0, 'ff_velocity_scale': 0.0}}
    assert all(list(g) == list(KEYS) for g in params['gains'].values())
    # The comment says where a PD file's clamps come from.
    assert "i = 0 and the clamps are the joint's torque limit, +-150, +-15 N m" in text


def test_pid_gains_keep_their_clamps_and_a_joint_without_gains_is_refused():
    params = yaml.safe_load(jtc_yaml(PID, JOINT_NAMES, LIMITS, 'arm_controller'))
    gains = params['arm_controller']['ros__parameters']['gains']
    assert gains['joint1'] == dict(PID['joint1'], ff_velocity_scale=0.0)
    assert gains['joint2']['i_clamp_min'] == -1.5
    with pytest.raises(ExportError, match='no gains for joint2'):
        jtc_yaml({'joint1': PD['joint1']}, JOINT_NAMES, LIMITS)
    with pytest.raises(ExportError, match='joint1 p must be a finite number'):
        jtc_yaml({'joint1': {'p': float('nan'), 'd': 1.0}, 'joint2': PD['joint2']},
                 JOINT_NAMES, LIMITS)
    with pytest.raises(ExportError, match='i_clamp_min 2.0 is above i_clamp_max 1.0'):
        jtc_yaml({'joint1': dict(PID['joint1'], i_clamp_min=2.0, i_clamp_max=1.0),
                  'joint2': PD['joint2']}, JOINT_NAMES, LIMITS)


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
    write_jtc(path, gains, JOINT_NAMES, LIMITS)
    values, types = _rcl_values(path)
    assert values['joints'] == ['joint1', 'joint2']
    assert values['command_interfaces'] == ['effort']
    assert values['state_interfaces'] == ['position', 'velocity']
    for joint in JOINT_NAMES:
        for key in KEYS:
            # Every gain is a double (type 3): JTC's generated parameters refuse an integer.
            assert types[f'gains.{joint}.{key}'] == 3
        expected = yaml.safe_load(jtc_yaml(gains, JOINT_NAMES, LIMITS))
        expected = expected[DEFAULT_CONTROLLER]['ros__parameters']['gains'][joint]
        assert {k: values[f'gains.{joint}.{k}'] for k in KEYS} == expected
    ours = read_gains_by_joint(path)
    assert ours == {j: {k: v for k, v in expected_joint.items() if k != 'ff_velocity_scale'}
                    for j, expected_joint in yaml.safe_load(jtc_yaml(
                        gains, JOINT_NAMES, LIMITS))[DEFAULT_CONTROLLER]['ros__parameters'][
                        'gains'].items()}


# -- the same rollout through --gains-file -----------------------------------------------------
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


# -- pd_controller --params-file ---------------------------------------------------------------
def _pd_controller_gains(path, *ros_args):
    """Start pd_controller with ``--params-file path``; return its gains or the error text."""
    import rclpy
    from rclpy.signals import SignalHandlerOptions
    from mjopd_ros.nodes.pd_controller import PdController

    context = rclpy.Context()
    rclpy.init(args=['pd_controller', '--ros-args', '--params-file', str(path), *ros_args],
               context=context, signal_handler_options=SignalHandlerOptions.NO)
    try:
        node = PdController(context=context)
        gains = {j: {kind: node.gains[kind][n] for kind in node.gains}
                 for n, j in enumerate(node.joints)}
        node.destroy_node()
        return gains
    except Exception as error:  # noqa: B902 - the node's ParameterError
        return str(error)
    finally:
        rclpy.try_shutdown(context=context)


def _expected(gains):
    return {j: {k: v for k, v in g.items() if k != 'ff_velocity_scale'}
            for j, g in yaml.safe_load(jtc_yaml(gains, JOINT_NAMES, LIMITS))[
                DEFAULT_CONTROLLER]['ros__parameters']['gains'].items()}


def _only_gains(path, out, all_nodes=False):
    """Write the export without the keys pd_controller does not declare (what it takes)."""
    data = yaml.safe_load(path.read_text())
    params = data[DEFAULT_CONTROLLER]['ros__parameters']
    del params['command_interfaces'], params['state_interfaces']
    for g in params['gains'].values():
        del g['ff_velocity_scale']
    out.write_text(yaml.safe_dump({'/**' if all_nodes else DEFAULT_CONTROLLER: data[
        DEFAULT_CONTROLLER]}))
    return out


@pytest.mark.ros
@pytest.mark.parametrize('how', ['remap', 'wildcard'])
def test_pd_controller_takes_the_exported_gains(tmp_path, how):
    """
    Check what pd_controller takes of the export today: p, i, d and both clamps.

    Without the file's other keys the gains load under the controller's name
    (``__node:=`` remap) and under ``/**``; the next test loads the whole file.
    """
    path = tmp_path / 'jtc.yaml'
    write_jtc(path, PID, JOINT_NAMES, LIMITS)
    gains_only = _only_gains(path, tmp_path / 'gains.yaml', all_nodes=how == 'wildcard')
    remap = ['-r', f'__node:={DEFAULT_CONTROLLER}'] if how == 'remap' else []
    assert _pd_controller_gains(gains_only, *remap) == _expected(PID)


@pytest.mark.ros
@pytest.mark.parametrize('how', ['remap', 'wildcard'])
def test_pd_controller_takes_the_whole_export(tmp_path, how):
    path = tmp_path / 'jtc.yaml'
    write_jtc(path, PID, JOINT_NAMES, LIMITS)
    if how == 'wildcard':
        path.write_text(path.read_text().replace(f'\n{DEFAULT_CONTROLLER}:', '\n/**:'))
    remap = ['-r', f'__node:={DEFAULT_CONTROLLER}'] if how == 'remap' else []
    assert _pd_controller_gains(path, *remap) == _expected(PID)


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
])
def test_bad_values_are_one_line_and_exit_2(argv, message, tmp_path, capsys):
    write_jtc(tmp_path / 'pid.yaml', PID, JOINT_NAMES, LIMITS)
    argv = [a.format(tmp=tmp_path) for a in argv]
    status, out, err = run_cli(argv, capsys)
    assert status == 2 and out == ''
    assert err.count('\n') == 1
    assert err.startswith(f'mjopd {argv[0]}: error: {message.format(tmp=tmp_path)}'), err
    assert not (tmp_path / 'jtc.yaml').exists()


@pytest.mark.ros
@pytest.mark.parametrize('key, value, message', [
    ('command_interfaces', ['position'], 'command_interfaces must be [effort]: pd_controller '
     "commands effort only, got ['position']"),
    ('state_interfaces', ['position'], 'state_interfaces must include position and velocity'),
    ('ff_velocity_scale', 0.5, 'gains.joint1.ff_velocity_scale must be 0.0: pd_controller '
     'applies no velocity feed-forward (only 0.0 is supported), got 0.5'),
])
def test_pd_controller_refuses_what_it_does_not_run(tmp_path, key, value, message):
    """An effort-only controller without feed-forward: other values are one clear line."""
    path = tmp_path / 'jtc.yaml'
    write_jtc(path, PID, JOINT_NAMES, LIMITS)
    data = yaml.safe_load(path.read_text())
    params = data[DEFAULT_CONTROLLER]['ros__parameters']
    if key == 'ff_velocity_scale':
        params['gains']['joint1'][key] = value
    else:
        params[key] = value
    path.write_text(yaml.safe_dump(data))
    error = _pd_controller_gains(path, '-r', f'__node:={DEFAULT_CONTROLLER}')
    assert isinstance(error, str) and message in error and '\n' not in error
