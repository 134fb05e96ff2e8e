"""
Launch N worker graphs: ``ros2 launch mjopd_ros sim.launch.py [workers:=N]``.

The default is 2 workers, /w0 and /w1, each with its clock remapped to
/wI/clock: the workers ``config/tuner.yaml``, ``mjopd tune`` and ``mjopd demo``
expect, exactly as ``mjopd sim`` (mjopd_ros.graph.bringup) starts them. N > 2 workers
run under /w0 .. /w{N-1}; ``workers:=1`` runs one worker in the root namespace
with /clock. ``tune.launch.py`` brings up the workers and the tuner together.
``prefix:=hostA`` puts them under /hostA (one worker) or /hostA/w0 .. (N), as
``mjopd sim --prefix hostA``. ``compose:=true`` (the default, as ``mjopd sim``)
runs each worker's three nodes in one process (the ``worker`` executable);
``compose:=false`` runs one process per node. The launch runs until Ctrl-C,
as ``mjopd sim`` does; every parameter it passes is a file or a boolean, so
launch_ros never writes a list with a Python tag.
"""

import os
import re

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.actions import OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

NODES = ('plant', 'pd_controller', 'trajectory_publisher')
SIM_TIME_NODES = ('pd_controller', 'trajectory_publisher')
FREE_RUNNING_NODES = ('plant', 'trajectory_publisher')


DEFAULT_WORKERS = 2


NAMESPACE = re.compile(r'(/[A-Za-z_][A-Za-z0-9_]*)+')


def worker_namespaces(workers, prefix=''):
    """Return the worker namespaces as mjopd_ros.graph.bringup.worker_namespaces gives them."""
    if workers < 1:
        raise ValueError(f'workers must be >= 1, got {workers}')
    base = '/' + prefix.strip('/') if prefix.strip('/') else ''
    if base and ('//' in prefix or not NAMESPACE.fullmatch(base)):
        raise ValueError(f'prefix: {prefix!r} is not a valid ROS namespace')
    return [base] if workers == 1 else [f'{base}/w{i}' for i in range(workers)]


SENSING_ARGUMENTS = ('encoder_counts', 'position_noise', 'velocity_estimate',
                     'velocity_filter_hz', 'command_delay', 'torque_rate_limit', 'seed')
"""Launch arguments ``sensing.<name>`` of the plants (DESIGN.md section 7; '' = default)."""


def node_parameters_file(robot='', urdf='', sensing=None):
    """
    Return a parameters file (path) with the robot for every node and the plants' sensing.

    ``robot`` a shipped name, ``urdf`` a URDF file (its text becomes ``robot_description``);
    None when there is nothing to set. As ``mjopd sim --robot/--urdf`` writes it.
    """
    import pathlib
    import tempfile

    from mjopd_ros.graph.processes import robot_params_text

    parameters = {}
    if urdf:
        parameters.update(robot=pathlib.Path(urdf).stem,
                          robot_description=pathlib.Path(urdf).read_text())
    elif robot and robot != 'paper_2dof':
        parameters['robot'] = robot
    for name, value in (sensing or {}).items():
        if value != '':
            parameters[f'sensing.{name}'] = value
    if not parameters:
        return None
    handle, path = tempfile.mkstemp(prefix='mjopd-launch-', suffix='.yaml')
    with os.fdopen(handle, 'w') as f:
        f.write(robot_params_text(parameters))
    return path


def _typed(text):
    """Return a launch argument's text as an int, a float or the text itself."""
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text


def worker_nodes(workers, params_file, free_running, prefix='', compose=False, extra=None):
    """
    Return the launch_ros Node actions of ``workers`` worker graphs under ``prefix``.

    ``extra`` is a parameters file given after ``params_file`` (:func:`node_parameters_file`).
    """
    namespaces = worker_namespaces(workers, prefix)
    actions = []
    files = [f for f in (params_file, extra) if f]
    for ns in namespaces:
        if compose:  # The worker sets use_sim_time and lockstep on the right nodes itself.
            actions.append(Node(
                package='mjopd_ros', executable='worker', namespace=ns or None,
                arguments=['--free-running'] if free_running else [],
                parameters=list(files),
                remappings=[('/clock', f'{ns}/clock')] if ns else [],
                output='screen'))
            continue
        for name in NODES:
            parameters = list(files)
            overrides = {}
            if name in SIM_TIME_NODES:
                overrides['use_sim_time'] = True
            if free_running and name in FREE_RUNNING_NODES:
                overrides['lockstep'] = False
            if overrides:
                parameters.append(overrides)
            actions.append(Node(
                package='mjopd_ros', executable=name, name=name, namespace=ns or None,
                parameters=parameters,
                remappings=[('/clock', f'{ns}/clock')] if ns else [],
                output='screen'))
    return actions


def _expand(context):
    workers = int(LaunchConfiguration('workers').perform(context))
    params_file = LaunchConfiguration('params_file').perform(context)
    free_running = LaunchConfiguration('free_running').perform(context).lower() in (
        'true', '1', 'yes')
    prefix = LaunchConfiguration('prefix').perform(context)
    compose = LaunchConfiguration('compose').perform(context).lower() in ('true', '1', 'yes')
    params_file, extra = robot_files(context, params_file)
    return worker_nodes(workers, params_file, free_running, prefix, compose, extra)


def robot_files(context, params_file):
    """
    Return (params_file, extra file) of the robot:=, urdf:= and sensing.* arguments.

    config/sim.yaml is the paper arm's: with another robot the default is left out.
    """
    robot = LaunchConfiguration('robot').perform(context)
    urdf = LaunchConfiguration('urdf').perform(context)
    sensing = {name: _typed(LaunchConfiguration(f'sensing.{name}').perform(context))
               for name in SENSING_ARGUMENTS}
    if (urdf or robot not in ('', 'paper_2dof')) and params_file.endswith('sim.yaml'):
        params_file = ''
    return params_file, node_parameters_file(robot, urdf, sensing)


def robot_arguments():
    """Return the robot:=, urdf:= and sensing.<name>:= launch arguments."""
    return [DeclareLaunchArgument('robot', default_value='',
                                  description='a shipped robot: paper_2dof (default), ur5e, '
                                              'panda'),
            DeclareLaunchArgument('urdf', default_value='',
                                  description='instead of robot: a URDF file')] + [
        DeclareLaunchArgument(f'sensing.{name}', default_value='',
                              description=f"the plants' sensing.{name} (default off)")
        for name in SENSING_ARGUMENTS]


def generate_launch_description():
    """Return the launch description (workers, prefix, params_file, free_running arguments)."""
    try:
        default_params = os.path.join(get_package_share_directory('mjopd_ros'), 'config',
                                      'sim.yaml')
    except Exception:  # noqa: B902 - package not installed: no params file
        default_params = ''
    return LaunchDescription([
        DeclareLaunchArgument('workers', default_value=str(DEFAULT_WORKERS),
                              description='number of worker graphs (default 2: /w0, /w1; '
                                          '1: the root namespace)'),
        DeclareLaunchArgument('prefix', default_value='',
                              description='namespace of the workers: /NAME or /NAME/wI'),
        DeclareLaunchArgument('params_file', default_value=default_params,
                              description='ROS 2 parameters file for every node'),
        DeclareLaunchArgument('free_running', default_value='false',
                              description='plant on a wall timer instead of lock-step'),
        DeclareLaunchArgument('compose', default_value='true',
                              description="each worker's three nodes in one process (true) "
                                          'or one process per node (false)'),
        *robot_arguments(),
        OpaqueFunction(function=_expand),
    ])
