"""``mjopd demo``: the main job (see :mod:`mjopd_ros.demo`, which parses the arguments)."""

import argparse

from mjopd_ros.cli.args import PASS_THROUGH

HELP = 'the main job: ZN and the GA through worker graphs, bag, report (mjopd demo --help)'
PARSER_OPTIONS = PASS_THROUGH


def add_arguments(parser):
    """Add the pass-through arguments."""
    parser.add_argument('rest', nargs=argparse.REMAINDER)


def main(args):
    """Run the main job."""
    from mjopd_ros.demo import demo_main
    return demo_main(args.rest)
