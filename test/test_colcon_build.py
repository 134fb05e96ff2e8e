"""`colcon build` of this package yields the install tree `ros2 run` / `ros2 launch` expect."""

import configparser
import os
import pathlib
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parent.parent
ENTRY_POINTS = {
    'mjopd': 'mjopd_ros.cli:main',
    'trajectory_publisher': 'mjopd_ros.nodes.trajectory_publisher:main',
    'pd_controller': 'mjopd_ros.nodes.pd_controller:main',
    'plant': 'mjopd_ros.nodes.plant:main',
    'worker': 'mjopd_ros.nodes.worker:main',
    'tuner': 'mjopd_ros.nodes.tuner:main',
    'evaluator': 'mjopd_ros.nodes.evaluator:main',
    'bag_replay': 'mjopd_ros.nodes.bag_replay:main',
}
SITE_PACKAGES = f'lib/python{sys.version_info[0]}.{sys.version_info[1]}/site-packages'
# Folders a developer may already have in the repo (e.g. from an earlier in-tree build).
PREEXISTING = {name for name in ('build', 'install', 'log') if (ROOT / name).exists()}


@pytest.fixture(scope='module')
def install_prefix(tmp_path_factory):
    """Build into a temporary workspace (nothing is written into the repo) and return it."""
    workspace = tmp_path_factory.mktemp('colcon_ws')
    env = dict(os.environ)
    env['PATH'] = os.pathsep.join([os.path.dirname(sys.executable), env.get('PATH', '')])
    env['COLCON_HOME'] = str(workspace / 'colcon_home')  # Ignore the user's colcon defaults.
    env.pop('COLCON_DEFAULTS_FILE', None)
    command = [
        sys.executable, '-m', 'colcon', '--log-base', str(workspace / 'log'), 'build',
        '--base-paths', str(ROOT),
        '--build-base', str(workspace / 'build'),
        '--install-base', str(workspace / 'install'),
        '--event-handlers', 'console_direct-',
    ]
    result = subprocess.run(
        command, cwd=workspace, env=env, stdin=subprocess.DEVNULL, capture_output=True,
        text=True, timeout=300)
    assert result.returncode == 0, (
        f'colcon build exited {result.returncode}\n'
        f'stdout:\n{result.stdout}\nstderr:\n{result.stderr}')
    assert 'Summary: 1 package finished' in result.stdout, result.stdout
    return workspace / 'install' / 'mjopd_ros'


@pytest.mark.parametrize('relative_path', [
    'share/ament_index/resource_index/packages/mjopd_ros',
    'share/mjopd_ros/package.xml',
    'share/mjopd_ros/layouts/foxglove.json',
    'share/mjopd_ros/layouts/plotjuggler.xml',
] + [f'lib/mjopd_ros/{script}' for script in sorted(ENTRY_POINTS)])
def test_install_tree_has(install_prefix, relative_path):
    path = install_prefix / relative_path
    assert path.is_file(), f'{path} missing; installed: {sorted(_tree(install_prefix))}'


@pytest.mark.parametrize('script', sorted(ENTRY_POINTS))
def test_console_script_is_executable(install_prefix, script):
    path = install_prefix / 'lib' / 'mjopd_ros' / script
    assert os.access(path, os.X_OK), f'{path} is not executable'
    assert path.read_text().startswith('#!'), f'{path} has no shebang'


def test_entry_points_installed(install_prefix):
    (egg_info,) = (install_prefix / SITE_PACKAGES).glob('mjopd_ros-*.egg-info')
    entry_points = configparser.ConfigParser()
    entry_points.read(egg_info / 'entry_points.txt')
    assert dict(entry_points['console_scripts']) == ENTRY_POINTS


def test_installed_package_imports(install_prefix):
    site_packages = install_prefix / SITE_PACKAGES
    env = dict(os.environ, PYTHONPATH=str(site_packages))
    result = subprocess.run(
        [sys.executable, '-c', 'import mjopd_ros; print(mjopd_ros.__file__)'],
        cwd=install_prefix, env=env, capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    assert pathlib.Path(result.stdout.strip()).is_relative_to(site_packages), result.stdout


def test_source_tree_untouched(install_prefix):
    created = [name for name in ('build', 'install', 'log')
               if (ROOT / name).exists() and name not in PREEXISTING]
    assert not created, f'colcon build wrote {created} into {ROOT}'


def _tree(prefix):
    return (str(p.relative_to(prefix)) for p in prefix.rglob('*') if p.is_file())
