"""
pd_controller reads the joint_trajectory_controller export as it is (issue 27).

``--params-file`` with the controller name remapped or matched by ``/**``; the
JTC's ``type``, the deprecated ``i_clamp`` (plus and minus it the clamps a file does not
give, as from joint_trajectory_controller 4.33.1 on) and the output clamps (never
inside the torque limit); what it does not run refused in one line at start, and
clamps control_toolbox refuses refused by the set-parameters callback with a reason.
"""

from mjopd_ros.core.paper import JOINT_NAMES
from mjopd_ros.params.ros2_control import DEFAULT_CONTROLLER, jtc_yaml, write_jtc
import pytest
import yaml

PID = {'joint1': {'p': 5611.43, 'd': 969.85, 'i': 1000.0, 'i_clamp_max': 5.0,
                  'i_clamp_min': -4.0},
       'joint2': {'p': 1495.46, 'd': 424.93, 'i': 250.5, 'i_clamp_max': 1.0,
                  'i_clamp_min': -1.5}}
LIMITS = (150.0, 15.0)


# -- pd_controller --params-file ---------------------------------------------------------------
def _pd_controller_gains(path, *ros_args, changes=()):
    """
    Start pd_controller with ``--params-file path``; return its gains or the error text.

    ``changes``: lists of ``(name, value)`` set one list at a time after the start; then
    ``(gains, [(successful, reason) of each list])`` is returned.
    """
    import rclpy
    from rclpy.parameter import Parameter
    from rclpy.signals import SignalHandlerOptions
    from mjopd_ros.nodes.pd_controller import PdController

    context = rclpy.Context()
    rclpy.init(args=['pd_controller', '--ros-args', '--params-file', str(path), *ros_args],
               context=context, signal_handler_options=SignalHandlerOptions.NO)
    try:
        node = PdController(context=context)
        results = [node.set_parameters_atomically([Parameter(n, value=v) for n, v in change])
                   for change in changes]
        gains = {j: {kind: node.gains[kind][n] for kind in node.gains}
                 for n, j in enumerate(node.joints)}
        node.destroy_node()
        if changes:
            return gains, [(r.successful, r.reason) for r in results]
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
    del params['command_interfaces'], params['state_interfaces'], params['type']
    for g in params['gains'].values():
        del g['ff_velocity_scale']
    out.write_text(yaml.safe_dump({'/**' if all_nodes else DEFAULT_CONTROLLER: data[
        DEFAULT_CONTROLLER]}))
    return out


@pytest.mark.ros
@pytest.mark.parametrize('how', ['remap', 'wildcard'])
def test_pd_controller_takes_the_exported_gains(tmp_path, how):
    """
    Check what pd_controller takes of the export without its other keys: the gains.

    They load under the controller's name (``__node:=`` remap) and under ``/**``; the
    next test loads the whole file.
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


@pytest.mark.ros
@pytest.mark.parametrize('key, value, message', [
    ('command_interfaces', ['position'], 'command_interfaces must be [effort]: pd_controller '
     "commands effort only, got ['position']"),
    ('state_interfaces', ['position'], 'state_interfaces must include position and velocity'),
    ('ff_velocity_scale', 0.5, 'gains.joint1.ff_velocity_scale must be 0.0: pd_controller '
     'applies no velocity feed-forward (only 0.0 is supported), got 0.5'),
    ('type', 'effort_controllers/JointGroupEffortController', 'type must be '
     'joint_trajectory_controller/JointTrajectoryController: pd_controller runs that '
     "controller's effort law, got 'effort_controllers/JointGroupEffortController'"),
    ('i_clamp_min', 0.5, 'gains.joint1.i_clamp_min must be <= 0 (control_toolbox requires '
     'i_clamp_min <= 0 <= i_clamp_max), got 0.5'),
    ('i_clamp_max', -0.5, 'gains.joint1.i_clamp_max must be >= 0 (control_toolbox requires'),
    ('i_clamp', -1.0, 'gains.joint1.i_clamp must be >= 0 (control_toolbox requires'),
    ('u_clamp_max', 100.0, "gains.joint1.u_clamp_max must be >= 150 (the joint's torque "
     'limit in N m: the plant saturates there, a narrower output clamp is not modelled), '
     'got 100.0'),
    ('u_clamp_min', -149.5, 'gains.joint1.u_clamp_min must be <= -150 (the joint'),
])
def test_pd_controller_refuses_what_it_does_not_run(tmp_path, key, value, message):
    """The JTC's effort PID without feed-forward: other values are one clear line."""
    path = tmp_path / 'jtc.yaml'
    write_jtc(path, PID, JOINT_NAMES, LIMITS)
    data = yaml.safe_load(path.read_text())
    params = data[DEFAULT_CONTROLLER]['ros__parameters']
    if key in PID['joint1'] or key in ('ff_velocity_scale', 'i_clamp', 'u_clamp_max',
                                       'u_clamp_min'):
        params['gains']['joint1'][key] = value
    else:
        params[key] = value
    path.write_text(yaml.safe_dump(data))
    error = _pd_controller_gains(path, '-r', f'__node:={DEFAULT_CONTROLLER}')
    assert isinstance(error, str) and message in error and '\n' not in error


@pytest.mark.ros
def test_pd_controller_applies_i_clamp_where_the_file_gives_no_clamp(tmp_path):
    """joint_trajectory_controller >= 4.33.1: a given side wins, else +-i_clamp."""
    path = tmp_path / 'legacy.yaml'
    path.write_text(f'{DEFAULT_CONTROLLER}:\n  ros__parameters:\n    gains:\n'
                    '      joint1: {p: 100.0, d: 10.0, i: 5.0, i_clamp: 2.0}\n'
                    '      joint2: {p: 50.0, d: 5.0, i: 1.0, i_clamp: 2.0, i_clamp_min: -0.5,'
                    ' u_clamp_max: .inf, u_clamp_min: -.inf}\n')
    gains = _pd_controller_gains(path, '-r', f'__node:={DEFAULT_CONTROLLER}')
    assert gains == {
        'joint1': {'p': 100.0, 'd': 10.0, 'i': 5.0, 'i_clamp': 2.0, 'i_clamp_max': 2.0,
                   'i_clamp_min': -2.0, 'u_clamp_max': float('inf'),
                   'u_clamp_min': -float('inf')},
        'joint2': {'p': 50.0, 'd': 5.0, 'i': 1.0, 'i_clamp': 2.0, 'i_clamp_max': 2.0,
                   'i_clamp_min': -0.5, 'u_clamp_max': float('inf'),
                   'u_clamp_min': -float('inf')}}


@pytest.mark.ros
def test_the_callback_refuses_clamps_control_toolbox_refuses(tmp_path):
    """At run time: the reason names the parameter and the rule; a good set still applies."""
    path = tmp_path / 'jtc.yaml'
    write_jtc(path, PID, JOINT_NAMES, LIMITS)
    gains, results = _pd_controller_gains(
        path, '-r', f'__node:={DEFAULT_CONTROLLER}',
        changes=[[('gains.joint1.i_clamp_min', 0.25)], [('gains.joint2.i_clamp_max', -1)],
                 [('gains.joint1.u_clamp_max', 149.0)], [('gains.joint2.u_clamp_min', 0.0)],
                 [('gains.joint1.i_clamp', 3.0)],
                 [('gains.joint1.i_clamp_min', -2.0), ('gains.joint1.u_clamp_max', 1e9)]])
    assert results[:4] == [
        (False, 'gains.joint1.i_clamp_min must be <= 0 (control_toolbox requires i_clamp_min '
                '<= 0 <= i_clamp_max), got 0.25'),
        (False, 'gains.joint2.i_clamp_max must be >= 0 (control_toolbox requires i_clamp_min '
                '<= 0 <= i_clamp_max), got -1.0'),
        (False, "gains.joint1.u_clamp_max must be >= 150 (the joint's torque limit in N m: the "
                'plant saturates there, a narrower output clamp is not modelled), got 149.0'),
        (False, "gains.joint2.u_clamp_min must be <= -15 (the joint's torque limit in N m: the "
                'plant saturates there, a narrower output clamp is not modelled), got 0.0')]
    assert results[4][0] is False and 'read-only' in results[4][1]  # read at start only
    assert results[5] == (True, '')
    assert gains['joint1']['i_clamp_min'] == -2.0 and gains['joint1']['u_clamp_max'] == 1e9
    assert gains['joint2'] == _expected(PID)['joint2']
