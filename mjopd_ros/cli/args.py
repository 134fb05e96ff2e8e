"""
Argument types and the one-line parser of every ``mjopd`` command.

A leaf module (it imports only the standard library), so that every command,
wherever it lives, takes its argparse types from here. Bad input prints one
line and exits 2, never a traceback::

    mjopd VERB: error: argument --X: <what is wrong>; <what is allowed>

One wording per kind of mistake: ``'x' is not an integer``, ``'x' is not a
number``, ``'x' is not finite``, ``V is too small``, ``V is too large``,
``'x' is not a choice``; then ``expected ...`` with the allowed range. Output
paths are checked (a probe file or directory is made and removed) before any
work starts.
"""

import argparse
import math
import os
import re
import tempfile


class UsageError(Exception):
    """Bad command-line input; the message names the argument."""


class ArgumentParser(argparse.ArgumentParser):
    """
    An ArgumentParser whose errors are one line on stderr and exit status 2.

    Abbreviated options are off (``allow_abbrev=False``): ``--gains`` never
    stands for ``--gains-file``. Sub-parsers are of the same class.
    """

    def __init__(self, *args, **kwargs):
        kwargs.setdefault('allow_abbrev', False)
        super().__init__(*args, **kwargs)

    def error(self, message):
        """Print ``prog: error: message`` (one line) and exit 2."""
        message = ' '.join(message.split())
        # A value given to a flag that takes none: in the one wording ("; expected ...").
        match = re.fullmatch(r'argument (\S+): ignored explicit argument (.*)', message)
        if match:
            message = (f'argument {match.group(1)}: {match.group(2)} is not allowed; '
                       f'expected the flag alone, without a value')
        self.exit(2, f'{self.prog}: error: {message}\n')

    def _check_value(self, action, value):
        # The one wording of a bad choice (argparse's own says "invalid choice").
        if action.choices is not None and value not in action.choices:
            allowed = ', '.join(map(str, action.choices))
            raise argparse.ArgumentError(action, f'{value!r} is not a choice; expected one '
                                                 f'of {allowed}')


def parse_args(parser, argv):
    """Return (namespace, None) or (None, exit status) for ``argv``."""
    try:
        return parser.parse_args(argv), None
    except SystemExit as exit_request:  # a bad argument (2, reported) or --help (0)
        return None, exit_request.code or 0


def add_compose_argument(parser):
    """Add ``--compose`` / ``--no-compose``: one process per worker (default) or per node."""
    parser.add_argument('--compose', action=argparse.BooleanOptionalAction, default=True,
                        help="run each worker's plant, pd_controller and trajectory_publisher "
                             'in one process (default: the same nodes and topics, several '
                             'times less CPU per control step); --no-compose: one process per '
                             'node')


def bad(what, allowed):
    """Return the ArgumentTypeError ``<what>; expected <allowed>``."""
    return argparse.ArgumentTypeError(f'{what}; expected {allowed}')


# -- numbers ----------------------------------------------------------------------------
def _num(value):
    return str(value) if isinstance(value, int) else f'{value:g}'


def _range_text(kind, low, high, low_open, unit):
    if high is None:
        return f'{kind}{unit} {">" if low_open else ">="} {_num(low)}'
    if low_open:
        return f'{kind}{unit} > {_num(low)} and <= {_num(high)}'
    return f'{kind}{unit} from {_num(low)} to {_num(high)}'


def number(low=None, high=None, *, low_open=False, unit=''):
    """
    Return an argparse type parsing a finite number in ``[low, high]``.

    ``low_open`` excludes ``low`` (``> low``); ``unit`` (e.g. ``'seconds'``)
    goes into the message: ``expected a number of seconds > 0 and <= 60``.
    """
    unit_text = f' of {unit}' if unit else ''
    allowed = 'a finite number' + unit_text if low is None else \
        _range_text('a number', low, high, low_open, unit_text)

    def parse(text):
        try:
            value = float(text)
        except ValueError:
            raise bad(f'{text!r} is not a number', allowed) from None
        if not math.isfinite(value):
            raise bad(f'{text!r} is not finite', allowed)
        if low is not None and (value < low or (low_open and value == low)):
            raise bad(f'{text} is too small', allowed)
        if high is not None and value > high:
            raise bad(f'{text} is too large', allowed)
        return value
    parse.__name__ = 'number'
    parse.allowed = allowed
    return parse


def integer(low, high=None):
    """Return an argparse type parsing an integer in ``[low, high]`` (no upper bound: None)."""
    allowed = _range_text('an integer', low, high, False, '')

    def parse(text):
        try:
            value = int(text)
        except ValueError:
            raise bad(f'{text!r} is not an integer', allowed) from None
        if value < low:
            raise bad(f'{value} is too small', allowed)
        if high is not None and value > high:
            raise bad(f'{value} is too large', allowed)
        return value
    parse.__name__ = 'integer'
    parse.allowed = allowed
    return parse


positive_float = number(0.0, low_open=True)
"""A finite number > 0."""

nonnegative_float = number(0.0, unit='seconds')
"""A finite number of seconds >= 0."""

positive_int = integer(1)
"""An integer >= 1."""

positive_count = positive_int
"""The same as :data:`positive_int` (one wording for every command)."""

population_int = integer(2)
"""A population size (>= 2; the commands bound it above with :func:`integer`)."""


MAX_LIST = 64
"""Most values of a per-joint list (``--start``, ``--kp``, ...)."""


def number_list(count):
    """
    Return an argparse type parsing ``count`` comma-separated finite numbers.

    ``count`` None takes 1 to :data:`MAX_LIST` numbers (one per joint: the robot,
    known only after parsing, checks the count).
    """
    allowed = (f'{count} comma-separated finite numbers' if count is not None
               else f'1 to {MAX_LIST} comma-separated finite numbers (one per joint)')

    def parse(text):
        if len(text) > 64 * MAX_LIST:
            raise bad(f'{len(text)} characters is too long', allowed)
        parts = [p.strip() for p in text.split(',')]
        wrong = len(parts) > MAX_LIST if count is None else len(parts) != count
        if wrong:
            raise bad(f'{len(parts)} values in {text!r}', allowed)
        try:
            values = [float(p) for p in parts]
        except ValueError:
            raise bad(f'{text!r} is not a list of numbers', allowed) from None
        if not all(math.isfinite(v) for v in values):
            raise bad(f'{text!r} is not finite', allowed)
        return tuple(values)
    parse.__name__ = f'{count} numbers' if count is not None else 'numbers'
    return parse


def gain_pair(text):
    """Parse non-negative gains ``A,B,...``, one per joint (the robot checks the count)."""
    values = number_list(None)(text)
    if any(v < 0 for v in values):
        raise bad(f'{text!r} has a negative gain',
                  'comma-separated finite numbers >= 0, one per joint')
    return values


def choice(kind, values):
    """Return an argparse type accepting one of ``values`` (the wording of a bad choice)."""
    def parse(text):
        if text not in values:
            raise bad(f'{text!r} is not a choice', f'one of {", ".join(values)}')
        return text
    parse.__name__ = kind
    return parse


# -- output paths -----------------------------------------------------------------------
def _reason(exc):
    return exc.strerror or str(exc)


def writable_file(text):
    """Parse the path of a file to write: its directory exists and takes a new file."""
    allowed = 'a file in an existing, writable directory'
    if not text:
        raise bad('an empty path', allowed)
    if os.path.isdir(text):
        raise bad(f'{text} is a directory', allowed)
    parent = os.path.dirname(text) or '.'
    if not os.path.isdir(parent):
        raise bad(f'no directory {parent}', allowed)
    try:
        with tempfile.NamedTemporaryFile(dir=parent, prefix='.mjopd-probe-'):
            pass
    except OSError as exc:
        raise bad(f'cannot write in {parent} ({_reason(exc)})', allowed) from None
    return text


def _nearest_existing(path):
    path = os.path.abspath(path)
    while not os.path.exists(path):
        path = os.path.dirname(path)
    return path


def _probe(directory, allowed):
    """Make and remove a directory in ``directory`` (os.access is no test for root)."""
    try:
        os.rmdir(tempfile.mkdtemp(dir=directory, prefix='.mjopd-probe-'))
    except OSError as exc:
        raise bad(f'cannot create a directory in {directory} ({_reason(exc)})', allowed) \
            from None


def writable_directory(text):
    """Parse a directory to write into (it may not exist yet: it is made where allowed)."""
    allowed = 'a directory that exists or can be created'
    if not text:
        raise bad('an empty path', allowed)
    existing = _nearest_existing(text)
    if not os.path.isdir(existing):
        raise bad(f'{existing} is not a directory', allowed)
    _probe(existing, allowed)
    return text


def new_directory(text):
    """Parse a directory to create (it must not exist; its parent must take it)."""
    allowed = 'a new directory in an existing, writable directory'
    if not text:
        raise bad('an empty path', allowed)
    if os.path.lexists(text):
        raise bad(f'{text} exists', allowed)
    parent = os.path.dirname(os.path.abspath(text))
    if not os.path.isdir(parent):
        raise bad(f'no directory {parent}', allowed)
    _probe(parent, allowed)
    return text


# -- negative numbers as option values --------------------------------------------------------
NUMBER_LIST_OPTIONS = ('--kp', '--kd', '--ki', '--i-clamp-max', '--i-clamp-min', '--start',
                       '--goal', '--kp-factors', '--kd-factors')


def join_negative_values(argv):
    """Turn ``--kp -1,2`` into ``--kp=-1,2`` so argparse sees a value, not an option."""
    out = []
    i = 0
    while i < len(argv):
        token = argv[i]
        nxt = argv[i + 1] if i + 1 < len(argv) else ''
        if token in NUMBER_LIST_OPTIONS and len(nxt) > 1 and nxt[0] == '-' \
                and (nxt[1].isdigit() or nxt[1] == '.'):
            out.append(f'{token}={nxt}')
            i += 2
            continue
        out.append(token)
        i += 1
    return out


#: ``add_parser`` options of a verb that parses its own arguments: every token after the
#: verb, options and ``--help`` included, goes to its ``rest`` (no option starts with '+').
PASS_THROUGH = {'add_help': False, 'prefix_chars': '+'}
