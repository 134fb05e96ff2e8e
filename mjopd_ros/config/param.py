"""
A parameter of the schema and what comes from it (issue 28 item 3; no rclpy).

:class:`Param` is one declaration: its node parameter name, type, default, bounds or
choices, unit, description and CLI flag. From it: the node-side check (:func:`check`, whose
messages name the parameter: :class:`~mjopd_ros.config.values.ParameterError`), the fields
of a typed node descriptor (:func:`descriptor_fields`, made a ParameterDescriptor by
:mod:`mjopd_ros.ros.schema`), the argparse flag (:func:`add_argument`, :func:`cli_type`)
and a docs table (:func:`markdown_table`). The parameters themselves are declared in
:mod:`mjopd_ros.config.schema`.
"""

from dataclasses import dataclass, field

from mjopd_ros.cli.args import bad, choice, integer, MAX_LIST, number, number_list
from mjopd_ros.config.values import ParameterError, to_bool, to_choice, to_float
from mjopd_ros.config.values import to_float_list, to_int, to_string
from mjopd_ros.core.bounds import check_factors

TYPES = ('double', 'integer', 'bool', 'string', 'double_array', 'string_array')
"""The parameter types (rcl_interfaces ParameterType without the byte and bool arrays)."""

UNIT_WORDS = {'s': 'seconds', 'rad': 'radians'}
"""How a unit is spelled in a CLI message (``expected a number of seconds ...``)."""

MAX_FACTOR = 1e6
"""Largest ZN factor of ``kp_factors`` and ``kd_factors``."""


@dataclass(frozen=True)
class Param:
    """
    One parameter, declared once.

    Attributes
    ----------
    name : str
        The node parameter name ('' for a CLI-only option).
    kind : str
        One of :data:`TYPES`.
    default
        The node's default (also the CLI's unless ``cli_default`` is given).
    description : str
        What it is (the node descriptor's description, the table's text, the CLI help).
    unit : str
        SI unit ('' for none).
    low, high : float or None
        Bounds (inclusive; ``low_open``: ``> low``).
    choices : tuple
        The allowed strings of a string parameter.
    flag : str or None
        The CLI flag (None: no flag).
    metavar : str or None
        The CLI metavar.
    cli_default
        The CLI default when it differs from the node's (None: "the robot's", filled later).
    cli_help : str or None
        The CLI help when it says more than the description (its default and range).
    label : str or None
        The word of a bad choice on the CLI (``'x' is not a choice``), default the name.
    high_rule : str or None
        The node message of a value above ``high`` (``below 2^63``), else the range.
    size : int or None
        The length of an array parameter with a fixed one.
    cli_parse : callable or None
        A CLI type of its own (lists of factors, joint names).
    checker : callable or None
        ``checker(value, name)``: the node-side check of a parameter whose values mean more
        than a range (the margin limits: negative is the robot's default, NaN none).
    allowed : str or None
        The docs' text of what is allowed, for a parameter with a ``checker``.

    """

    name: str
    kind: str
    default: object
    description: str
    unit: str = ''
    low: float = None
    high: float = None
    low_open: bool = False
    choices: tuple = ()
    flag: str = None
    metavar: str = None
    cli_default: object = field(default='same')
    cli_help: str = None
    label: str = None
    high_rule: str = None
    size: int = None
    cli_parse: object = None
    checker: object = None
    allowed: str = None

    @property
    def dest(self):
        """Return the argparse destination of the flag."""
        return self.flag.lstrip('-').replace('-', '_')

    @property
    def cli_value(self):
        """Return the CLI default."""
        return self.default if self.cli_default == 'same' else self.cli_default


# -- node-side checks ----------------------------------------------------------------------
def _kind(param):
    return 'an integer' if param.kind == 'integer' else 'a number'


def _check_high(param, value, name):
    if param.high is None or value <= param.high:
        return value
    if param.high_rule is not None:
        raise ParameterError(f'{name} must be {param.high_rule}, got {value}')
    low = 0 if param.low is None else param.low
    raise ParameterError(f'{name} must be {_kind(param)} from {low:g} to {param.high:g}, '
                         f'got {value!r}')


def check(param, value, name=None, size=None):
    """
    Return ``value`` converted to the parameter's type, or raise ParameterError naming it.

    Integers are accepted for a double (``ros2 param set ... 5`` sends an INTEGER). The
    messages are those of :mod:`mjopd_ros.config.values` for the type and the lower bound.
    ``size`` is the length of a per-joint array (default the parameter's, else any).
    """
    name = name or param.name
    if param.checker is not None:
        return param.checker(value, name)
    kind = param.kind
    if kind == 'double':
        positive = param.low == 0 and param.low_open
        value = to_float(value, name, positive=positive,
                         nonnegative=param.low == 0 and not param.low_open)
        if param.low not in (None, 0) and (value < param.low
                                           or (param.low_open and value == param.low)):
            raise ParameterError(f'{name} must be {">" if param.low_open else ">="} '
                                 f'{param.low:g}, got {value}')
        return _check_high(param, value, name)
    if kind == 'integer':
        value = to_int(value, name, minimum=None if param.low is None else int(param.low))
        return _check_high(param, value, name)
    if kind == 'bool':
        return to_bool(value, name)
    if kind == 'string':
        return to_choice(value, name, param.choices) if param.choices \
            else to_string(value, name)
    if kind == 'double_array':
        size = size or param.size
        if size is None:
            size = len(value if isinstance(value, (list, tuple)) else param.default)
        return to_float_list(value, name, size, nonnegative=param.low == 0)
    return list(value)


def check_values(params, values):
    """Return ``{name: checked value}`` of the ``params`` in ``values`` (a dict by name)."""
    return {p.name: check(p, values[p.name]) for p in params if p.name in values}


def descriptor_fields(param, read_only=False):
    """
    Return the fields of the node's ParameterDescriptor (no rclpy: :mod:`mjopd_ros.ros.schema`).

    ``type`` (the ParameterType name), ``description`` (with the unit and the choices),
    ``read_only``, and ``floating_point_range`` or ``integer_range`` ``(low, high)`` when
    both bounds are closed and known (an open or missing bound is checked by the node's
    callback, whose message names the parameter).
    """
    text = param.description + (f' [{param.unit}]' if param.unit else '')
    if param.choices:
        text += f' (one of {", ".join(param.choices)})'
    fields = {'type': param.kind, 'description': text, 'read_only': read_only}
    closed = param.low is not None and param.high is not None and not param.low_open \
        and param.checker is None
    if closed and param.kind == 'double':
        fields['floating_point_range'] = (float(param.low), float(param.high))
    elif closed and param.kind == 'integer':
        fields['integer_range'] = (int(param.low), int(param.high))
    return fields


def coerce(param, value):
    """Return ``value`` in the declared type where rclpy would refuse a harmless form."""
    if param.kind == 'double' and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if param.kind == 'double_array' and isinstance(value, (list, tuple)) and all(
            isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
        return [float(v) for v in value]
    return value


# -- the CLI -------------------------------------------------------------------------------
def cli_type(param):
    """Return the argparse type of ``param``'s flag (the messages of :mod:`mjopd_ros.cli.args`)."""
    if param.cli_parse is not None:
        return param.cli_parse
    if param.choices:
        return choice(param.label or param.name, param.choices)
    if param.kind == 'double':
        unit = UNIT_WORDS.get(param.unit, param.unit)
        return number(param.low, param.high, low_open=param.low_open, unit=unit)
    if param.kind == 'integer':
        return integer(int(param.low), None if param.high is None else int(param.high))
    if param.kind == 'double_array':
        return number_list(param.size)
    return None


def cli_metavar(param):
    """Return the metavar of ``param``'s flag (``{a,b}`` for choices)."""
    if param.metavar is not None:
        return param.metavar
    if param.choices:
        return '{' + ','.join(param.choices) + '}'
    return None


def add_argument(group, param, **overrides):
    """Add ``param``'s flag to an argparse ``group`` (``overrides``: help, default, ...)."""
    kwargs = {'type': cli_type(param), 'default': param.cli_value,
              'metavar': cli_metavar(param), 'help': param.cli_help or param.description}
    if param.kind == 'bool' and param.cli_parse is None:  # A switch: --flag sets it.
        kwargs = {'action': 'store_true', 'help': kwargs['help']}
    kwargs.update(overrides)
    group.add_argument(param.flag, **kwargs)


def add_arguments(group, params, **overrides):
    """Add the flag of every one of ``params`` that has one (``overrides``: by flag)."""
    for param in params:
        if param.flag is not None:
            add_argument(group, param, **overrides.get(param.flag, {}))


def flags(params):
    """Return ``{dest: flag}`` of the ``params`` with a flag."""
    return {p.dest: p.flag for p in params if p.flag is not None}


def flag_values(params, args):
    """Return ``{node parameter name: value}`` of the ``params``' flags in ``args``."""
    out = {}
    for param in params:
        value = getattr(args, param.dest)
        out[param.name] = list(value) if isinstance(value, tuple) else value
    return out


# -- argparse types of their own -------------------------------------------------------
def factors(name):
    """Return an argparse type parsing ZN factors ``LO,HI`` (``0 <= LO < HI <= 1e6``)."""
    allowed = f'LO,HI with 0 <= LO < HI <= {MAX_FACTOR:g} (multiples of the ZN gain)'

    def parse(text):
        low, high = number_list(2)(text)
        if low < 0:
            raise bad(f'LO {low:g} is below 0', allowed)
        if not low < high:
            raise bad(f'LO {low:g} is not below HI {high:g}', allowed)
        if high > MAX_FACTOR:
            raise bad(f'HI {high:g} is too large', allowed)
        return check_factors((low, high), name)
    parse.__name__ = name
    return parse


def joint_names(text):
    """Parse ``J,J,...``: comma-separated joint names (the robot checks them)."""
    allowed = f'1 to {MAX_LIST} comma-separated joint names'
    names = [name.strip() for name in text.split(',')]
    if len(names) > MAX_LIST or not all(names):
        raise bad(f'{text[:80]!r} is not a list of joint names', allowed)
    return tuple(names)


# -- docs --------------------------------------------------------------------------------
def _text(value):
    if value is None:
        return 'see description'
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, float):
        return f'{value:g}'
    if isinstance(value, (list, tuple)):
        return '[' + ', '.join(_text(v) for v in value) + ']'
    return repr(value) if value == '' else str(value)


def _allowed(param):
    if param.allowed is not None:
        return param.allowed
    if param.choices:
        return ', '.join(param.choices)
    if param.low is None and param.high is None:
        return ''
    low = '' if param.low is None else f'{">" if param.low_open else ">="} {_text(param.low)}'
    high = '' if param.high is None else f'<= {_text(param.high)}'
    return ' and '.join(part for part in (low, high) if part)


def markdown_table(params):
    """Return the docs/reference.md table of ``params`` (one row per parameter)."""
    rows = ['| parameter | type | default | allowed | unit | flag | description |',
            '|---|---|---|---|---|---|---|']
    for p in params:
        name = f'`{p.name}`' if p.name else ''
        flag = f'`{p.flag}`' if p.flag else ''
        description = p.description.replace('|', '\\|')
        default = 'see description' if p.default is None else f'`{_text(p.default)}`'
        rows.append(f'| {name} | {p.kind} | {default} | {_allowed(p)} | {p.unit} | '
                    f'{flag} | {description} |')
    return '\n'.join(rows)


def by_name(params):
    """Return ``{node name: Param}`` of ``params``."""
    return {p.name: p for p in params}
