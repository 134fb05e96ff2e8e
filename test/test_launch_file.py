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


def test_composed_worker_nodes_are_one_worker_executable_each():
    module = _load()
    nodes = module.worker_nodes(2, 'sim.yaml', True, '', compose=True)
    assert [n.kwargs['executable'] for n in nodes] == ['worker', 'worker']
    assert [n.kwargs['namespace'] for n in nodes] == ['/w0', '/w1']
    assert all(n.kwargs['arguments'] == ['--free-running'] for n in nodes)
    assert all(n.kwargs['parameters'] == ['sim.yaml'] for n in nodes)
    assert 'name' not in nodes[0].kwargs  # One name would rename all three nodes.


# -- tune.launch.py, and both files against stand-ins of launch/launch_ros ------------------
TUNE_LAUNCH_FILE = LAUNCH_FILE.with_name('tune.launch.py')


class _Recorded:
    """Stand-in of a launch action: keeps its arguments."""

    def __init__(self, *args, **kwargs):
        self.args = args
        self.kwargs = kwargs
        self.name = args[0] if args and isinstance(args[0], str) else kwargs.get('name')
        self.entities = args[0] if args and isinstance(args[0], list) else []


def _load_with_stand_ins(monkeypatch, path):
    """Load a launch file with stand-in launch and launch_ros modules (a venv has neither)."""
    import sys
    import types

    modules = {}
    for name in ('launch', 'launch.actions', 'launch.substitutions', 'launch.event_handlers',
                 'launch.events', 'launch_ros', 'launch_ros.actions'):
        modules[name] = types.ModuleType(name)
    modules['launch'].LaunchDescription = _Recorded
    for action in ('DeclareLaunchArgument', 'OpaqueFunction', 'EmitEvent',
                   'RegisterEventHandler'):
        setattr(modules['launch.actions'], action, _Recorded)
    modules['launch.event_handlers'].OnProcessExit = _Recorded
    modules['launch.events'].Shutdown = _Recorded
    modules['launch.substitutions'].LaunchConfiguration = _Recorded
    modules['launch_ros.actions'].Node = _Recorded
    for name, module in modules.items():
        monkeypatch.setitem(sys.modules, name, module)
    spec = importlib.util.spec_from_file_location(path.stem.replace('.', '_'), path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _defaults(description):
    return {e.name: e.kwargs.get('default_value') for e in description.entities
            if 'default_value' in e.kwargs}


def test_tune_launch_file_exists():
    assert TUNE_LAUNCH_FILE.is_file()


def test_sim_launch_defaults_to_the_tuners_workers(monkeypatch):
    import yaml

    module = _load_with_stand_ins(monkeypatch, LAUNCH_FILE)
    assert _defaults(module.generate_launch_description())['workers'] == '2'
    tuner_yaml = yaml.safe_load((LAUNCH_FILE.parent.parent / 'config' / 'tuner.yaml')
                                .read_text())
    expected = tuner_yaml['/**/tuner']['ros__parameters']['workers']
    namespaces = {n.kwargs['namespace'] for n in module.worker_nodes(2, '', False)}
    assert namespaces == set(expected) == {'/w0', '/w1'}
    assert [n.kwargs['namespace'] for n in module.worker_nodes(1, '', False)] == [None] * 3


@pytest.mark.parametrize('workers, namespaces', [(1, ['/']), (2, ['/w0', '/w1']),
                                                 (3, ['/w0', '/w1', '/w2'])])
def test_tune_launch_tuner_uses_the_launched_workers(monkeypatch, tmp_path, workers,
                                                     namespaces):
    from mjopd_ros.params.files import check_params_file

    module = _load_with_stand_ins(monkeypatch, TUNE_LAUNCH_FILE)
    tuner = module.tuner_node(workers, 'tuner.yaml', directory=tmp_path)
    assert tuner.kwargs['executable'] == 'tuner'
    first, workers_file = tuner.kwargs['parameters']
    assert first == 'tuner.yaml'
    text = pathlib.Path(workers_file).read_text()
    assert '!!' not in text  # Plain YAML: no tag for launch_ros or rcl to read.
    (_, _, values, _), = check_params_file(workers_file, ['tuner'])
    assert values == {'workers': namespaces}
    nodes = module.SIM.worker_nodes(workers, '', False)
    assert len(nodes) == 3 * workers


class _Exited:
    def __init__(self, returncode):
        self.returncode = returncode


def test_tune_launch_ends_with_the_tuner(monkeypatch, tmp_path):
    """Check the tuner's exit shuts the launch down, and fails it after a failed tuner."""
    module = _load_with_stand_ins(monkeypatch, TUNE_LAUNCH_FILE)
    monkeypatch.setattr(module.tempfile, 'tempdir', str(tmp_path))
    tuner, handler = module.tuner_actions(2, 'tuner.yaml')
    on_exit = handler.args[0].kwargs
    assert on_exit['target_action'] is tuner and on_exit['on_exit'] is module.on_tuner_exit
    emit, = module.on_tuner_exit(_Exited(0), None)
    assert emit.kwargs['event'].kwargs == {'reason': 'the tuner finished'}
    with pytest.raises(RuntimeError, match=r'^the tuner exited with status 3$'):
        module.on_tuner_exit(_Exited(3), None)


def test_tune_launch_defaults_find_the_config_files(monkeypatch):
    from mjopd_ros.graph import bringup

    module = _load_with_stand_ins(monkeypatch, TUNE_LAUNCH_FILE)
    defaults = _defaults(module.generate_launch_description())
    assert defaults['workers'] == '2'
    assert defaults['tuner_params_file'] == bringup.default_params_file('tuner.yaml')
    assert defaults['tuner_params_file'].endswith('config/tuner.yaml')
    assert defaults['params_file'].endswith('config/sim.yaml')


def test_tune_launch_description_builds():
    _load()  # Skips without launch_ros.
    spec = importlib.util.spec_from_file_location('tune_launch', TUNE_LAUNCH_FILE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    names = {getattr(e, 'name', None) for e in module.generate_launch_description().entities}
    assert {'workers', 'params_file', 'free_running', 'tuner_params_file'} <= names


def test_default_params_file_prefers_the_install_share(tmp_path, monkeypatch):
    from mjopd_ros.graph import processes as bringup

    assert bringup.default_params_file('tuner.yaml') == str(
        bringup.PACKAGE_ROOT / 'config' / 'tuner.yaml')
    assert bringup.default_params_file('nosuch.yaml') is None
    prefix = tmp_path / 'install'
    site = prefix / 'lib' / 'python3.12' / 'site-packages'
    module = site / 'mjopd_ros' / 'graph' / 'processes.py'
    module.parent.mkdir(parents=True)
    share = prefix / 'share' / 'mjopd_ros' / 'config'
    share.mkdir(parents=True)
    (share / 'tuner.yaml').write_text('{}\n')
    monkeypatch.setattr(bringup, '__file__', str(module))
    assert bringup.default_params_file('tuner.yaml') == str(share / 'tuner.yaml')
    assert bringup.default_params_file('sim.yaml') == str(
        bringup.PACKAGE_ROOT / 'config' / 'sim.yaml')
