"""launch/sim.launch.py builds (needs launch_ros, which a pip-only venv lacks)."""

import importlib.util
import pathlib

import pytest

LAUNCH_FILE = pathlib.Path(__file__).resolve().parent.parent / 'launch' / 'sim.launch.py'


def _load():
    pytest.importorskip('launch', reason='launch is not installed (no full ROS 2 install)')
    pytest.importorskip('launch_ros', reason='launch_ros is not installed (no full ROS 2 '
                                             'install); `mjopd sim` covers the bring-up')
    spec = importlib.util.spec_from_file_location('sim_launch', LAUNCH_FILE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_launch_file_exists():
    assert LAUNCH_FILE.is_file()


def test_description_builds():
    module = _load()
    description = module.generate_launch_description()
    names = {getattr(entity, 'name', None) for entity in description.entities}
    assert {'workers', 'prefix', 'params_file', 'free_running'} <= names


@pytest.mark.parametrize('workers, count', [(1, 3), (3, 9)])
def test_worker_nodes(workers, count):
    module = _load()
    nodes = module.worker_nodes(workers, '', False)
    assert len(nodes) == count


def test_worker_nodes_under_a_prefix():
    module = _load()
    assert module.worker_namespaces(2, 'hostA') == ['/hostA/w0', '/hostA/w1']
    assert module.worker_namespaces(1, 'hostA') == ['/hostA']
    with pytest.raises(ValueError, match='not a valid ROS namespace'):
        module.worker_namespaces(1, 'a b')
    nodes = module.worker_nodes(2, '', False, 'hostA')
    assert len(nodes) == 6
