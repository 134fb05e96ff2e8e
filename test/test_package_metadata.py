"""package.xml, setup.py and mjopd_ros.__version__ agree; package.xml names real rosdep keys."""

import pathlib
import re
import subprocess
import sys
import xml.etree.ElementTree as ElementTree

import mjopd_ros
import pytest

ROOT = pathlib.Path(__file__).resolve().parent.parent

# rosdep keys this package may depend on at run time: ROS 2 Jazzy packages and
# rosdep system keys (python3-rosbags has no key in some distros: see README).
KNOWN_EXEC_KEYS = {
    'rclpy', 'rcl_interfaces', 'builtin_interfaces', 'std_msgs', 'std_srvs', 'sensor_msgs',
    'trajectory_msgs', 'rosgraph_msgs', 'diagnostic_msgs', 'launch', 'launch_ros',
    'python3-numpy', 'python3-scipy', 'python3-yaml', 'python3-matplotlib', 'python3-numba',
    'python3-rosbags',
}
KNOWN_TEST_KEYS = {'ament_flake8', 'ament_pep257', 'python3-pytest', 'python3-hypothesis'}
ROSDEP_KEY = re.compile(r'^(?:[a-z][a-z0-9_]*|python3-[a-z0-9][a-z0-9-]*)$')


@pytest.fixture(scope='module')
def manifest():
    return ElementTree.parse(ROOT / 'package.xml').getroot()


def _keys(manifest, tag):
    return [element.text.strip() for element in manifest.findall(tag)]


def test_manifest_basics(manifest):
    assert manifest.get('format') == '3'
    assert manifest.findtext('name') == 'mjopd_ros'
    assert manifest.findtext('license') == 'Apache-2.0'
    assert manifest.findtext('export/build_type') == 'ament_python'
    assert manifest.find('maintainer').get('email')


def test_versions_agree(manifest):
    setup_py = subprocess.run(
        [sys.executable, 'setup.py', '--version'], cwd=ROOT, capture_output=True, text=True,
        check=True)
    setup_version = setup_py.stdout.strip().splitlines()[-1]
    assert (manifest.findtext('version'), setup_version) == (mjopd_ros.__version__,) * 2


@pytest.mark.parametrize(('tag', 'known'), [
    ('exec_depend', KNOWN_EXEC_KEYS),
    ('test_depend', KNOWN_TEST_KEYS),
])
def test_dependency_keys_are_plausible(manifest, tag, known):
    keys = _keys(manifest, tag)
    assert keys, f'package.xml has no <{tag}>'
    assert len(keys) == len(set(keys)), f'duplicate <{tag}> in package.xml: {keys}'
    malformed = [key for key in keys if not ROSDEP_KEY.match(key)]
    assert not malformed, f'not shaped like rosdep keys: {malformed}'
    unknown = sorted(set(keys) - known)
    assert not unknown, (
        f'<{tag}> keys not in the reviewed list {sorted(known)}: {unknown} '
        '(check the key exists in rosdep for Jazzy, then add it here)')


def test_runtime_dependencies_complete(manifest):
    """Every message package and library the design names is declared."""
    missing = sorted(KNOWN_EXEC_KEYS - set(_keys(manifest, 'exec_depend')))
    assert not missing, f'package.xml lacks <exec_depend> for {missing}'
