"""
``mjopd bench core|graph|soak|hosts``: the benchmarks.

Each parses its own arguments: :mod:`mjopd_ros.bench.core`,
:mod:`mjopd_ros.bench.graph`, :mod:`mjopd_ros.bench.soak`, :mod:`mjopd_ros.bench.hosts`.
"""

import argparse

from mjopd_ros.cli.args import PASS_THROUGH, UsageError

BENCHMARKS = {
    'core': 'in-process rollouts and GA runs',
    'graph': 'lock-step rollouts through the node graph against a plain rclpy ping-pong',
    'soak': 'many rollouts on one graph: memory, entities, bit-identical records',
    'hosts': 'the control step and rollouts across simulated hosts (network namespaces; root)',
}
HELP = ('benchmarks: core (in-process), graph, soak (many rollouts on one graph) or hosts '
        '(simulated hosts, root) (mjopd bench core|graph|soak|hosts --help)')
PARSER_OPTIONS = PASS_THROUGH
USAGE = 'usage: mjopd bench {core,graph,soak,hosts} [--help] ...'


def add_arguments(parser):
    """Add the benchmark choice and the pass-through arguments."""
    parser.add_argument('what', nargs='?', metavar='BENCHMARK')
    parser.add_argument('rest', nargs=argparse.REMAINDER)


def help_text():
    """Return the text of ``mjopd bench --help``."""
    lines = [USAGE, '', 'Benchmarks (mjopd bench BENCHMARK --help for their options):']
    lines += [f'  {name:<6} {text}' for name, text in BENCHMARKS.items()]
    return '\n'.join(lines)


def main(args):
    """Run a benchmark."""
    allowed = f'expected one of {", ".join(BENCHMARKS)} (mjopd bench --help)'
    if args.what in ('-h', '--help'):
        print(help_text())
        return 0
    if args.what is None:
        raise UsageError(f'argument BENCHMARK: missing; {allowed}')
    if args.what not in BENCHMARKS:
        raise UsageError(f'argument BENCHMARK: {args.what!r} is not a choice; {allowed}')
    if args.what == 'graph':
        from mjopd_ros.bench.graph import bench_main
        return bench_main(args.rest)
    if args.what == 'hosts':
        from mjopd_ros.bench.hosts import hosts_main
        return hosts_main(args.rest)
    if args.what == 'soak':
        from mjopd_ros.bench.soak import soak_main
        return soak_main(args.rest)
    from mjopd_ros.bench.core import bench_main
    return bench_main(args.rest)
