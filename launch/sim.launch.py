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


def worker_nodes(workers, params_file, free_running, prefix='', compose=False):
    """Return the launch_ros Node actions of ``workers`` worker graphs under ``prefix``."""
    namespaces = worker_namespaces(workers, prefix)
    actions = []
    for ns in namespaces:
        if compose:  # The worker sets use_sim_time and lockstep on the right nodes itself.
            actions.append(Node(
                package='mjopd_ros', executable='worker', namespace=ns or None,
                arguments=['--free-running'] if free_running else [],
                parameters=[params_file] if params_file else [],
                remappings=[('/clock', f'{ns}/clock')] if ns else [],
                output='screen'))
            continue
        for name in NODES:
            parameters = [params_file] if params_file else []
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
    return worker_nodes(workers, params_file, free_running, prefix, compose)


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
        OpaqueFunction(function=_expand),
    ])
