"""
Config and parameters files: the parent-side check and the nodes' own refusal.

Pure tests of :func:`mjopd_ros.params.files.check_params_file` (unknown keys,
wrong types, YAML that is not a mapping, tags that would construct objects),
of rcl's scalar typing against the real rcl parser, of ``mjopd sim``, ``tune``
and ``demo`` refusing a bad ``--params-file`` before any process starts, and
of real node processes refusing an undeclared or badly typed override.
"""

import os
import pathlib
import re
import signal
import subprocess
import sys
import time

from graph_fixtures import node_command, RosTestNode  # noqa: I100
import pytest

from rcl_interfaces.srv import GetParameters  # noqa: I100
from std_srvs.srv import Trigger

from mjopd_ros import cli  # noqa: I100
from mjopd_ros import demo
from mjopd_ros.cli import sim
from mjopd_ros.graph import bringup
from mjopd_ros.params import files as params_file
from mjopd_ros.params.files import check_params_file, ParamsFileError

ROOT = pathlib.Path(__file__).resolve().parent.parent
SIM_YAML = ROOT / 'config' / 'sim.yaml'
TUNER_YAML = ROOT / 'config' / 'tuner.yaml'


def write(tmp_path, text, name='bad.yaml'):
    """Write ``text`` to ``tmp_path/name`` and return the path as a string."""
    path = tmp_path / name
    path.write_text(text, encoding='utf-8')
    return str(path)


def dds_free(stderr):
    """Return the stderr lines without Fast DDS's shared-memory transport notes."""
    return [line for line in stderr.splitlines() if line and 'RTPS_TRANSPORT_SHM' not in line]


# -- the shipped files ----------------------------------------------------------------------
def test_shipped_config_files_pass_the_check():
    entries = check_params_file(SIM_YAML, params_file.WORKER_NODES)
    assert [key for key, *_ in entries] == ['/**/trajectory_publisher', '/**/pd_controller',
                                            '/**/plant']
    plant = entries[2][2]
    assert plant['friction.viscous'] == [2.288, 0.175] and plant['substeps'] == 4
    assert plant['lockstep'] is True
    assert entries[1][2]['gains.joint1.p'] == 8550.0
    check_params_file(SIM_YAML, params_file.NODE_SPECS)  # No tuner entry: nothing more.
    entries = check_params_file(TUNER_YAML, ['tuner'])
    tuner = entries[0][2]
    assert tuner['workers'] == ['/w0', '/w1'] and tuner['weights.alpha'] == 10.0
    assert tuner['bag'] == '' and tuner['task.friction'] == ''
    for namespaces in ([''], ['/w0', '/w1']):
        check_params_file(SIM_YAML, params_file.WORKER_NODES, namespaces=namespaces)


def test_the_tuner_file_lists_every_parameter_with_its_default():
    from mjopd_ros.config.tuner import PARAMETERS

    tuner = check_params_file(TUNER_YAML, ['tuner'])[0][2]
    # Empty lists cannot be written in a ROS parameters file (the header says so).
    unlisted = {name for name, value in PARAMETERS.items() if value == []}
    assert unlisted == {'initial_kp', 'initial_kd', 'zn_kp', 'zn_kd', 'initial_ki', 'i_clamp'}
    assert set(tuner) == set(PARAMETERS) - unlisted
    assert {name: tuner[name] for name in tuner} == {
        name: list(value) if isinstance(value, tuple) else value
        for name, value in PARAMETERS.items() if name in tuner}


# -- bad files: one line naming the key -----------------------------------------------------
PLANT = '/**/plant:\n  ros__parameters:\n'
BAD_FILES = [
    # unknown keys
    (PLANT + '    friction:\n      viscuos: [1.0, 1.0]\n', 'WORKERS',
     r'^F: /\*\*/plant\.ros__parameters\.friction\.viscuos: unknown parameter of plant '
     r'\(did you mean friction\.viscous\?\)$'),
    (PLANT + '    substep: 4\n', 'WORKERS',
     r'^F: /\*\*/plant\.ros__parameters\.substep: unknown parameter of plant'),
    ('/w0/pd_controller:\n  ros__parameters:\n    gains: {joint3: {p: 1.0}}\n', 'WORKERS',
     r'^F: /w0/pd_controller\.ros__parameters\.gains\.joint3\.p: unknown parameter of '
     r'pd_controller'),
    ('/**/pd_controller:\n  ros__parameters:\n    joints: [a, b]\n'
     '    gains: {joint1: {p: 1.0}}\n', 'WORKERS',
     r'^F: /\*\*/pd_controller\.ros__parameters\.gains\.joint1\.p: unknown parameter'),
    ('/**:\n  ros__parameters:\n    control_period: 0.002\n', 'WORKERS',
     r'^F: /\*\*\.ros__parameters\.control_period: unknown parameter of pd_controller$'),
    ('/**/tuner:\n  ros__parameters:\n    task: {durations: 2.0}\n', ['tuner'],
     r'^F: /\*\*/tuner\.ros__parameters\.task\.durations: unknown parameter of tuner '
     r'\(did you mean task\.duration\?\)$'),
    # wrong types and values, named by the node's own validators
    ('/**/trajectory_publisher:\n  ros__parameters:\n    duration: two\n', 'WORKERS',
     r'^F: /\*\*/trajectory_publisher\.ros__parameters\.duration: must be a number, '
     r"got 'two'$"),
    ('/**/pd_controller:\n  ros__parameters:\n    gains: {joint1: {p: [1]}}\n', 'WORKERS',
     r'^F: /\*\*/pd_controller\.ros__parameters\.gains\.joint1\.p: must be an integer or '
     r'double, got \[1\]$'),
    ('/**/pd_controller:\n  ros__parameters:\n    gains: {joint2: {d: yes}}\n', 'WORKERS',
     r'^F: /\*\*/pd_controller\.ros__parameters\.gains\.joint2\.d: must be an integer or '
     r'double, got True$'),
    (PLANT + '    substeps: 2.0\n', 'WORKERS',
     r'^F: /\*\*/plant\.ros__parameters\.substeps: must be an integer, got 2\.0$'),
    (PLANT + '    friction: {coulomb_velocity: -1}\n', 'WORKERS',
     r'^F: /\*\*/plant\.ros__parameters\.friction\.coulomb_velocity: must be positive, '
     r'got -1\.0$'),
    (PLANT + '    lockstep: 1\n', 'WORKERS',
     r'^F: /\*\*/plant\.ros__parameters\.lockstep: must be true or false, got 1$'),
    (PLANT + '    torque_limits: [150.0]\n', 'WORKERS',
     r'^F: /\*\*/plant\.ros__parameters\.torque_limits: needs 2 values, got 1$'),
    ('/**:\n  ros__parameters:\n    use_sim_time: 1\n', 'WORKERS',
     r'^F: /\*\*\.ros__parameters\.use_sim_time: must be true or false, got 1$'),
    ('/**/trajectory_publisher:\n  ros__parameters:\n    duration: 30.0\n', 'WORKERS',
     r'^F: /\*\*/trajectory_publisher\.ros__parameters\.duration: duration/control_period '
     r'gives 30001 samples, more than the 20001'),
    ('/**/tuner:\n  ros__parameters:\n    population: 1\n', ['tuner'],
     r'^F: /\*\*/tuner\.ros__parameters\.population: must be >= 2, got 1$'),
    ('/**/tuner:\n  ros__parameters:\n    task: {friction: sticky}\n', ['tuner'],
     r"^F: /\*\*/tuner\.ros__parameters\.task\.friction: must be one of \['viscous', "),
    # values ROS cannot read
    (PLANT + '    initial_positions: [0.0, a]\n', 'WORKERS',
     r'^F: /\*\*/plant\.ros__parameters\.initial_positions: a list must hold one type \(ROS '
     r"has no mixed lists\), got float and str in \[0\.0, 'a'\]$"),
    (PLANT + '    torque_limits: [150, 15.0]\n', 'WORKERS',
     r'^F: /\*\*/plant\.ros__parameters\.torque_limits: a list must hold one type'),
    (PLANT + '    torque_limits: [[150.0], [15.0]]\n', 'WORKERS',
     r'^F: /\*\*/plant\.ros__parameters\.torque_limits: a list of plain values is needed'),
    (PLANT + '    substeps:\n', 'WORKERS',
     r'^F: /\*\*/plant\.ros__parameters\.substeps: no value$'),
    (PLANT + '    friction.coulomb_velocity: 1\n    friction: {coulomb_velocity: 2.0}\n',
     'WORKERS', r'^F: /\*\*/plant\.ros__parameters\.friction\.coulomb_velocity: given twice '
     r'with two types \(int, then float\); rcl keeps both and the node gets one of them by '
     r'type, not by order$'),
    (PLANT + '    substeps: 4\n    substeps: [5]\n', 'WORKERS',
     r'^F: /\*\*/plant\.ros__parameters\.substeps: given twice with two types \(int, then '
     r'list of int\)'),
    (PLANT + '    a: &x 1.0\n    b: *x\n', 'WORKERS',
     r'^F: line 4: aliases \(\*name\) are not supported'),
    # layout
    ('- plant\n- pd_controller\n', 'WORKERS',
     r'^F: line 1: expected a mapping of node names to \{ros__parameters: \.\.\.\} at the top '
     r'level, got a list$'),
    ('42\n', 'WORKERS', r"^F: line 1: expected a mapping .* top level, got the value '42'$"),
    ('just a string\n', 'WORKERS',
     r"^F: line 1: expected a mapping .* got the value 'just a string'$"),
    ('/**/plant:\n  params:\n    substeps: 4\n', 'WORKERS',
     r'^F: line 3: /\*\*/plant/params/substeps: expected a mapping with the key '
     r"ros__parameters, got the value '4' \(rcl: .Cannot have a value before "
     r'ros__parameters.\)$'),
    (PLANT + '    substeps: 4\n  extra: 1\n', 'WORKERS',
     r'^F: line 4: /\*\*/plant: expected exactly the key ros__parameters, got the keys '
     r"'ros__parameters', 'extra'$"),
    ('/**/plant:\n', 'WORKERS',
     r'^F: line \d: /\*\*/plant: expected a mapping with the key ros__parameters, got no '
     r'value'),
    ('/**/plant:\n  ros__parameters: [1, 2]\n', 'WORKERS',
     r'^F: /\*\*/plant\.ros__parameters: expected a mapping of parameters, got a list$'),
    ('plant node:\n  ros__parameters: {}\n', 'WORKERS',
     r'^F: plant node: not a node name or pattern'),
    (PLANT + '    substeps: [4\n', 'WORKERS', r"^F: line 4: expected ',' or '\]'"),
    # An entry for other nodes is still read by ROS: its layout must be valid.
    ('/**/rviz:\n  ros__parameters:\n    a: [1, x]\n', 'WORKERS',
     r'^F: /\*\*/rviz\.ros__parameters\.a: a list must hold one type'),
]


@pytest.mark.parametrize('text, nodes, match', BAD_FILES)
def test_bad_file_is_one_line_naming_the_key(tmp_path, text, nodes, match):
    path = write(tmp_path, text)
    nodes = params_file.WORKER_NODES if nodes == 'WORKERS' else nodes
    with pytest.raises(ParamsFileError, match=match.replace('F', re.escape(path), 1)) as info:
        check_params_file(path, nodes)
    assert '\n' not in str(info.value)


def test_missing_file(tmp_path):
    path = str(tmp_path / 'nope.yaml')
    with pytest.raises(ParamsFileError, match=rf'^{re.escape(path)}: cannot read \(No such '):
        check_params_file(path)


@pytest.mark.parametrize('text, match', [
    ('!!python/object/apply:os.system ["touch {marker}"]\n',
     r'line 1: expected a mapping of node names .* got a list$'),
    (PLANT + '    substeps: !!python/object/apply:os.system ["touch {marker}"]\n',
     r"/\*\*/plant\.ros__parameters\.substeps: must be an integer, got \['touch "),
    (PLANT + '    substeps: !!python/object/new:subprocess.Popen [["touch", "{marker}"]]\n',
     r'/\*\*/plant\.ros__parameters\.substeps: a list of plain values is needed, got a list'),
    (PLANT + '    substeps: !!python/name:os.system\n',
     r'/\*\*/plant\.ros__parameters\.substeps: no value$'),
    (PLANT + '    substeps: !!binary aGVsbG8=\n',
     r"/\*\*/plant\.ros__parameters\.substeps: must be an integer, got 'aGVsbG8='"),
])
def test_python_tags_are_ignored_as_rcl_ignores_them(tmp_path, monkeypatch, text, match):
    """Check a tag never constructs anything: rcl ignores it, the value checks still run."""
    marker = tmp_path / 'constructed'
    calls = []
    monkeypatch.setattr(os, 'system', lambda *args: calls.append(args))
    path = write(tmp_path, text.replace('{marker}', str(marker)))
    with pytest.raises(ParamsFileError, match=rf'^{re.escape(path)}: {match}'):
        check_params_file(path)
    time.sleep(0.1)
    assert not marker.exists() and calls == []


# -- what applies to which node -------------------------------------------------------------
def test_entries_for_other_nodes_are_ignored(tmp_path):
    path = write(tmp_path, '/**/rviz:\n  ros__parameters:\n    anything: 1\n'
                           'camera:\n  ros__parameters:\n    fps: [30, 60]\n'
                           '/w9/plant:\n  ros__parameters:\n    link: {m3: 1.0}\n')
    with pytest.raises(ParamsFileError, match=r'/w9/plant\.ros__parameters\.link\.m3'):
        check_params_file(path)  # Any namespace: /w9 may be a worker.
    check_params_file(path, namespaces=['/w0', '/w1'])  # Not one of these workers.
    check_params_file(path, nodes=['tuner'])


def test_builtin_and_qos_parameters_are_allowed(tmp_path):
    path = write(tmp_path, '/**:\n  ros__parameters:\n    use_sim_time: true\n'
                           '    start_type_description_service: false\n'
                           '    qos_overrides:\n      /clock:\n        subscription:\n'
                           '          depth: 5\n')
    entries = check_params_file(path, params_file.NODE_SPECS)
    assert entries[0][2] == {'use_sim_time': True, 'start_type_description_service': False,
                             'qos_overrides./clock.subscription.depth': 5}


def test_later_entries_win_per_node_name(tmp_path):
    # In the root namespace the trajectory publisher gets duration 30 at 1 kHz (too many
    # samples); under /w0 the second entry makes it 15001 samples, which is fine.
    path = write(tmp_path, '/**/trajectory_publisher:\n  ros__parameters:\n    duration: 30.0\n'
                           '/w0/trajectory_publisher:\n  ros__parameters:\n'
                           '    control_period: 0.002\n')
    check_params_file(path, namespaces=['/w0'])
    with pytest.raises(ParamsFileError, match=r'\.duration: duration/control_period gives '
                                              r'30001 samples'):
        check_params_file(path, namespaces=[''])
    path = write(tmp_path, PLANT + '    substeps: 0\n/w0/plant:\n  ros__parameters:\n'
                                   '    substeps: 2\n', 'two.yaml')
    check_params_file(path, namespaces=['/w0'])
    with pytest.raises(ParamsFileError, match=r'/\*\*/plant\.ros__parameters\.substeps: must '
                                              r'be >= 1, got 0'):
        check_params_file(path)


@pytest.mark.parametrize('key, fqn, matches', [
    ('/**/plant', '/plant', True), ('/**/plant', '/w0/plant', True),
    ('/**/plant', '/a/b/plant', True), ('plant', '/plant', True), ('plant', '/w0/plant', False),
    ('/w0/plant', '/w0/plant', True), ('/w0/plant', '/w1/plant', False),
    ('/*/plant', '/w1/plant', True), ('/*/plant', '/plant', False), ('/**', '/w0/tuner', True),
    ('/*', '/plant', True), ('/*', '/w0/plant', False), ('/w0/*', '/w0/pd_controller', True),
])
def test_node_patterns_match_as_rclpy_matches(key, fqn, matches):
    data = {key: {'ros__parameters': {'x': 1}}}
    (_, regex, _, _), = params_file.parse_params_file(data, 'f')
    assert bool(regex.fullmatch(fqn)) == matches


# -- scalars are typed as rcl types them ----------------------------------------------------
SCALARS = ['1e3', '.inf', '-.Inf', 'NaN', 'inf', '0x10', '010', '08', '+1', '-0x1F', '1.',
           '-.5', '1_000', '~', 'null', 'yes', 'Off', 'y', 'True', 'abc', '1e400', '1e-400',
           '99999999999999999999', '0.0', '2.5e-3', 'infinity']


@pytest.mark.parametrize('text, expected', [
    ('1e3', 1000.0), ('0x10', 16), ('010', 8), ('08', 8.0), ('1_000', '1_000'), ('~', '~'),
    ('yes', True), ('Off', False), ('1e400', '1e400'), ('99999999999999999999', 1e20),
])
def test_rcl_scalar(text, expected):
    value = params_file.rcl_scalar(text)
    assert value == expected and type(value) is type(expected)


@pytest.mark.ros
def test_scalar_typing_equals_the_rcl_parser(tmp_path):
    import math

    import rclpy
    from rclpy.node import Node
    from rclpy.signals import SignalHandlerOptions

    lines = ''.join(f'    p{i}: {text}\n' for i, text in enumerate(SCALARS))
    lines += "    quoted: '1.5'\n    ints: [1, 2]\n    strs: [a, '1']\n    empty: []\n"
    path = write(tmp_path, f'/**:\n  ros__parameters:\n{lines}', 'scalars.yaml')
    (_, _, ours, _), = check_params_file(path, nodes=())
    context = rclpy.Context()
    rclpy.init(args=['x', '--ros-args', '--params-file', path], context=context,
               signal_handler_options=SignalHandlerOptions.NO)
    try:
        node = Node('scalar_probe', context=context)
        theirs = {name: p.value for name, p in node._parameter_overrides.items()}
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)
    assert sorted(theirs) == sorted(ours)
    for name, value in ours.items():
        other = theirs[name]
        if isinstance(value, float) and math.isnan(value):
            assert math.isnan(other), name
        else:
            assert type(other) is type(value) and other == value, (name, value, other)


# -- the CLIs refuse a bad --params-file before starting anything ---------------------------
BAD_PLANT = PLANT + '    friction:\n      viscuos: [1.0, 1.0]\n'


def node_processes_with(text):
    """Return the cmdlines of running processes whose command line holds ``text``."""
    found = []
    for entry in os.listdir('/proc'):
        if entry.isdigit() and int(entry) != os.getpid():
            try:
                with open(f'/proc/{entry}/cmdline', 'rb') as handle:
                    cmdline = handle.read().replace(b'\0', b' ').decode(errors='replace')
            except OSError:
                continue
            if text in cmdline and 'mjopd_ros.nodes.' in cmdline:
                found.append(cmdline)
    return found


@pytest.mark.parametrize('argv', [
    ['sim'], ['sim', '--workers', '2'], ['tune', '--backend', 'graph'], ['demo'],
])
def test_cli_bad_params_file_exits_2_with_one_line(tmp_path, argv):
    path = write(tmp_path, BAD_PLANT)
    result = subprocess.run([sys.executable, '-m', 'mjopd_ros.cli', *argv, '--params-file', path,
                             *(['--out', str(tmp_path / 'runs')] if argv == ['demo'] else [])],
                            env=bringup.child_environment(), capture_output=True, text=True,
                            timeout=120)
    prog = 'mjopd sim' if argv[0] == 'sim' else f'mjopd {argv[0]}'
    assert result.returncode == 2, result.stderr
    assert result.stderr.splitlines() == [
        f'{prog}: error: argument --params-file: {path}: /**/plant.ros__parameters.'
        f'friction.viscuos: unknown parameter of plant (did you mean friction.viscous?)'
    ], result.stderr
    assert result.stdout == ''
    assert node_processes_with(path) == []
    assert not (tmp_path / 'runs').exists()


def test_cli_parsers_check_before_any_start(tmp_path, monkeypatch, capsys):
    def no_start(*args, **kwargs):
        raise AssertionError('a process was started')

    monkeypatch.setattr(subprocess, 'Popen', no_start)
    monkeypatch.setattr(bringup.GraphBringup, 'start', no_start)
    for text in ('- a list\n', 'scalar\n', BAD_PLANT,
                 '/**/trajectory_publisher:\n  ros__parameters:\n    duration: two\n'):
        path = write(tmp_path, text)
        assert sim.sim_main(['--params-file', path]) == 2
        err = capsys.readouterr().err
        assert err.startswith(f'mjopd sim: error: argument --params-file: {path}: ')
        assert len(err.splitlines()) == 1
        for main in (lambda: cli.main(['tune', '--backend', 'graph', '--params-file', path]),
                     lambda: demo.demo_main(['--params-file', path, '--out',
                                             str(tmp_path / 'runs')])):
            with pytest.raises(SystemExit) as info:
                main()
            assert info.value.code == 2
            err = capsys.readouterr().err
            assert f'error: argument --params-file: {path}: ' in err
            assert len(err.splitlines()) == 1
    assert not (tmp_path / 'runs').exists()
    assert sim.sim_main(['--params-file', str(tmp_path / 'none.yaml')]) == 2
    assert 'argument --params-file: no such file' in capsys.readouterr().err


# -- the nodes refuse what they do not declare ----------------------------------------------
NODE_STARTS = [
    ('plant', BAD_PLANT, [], 'plant: bad parameter friction.viscuos: unknown parameter (known: '),
    ('plant', PLANT + '    foo: 1\n', [], 'plant: bad parameter foo: unknown parameter'),
    ('plant', PLANT + '    substeps: two\n', [],
     "plant: bad parameter substeps must be an integer, got 'two'"),
    ('trajectory_publisher', '/**/trajectory_publisher:\n  ros__parameters:\n'
     '    duration: two\n', [], 'trajectory_publisher: bad parameter duration must be a number, '
                                "got 'two'"),
    ('trajectory_publisher', '/**/trajectory_publisher:\n  ros__parameters:\n'
     '    control_period: 5.0\n', [], 'trajectory_publisher: bad parameter duration 2.0 is '
                                      'shorter than one control period 5.0'),
    ('pd_controller', '/**/pd_controller:\n  ros__parameters:\n'
     '    gains: {joint1: {p: [1]}}\n', [],
     'pd_controller: bad parameter gains.joint1.p must be an integer or double, got [1]'),
    ('pd_controller', '/**:\n  ros__parameters:\n    control_period: 0.002\n', [],
     'pd_controller: bad parameter control_period: unknown parameter'),
    ('tuner', '/**/tuner:\n  ros__parameters:\n    weights: {alpha: 1.0, epsilon: 2.0}\n', [],
     'tuner: bad parameter weights.epsilon: unknown parameter'),
    ('evaluator', '/**:\n  ros__parameters:\n    bogus: 1\n', [],
     'evaluator: bad parameter bogus: unknown parameter'),
    ('bag_replay', '/**:\n  ros__parameters:\n    bag: /nonexistent\n    rates: 1.0\n', [],
     'bag_replay: bad parameter rates: unknown parameter'),
    ('plant', None, ['-p', 'bogus:=1'], 'plant: bad parameter bogus: unknown parameter'),
    ('plant', None, ['-p', 'use_sim_time:=5'],
     "plant: bad parameter use_sim_time: Trying to set parameter 'use_sim_time' to '5'"),
    # Files rcl cannot parse: one line naming the key, not rcl's parse error.
    ('plant', '- a\n- b\n', [],
     'plant: cannot start: {path}: line 1: expected a mapping of node names'),
    ('plant', PLANT + '    initial_positions: [0.0, a]\n', [],
     'plant: cannot start: {path}: /**/plant.ros__parameters.initial_positions: a list must '
     'hold one type'),
    ('tuner', '/**/tuner:\n  ros__parameters:\n    bag:\n', [],
     'tuner: cannot start: {path}: /**/tuner.ros__parameters.bag: no value'),
    # A tag is ignored, as rcl ignores it: a list of one string, which the node refuses.
    ('pd_controller', '/**/pd_controller:\n  ros__parameters:\n'
     '    gains: !!python/object/apply:os.system ["true"]\n', [],
     'pd_controller: bad parameter gains: unknown parameter'),
]


@pytest.mark.ros
def test_nodes_refuse_bad_overrides_with_one_line(tmp_path):
    runs = []
    for index, (module, text, extra, expected) in enumerate(NODE_STARTS):
        args = list(extra)
        path = ''
        if text is not None:
            path = write(tmp_path, text, f'bad{index}.yaml')
            args = ['--params-file', path] + args
        process = subprocess.Popen(node_command(module, *args), env=bringup.child_environment(),
                                   stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        runs.append((module, expected.replace('{path}', path), process))
    failures = []
    for module, expected, process in runs:
        try:
            _, err = process.communicate(timeout=60)
        except subprocess.TimeoutExpired:
            process.kill()
            _, err = process.communicate()
            failures.append(f'{module}: still running after 60 s; expected {expected!r}')
            continue
        lines = dds_free(err)
        if process.returncode != 1 or len(lines) != 1 or not lines[0].startswith(expected) \
                or 'Traceback' in err:
            failures.append(f'{module}: status {process.returncode}, stderr {err!r}; '
                            f'expected {expected!r}')
    assert not failures, '\n'.join(failures)


@pytest.mark.ros
def test_node_with_builtin_and_qos_overrides_starts(tmp_path):
    path = write(tmp_path, '/**:\n  ros__parameters:\n    use_sim_time: false\n'
                           '    start_type_description_service: true\n'
                           '    qos_overrides:\n      /clock:\n        publisher:\n'
                           '          depth: 5\n'
                           '/**/plant:\n  ros__parameters:\n    substeps: 2\n', 'good.yaml')
    namespace = f'/cfg_{os.getpid()}'
    process = subprocess.Popen(node_command('plant', '-r', f'__ns:={namespace}',
                                            '--params-file', path),
                               env=bringup.child_environment(), stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True)
    probe = RosTestNode(f'cfg_probe_{os.getpid()}')
    try:
        client = probe.node.create_client(Trigger, f'{namespace}/plant/reset')
        up = probe.spin_until(lambda: client.service_is_ready() or process.poll() is not None,
                              timeout=60.0)
        assert up and process.poll() is None, process.communicate(timeout=10)
        getter = probe.node.create_client(GetParameters, f'{namespace}/plant/get_parameters')
        assert probe.spin_until(getter.service_is_ready, timeout=30.0)
        request = GetParameters.Request(names=['substeps', 'use_sim_time'])
        values = probe.wait(getter.call_async(request)).values
        assert (values[0].integer_value, values[1].bool_value) == (2, False)
    finally:
        probe.close()
        if process.poll() is None:
            process.send_signal(signal.SIGINT)
        try:
            _, err = process.communicate(timeout=30)
        except subprocess.TimeoutExpired:
            process.kill()
            _, err = process.communicate()
    assert process.returncode == 0, err
