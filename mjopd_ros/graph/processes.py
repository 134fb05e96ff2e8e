"""
The processes of a worker graph: their command lines, environment and discovery.

:func:`node_command` is the argv of one node (``python -m mjopd_ros.nodes.<node>
--ros-args ...``) or of a whole worker in one process (``mjopd_ros.nodes.worker``);
:func:`node_processes` finds the running ones (Linux /proc). Used by
:mod:`mjopd_ros.graph.bringup`, the launch-free tests and the benches.
"""

import os
import pathlib
import signal
import sys

from mjopd_ros.interface import names

PACKAGE_ROOT = pathlib.Path(__file__).resolve().parents[2]
"""The directory holding the mjopd_ros package (a source checkout or site-packages)."""


NODE_MODULE_MARK = 'mjopd_ros.nodes.'
"""Part of the command line of every node process (``python -m mjopd_ros.nodes.<node>``)."""


def node_processes(root=None):
    """
    Return {pid: command line} of the running node processes descended from ``root``.

    ``root`` defaults to this process. Zombies do not count. Reads /proc (Linux).
    """
    root = os.getpid() if root is None else root
    parents = {}
    for entry in os.listdir('/proc'):
        if not entry.isdigit():
            continue
        try:
            with open(f'/proc/{entry}/stat') as handle:
                text = handle.read()
        except OSError:  # The process ended while we looked.
            continue
        # "pid (comm) state ppid ...": comm may itself hold spaces and parentheses.
        state, ppid = text[text.rindex(')') + 2:].split()[:2]
        if state != 'Z':
            parents[int(entry)] = int(ppid)
    found = {}
    for pid in parents:
        ancestor = parents.get(pid)
        while ancestor is not None and ancestor not in (root, 0, 1):
            ancestor = parents.get(ancestor)
        if ancestor != root:
            continue
        try:
            with open(f'/proc/{pid}/cmdline', 'rb') as handle:
                cmdline = handle.read().replace(b'\0', b' ').decode(errors='replace')
        except OSError:
            continue
        if NODE_MODULE_MARK in cmdline:
            found[pid] = cmdline
    return found


def worker_namespaces(workers, prefix=''):
    """Return the namespaces of N workers: '' or '/w0'..; '/hostA' or '/hostA/w0'.. (prefix)."""
    if workers < 1:
        raise ValueError(f'workers must be >= 1, got {workers}')
    base = names.check_namespace(prefix)
    return [base] if workers == 1 else [f'{base}/w{i}' for i in range(workers)]


def default_params_file(name='sim.yaml'):
    """Return share/mjopd_ros/config/``name`` of the install prefix, else the source's."""
    share = pathlib.Path('share') / 'mjopd_ros' / 'config' / name
    # <prefix>/lib/pythonX.Y/site-packages/mjopd_ros/graph/processes.py
    here = pathlib.Path(__file__).resolve()
    candidates = [here.parents[5] / share] if len(here.parents) > 5 else []
    try:
        from ament_index_python.packages import get_package_share_directory
        candidates.append(pathlib.Path(get_package_share_directory('mjopd_ros'))
                          / 'config' / name)
    except Exception:  # noqa: B902 - no ament index (plain venv) or package not installed
        pass
    candidates += [PACKAGE_ROOT / 'config' / name, pathlib.Path(sys.prefix) / share]
    for candidate in candidates:
        if candidate.is_file():
            return str(candidate)
    return None


def robot_params_text(parameters):
    """
    Return a ROS 2 parameters file (text) setting ``parameters`` on every node (``/**``).

    ``sensing.*`` go to the plants only (``/**/plant``).

    Strings are written as JSON strings, which are YAML double-quoted scalars (a
    whole URDF in ``robot_description`` included); numbers and bools as they are.
    """
    import json

    lines = []
    shared = {k: v for k, v in parameters.items() if not k.startswith('sensing.')}
    plant = {k: v for k, v in parameters.items() if k.startswith('sensing.')}
    for node, values in (('/**', shared), (f'/**/{names.PLANT}', plant)):
        if values:
            lines += [f'{node}:', '  ros__parameters:']
            lines += [f'    {name}: {json.dumps(value)}' for name, value in values.items()]
    return '\n'.join(lines) + '\n'


def node_command(node, namespace, *, params_file=None, free_running=False, python=None,
                 extra_params_files=()):
    """
    Return the argv that starts one node of a worker, or the whole worker in one process.

    Parameters
    ----------
    node : str
        One of :data:`~mjopd_ros.interface.names.WORKER_NODES`, or
        :data:`~mjopd_ros.interface.names.WORKER` for the three in one process
        (:mod:`mjopd_ros.nodes.worker`).
    namespace : str
        '' (root namespace, clock on /clock) or '/wI', '/hostA/wI' (<namespace>/clock).
    params_file : str, optional
        A ROS 2 parameters file passed with ``--params-file``.
    free_running : bool
        Pass ``lockstep:=false`` to the plant and the trajectory publisher.
    python : str, optional
        The interpreter (``sys.executable`` by default).
    extra_params_files : sequence of str
        More parameters files, after ``params_file`` (the robot's, :func:`robot_params_text`).

    """
    argv = [python or sys.executable, '-m', f'mjopd_ros.nodes.{node}']
    if node == names.WORKER and free_running:
        argv.append('--free-running')
    argv.append('--ros-args')
    if namespace:
        argv += ['-r', f'__ns:={namespace}', '-r', f'/clock:={namespace}/clock']
    if params_file:
        argv += ['--params-file', str(params_file)]
    for extra in extra_params_files:
        argv += ['--params-file', str(extra)]
    if node in names.SIM_TIME_NODES:
        argv += ['-p', 'use_sim_time:=true']
    if free_running and node in names.FREE_RUNNING_NODES:
        argv += ['-p', 'lockstep:=false']
    return argv


def child_environment(env=None):
    """Return ``env`` (default os.environ) with the package's root first on PYTHONPATH."""
    env = dict(os.environ if env is None else env)
    paths = [p for p in env.get('PYTHONPATH', '').split(os.pathsep) if p]
    root = str(PACKAGE_ROOT)
    if root not in paths:
        paths.insert(0, root)
    env['PYTHONPATH'] = os.pathsep.join(paths)
    env.setdefault('PYTHONUNBUFFERED', '1')
    return env


def describe_status(code):
    """Return an exit status as text: ``1``, or ``-9 (SIGKILL)`` for a signal."""
    if code is not None and code < 0:
        try:
            return f'{code} ({signal.Signals(-code).name})'
        except ValueError:
            pass
    return f'{code}'
