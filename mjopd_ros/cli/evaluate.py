"""``mjopd evaluate``: a recorded run's report, tables and figures (``report.evaluate``)."""

import argparse

from mjopd_ros.cli.args import PASS_THROUGH

HELP = 'report, tables and figures of a recorded run (mjopd evaluate --help)'
PARSER_OPTIONS = PASS_THROUGH


def add_arguments(parser):
    """Add the pass-through arguments (``report.evaluate.evaluate_main`` parses them)."""
    parser.add_argument('rest', nargs=argparse.REMAINDER)


def main(args):
    """Evaluate a recorded run offline."""
    from mjopd_ros.report.evaluate import evaluate_main
    return evaluate_main(args.rest)
