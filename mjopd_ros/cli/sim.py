"""
``mjopd sim``: bring up worker graphs and keep them running.

The process supervisor is :class:`mjopd_ros.graph.bringup.GraphBringup`; this module
is its command line.
"""

import argparse
import signal
import sys
import time

from mjopd_ros.cli.args import add_compose_argument, ArgumentParser, choice, number
from mjopd_ros.cli.args import parse_args
from mjopd_ros.cli.args import PASS_THROUGH
from mjopd_ros.cli.options import MAX_TIMEOUT, MAX_WORKERS
from mjopd_ros.cli.options import timeout_type, workers_type
from mjopd_ros.cli.sensing_options import add_sensing_arguments, sensing_from_args
from mjopd_ros.graph.bringup import BringupError, GraphBringup
from mjopd_ros.interface.names import check_namespace
from mjopd_ros.params.files import worker_params_file
from mjopd_ros.robots.catalog import SHIPPED

HELP = 'bring up worker graphs (mjopd sim --help)'
PARSER_OPTIONS = PASS_THROUGH


def add_arguments(parser):
    """Add the pass-through arguments (``sim_main`` parses them)."""
    parser.add_argument('rest', nargs=argparse.REMAINDER)


def main(args):
    """Bring up worker graphs."""
    return sim_main(args.rest)


def namespace_prefix(text):
    """Parse ``--prefix``: a ROS namespace ('hostA', 'site1/hostA'); '' for none."""
    try:
        return check_namespace(text)
    except ValueError as error:
        raise argparse.ArgumentTypeError(str(error)) from None


def sim_parser():
    """Return the argument parser of ``mjopd sim``."""
    parser = ArgumentParser(
        prog='mjopd sim',
        description='Start N worker graphs (plant, pd_controller, trajectory_publisher) as '
                    'processes and keep them running until SIGINT/SIGTERM; a node that '
                    'exits is reported and restarted.')
    parser.add_argument('--workers', type=workers_type, default=2, metavar='N',
                        help=f'number of worker graphs (1 to {MAX_WORKERS}), default 2: /w0 and '
                             '/w1, the workers mjopd tune, mjopd demo and config/tuner.yaml '
                             'use (1: one worker in the root namespace; N: /w0 .. /wN-1)')
    parser.add_argument('--prefix', type=namespace_prefix, default='', metavar='NAME',
                        help='put the workers under /NAME (one) or /NAME/w0.. (N), unique '
                             'per machine when several run in one domain (default: none)')
    # worker_params_file checks the file before any process starts.
    parser.add_argument('--params-file', type=worker_params_file, default=None,
                        help='ROS 2 parameters file for every node (default config/sim.yaml)')
    parser.add_argument('--free-running', action='store_true',
                        help='plant on a wall timer instead of lock-step')
    add_compose_argument(parser)
    robot = parser.add_mutually_exclusive_group()
    robot.add_argument('--robot', type=choice('robot', SHIPPED), default=None, metavar='NAME',
                       help=f'the arm every plant simulates ({", ".join(SHIPPED)}), default '
                            'paper_2dof (the nodes get it as the robot parameter)')
    robot.add_argument('--urdf', default=None, metavar='FILE',
                       help='instead of --robot: your own serial arm as a URDF file (the '
                            'nodes get its text as robot_description)')
    add_sensing_arguments(parser)
    parser.add_argument('--ready-timeout', type=timeout_type, default=60.0, metavar='S',
                        help=f'seconds to wait for the graph (> 0 and <= {MAX_TIMEOUT:g}), '
                             'default 60')
    parser.add_argument('--no-respawn', dest='respawn', action='store_false',
                        help='do not restart a node that exits (default: restart it)')
    parser.add_argument('--respawn-delay', type=number(0.0, 60.0, unit='seconds'), default=1.0,
                        metavar='S',
                        help="seconds between a node's exit and its restart (0 to 60), "
                             'default 1')
    return parser


def node_parameters(args):
    """
    Return the parameters every node gets: the robot, and the sensing of the plant.

    Raises
    ------
    ValueError
        One line naming the flag (a URDF that cannot be read or is refused).

    """
    from mjopd_ros.cli.options import robot_from_args
    from mjopd_ros.cli.args import UsageError

    parameters = {}
    try:
        robot = robot_from_args(args)
    except UsageError as error:
        raise ValueError(str(error)) from None
    if args.urdf is not None:
        parameters.update(robot=robot.name, robot_description=robot.urdf)
    elif args.robot not in (None, 'paper_2dof'):
        parameters['robot'] = args.robot
    sensing = sensing_from_args(args, getattr(robot, 'name', 'paper_2dof'))
    if not sensing.ideal or args.noise_seed:
        parameters.update({f'sensing.{name}': value
                           for name, value in sensing.as_dict().items()})
        parameters['sensing.seed'] = int(args.noise_seed)
    return parameters


def sim_main(argv=None):
    """Run ``mjopd sim``; return the exit status."""
    args, status = parse_args(sim_parser(), argv)
    if args is None:
        return status
    stop = []

    def request_stop(signum, frame):
        del frame
        stop.append(signum)

    signals = (signal.SIGINT, signal.SIGTERM)
    previous = {sig: signal.signal(sig, request_stop) for sig in signals}
    try:
        parameters = node_parameters(args)
    except ValueError as error:
        print(f'mjopd sim: error: {error}', file=sys.stderr)
        return 2
    # stdout carries only the ready line: the children's (Fast DDS logs there) goes to stderr.
    bringup = GraphBringup(args.workers, args.params_file, args.free_running,
                           respawn=args.respawn, respawn_delay=args.respawn_delay,
                           prefix=args.prefix, compose=args.compose,
                           node_parameters=parameters, stdout=sys.stderr)
    try:
        bringup.start()
        try:
            if not bringup.wait_ready(args.ready_timeout, cancel=lambda: bool(stop)):
                return 0
        except BringupError as error:
            print(f'mjopd sim: {error}', file=sys.stderr)
            return 1
        print(bringup.ready_line(), flush=True)
        while not stop:
            bringup.supervise()
            time.sleep(0.2)
        return 0
    finally:
        bringup.stop()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
