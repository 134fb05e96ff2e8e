"""
Every form of parameters file, read by our loader as rcl_yaml_param_parser reads it.

Pure tests of :func:`mjopd_ros.params.rcl_yaml.parse_params_text` (the one loader
of gains files, the tuner's and the workers' parameters files): each form of
docs/design.md "Parameter files as rcl reads them" accepted with the values rcl
gives, or refused with its message; files written as launch_ros writes them
(``yaml.dump`` of its dict, lists as ``!!python/tuple``, under ``/**``) give the
same parameters as the plain files, for the config files and every parameter
of both launch files; ``--gains-file`` in every form gives the same rollout.
The tests marked ``ros`` check the same tables against the real rcl parser
(through rclpy): accepted, refused, or (the last table) read by rcl but
refused by us because rcl would give other names or values than the file says.
"""

from contextlib import redirect_stdout
import io
import json
import pathlib
import re

from mjopd_ros import cli
from mjopd_ros.params import files
from mjopd_ros.params.gains import GainsFileError, read_gains, read_gains_by_joint
from mjopd_ros.params.rcl_yaml import ParamsFileError, parse_params_file, parse_params_text
import pytest
import yaml

ROOT = pathlib.Path(__file__).resolve().parent.parent
P = '/**:\n  ros__parameters:\n'

# (id, text, fully qualified node name, the parameters that node gets)
ACCEPTED = [
    ('launch_ros tuple', P + '    workers: !!python/tuple\n    - /w0\n    - /w1\n',
     '/tuner', {'workers': ['/w0', '/w1']}),
    ('tuple of floats', P + '    kp: !!python/tuple\n    - 1.0\n    - 2.5\n', '/x',
     {'kp': [1.0, 2.5]}),
    ('empty tuple', P + '    a: !!python/tuple []\n', '/x', {'a': None}),
    ('!!str', P + '    s: !!str 5\n    t: !!str true\n', '/x', {'s': '5', 't': 'true'}),
    ('other scalar tags ignored', P + '    n: !!python/int 5\n    f: !!float 5\n'
     '    q: !!int "5"\n    b: !!binary aGVsbG8=\n', '/x',
     {'n': 5, 'f': 5, 'q': '5', 'b': 'aGVsbG8='}),
    ('non-specific, verbatim and local tags', P + '    a: ! 5\n'
     '    b: !<tag:yaml.org,2002:str> 6\n    c: !local 7\n', '/x', {'a': 5, 'b': '6', 'c': 7}),
    ('YAML 1.1 forms rcl types as C does', '%YAML 1.1\n---\n' + P + '    a: 0o17\n'
     '    b: 1:20\n    c: 0b11\n    d: +.inf\n    e: -0x10\n...\n', '/x',
     {'a': '0o17', 'b': '1:20', 'c': '0b11', 'd': float('inf'), 'e': -16}),
    ('tag on a mapping ignored', P + '    m: !!python/object:os.system {b: 4}\n', '/x',
     {'m.b': 4}),
    ('tag on a sequence ignored, nothing constructed',
     P + '    a: !!python/object/apply:os.system ["true"]\n', '/x', {'a': ['true']}),
    ('anchor without alias', P + '    a: &x 3\n    b: &y [1, 2]\n', '/x',
     {'a': 3, 'b': [1, 2]}),
    ('nested keys', P + '    gains:\n      joint1: {p: 5000.0, d: 1.0}\n', '/x',
     {'gains.joint1.p': 5000.0, 'gains.joint1.d': 1.0}),
    ('dotted keys', P + '    gains.joint1.p: 5000.0\n    gains.joint1.d: 1.0\n', '/x',
     {'gains.joint1.p': 5000.0, 'gains.joint1.d': 1.0}),
    ('dotted and nested mixed', P + '    gains.joint1.p: 1.0\n    gains: {joint1: {d: 2.0}}\n',
     '/x', {'gains.joint1.p': 1.0, 'gains.joint1.d': 2.0}),
    ('same name twice: later wins', P + '    a: 1\n    a: 2\n', '/x', {'a': 2}),
    ('same name dotted and nested: later wins', P + '    a.b: 1.0\n    a: {b: 2.5}\n', '/x',
     {'a.b': 2.5}),
    ('an empty list after a list sets nothing', P + '    a: [1, 2]\n    a: []\n', '/x',
     {'a': [1, 2]}),
    ('empty list', P + '    a: []\n    b: 1\n', '/x', {'a': None, 'b': 1}),
    ('literal block, stripped: typed as plain', P + '    a: |-\n      5\n', '/x', {'a': 5}),
    ('literal block keeps its newline', P + '    a: |\n      ab\n', '/x', {'a': 'ab\n'}),
    ('folded block', P + '    a: >-\n      a\n      b\n', '/x', {'a': 'a b'}),
    ('multi-line plain scalar', P + '    a: one\n      two\n', '/x', {'a': 'one two'}),
    ('quoted empty string', P + '    e: ""\n    f: \'\'\n', '/x', {'e': '', 'f': ''}),
    ('~ and null are strings', P + '    a: ~\n    b: null\n', '/x', {'a': '~', 'b': 'null'}),
    ('unicode escapes', P + '    c: "x\\u00e9"\n', '/x', {'c': 'x\u00e9'}),
    ('keys are text', P + '    1: 2\n    true: 3\n    <<: {a: 1}\n', '/x',
     {'1': 2, 'true': 3, '<<.a': 1}),
    ('/**/name', '/**/pd:\n  ros__parameters:\n    a: 1\n', '/a/b/pd', {'a': 1}),
    ('/*/name', '/*/pd:\n  ros__parameters:\n    a: 1\n', '/w0/pd', {'a': 1}),
    ('fully qualified', '/w0/pd:\n  ros__parameters:\n    a: 1\n', '/w0/pd', {'a': 1}),
    ('namespaced without a leading /', 'w0/pd:\n  ros__parameters:\n    a: 1\n', '/w0/pd',
     {'a': 1}),
    ('a name without / is the root namespace', 'pd:\n  ros__parameters:\n    a: 1\n',
     '/w0/pd', {}),
    ('quoted node name', '"/**":\n  ros__parameters:\n    a: 1\n', '/w0/pd', {'a': 1}),
    ('nested node names are namespaces',
     'w0:\n  pd:\n    ros__parameters:\n      a: 1\n  plant:\n    ros__parameters:\n'
     '      b: 1\n', '/w0/plant', {'b': 1}),
    ('several sections: later wins',
     P + '    a: 1\n    c: 1\n/w0/pd:\n  ros__parameters:\n    a: 2\n', '/w0/pd',
     {'a': 2, 'c': 1}),
    ('one name twice merges in its first place',
     P + '    a: 1\n/w0/pd:\n  ros__parameters:\n    a: 2\n' + P + '    a: 3\n', '/w0/pd',
     {'a': 2}),
    ('several documents', P + '    a: 1\n---\n' + P + '    b: 1\n', '/x', {'a': 1, 'b': 1}),
    ('ros__parameters is compared on its first 15 characters',
     '/**:\n  ros__parametersXY:\n    a: 1\n', '/x', {'a': 1}),
    ('anchor on ros__parameters', '/**:\n  &n ros__parameters:\n    a: 1\n', '/x', {'a': 1}),
    ('empty node section', '/**: {}\n/w0/pd:\n  ros__parameters:\n    a: 1\n', '/w0/pd',
     {'a': 1}),
    ('empty ros__parameters', P + '    {}\n', '/x', {}),
    ('empty file', '', '/x', {}),
    ('only a comment', '# nothing\n', '/x', {}),
]

# (id, text, our message; rcl refuses these too)
REFUSED = [
    ('alias', P + '    a: &x 1\n    b: *x\n',
     r'^F: line 4: aliases \(\*name\) are not supported in ROS 2 parameter files '
     r'\(rcl: "Will not support aliasing"\)$'),
    ('no value', P + '    a:\n    b: 1\n', r'^F: /\*\*\.ros__parameters\.a: no value$'),
    ('!!str without a value', P + '    a: !!str\n', r'^F: /\*\*\.ros__parameters\.a: no value$'),
    ('empty block scalar', P + '    a: |\n    b: 1\n',
     r'^F: /\*\*\.ros__parameters\.a: no value$'),
    ('empty key', '/**/pd:\n  ros__parameters:\n    "": 1\n',
     r'^F: line 3: /\*\*/pd\.ros__parameters: empty key \(rcl: "No key"\)$'),
    ('list as a key', P + '    ? [x]\n    : 1\n',
     r'^F: line 3: /\*\*\.ros__parameters: a list cannot be a key \(rcl: "Sequences cannot '
     r'be key"\)$'),
    ('mapping as a key', P + '    ? {x: 1}\n    : 1\n',
     r'^F: line 3: /\*\*\.ros__parameters: a mapping cannot be a key$'),
    ('mixed list', P + '    a: [1, 2.0]\n',
     r'^F: /\*\*\.ros__parameters\.a: a list must hold one type \(ROS has no mixed lists\), '
     r'got float and int in \[1, 2\.0\]$'),
    ('empty mapping before another key', P + '    a: {}\n    b: 1\n',
     r'^F: /\*\*\.ros__parameters\.a: an empty mapping is not a parameter value \(rcl then '
     r'reads the names after it wrongly\)$'),
    ('top-level list', '- a\n- b\n',
     r'^F: line 1: expected a mapping of node names to \{ros__parameters: \.\.\.\} at the top '
     r'level, got a list$'),
    ('value for a node', '/**: 5\n',
     r"^F: line 1: /\*\*: expected a mapping with the key ros__parameters, got the value '5' "
     r'\(rcl: "Cannot have a value before ros__parameters"\)$'),
    ('value for ros__parameters', '/**:\n  ros__parameters: 5\n',
     r"^F: /\*\*\.ros__parameters: expected a mapping of parameters, got the value '5'$"),
    ('ros__parameters without a node', 'ros__parameters:\n  a: 1\n',
     r'^F: line 1: no node name before ros__parameters \(rcl: "There are no node names '
     r'before ros__parameters"\)$'),
    ('repeated /', '/w0//pd:\n  ros__parameters:\n    a: 1\n',
     r'^F: /w0//pd: not a node name or pattern \(names, / and the wildcards \* and \*\*\)$'),
    ('trailing /', '/**/pd/:\n  ros__parameters:\n    a: 1\n', r'^F: /\*\*/pd/: not a node name'),
    ('name starting with a digit', '/**/9pd:\n  ros__parameters:\n    a: 1\n',
     r'^F: /\*\*/9pd: not a node name'),
    ('a node section beside ros__parameters',
     P + '    a: 1\n  pd:\n    ros__parameters:\n      b: 2\n',
     r'^F: line 4: /\*\*: expected exactly the key ros__parameters, got the keys '
     r"'ros__parameters', 'pd'$"),
    ('syntax error', P + '    a: [4\n', r"^F: line 4: expected ',' or '\]'"),
]

# (id, text, our message): rcl reads these, but not as the file says, so we refuse them.
STRICTER = [
    ('one name with two types', P + '    a: 1\n    a: [1, 2]\n',
     r'^F: /\*\*\.ros__parameters\.a: given twice with two types \(int, then list of int\); '
     r'rcl keeps both and the node gets one of them by type, not by order$'),
    ('list of lists', P + '    a: [[1, 2]]\n',
     r'^F: /\*\*\.ros__parameters\.a: a list of plain values is needed, got a list in it$'),
    ('list of mappings', P + '    a: [{b: 1}]\n',
     r'^F: /\*\*\.ros__parameters\.a: a list of plain values is needed, got a mapping in it$'),
    ('empty mapping inside a mapping', P + '    g:\n      a: {}\n      b: 1\n    c: 2\n',
     r'^F: /\*\*\.ros__parameters\.g\.a: an empty mapping is not a parameter value'),
    # rcl reads this one right (a is NOT_SET), an empty mapping anywhere else not: refused.
    ('empty mapping as the last value', P + '    b: 1\n    a: {}\n',
     r'^F: /\*\*\.ros__parameters\.a: an empty mapping is not a parameter value'),
    ('top-level scalar', 'hello\n',
     r"^F: line 1: expected a mapping .* at the top level, got the value 'hello'$"),
]


def _values(entries, fqn):
    out = {}
    for _, regex, values, _ in entries:
        if regex.fullmatch(fqn):
            out.update(values)
    return out


def _same(ours, theirs):
    assert sorted(ours) == sorted(theirs), (ours, theirs)
    for name, value in ours.items():
        assert type(theirs[name]) is type(value) and theirs[name] == value, (name, value)


@pytest.mark.parametrize('text, fqn, expected', [f[1:] for f in ACCEPTED],
                         ids=[f[0] for f in ACCEPTED])
def test_accepted_forms(text, fqn, expected):
    _same(_values(parse_params_text(text, 'F'), fqn), expected)


@pytest.mark.parametrize('text, match', [f[1:] for f in REFUSED + STRICTER],
                         ids=[f[0] for f in REFUSED + STRICTER])
def test_refused_forms(text, match):
    with pytest.raises(ParamsFileError, match=match):
        parse_params_text(text, 'F')


def _rcl_reads(tmp_path, text, fqn):
    """Return what real rcl gives node ``fqn`` for this file, or raise RuntimeError."""
    import rclpy
    from rclpy.node import Node
    from rclpy.signals import SignalHandlerOptions

    path = tmp_path / 'params.yaml'
    path.write_text(text)
    namespace, name = fqn.rsplit('/', 1)
    context = rclpy.Context()
    try:
        rclpy.init(args=['x', '--ros-args', '--params-file', str(path)], context=context,
                   signal_handler_options=SignalHandlerOptions.NO)
    except Exception as error:  # noqa: B902 - rclpy's RCLError
        raise RuntimeError(str(error)) from None
    try:
        node = Node(name, namespace=namespace or '/', context=context)
        values = {key: p.value for key, p in node._parameter_overrides.items()}
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)
    return values


@pytest.mark.ros
@pytest.mark.parametrize('text, fqn, expected', [f[1:] for f in ACCEPTED],
                         ids=[f[0] for f in ACCEPTED])
def test_rcl_accepts_the_accepted_forms(tmp_path, text, fqn, expected):
    _same(_rcl_reads(tmp_path, text, fqn), expected)


@pytest.mark.ros
@pytest.mark.parametrize('text', [f[1] for f in REFUSED], ids=[f[0] for f in REFUSED])
def test_rcl_refuses_the_refused_forms(tmp_path, text):
    with pytest.raises(RuntimeError, match="Couldn't parse params file"):
        _rcl_reads(tmp_path, text, '/w0/x')


@pytest.mark.ros
@pytest.mark.parametrize('text', [f[1] for f in STRICTER], ids=[f[0] for f in STRICTER])
def test_rcl_reads_the_forms_we_refuse_otherwise_than_written(tmp_path, text):
    """Check rcl does read these (so refusing them is our choice, documented)."""
    _rcl_reads(tmp_path, text, '/w0/x')


# -- files as launch_ros writes them -----------------------------------------------------------
def _as_launch_ros(values):
    """Return launch_ros's evaluated form of flat parameters: every list a tuple."""
    return {name: tuple(value) if isinstance(value, list) else value
            for name, value in values.items() if value is not None}


def launch_ros_dump(parameters, node='/**'):
    """Return the file launch_ros writes for ``parameters=[{...}]`` (Node, Jazzy)."""
    stream = io.StringIO()
    yaml.dump({node: {'ros__parameters': parameters}}, stream, default_flow_style=False)
    return stream.getvalue()


@pytest.mark.parametrize('config, nodes', [('sim.yaml', files.WORKER_NODES),
                                           ('tuner.yaml', ['tuner'])])
def test_launch_ros_dump_of_the_config_files_gives_the_same_parameters(config, nodes):
    plain = files.check_params_file(ROOT / 'config' / config, nodes)
    for key, _, values, _ in plain:
        text = launch_ros_dump(_as_launch_ros(values))
        assert '!!python/tuple' in text
        entries = parse_params_text(text, 'dump')
        assert entries[0][2] == {name: v for name, v in values.items() if v is not None}
        # The node's own checks pass on the dump as on the file.
        files.check_params_data(entries, 'dump', [n for n in nodes if key.endswith(n)])


def test_a_python_dict_is_read_as_launch_ros_writes_it():
    entries = parse_params_file({'/**': {'ros__parameters': {'workers': ('/w0', '/w1')}}}, 'd')
    assert entries[0][2] == {'workers': ['/w0', '/w1']}


def _launch_modules(monkeypatch):
    import sys

    sys.path.insert(0, str(ROOT / 'test'))
    try:
        from test_launch_file import _load_with_stand_ins, LAUNCH_FILE, TUNE_LAUNCH_FILE
    finally:
        sys.path.remove(str(ROOT / 'test'))
    return (_load_with_stand_ins(monkeypatch, LAUNCH_FILE),
            _load_with_stand_ins(monkeypatch, TUNE_LAUNCH_FILE))


@pytest.mark.parametrize('compose', [True, False])
@pytest.mark.parametrize('free_running', [True, False])
def test_every_launch_parameter_loads_as_launch_ros_passes_it(monkeypatch, tmp_path, compose,
                                                              free_running):
    """Check each parameter of both launch files, dumped as launch_ros dumps it, loads."""
    sim, tune = _launch_modules(monkeypatch)
    monkeypatch.setattr(tune.tempfile, 'tempdir', str(tmp_path))
    sim_yaml, tuner_yaml = str(ROOT / 'config' / 'sim.yaml'), str(ROOT / 'config' / 'tuner.yaml')
    nodes = sim.worker_nodes(2, sim_yaml, free_running, '', compose)
    nodes += tune.SIM.worker_nodes(1, sim_yaml, free_running, '', compose)
    nodes += [tune.tuner_actions(2, tuner_yaml)[0]]
    checked = 0
    for node in nodes:
        executable = node.kwargs['executable']
        targets = files.WORKER_NODES if executable == 'worker' else [executable]
        for parameters in node.kwargs['parameters']:
            if isinstance(parameters, dict):
                text = launch_ros_dump(_as_launch_ros(parameters))
                entries = parse_params_text(text, 'dump')
                assert entries[0][2] == parameters
                files.check_params_data(entries, 'dump', targets)
            else:
                assert '!!' not in pathlib.Path(parameters).read_text()
                files.check_params_file(parameters, targets)
            checked += 1
    assert checked >= len(nodes)


# -- --gains-file in every form -----------------------------------------------------------------
GAINS = {'joint1': {'p': 5000.0, 'd': 100.0}, 'joint2': {'p': 1500.0, 'd': 40.0}}
GAINS_FORMS = {
    'written': None,
    'nested': '/**/pd_controller:\n  ros__parameters:\n    gains:\n'
              '      joint1: {p: 5000.0, d: 100.0}\n      joint2: {p: 1500.0, d: 40.0}\n',
    'dotted': '/**/pd_controller:\n  ros__parameters:\n    gains.joint1.p: 5000.0\n'
              '    gains.joint1.d: 100.0\n    gains.joint2.p: 1500.0\n    gains.joint2.d: 40.0\n',
    'all nodes': '/**:\n  ros__parameters:\n    gains:\n      joint1: {p: 5000, d: 100.0}\n'
                 '      joint2: {p: 1500.0, d: 40.0}\n',
    'namespaced': '/w0/pd_controller:\n  ros__parameters:\n    gains.joint1.p: 5000.0\n'
                  '    gains.joint1.d: 100.0\n    gains.joint2.p: 1500.0\n'
                  '    gains.joint2.d: 40.0\n',
    'nested namespace': 'w1:\n  pd_controller:\n    ros__parameters:\n      gains:\n'
                        '        joint1: {p: 5000.0, d: 100.0}\n'
                        '        joint2: {p: 1500.0, d: 40.0}\n',
    'ros2 param dump': '/w0/pd_controller:\n  ros__parameters:\n    control_period: 0.001\n'
                       '    gains:\n      joint1:\n        d: 100.0\n        p: 5000\n'
                       '      joint2:\n        d: 40.0\n        p: 1500.0\n    joints:\n'
                       '    - joint1\n    - joint2\n    qos_overrides:\n'
                       '      /parameter_events:\n        publisher:\n'
                       '          depth: 1000\n          durability: volatile\n'
                       '    start_type_description_service: true\n    use_sim_time: true\n',
    'launch_ros dump': launch_ros_dump({'gains.joint1.d': 100.0, 'gains.joint1.p': 5000.0,
                                        'gains.joint2.d': 40.0, 'gains.joint2.p': 1500.0,
                                        'joints': ('joint1', 'joint2')}),
    'several entries': '/**:\n  ros__parameters:\n    use_sim_time: true\n'
                       '    gains.joint1.p: 1.0\n/**/pd_controller:\n  ros__parameters:\n'
                       '    gains.joint1.p: 5000.0\n    gains.joint1.d: 100.0\n'
                       '    gains.joint2.p: 1500.0\n    gains.joint2.d: 40.0\n'
                       '/**/plant:\n  ros__parameters:\n    substeps: 4\n',
    'joint_trajectory_controller': 'arm_controller:\n  ros__parameters:\n'
                                   '    joints: [joint1, joint2]\n    gains:\n'
                                   '      joint1: {p: 5000.0, i: 0.0, d: 100.0, '
                                   'i_clamp_max: 1.0, i_clamp_min: -1.0, '
                                   'ff_velocity_scale: 0.0}\n'
                                   '      joint2: {p: 1500.0, d: 40.0}\n',
    'tune --json': json.dumps({'gains': GAINS, 'cost': 1.0}),
}


def _gains_file(tmp_path, form):
    from mjopd_ros.params.gains import write_gains

    path = tmp_path / f'{form.replace(" ", "_")}.yaml'
    if GAINS_FORMS[form] is None:
        write_gains(path, (5000.0, 1500.0), (100.0, 40.0))
    else:
        path.write_text(GAINS_FORMS[form])
    return path


@pytest.mark.parametrize('form', list(GAINS_FORMS))
def test_gains_file_forms_give_the_same_gains(tmp_path, form):
    path = _gains_file(tmp_path, form)
    assert read_gains(path) == ((5000.0, 1500.0), (100.0, 40.0))
    gains = read_gains_by_joint(path)
    assert list(gains) == ['joint1', 'joint2']
    assert {joint: {k: gains[joint][k] for k in 'pd'} for joint in gains} == GAINS


def test_gains_by_joint_any_joint_names_in_file_order_with_i_terms(tmp_path):
    path = tmp_path / 'ur.yaml'
    path.write_text('/**/pd_controller:\n  ros__parameters:\n'
                    '    gains.shoulder_pan_joint.p: 10.0\n    gains.shoulder_pan_joint.d: 1\n'
                    '    gains.shoulder_pan_joint.i: 0.5\n'
                    '    gains.shoulder_pan_joint.i_clamp_max: 2.0\n'
                    '    gains.shoulder_pan_joint.i_clamp_min: -2.0\n'
                    '    gains.elbow_joint.p: 3.0\n    gains.elbow_joint.d: 0.25\n')
    assert read_gains_by_joint(path) == {
        'shoulder_pan_joint': {'p': 10.0, 'd': 1.0, 'i': 0.5, 'i_clamp_max': 2.0,
                               'i_clamp_min': -2.0},
        'elbow_joint': {'p': 3.0, 'd': 0.25}}
    assert list(read_gains_by_joint(path)) == ['shoulder_pan_joint', 'elbow_joint']
    with pytest.raises(GainsFileError, match=r'ur\.yaml: gains\.joint1 needs keys p and d '
                                             r'\(the file has gains for shoulder_pan_joint, '
                                             r'elbow_joint\)$'):
        read_gains(path)


@pytest.mark.parametrize('text, match', [
    ('/**/plant:\n  ros__parameters:\n    substeps: 4\n',
     r'F: no pd_controller gains found \(expected gains\.<joint>\.p and \.d under '
     r'ros__parameters\)$'),
    ('/w0/pd_controller:\n  ros__parameters:\n    gains.joint1.p: 1.0\n    gains.joint1.d: 2.0\n'
     '/w1/pd_controller:\n  ros__parameters:\n    gains.joint1.p: 3.0\n'
     '    gains.joint1.d: 2.0\n',
     r'F: different gains for /w0/pd_controller and /w1/pd_controller; give the gains of one '
     r'pd_controller$'),
    ('a:\n  ros__parameters:\n    gains.j.p: 1.0\n    gains.j.d: 1.0\n'
     'b:\n  ros__parameters:\n    gains.j.p: 2.0\n    gains.j.d: 1.0\n',
     r'F: gains for several nodes \(a, b\) and none for pd_controller; give one$'),
    ('/**:\n  ros__parameters:\n    gains.joint1.p: 1.0\n',
     r'F: gains\.joint1 needs keys p and d$'),
    ('/**:\n  ros__parameters:\n    gains.joint1.p: -1.0\n    gains.joint1.d: 1.0\n',
     r'F: gains\.joint1\.p must be a finite number >= 0, got -1\.0$'),
    ('/**:\n  ros__parameters:\n    gains.joint1.p: .nan\n    gains.joint1.d: 1.0\n',
     r'F: gains\.joint1\.p must be a finite number >= 0, got nan$'),
    ('/**:\n  ros__parameters:\n    gains.joint1.p: true\n    gains.joint1.d: 1.0\n',
     r'F: gains\.joint1\.p must be a finite number >= 0, got True$'),
    ('/**:\n  ros__parameters:\n    gains.joint1.p: 1.0\n    gains.joint1.d: 1.0\n'
     '    gains.joint1.i_clamp_min: 2.0\n    gains.joint1.i_clamp_max: 1.0\n',
     r'F: gains\.joint1: i_clamp_min 2\.0 is above i_clamp_max 1\.0$'),
    ('/**:\n  ros__parameters:\n    gains.joint1.p: 1.0\n    gains.joint1.d: &x 1.0\n'
     '    gains.joint2.p: *x\n', r'F: line 5: aliases \(\*name\) are not supported'),
    ('{"gains": []}', r'F: "gains" must map joint names to \{"p": \.\., "d": \.\.\}$'),
])
def test_bad_gains_files(tmp_path, text, match):
    path = tmp_path / 'F'
    path.write_text(text)
    with pytest.raises(GainsFileError, match=f'^{re.escape(str(tmp_path))}/{match}'):
        read_gains_by_joint(path)


def _rollout_json(path):
    out = io.StringIO()
    with redirect_stdout(out):
        status = cli.main(['rollout', '--gains-file', str(path), '--duration', '0.2', '--json'])
    assert status in (0, None)
    return json.loads(out.getvalue())


def test_rollout_gains_file_forms_give_the_same_rollout(tmp_path):
    """Check ``mjopd rollout --gains-file F --json`` is the same for every form of F."""
    reference = _rollout_json(_gains_file(tmp_path, 'written'))
    for form in ('dotted', 'all nodes', 'namespaced', 'nested namespace', 'ros2 param dump',
                 'launch_ros dump', 'joint_trajectory_controller'):
        assert _rollout_json(_gains_file(tmp_path, form)) == reference, form
