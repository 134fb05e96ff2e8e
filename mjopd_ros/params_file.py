"""
Check a ROS 2 parameters file before the nodes that will read it are started.

:func:`check_params_file` loads the file safely (a SafeLoader: no Python
objects are constructed, ``!!python/...`` tags are refused), requires the
layout ROS 2 reads::

    /**/plant:                # a node name or pattern (*, **), with or without a leading /
      ros__parameters:
        substeps: 4
        link: {m1: 23.9}      # nested mappings are dotted names: link.m1

and checks what ROS itself would refuse late or not name (a value that is
missing, a list of mixed types). For every entry that applies to one of the
given nodes it then checks the parameters the way the node does at start:
an undeclared name is refused (as the node refuses it) and the values go
through the node's own validators (:func:`mjopd_ros.nodes.plant.plant_config`,
:func:`mjopd_ros.nodes.trajectory_publisher.plan_from_values`,
:func:`mjopd_ros.nodes.params.check_gain_value`,
:func:`mjopd_ros.config.tuner.tuner_config`). Entries that match none of the
nodes are ignored, as ROS ignores them. Scalars are typed as rcl types them
(``1e3`` is a double, ``~`` and ``1_000`` are strings, ``yes`` is true), so
the values checked are the values the node would get. Every error is one
line ``FILE: KEY: what is wrong`` naming the key, e.g.
``sim.yaml: /**/plant.ros__parameters.link.m3: unknown parameter of plant``.

Stricter than rcl: duplicate keys, YAML aliases, an entry with keys besides
``ros__parameters`` (rcl's nested-namespace form) and tags outside the YAML
core schema are refused.
"""

import argparse
import difflib
import math
import os
import re
import sys

import yaml

ROS_PARAMETERS = 'ros__parameters'

WORKER_NODES = ('plant', 'pd_controller', 'trajectory_publisher')
"""The nodes of one worker graph (what ``mjopd sim``, ``tune`` and ``demo`` start)."""

_NAME_TOKEN = re.compile(r'\*\*?|[A-Za-z_][A-Za-z0-9_]*')


class ParamsFileError(ValueError):
    """A parameters file that cannot be used; the message is ``FILE: KEY: what is wrong``."""

    def __init__(self, message):
        super().__init__(' '.join(str(message).splitlines()))


class _NoValue:
    """An empty plain scalar (``key:`` with nothing after it), which rcl refuses."""

    def __repr__(self):
        return 'no value'


NO_VALUE = _NoValue()


# -- rcl's scalar typing ------------------------------------------------------------------
_TRUE = {'Y', 'y', 'yes', 'Yes', 'YES', 'true', 'True', 'TRUE', 'on', 'On', 'ON'}
_FALSE = {'N', 'n', 'no', 'No', 'NO', 'false', 'False', 'FALSE', 'off', 'Off', 'OFF'}
_YAML_SPECIAL = {'.nan': math.nan, '.NaN': math.nan, '.NAN': math.nan}
_YAML_SPECIAL.update({f'{sign}{inf}': -math.inf if sign == '-' else math.inf
                      for sign in ('', '+', '-') for inf in ('.inf', '.Inf', '.INF')})
_C_INT = re.compile(r'[+-]?(0[xX][0-9a-fA-F]+|0[0-7]*|[1-9][0-9]*)')
_C_FLOAT = re.compile(r'[+-]?((\d+\.?\d*|\.\d+)([eE][+-]?\d+)?|inf(inity)?|nan(\(\w*\))?)',
                      re.IGNORECASE)
_C_HEX_FLOAT = re.compile(r'[+-]?0[xX]([0-9a-fA-F]+\.?[0-9a-fA-F]*|\.[0-9a-fA-F]+)'
                          r'([pP][+-]?\d+)?')
_INT64 = (-2 ** 63, 2 ** 63 - 1)


def _c_int(text):
    """Return ``strtol(text, 0)`` when it takes the whole text and is in range, else None."""
    match = _C_INT.fullmatch(text)
    if match is None:
        return None
    digits = match.group(1)
    sign = -1 if text.startswith('-') else 1
    if digits[:2] in ('0x', '0X'):
        value = int(digits[2:], 16)
    elif digits.startswith('0'):
        value = int(digits, 8)
    else:
        value = int(digits)
    value *= sign
    return value if _INT64[0] <= value <= _INT64[1] else None  # ERANGE: tried as a double


def _c_double(text):
    """Return ``strtod(text)`` when it takes the whole text without ERANGE, else None."""
    if text in _YAML_SPECIAL:
        return _YAML_SPECIAL[text]
    if _C_HEX_FLOAT.fullmatch(text):
        value = float.fromhex(text)
        mantissa = re.split('[pP]', text)[0].lstrip('+-')[2:]
    elif _C_FLOAT.fullmatch(text):
        value = float(re.sub(r'\(.*\)', '', text))
        if text.lstrip('+-')[:1] in 'iInN':
            return value  # inf, infinity, nan: spelled out, not an overflow.
        mantissa = re.split('[eE]', text)[0]
    else:
        return None
    if math.isinf(value) or 0.0 < abs(value) < sys.float_info.min:
        return None  # Overflow or underflow (ERANGE): rcl keeps the text as a string.
    if value == 0.0 and re.search('[1-9a-fA-F]', mantissa):
        return None  # Underflow to zero.
    return value


def rcl_scalar(text):
    """
    Return a plain (unquoted) YAML scalar typed as rcl types it.

    bool (rcl's spellings), then int (C ``strtol`` base 0, int64), then
    double (C ``strtod`` and YAML's ``.inf``/``.nan``), else the string.
    """
    if text in _TRUE:
        return True
    if text in _FALSE:
        return False
    value = _c_int(text)
    if value is not None:
        return value
    value = _c_double(text)
    return text if value is None else value


# -- safe loading -------------------------------------------------------------------------
class _Loader(yaml.SafeLoader):
    """A SafeLoader with rcl's scalar typing, string keys, no aliases or duplicate keys."""

    yaml_implicit_resolvers = {}

    def compose_node(self, parent, index):
        """Refuse an alias (``*name``), which rcl refuses too."""
        if self.check_event(yaml.AliasEvent):
            raise yaml.composer.ComposerError(
                None, None, 'aliases (*name) are not supported in ROS 2 parameter files',
                self.peek_event().start_mark)
        return super().compose_node(parent, index)

    def construct_mapping(self, node, deep=False):
        """Return a mapping whose keys are the keys' text; refuse duplicate and complex keys."""
        if not isinstance(node, yaml.MappingNode):
            raise yaml.constructor.ConstructorError(
                None, None, f'expected a mapping, found {node.id}', node.start_mark)
        mapping = {}
        for key_node, value_node in node.value:
            if not isinstance(key_node, yaml.ScalarNode):
                raise yaml.constructor.ConstructorError(
                    None, None, 'a key must be a name, not a list or mapping',
                    key_node.start_mark)
            if key_node.value in mapping:
                raise yaml.constructor.ConstructorError(
                    None, None, f'duplicate key {key_node.value!r}', key_node.start_mark)
            mapping[key_node.value] = self.construct_object(value_node, deep=deep)
        return mapping


def _construct_plain(loader, node):
    return NO_VALUE if node.value == '' else rcl_scalar(node.value)


# Every plain scalar resolves to this tag (quoted ones stay strings); explicit tags keep the
# safe constructors, and any other tag (e.g. !!python/object) has no constructor.
_Loader.add_implicit_resolver('!rcl-plain', re.compile(r'.*', re.DOTALL), None)
_Loader.add_constructor('!rcl-plain', _construct_plain)


def load_params_yaml(text, path='<string>'):
    """
    Return the YAML document in ``text`` loaded safely, with rcl's scalar typing.

    Raises
    ------
    ParamsFileError
        For YAML syntax errors, tags outside the core schema (nothing is
        constructed), aliases and duplicate keys; the message gives the line.

    """
    try:
        return yaml.load(text, Loader=_Loader)  # A SafeLoader: constructs no objects.
    except yaml.MarkedYAMLError as error:
        mark = error.problem_mark or error.context_mark
        where = f'line {mark.line + 1}: ' if mark is not None else ''
        problem = error.problem or error.context or 'not valid YAML'
        if isinstance(error, yaml.constructor.ConstructorError) and ' for the tag ' in problem:
            tag = problem.split(' for the tag ', 1)[1].strip("'")
            tag = tag.replace('tag:yaml.org,2002:', '!!')
            problem = f'tag {tag} refused (loaded safely: plain YAML values only)'
        raise ParamsFileError(f'{path}: {where}{problem}') from None
    except yaml.YAMLError as error:
        raise ParamsFileError(f'{path}: not valid YAML: {error}') from None


# -- layout ---------------------------------------------------------------------------------
def _describe(value):
    if value is NO_VALUE:
        return 'no value'
    if isinstance(value, dict):
        return 'a mapping'
    if isinstance(value, list):
        return 'a list'
    return f'{type(value).__name__} {value!r}'


def _flatten(mapping, prefix, out, key_of, where):
    for key, value in mapping.items():
        name = f'{prefix}{key}'
        at = f'{where}.{name}'
        if not key:
            raise ParamsFileError(f'{at}: empty parameter name')
        if isinstance(value, dict):
            if value:
                _flatten(value, f'{name}.', out, key_of, where)
                continue
            value = None  # rcl: an empty mapping is a parameter that is NOT_SET.
        elif isinstance(value, list):
            value = _list_value(value, at)
        elif value is NO_VALUE:
            raise ParamsFileError(f'{at}: no value')
        elif type(value) not in (bool, int, float, str):
            raise ParamsFileError(f'{at}: {_describe(value)} is not a parameter value')
        if name in out:
            raise ParamsFileError(f'{at}: given twice in this entry')
        out[name] = value
        key_of[name] = at


def _list_value(items, at):
    if not items:
        return None  # rcl: an empty list is a parameter that is NOT_SET.
    kinds = []
    for item in items:
        if type(item) not in (bool, int, float, str):
            raise ParamsFileError(f'{at}: a list of plain values is needed, got '
                                  f'{_describe(item)} in it')
        kinds.append(type(item))
    if len(set(kinds)) > 1:
        names = sorted({kind.__name__ for kind in kinds})
        raise ParamsFileError(f'{at}: a list must hold one type (ROS has no mixed lists), '
                              f'got {" and ".join(names)} in {items!r}')
    return list(items)


def _pattern(key, path):
    name = key if key.startswith('/') else f'/{key}'
    tokens = name[1:].split('/')
    if not all(_NAME_TOKEN.fullmatch(token) for token in tokens):
        raise ParamsFileError(f'{path}: {key}: not a node name or pattern (names, / and the '
                              f'wildcards * and **)')
    return re.compile(name.replace('/*', r'(/\w+)'))  # As rclpy matches node names.


def parse_params_file(data, path):
    """
    Return the entries of a loaded parameters file, in file order.

    Returns
    -------
    list of tuple
        ``(key, regex, {dotted name: value}, {dotted name: location})``, the
        location being ``'FILE: KEY.ros__parameters.NAME'``; a value is None
        where ROS sets nothing (an empty list or mapping).

    Raises
    ------
    ParamsFileError
        If ``data`` is not a mapping of node names to ``{ros__parameters: mapping}``
        or holds a value ROS cannot read.

    """
    if data is None:
        raise ParamsFileError(f'{path}: empty file: expected a mapping of node names to '
                              f'{{{ROS_PARAMETERS}: ...}}')
    if not isinstance(data, dict):
        raise ParamsFileError(f'{path}: expected a mapping of node names to '
                              f'{{{ROS_PARAMETERS}: ...}} at the top level, got '
                              f'{_describe(data)}')
    entries = []
    for key, section in data.items():
        regex = _pattern(key, path)
        if not isinstance(section, dict) or set(section) != {ROS_PARAMETERS}:
            if not isinstance(section, dict):
                got = _describe(section)
            elif not section:
                got = 'an empty mapping'
            else:
                got = f'the keys {", ".join(map(repr, section))}'
            raise ParamsFileError(f'{path}: {key}: expected exactly the key {ROS_PARAMETERS}, '
                                  f'got {got}')
        parameters = section[ROS_PARAMETERS]
        where = f'{path}: {key}.{ROS_PARAMETERS}'
        if not isinstance(parameters, dict):
            raise ParamsFileError(f'{where}: expected a mapping of parameters, got '
                                  f'{_describe(parameters)}')
        values, key_of = {}, {}
        _flatten(parameters, '', values, key_of, where)
        entries.append((key, regex, values, key_of))
    return entries


# -- the nodes' own checks ----------------------------------------------------------------
def _parameter_type(value):
    from rclpy.parameter import Parameter

    return Parameter.Type.from_parameter_value(value).value


class _NodeSpec:
    """The parameters of one of our nodes: defaults, declared names, the node's validation."""

    def __init__(self, defaults, validate, known=None):
        self.defaults = defaults
        self.validate = validate
        self.known = known or (lambda values: set(self.defaults))


def _plant_spec():
    from mjopd_ros.nodes import params
    from mjopd_ros.nodes import plant

    def validate(values):
        params.to_bool(values['lockstep'], 'lockstep')
        plant.plant_config(values)

    return _NodeSpec(dict(plant.PARAMETERS, joints=list(params.DEFAULT_JOINTS), lockstep=True),
                     validate)


def _pd_controller_spec():
    from mjopd_ros.core import gains
    from mjopd_ros.nodes import params
    from mjopd_ros.nodes import pd_controller

    kp, kd = gains.preset(pd_controller.DEFAULT_PRESET)
    defaults = {'joints': list(params.DEFAULT_JOINTS)}
    for index, joint in enumerate(params.DEFAULT_JOINTS):
        defaults[f'gains.{joint}.p'] = float(kp[index])
        defaults[f'gains.{joint}.d'] = float(kd[index])

    def known(values):
        return {'joints'} | set(params.gain_parameter_names(params.to_joints(values['joints'])))

    def validate(values):
        for name in sorted(known(values) - {'joints'}):
            if name in values:
                params.check_gain_value(_parameter_type(values[name]), values[name], name)

    return _NodeSpec(defaults, validate, known)


def _trajectory_publisher_spec():
    from mjopd_ros.nodes import params
    from mjopd_ros.nodes import trajectory_publisher

    def validate(values):
        joints = params.to_joints(values['joints'])
        params.to_bool(values['lockstep'], 'lockstep')
        trajectory_publisher.plan_from_values(values, len(joints),
                                              max_samples=params.BURST_DEPTH)

    return _NodeSpec(dict(trajectory_publisher.PARAMETERS,
                          joints=list(params.DEFAULT_JOINTS), lockstep=True), validate)


def _tuner_spec():
    from mjopd_ros.config import tuner

    return _NodeSpec(dict(tuner.PARAMETERS), tuner.tuner_config)


NODE_SPECS = {'plant': _plant_spec, 'pd_controller': _pd_controller_spec,
              'trajectory_publisher': _trajectory_publisher_spec, 'tuner': _tuner_spec}
"""The nodes :func:`check_params_file` knows, by node name."""


def _locate(message, key_of):
    """
    Return (key, reason) for a validator's message, which starts with the parameter name.

    ``key`` is the file key of that parameter (of the first one given in the
    file, for ``a/b ...`` naming several), or None if the message names none
    of the file's parameters; ``reason`` drops the name when the key shows it.
    """
    match = re.match(r'([\w.]+(?:/[\w.]+)*)(: | )', message)
    if match is None:
        return None, message
    names = match.group(1).split('/')
    given = [name for name in names if name in key_of]
    if not given:
        return None, message
    if len(names) > 1:
        return key_of[given[0]], message
    return key_of[given[0]], message[match.end():]


def _check_node(node, overrides, key_of, entry):
    """Check the merged ``overrides`` of one node as the node does at start."""
    from mjopd_ros.nodes import params

    spec = NODE_SPECS[node]()
    values = dict(spec.defaults)
    values.update(overrides)
    try:
        known = spec.known(values)
    except params.ParameterError as error:
        where, reason = _locate(str(error), key_of)
        raise ParamsFileError(f'{where or entry}: {reason}') from None
    for name in overrides:  # In file order.
        value = overrides[name]
        if name.startswith(params.QOS_OVERRIDES_PREFIX):
            continue
        if name in params.ROS_BUILTIN_PARAMETERS:  # rclpy's own, all booleans
            if not isinstance(value, bool):
                raise ParamsFileError(f'{key_of[name]}: must be true or false, got {value!r}')
            continue
        if name not in known:
            close = difflib.get_close_matches(name, sorted(known), n=1)
            hint = f' (did you mean {close[0]}?)' if close else ''
            raise ParamsFileError(f'{key_of[name]}: unknown parameter of {node}{hint}')
    try:
        spec.validate(values)
    except ValueError as error:  # ParameterError, or the core's reason for a bad plan.
        where, reason = _locate(' '.join(str(error).splitlines()), key_of)
        raise ParamsFileError(f'{where or entry}: {reason}') from None


def _candidate_names(entries, node, namespaces):
    """Return the fully qualified names of ``node`` that the entries may apply to."""
    if namespaces is not None:
        return [f'{ns.rstrip("/")}/{node}' for ns in namespaces]
    names = []
    for key, _, _, _ in entries:
        tokens = (key if key.startswith('/') else f'/{key}')[1:].split('/')
        if tokens[-1] not in ('*', '**', node):
            continue
        namespace = ''.join(f'/{"x" if token == "*" else token}' for token in tokens[:-1]
                            if token != '**')
        if f'{namespace}/{node}' not in names:
            names.append(f'{namespace}/{node}')
    return names


def check_params_data(data, path, nodes=WORKER_NODES, namespaces=None):
    """
    Check loaded parameters-file data; see :func:`check_params_file`.

    Returns
    -------
    list of tuple
        The entries, as :func:`parse_params_file` returns them.

    """
    entries = parse_params_file(data, path)
    for node in nodes:
        for fqn in _candidate_names(entries, node, namespaces):
            overrides, key_of, entry = {}, {}, None
            for key, regex, values, keys in entries:  # Later entries win, as in rclpy.
                if regex.fullmatch(fqn):
                    overrides.update(values)
                    key_of.update(keys)
                    entry = f'{path}: {key}.{ROS_PARAMETERS}'
                    if key.split('/')[-1] != node:
                        entry = f'{entry} (for {node})'
            if entry is not None:
                _check_node(node, overrides, key_of, entry)
    return entries


def check_params_file(path, nodes=WORKER_NODES, namespaces=None):
    """
    Check a ROS 2 parameters file for ``nodes``; raise ParamsFileError naming the bad key.

    Parameters
    ----------
    path : str or os.PathLike
        The file.
    nodes : iterable of str
        Names of our nodes that will read it (keys of :data:`NODE_SPECS`);
        empty: check only the YAML and the layout.
    namespaces : iterable of str, optional
        The namespaces the nodes run in ('' = root). Default: any namespace
        (the node name each entry names is checked, with every entry that
        matches it).

    Returns
    -------
    list of tuple
        The entries, as :func:`parse_params_file` returns them.

    Raises
    ------
    ParamsFileError
        One line ``FILE: KEY: what is wrong``.

    """
    path = os.fspath(path)
    try:
        with open(path, encoding='utf-8') as handle:
            text = handle.read()
    except OSError as error:
        raise ParamsFileError(f'{path}: cannot read ({error.strerror})') from None
    except UnicodeDecodeError:
        raise ParamsFileError(f'{path}: not a UTF-8 text file') from None
    data = load_params_yaml(text, path)
    return check_params_data(data, path, nodes, namespaces)


def worker_params_file(text):
    """Argparse type of ``--params-file`` for worker nodes: the path, checked before any start."""
    if not os.path.isfile(text):
        raise argparse.ArgumentTypeError(f'no such file: {text}')
    try:
        check_params_file(text, WORKER_NODES)
    except ParamsFileError as error:
        raise argparse.ArgumentTypeError(str(error)) from None
    return text


def ros_args_params_files(args):
    """Return the files given with ``--params-file`` inside ``--ros-args`` in ``args``."""
    files = []
    inside = False
    tokens = list(args)
    for index, token in enumerate(tokens):
        if token == '--ros-args':
            inside = True
        elif token == '--':
            inside = False
        elif inside and token == '--params-file' and index + 1 < len(tokens):
            files.append(tokens[index + 1])
    return files
