"""
``mjopd replay``: publish a recorded run's streams with its sim clock.

The verb parses its own arguments (:func:`replay_main`) and runs the
:class:`~mjopd_ros.replay.BagReplay` node in this process.
"""

import argparse
import math
import sys

from mjopd_ros.cli.args import ArgumentParser, PASS_THROUGH, positive_float

HELP = "publish a recorded run's streams with its sim clock (mjopd replay --help)"
PARSER_OPTIONS = PASS_THROUGH
PROG = 'mjopd replay'
DESCRIPTION = ("Bag replay node: publish a recorded run's rollout streams with its sim clock, "
               'then exit.')


def add_arguments(parser):
    """Add the pass-through arguments (:func:`replay_main` parses them)."""
    parser.add_argument('rest', nargs=argparse.REMAINDER)


def main(args):
    """Replay a recorded run's streams."""
    return replay_main(args.rest)


def add_replay_arguments(parser):
    """Add the ``mjopd replay`` arguments to an argparse parser."""
    def rate(text):
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f'expected a number, got {text!r}') from None
        if not (math.isfinite(value) and value >= 0):
            raise argparse.ArgumentTypeError(f'must be >= 0, got {text!r}')
        return value

    parser.add_argument('bag', metavar='DIR', help='the bag directory of a run')
    parser.add_argument('--rate', type=rate, default=0.0, metavar='R',
                        help='sim seconds per wall second; 0 (default) = as fast as possible')
    parser.add_argument('--namespace', default='', metavar='NS',
                        help="replay every worker's streams under NS ('/' = root); default: "
                             'the recorded namespaces')
    parser.add_argument('--label', action='append', default=[], metavar='LABEL',
                        help='replay only the rollouts with this label (repeatable)')
    parser.add_argument('--wait-subscribers', type=int, default=0, metavar='N',
                        help='first wait until every stream has N subscribers')
    parser.add_argument('--wait-timeout', type=positive_float, default=10.0, metavar='S',
                        help='how long to wait for them, default 10 s')


def replay_main(argv=None):
    """Run ``mjopd replay`` on ``argv`` (without the subcommand); return the exit status."""
    from mjopd_ros import bag
    from mjopd_ros.replay import run
    from rclpy.parameter import Parameter

    parser = ArgumentParser(prog=PROG, description=DESCRIPTION)
    add_replay_arguments(parser)
    args = parser.parse_args(sys.argv[1:] if argv is None else list(argv))
    if args.wait_subscribers < 0:
        parser.error(f'argument --wait-subscribers: must be >= 0, got {args.wait_subscribers}')
    try:
        bag.BagReader(args.bag).close()  # Fail before starting ROS.
    except bag.BagError as error:
        print(f'{PROG}: error: {error}', file=sys.stderr)
        return 2
    overrides = [Parameter('bag', value=str(args.bag)),
                 Parameter('rate', value=float(args.rate)),
                 Parameter('namespace', value=args.namespace),
                 Parameter('labels', value=list(args.label) or ['']),
                 Parameter('wait_subscribers', value=args.wait_subscribers),
                 Parameter('wait_timeout', value=float(args.wait_timeout))]
    return run(node_args=[], overrides=overrides, prog=PROG)
