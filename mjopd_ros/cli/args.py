"""
Argument types and the one-line parser of every ``mjopd`` command.

A leaf module (it imports only the standard library), so that every command,
wherever it lives, takes its argparse types from here. Bad input prints one
line naming the argument and exits 2, never a traceback.
"""

import argparse
import math


class UsageError(Exception):
    """Bad command-line input; the message names the argument."""


class ArgumentParser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line on stderr and exit status 2."""

    def error(self, message):
        """Print ``prog: error: message`` and exit 2."""
        self.exit(2, f'{self.prog}: error: {message}\n')


def parse_args(parser, argv):
    """Return (namespace, None) or (None, exit status) for ``argv``."""
    try:
        return parser.parse_args(argv), None
    except SystemExit as exit_request:  # a bad argument (2, reported) or --help (0)
        return None, exit_request.code or 0


# -- argument types -------------------------------------------------------------------------
def number_list(count):
    """Return an argparse type parsing ``count`` comma-separated finite numbers."""
    def parse(text):
        parts = [p.strip() for p in text.split(',')]
        try:
            values = [float(p) for p in parts]
        except ValueError:
            raise argparse.ArgumentTypeError(
                f'expected {count} comma-separated numbers, got {text!r}') from None
        if len(values) != count:
            raise argparse.ArgumentTypeError(
                f'expected {count} comma-separated numbers, got {len(values)} in {text!r}')
        if not all(math.isfinite(v) for v in values):
            raise argparse.ArgumentTypeError(f'values must be finite, got {text!r}')
        return tuple(values)
    parse.__name__ = f'{count} numbers'
    return parse


def gain_pair(text):
    """Parse two non-negative gains ``A,B``."""
    values = number_list(2)(text)
    if any(v < 0 for v in values):
        raise argparse.ArgumentTypeError(f'gains must be >= 0, got {text!r}')
    return values


def positive_float(text):
    """Parse a positive finite float."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'expected a number, got {text!r}') from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f'must be positive, got {text!r}')
    return value


def nonnegative_float(text):
    """Parse a finite number of seconds >= 0."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'expected a number of seconds, got {text!r}') \
            from None
    if not value >= 0 or value == float('inf'):
        raise argparse.ArgumentTypeError(f'expected a finite number >= 0, got {text}')
    return value


def _integer_at_least(text, minimum, not_integer, too_small):
    """Return ``int(text)`` if >= ``minimum``; else ArgumentTypeError with the templates."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(not_integer.format(text=text)) from None
    if value < minimum:
        raise argparse.ArgumentTypeError(too_small.format(text=text, value=value))
    return value


def positive_int(text):
    """Parse a positive integer."""
    return _integer_at_least(text, 1, 'expected an integer, got {text!r}',
                             'must be >= 1, got {text!r}')


def positive_count(text):
    """Parse a positive integer (the wording of ``mjopd sim`` and ``mjopd bench``)."""
    return _integer_at_least(text, 1, 'expected a positive integer, got {text!r}',
                             'expected a positive integer, got {value}')


def population_int(text):
    """Parse a population size (>= 2)."""
    value = positive_int(text)
    if value < 2:
        raise argparse.ArgumentTypeError(f'must be >= 2, got {text!r}')
    return value


# -- negative numbers as option values --------------------------------------------------------
NUMBER_LIST_OPTIONS = ('--kp', '--kd', '--start', '--goal')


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
