"""
``mjopd bench core|graph|soak|hosts``: the benchmarks.

Each parses its own arguments: :mod:`mjopd_ros.bench_core`,
:mod:`mjopd_ros.bench_graph`, :mod:`mjopd_ros.bench_soak`, :mod:`mjopd_ros.bench_hosts`.
"""

import argparse

from mjopd_ros.cli.args import PASS_THROUGH

HELP = ('benchmarks: core (in-process), graph, soak (many rollouts on one graph) or hosts '
        '(simulated hosts, root) (mjopd bench core|graph|soak|hosts --help)')
PARSER_OPTIONS = PASS_THROUGH


def add_arguments(parser):
    """Add the benchmark choice and the pass-through arguments."""
    parser.add_argument('what', choices=('core', 'graph', 'soak', 'hosts'))
    parser.add_argument('rest', nargs=argparse.REMAINDER)


def main(args):
    """Run a benchmark."""
    if args.what == 'graph':
        from mjopd_ros.bench_graph import bench_main
        return bench_main(args.rest)
    if args.what == 'hosts':
        from mjopd_ros.bench_hosts import hosts_main
        return hosts_main(args.rest)
    if args.what == 'soak':
        from mjopd_ros.bench_soak import soak_main
        return soak_main(args.rest)
    from mjopd_ros.bench_core import bench_main
    return bench_main(args.rest)
