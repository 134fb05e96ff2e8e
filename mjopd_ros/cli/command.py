"""
The ``mjopd`` command line.

Subcommands: ``rollout`` (one in-process rollout), ``zn`` (Ziegler-Nichols
experiment), ``tune`` (the paper's GA), ``compare`` (Tables I-V, ZN-PD against
MJ-OPD), ``sim`` (bring up worker graphs) and ``bench``. Bad input prints one
line naming the argument and exits 2, never a traceback.
"""

import sys

from mjopd_ros import __version__
from mjopd_ros.cli import bench, compare, demo, evaluate, replay, rollout, sim, study, tune
from mjopd_ros.cli import zn
from mjopd_ros.cli.args import ArgumentParser, join_negative_values, UsageError

#: The verbs in the order of ``mjopd --help``. Each module has ``HELP``,
#: ``add_arguments(parser)`` and ``main(args)``; ``PARSER_OPTIONS`` (optional) go to
#: ``add_parser`` (:data:`~mjopd_ros.cli.args.PASS_THROUGH` for the verbs that parse
#: their own arguments).
VERBS = {
    'rollout': rollout,
    'zn': zn,
    'tune': tune,
    'compare': compare,
    'study': study,
    'sim': sim,
    'demo': demo,
    'bench': bench,
    'evaluate': evaluate,
    'replay': replay,
}


def build_parser():
    """Return the ``mjopd`` argument parser."""
    parser = ArgumentParser(prog='mjopd', description=__doc__.split('\n\n')[0])
    parser.add_argument('--version', action='version', version=f'mjopd {__version__}')
    sub = parser.add_subparsers(dest='command', required=True, metavar='COMMAND')
    for name, verb in VERBS.items():
        p = sub.add_parser(name, help=verb.HELP, **getattr(verb, 'PARSER_OPTIONS', {}))
        verb.add_arguments(p)
        p.set_defaults(func=verb.main)
    return parser


def main(argv=None):
    """Run ``mjopd``; return the exit status."""
    parser = build_parser()
    argv = sys.argv[1:] if argv is None else list(argv)
    args = parser.parse_args(join_negative_values(argv))
    try:
        return args.func(args)
    except UsageError as exc:
        print(f'mjopd {args.command}: error: {exc}', file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
