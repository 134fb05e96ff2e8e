"""
The ``mjopd`` command line.

Subcommands: ``robots`` (the shipped robots), ``rollout`` (one in-process
rollout), ``zn`` (Ziegler-Nichols
experiment), ``tune`` (the paper's GA), ``compare`` (Tables I-V, ZN-PD against
MJ-OPD), ``sim`` (bring up worker graphs) and ``bench``. Bad input prints one
line naming the argument and exits 2, never a traceback. A closed stdout (``mjopd
compare | head -3``) ends the command quietly with exit status 141 (128 + SIGPIPE,
what a shell reports for a command a pipe closed).
"""

import os
import signal
import sys
import threading

from mjopd_ros import __version__
from mjopd_ros.cli import bench, compare, demo, evaluate, replay, robots, rollout, sim, study
from mjopd_ros.cli import margins, robustness, tune, zn
from mjopd_ros.cli.args import ArgumentParser, join_negative_values, UsageError

#: The verbs in the order of ``mjopd --help``. Each module has ``HELP``,
#: ``add_arguments(parser)`` and ``main(args)``; ``PARSER_OPTIONS`` (optional) go to
#: ``add_parser`` (:data:`~mjopd_ros.cli.args.PASS_THROUGH` for the verbs that parse
#: their own arguments).
VERBS = {
    'robots': robots,
    'rollout': rollout,
    'zn': zn,
    'tune': tune,
    'compare': compare,
    'study': study,
    'robustness': robustness,
    'margins': margins,
    'sim': sim,
    'demo': demo,
    'bench': bench,
    'evaluate': evaluate,
    'replay': replay,
}


BROKEN_PIPE_STATUS = 141
"""Exit status when stdout was closed by the reader (128 + SIGPIPE)."""


def build_parser():
    """Return the ``mjopd`` argument parser; ``parser.verbs`` maps a verb to its parser."""
    parser = ArgumentParser(prog='mjopd', description=__doc__.split('\n\n')[0])
    parser.add_argument('--version', action='version', version=f'mjopd {__version__}')
    sub = parser.add_subparsers(dest='command', required=True, metavar='COMMAND')
    parser.verbs = {}
    for name, verb in VERBS.items():
        p = sub.add_parser(name, help=verb.HELP, description=verb.HELP,
                           **getattr(verb, 'PARSER_OPTIONS', {}))
        verb.add_arguments(p)
        p.set_defaults(func=verb.main)
        parser.verbs[name] = p
    return parser


def _quiet_stdout():
    """Point stdout at /dev/null so that the interpreter's last flush cannot fail."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError):
        pass


def _exit_on_sigterm(signum, frame):
    """Unwind the command on SIGTERM (its ``finally`` blocks stop what it started)."""
    del frame
    raise SystemExit(128 + signum)


def main(argv=None):
    """
    Run ``mjopd``; return the exit status.

    SIGTERM ends a command the way Ctrl-C does, through its clean-up, with status 143
    (commands that bring up graphs handle both signals themselves).
    """
    install = threading.current_thread() is threading.main_thread() \
        and signal.getsignal(signal.SIGTERM) is signal.SIG_DFL
    if install:
        signal.signal(signal.SIGTERM, _exit_on_sigterm)
    try:
        return _run(argv)
    finally:
        if install:
            signal.signal(signal.SIGTERM, signal.SIG_DFL)


def _run(argv):
    parser = build_parser()
    argv = sys.argv[1:] if argv is None else list(argv)
    args, extra = parser.parse_known_args(join_negative_values(argv))
    if extra:  # The verb's parser words it: "mjopd rollout: error: unrecognized ...".
        parser.verbs[args.command].error(f'unrecognized arguments: {" ".join(extra)}')
    try:
        status = args.func(args)
        sys.stdout.flush()
        return status
    except UsageError as exc:
        print(f'mjopd {args.command}: error: {" ".join(str(exc).split())}', file=sys.stderr)
        return 2
    except BrokenPipeError:
        _quiet_stdout()
        return BROKEN_PIPE_STATUS
    except KeyboardInterrupt:
        return 130
