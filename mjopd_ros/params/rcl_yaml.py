"""
Load a ROS 2 parameters file as rcl reads it, and check its layout.

:func:`load_params_yaml` loads safely (a SafeLoader: no Python objects are
constructed, ``!!python/...`` tags are refused) and types every plain scalar
as rcl types it (:func:`rcl_scalar`: ``1e3`` is a double, ``~`` and ``1_000``
are strings, ``yes`` is true); aliases and duplicate keys are refused.
:func:`parse_params_file` requires the layout ROS 2 reads (a mapping of node
names or patterns to ``{ros__parameters: mapping}``) and returns each entry's
parameters under their dotted names. Every error is one :class:`ParamsFileError`
line naming the file and the key. :mod:`mjopd_ros.params.files` checks the values.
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
