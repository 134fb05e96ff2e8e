"""
Launch the worker graphs and the tuner: ``ros2 launch mjopd_ros tune.launch.py``.

The workers are those of ``sim.launch.py`` (default 2: /w0 and /w1); the
tuner reads ``tuner_params_file`` (default the installed
``share/mjopd_ros/config/tuner.yaml``) and its ``workers`` parameter is set
to the namespaces started here, so the two always agree. Arguments:
``workers``, ``params_file`` (the worker nodes), ``free_running``,
``tuner_params_file``.

It behaves as ``mjopd tune --backend graph``: when the tuner exits, the launch
shuts down (every worker is stopped) and ``ros2 launch`` exits with status 0
if the tuner succeeded, else non-zero. The tuner's ``workers`` list goes in a
parameters file of plain YAML written here: a ``parameters=[{...}]`` dict
would be written by launch_ros with ``yaml.dump``, a list as
``!!python/tuple``.
"""

import importlib.util
import os
import tempfile

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.actions import EmitEvent
from launch.actions import OpaqueFunction
from launch.actions import RegisterEventHandler
from launch.event_handlers import OnProcessExit
from launch.events import Shutdown
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node
import yaml


def _sim_launch():
    """Return sim.launch.py (beside this file) as a module."""
    path = os.path.join(os.path.dirname(os.path.abspath(__file__)), 'sim.launch.py')
    spec = importlib.util.spec_from_file_location('mjopd_sim_launch', path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


SIM = _sim_launch()


def default_params(name):
    """Return share/mjopd_ros/config/``name`` of the install (else the source tree), or ''."""
    try:
        from ament_index_python.packages import get_package_share_directory
        path = os.path.join(get_package_share_directory('mjopd_ros'), 'config', name)
        if os.path.isfile(path):
            return path
    except Exception:  # noqa: B902 - no ament index or package not installed
        pass
    try:
        from mjopd_ros.graph.bringup import default_params_file
        return default_params_file(name) or ''
    except ImportError:
        return ''


def workers_params_text(workers):
    """Return a parameters file (plain YAML) setting the tuner's ``workers`` to the graphs."""
    namespaces = [ns or '/' for ns in SIM.worker_namespaces(workers)]
    return yaml.safe_dump({'/**': {'ros__parameters': {'workers': namespaces}}},
                          default_flow_style=False)


def workers_params_file(workers, directory=None):
    """Write :func:`workers_params_text` to a new file (as launch_ros writes its own); its path."""
    with tempfile.NamedTemporaryFile('w', prefix='mjopd_tuner_workers_', suffix='.yaml',
                                     dir=directory, delete=False) as handle:
        handle.write(workers_params_text(workers))
    return handle.name


def tuner_node(workers, tuner_params_file, directory=None, robot=None):
    """
    Return the tuner's Node action, its ``workers`` set to those of ``workers`` graphs.

    ``robot`` holds the tuner's ``robot`` / ``urdf`` parameters ('' values left out). A
    robot other than the paper arm searches the ZN intervals of our own ZN experiment,
    as ``mjopd tune --robot NAME`` does (the paper's box and ZN gains are its arm's).
    """
    parameters = [tuner_params_file] if tuner_params_file else []
    parameters.append(workers_params_file(workers, directory))
    robot = {name: value for name, value in (robot or {}).items() if value}
    if robot:
        parameters.append(robot)
        if robot.get('urdf') or robot.get('robot', 'paper_2dof') != 'paper_2dof':
            parameters.append({'bounds': 'zn', 'zn_source': 'ours'})
    return Node(package='mjopd_ros', executable='tuner', name='tuner',
                parameters=parameters, output='screen')


def on_tuner_exit(event, context):
    """
    End the launch when the tuner exits; fail it when the tuner failed.

    Returns
    -------
    list
        A Shutdown event after a tuner that exited with status 0.

    Raises
    ------
    RuntimeError
        After any other status: launch then shuts down and ``ros2 launch``
        exits with status 1.

    """
    if event.returncode == 0:
        return [EmitEvent(event=Shutdown(reason='the tuner finished'))]
    raise RuntimeError(f'the tuner exited with status {event.returncode}')


def tuner_actions(workers, tuner_params_file, robot=None):
    """Return the tuner's Node and the handler that ends the launch when it exits."""
    tuner = tuner_node(workers, tuner_params_file, robot=robot)
    return [tuner, RegisterEventHandler(OnProcessExit(target_action=tuner,
                                                      on_exit=on_tuner_exit))]


def _expand(context):
    workers = int(LaunchConfiguration('workers').perform(context))
    params_file = LaunchConfiguration('params_file').perform(context)
    free_running = LaunchConfiguration('free_running').perform(context).lower() in (
        'true', '1', 'yes')
    tuner_params_file = LaunchConfiguration('tuner_params_file').perform(context)
    compose = LaunchConfiguration('compose').perform(context).lower() in ('true', '1', 'yes')
    params_file, extra = SIM.robot_files(context, params_file)
    tuner = {name: LaunchConfiguration(name).perform(context) for name in ('robot', 'urdf')}
    return (SIM.worker_nodes(workers, params_file, free_running, '', compose, extra)
            + tuner_actions(workers, tuner_params_file, tuner))


def generate_launch_description():
    """Return the launch description (the sim.launch.py arguments and tuner_params_file)."""
    return LaunchDescription([
        DeclareLaunchArgument('workers', default_value=str(SIM.DEFAULT_WORKERS),
                              description='number of worker graphs (default 2: /w0, /w1)'),
        DeclareLaunchArgument('params_file', default_value=default_params('sim.yaml'),
                              description='ROS 2 parameters file for every worker node'),
        DeclareLaunchArgument('free_running', default_value='false',
                              description='plant on a wall timer instead of lock-step'),
        DeclareLaunchArgument('compose', default_value='true',
                              description="each worker's three nodes in one process (true) "
                                          'or one process per node (false)'),
        DeclareLaunchArgument('tuner_params_file', default_value=default_params('tuner.yaml'),
                              description='parameters file of the tuner (its workers are '
                                          'set to the graphs started here)'),
        *SIM.robot_arguments(),
        OpaqueFunction(function=_expand),
    ])
