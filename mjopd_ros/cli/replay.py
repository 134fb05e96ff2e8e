"""
``mjopd replay``: publish a recorded run's streams with its sim clock.

The verb parses its own arguments (:func:`replay_main`) and runs the
:class:`~mjopd_ros.replay.BagReplay` node in this process.
"""

import argparse
import sys

from mjopd_ros.cli.args import ArgumentParser, integer, number, PASS_THROUGH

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


def namespace_argument(text):
    """Parse ``--namespace``: '' (keep), '/' (root) or a ROS namespace (rclpy's rules)."""
    from mjopd_ros.interface.names import namespace_name
    from rclpy.validate_namespace import validate_namespace

    if text == '':
        return text
    name = namespace_name(text) or '/'
    try:
        validate_namespace(name)
    except Exception as exc:  # noqa: B902 - rclpy's InvalidNamespaceException, multi-line
        reason = str(exc).splitlines()[0].replace('Invalid namespace: ', '').rstrip(':')
        raise argparse.ArgumentTypeError(
            f'{text!r} is not a ROS namespace ({reason}); expected / or /name with '
            'alphanumerics and _, no token starting with a digit') from None
    return text


def add_replay_arguments(parser):
    """Add the ``mjopd replay`` arguments to an argparse parser."""
    parser.add_argument('bag', metavar='DIR', help='the bag directory of a run')
    parser.add_argument('--rate', type=number(0.0, 1000.0), default=0.0, metavar='R',
                        help='sim seconds per wall second (0 to 1000); 0 (default) = as fast '
                             'as possible')
    parser.add_argument('--namespace', default='', metavar='NS', type=namespace_argument,
                        help="replay every worker's streams under NS ('/' = root); default: "
                             'the recorded namespaces')
    parser.add_argument('--label', action='append', default=[], metavar='LABEL',
                        help='replay only the rollouts with this label (repeatable; a label '
                             'the bag does not hold is an error)')
    parser.add_argument('--wait-subscribers', type=integer(0, 100), default=0, metavar='N',
                        help='first wait until every stream has N subscribers (0 to 100)')
    parser.add_argument('--wait-timeout', type=number(0.0, 3600.0, low_open=True,
                                                      unit='seconds'),
                        default=10.0, metavar='S',
                        help='how long to wait for them (> 0 and <= 3600), default 10 s')


def replay_main(argv=None):
    """Run ``mjopd replay`` on ``argv`` (without the subcommand); return the exit status."""
    from mjopd_ros import bag
    from mjopd_ros.replay import run
    from rclpy.parameter import Parameter

    parser = ArgumentParser(prog=PROG, description=DESCRIPTION)
    add_replay_arguments(parser)
    args = parser.parse_args(sys.argv[1:] if argv is None else list(argv))
    try:  # Fail before starting ROS.
        reader = bag.BagReader(args.bag)
        try:
            labels = sorted({r['label'] for r in reader.read(labels=()).rollouts})
        finally:
            reader.close()
    except bag.BagError as error:
        print(f'{PROG}: error: {error}', file=sys.stderr)
        return 2
    unknown = [label for label in args.label if label not in labels]
    if unknown:
        parser.error(f'argument --label: {unknown[0]!r} is not a rollout label of '
                     f'{args.bag}; expected one of {", ".join(labels) or "(none recorded)"}')
    overrides = [Parameter('bag', value=str(args.bag)),
                 Parameter('rate', value=float(args.rate)),
                 Parameter('namespace', value=args.namespace),
                 Parameter('labels', value=list(args.label) or ['']),
                 Parameter('wait_subscribers', value=args.wait_subscribers),
                 Parameter('wait_timeout', value=float(args.wait_timeout))]
    return run(node_args=[], overrides=overrides, prog=PROG)
