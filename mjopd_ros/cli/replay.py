"""``mjopd replay``: publish a recorded run's streams with its sim clock."""

import argparse

from mjopd_ros.cli.args import PASS_THROUGH

HELP = "publish a recorded run's streams with its sim clock (mjopd replay --help)"
PARSER_OPTIONS = PASS_THROUGH


def add_arguments(parser):
    """Add the pass-through arguments (``mjopd_ros.nodes.bag_replay`` parses them)."""
    parser.add_argument('rest', nargs=argparse.REMAINDER)


def main(args):
    """Replay a recorded run's streams."""
    from mjopd_ros.nodes.bag_replay import replay_main
    return replay_main(args.rest)
