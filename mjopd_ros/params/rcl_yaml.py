"""
Read a ROS 2 parameters file as rcl reads it.

:func:`parse_params_text` is the one loader of the package: it walks the
YAML events as rcl_yaml_param_parser (rcl, Jazzy, ``src/parse.c``) does and
returns each node entry's parameters under their dotted names. Accepted as
rcl accepts them: nested and dotted parameter names, node names nested as
namespaces (``w0: {plant: {ros__parameters: ...}}`` is ``w0/plant``),
``/**``, ``/*``, namespaced and fully qualified names, several entries and
documents (one name's entries merge, later values win), anchors, tags
(ignored, as rcl ignores them, except ``!!str``, which makes a string:
``!!python/tuple`` as ``yaml.dump`` writes a tuple is a list), block
scalars, empty files. Refused as rcl refuses them: aliases, empty keys and
values, mixed lists, values outside ``ros__parameters``, bad node names.
Refused although rcl reads them, because rcl then gives other names or
values than the file says: an empty mapping as a value, a list holding
lists or mappings, one parameter given twice with two types, keys beside
``ros__parameters``. Nothing is ever constructed from a tag. Scalars are
typed as rcl types them (:func:`rcl_scalar`: ``1e3`` is a double, ``~`` and
``1_000`` are strings, ``yes`` is true). Every error is one
:class:`ParamsFileError` line naming the file and the key or line.
:mod:`mjopd_ros.params.files` checks the values. docs/design.md, "Parameter
files as rcl reads them", has the table of every form.
"""

import math
import re
import sys

import yaml

ROS_PARAMETERS = 'ros__parameters'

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


# -- the event walk of rcl_yaml_param_parser ----------------------------------------------
_STR_TAG = 'tag:yaml.org,2002:str'
_QUOTED = ("'", '"')


class Entries(list):
    """The entries of a parameters file, as :func:`parse_params_text` returns them."""


def _line(event):
    return event.start_mark.line + 1


def _kind(value):
    if isinstance(value, list):
        return f'list of {type(value[0]).__name__}'
    return type(value).__name__


class _Walk:
    """rcl's walk over the YAML events of one file, into entries in order of first appearance."""

    def __init__(self, events, path):
        self.events = events
        self.index = 0
        self.path = path
        self.entries = {}  # node name as rcl keeps it -> (values, key_of, first key)

    def error(self, event, what):
        """Return the error ``FILE: line N: what``."""
        return ParamsFileError(f'{self.path}: line {_line(event)}: {what}')

    def take(self):
        event = self.events[self.index]
        self.index += 1
        if isinstance(event, yaml.AliasEvent):
            raise self.error(event, 'aliases (*name) are not supported in ROS 2 parameter '
                                    'files (rcl: "Will not support aliasing")')
        return event

    def peek(self):
        return self.events[self.index]

    def skip(self):
        """Skip one node (a scalar, or a whole sequence or mapping)."""
        depth = 0
        while True:
            event = self.take()
            if isinstance(event, (yaml.SequenceStartEvent, yaml.MappingStartEvent)):
                depth += 1
            elif isinstance(event, (yaml.SequenceEndEvent, yaml.MappingEndEvent)):
                depth -= 1
            if depth == 0:
                return

    def key(self, where):
        event = self.take()
        if isinstance(event, yaml.SequenceStartEvent):
            raise self.error(event, f'{where}a list cannot be a key (rcl: "Sequences cannot '
                                    f'be key")')
        if isinstance(event, yaml.MappingStartEvent):
            raise self.error(event, f'{where}a mapping cannot be a key')
        if event.value == '':
            raise self.error(event, f'{where}empty key (rcl: "No key")')
        return event.value

    def run(self):
        while not isinstance(self.peek(), yaml.StreamEndEvent):
            event = self.take()
            if isinstance(event, yaml.DocumentStartEvent):
                if isinstance(self.peek(), yaml.DocumentEndEvent):
                    continue
                event = self.take()
                if not isinstance(event, yaml.MappingStartEvent):
                    self.index -= 1
                    self.skip()
                    what = 'a list' if isinstance(event, yaml.SequenceStartEvent) else (
                        f'the value {event.value!r}')
                    raise self.error(event, f'expected a mapping of node names to '
                                            f'{{{ROS_PARAMETERS}: ...}} at the top level, got '
                                            f'{what}')
                self.nodes([])
        entries = Entries()
        for name, (values, key_of, key) in self.entries.items():
            entries.append((key, _pattern(name, self.path), values, key_of))
        return entries

    def nodes(self, tokens):
        """Walk a mapping of node names (or namespaces) whose start event has been read."""
        seen = []
        while not isinstance(self.peek(), yaml.MappingEndEvent):
            start = self.peek()
            key = self.key(f'{"/".join(tokens)}: ' if tokens else '')
            seen.append(key)
            params = [k for k in seen if k.startswith(ROS_PARAMETERS)]  # rcl: first 15 chars
            if params and len(seen) > 1:
                raise self.error(start, f'{"/".join(tokens)}: expected exactly the key '
                                        f'{ROS_PARAMETERS}, got the keys '
                                        f'{", ".join(map(repr, seen))}')
            if params:
                if not tokens:
                    raise self.error(start, f'no node name before {ROS_PARAMETERS} (rcl: '
                                            f'"There are no node names before '
                                            f'{ROS_PARAMETERS}")')
                self.parameters('/'.join(tokens))
                continue
            event = self.take()
            if isinstance(event, yaml.MappingStartEvent):
                self.nodes(tokens + [key])
                continue
            got = 'a list' if isinstance(event, yaml.SequenceStartEvent) else (
                'no value' if event.value == '' else f'the value {event.value!r}')
            raise self.error(event, f'{"/".join(tokens + [key])}: expected a mapping with the '
                                    f'key {ROS_PARAMETERS}, got {got} (rcl: "Cannot have a '
                                    f'value before {ROS_PARAMETERS}")')
        self.take()

    def parameters(self, name):
        """Walk the value of ``ros__parameters`` of node ``name`` (as rcl joins it)."""
        _pattern(name, self.path)  # rcl validates the name before reading its parameters.
        event = self.take()
        label = f'{name}.{ROS_PARAMETERS}'
        if not isinstance(event, yaml.MappingStartEvent):
            if isinstance(event, yaml.SequenceStartEvent):
                self.index -= 1
                self.skip()
                got = 'a list'
            else:
                got = 'no value' if event.value == '' else f'the value {event.value!r}'
            raise ParamsFileError(f'{self.path}: {label}: expected a mapping of parameters, '
                                  f'got {got}')
        values, key_of, _ = self.entries.setdefault(name, ({}, {}, name))
        self.mapping('', values, key_of, label)

    def mapping(self, prefix, values, key_of, label):
        """Walk a mapping of parameters whose start event has been read."""
        while not isinstance(self.peek(), yaml.MappingEndEvent):
            key = self.key(f'{label}.{prefix}'.rstrip('.') + ': ')
            name = f'{prefix}{key}'
            at = f'{self.path}: {label}.{name}'
            event = self.take()
            if isinstance(event, yaml.MappingStartEvent):
                if isinstance(self.peek(), yaml.MappingEndEvent):
                    raise ParamsFileError(f'{at}: an empty mapping is not a parameter value '
                                          f'(rcl then reads the names after it wrongly)')
                self.mapping(f'{name}.', values, key_of, label)
                continue
            if isinstance(event, yaml.SequenceStartEvent):
                value = self.sequence(at)
            else:
                value = self.scalar(event, at)
            old = values.get(name)
            if name in values and value is None:
                continue  # rcl: an empty list sets nothing, the earlier value stays.
            if old is not None and _kind(old) != _kind(value):
                raise ParamsFileError(f'{at}: given twice with two types ({_kind(old)}, then '
                                      f'{_kind(value)}); rcl keeps both and the node gets one '
                                      f'of them by type, not by order')
            values[name] = value  # Later wins, in the place of the first (as rcl).
            key_of[name] = at
        self.take()

    def sequence(self, at):
        items = []
        while True:
            event = self.take()
            if isinstance(event, yaml.SequenceEndEvent):
                break
            if not isinstance(event, yaml.ScalarEvent):
                inner = 'list' if isinstance(event, yaml.SequenceStartEvent) else 'mapping'
                raise ParamsFileError(f'{at}: a list of plain values is needed, got a {inner} '
                                      f'in it')
            items.append(self.scalar(event, at))
        return _list_value(items, at)

    def scalar(self, event, at):
        if event.style not in _QUOTED and event.value == '':
            raise ParamsFileError(f'{at}: no value')
        if event.tag == _STR_TAG or event.style in _QUOTED:
            return event.value
        return rcl_scalar(event.value)  # Plain and block scalars; any other tag is ignored.


def parse_params_text(text, path='<string>'):
    """
    Return the entries of a parameters file's text, read as rcl reads it.

    Parameters
    ----------
    text : str
        The YAML text.
    path : str
        The file, for messages.

    Returns
    -------
    Entries
        A list of ``(key, regex, {dotted name: value}, {dotted name: location})``
        in order of first appearance (entries of one node name merged), the
        location being ``'FILE: KEY.ros__parameters.NAME'``; a value is None
        where ROS sets nothing (an empty list).

    Raises
    ------
    ParamsFileError
        One line naming the file and the key or line.

    """
    try:
        events = list(yaml.parse(text, Loader=yaml.SafeLoader))  # Events only: no objects.
    except yaml.MarkedYAMLError as error:
        mark = error.problem_mark or error.context_mark
        where = f'line {mark.line + 1}: ' if mark is not None else ''
        raise ParamsFileError(f'{path}: {where}{error.problem or error.context}') from None
    except yaml.YAMLError as error:
        raise ParamsFileError(f'{path}: not valid YAML: {error}') from None
    return _Walk(events, path).run()


def load_params_yaml(text, path='<string>'):
    """Return :func:`parse_params_text` of ``text`` (the name of the earlier API)."""
    return parse_params_text(text, path)


# -- layout ---------------------------------------------------------------------------------
def _list_value(items, at):
    if not items:
        return None  # rcl: an empty list is a parameter that is NOT_SET.
    kinds = [type(item) for item in items]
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
    Return the entries of a parameters file, in file order.

    Parameters
    ----------
    data : Entries or dict
        What :func:`parse_params_text` returned, or a Python dict as launch_ros
        holds one, which is written with ``yaml.dump`` (as launch_ros writes
        it, tuples as ``!!python/tuple``) and read back.
    path : str
        The file, for messages.

    Returns
    -------
    Entries
        As :func:`parse_params_text` returns them.

    Raises
    ------
    ParamsFileError
        If the data is not a parameters file rcl reads.

    """
    if isinstance(data, Entries):
        return data
    return parse_params_text(yaml.dump(data, default_flow_style=False), path)


def node_names(entries, node):
    """
    Return the fully qualified names of ``node`` that parsed entries may apply to.

    Each entry's key (``/**``, ``/**/node``, ``/ns/node``, ``node``, ``/*/node``) names
    a namespace pattern; ``*`` stands for one namespace token (``x``).
    """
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
