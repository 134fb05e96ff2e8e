"""
One worker graph in one process: plant, pd_controller and trajectory_publisher.

The same three nodes (names, topics, services, parameters) as three
``ros2 run`` processes, composed in one process like a component container:
one rclpy context, so one DDS participant, and one executor. Fast DDS then
hands the per-step messages from one node to the other within the process,
and the nodes' inline servers (:mod:`mjopd_ros.ros.inline`) share one loop:
a control step costs function calls instead of two thread switches per
message. Every other subscriber (a recorder, ``ros2 topic echo``) still
receives standard messages over DDS.

``worker [--free-running] --ros-args ...``: the ROS arguments apply to all
three nodes (``-r __ns:=/w0``, ``--params-file``); ``use_sim_time`` is set
on the pd_controller and the trajectory_publisher (the plant owns the clock),
and ``--free-running`` sets ``lockstep:=false`` on the plant and the
trajectory_publisher.
"""

import sys

from mjopd_ros.cli.args import ArgumentParser
from mjopd_ros.cli.args import parse_args
from mjopd_ros.interface import names
from mjopd_ros.nodes.pd_controller import PdController
from mjopd_ros.nodes.plant import Plant
from mjopd_ros.nodes.trajectory_publisher import TrajectoryPublisher
from mjopd_ros.ros.runner import run_node

NODE_CLASSES = (Plant, PdController, TrajectoryPublisher)
"""The node classes of a worker, in the order they are built."""


def parser():
    """Return the parser of the worker's own (non-ROS) arguments."""
    result = ArgumentParser(
        prog=names.WORKER,
        description='Run the plant, pd_controller and trajectory_publisher of one worker '
                    'graph in one process.')
    result.add_argument('--free-running', action='store_true',
                        help='plant on a wall timer at the control period (lockstep:=false)')
    return result


def build_nodes(free_running):
    """Build the worker's nodes; destroy the ones built if one of them fails."""
    from rclpy.parameter import Parameter

    nodes = []
    try:
        for node_class in NODE_CLASSES:
            overrides = []
            if node_class.NODE_NAME in names.SIM_TIME_NODES:
                overrides.append(Parameter('use_sim_time', Parameter.Type.BOOL, True))
            if free_running and node_class.NODE_NAME in names.FREE_RUNNING_NODES:
                overrides.append(Parameter('lockstep', Parameter.Type.BOOL, False))
            nodes.append(node_class(parameter_overrides=overrides))
    except BaseException:
        for node in reversed(nodes):
            node.destroy_node()
        raise
    return nodes


def main(args=None):
    """Run the three nodes of a worker in this process; return the exit status."""
    from rclpy.utilities import remove_ros_args

    argv = sys.argv if args is None else args
    options, status = parse_args(parser(), remove_ros_args(argv)[1:])
    if options is None:
        return status
    return run_node(None, argv, prog=names.WORKER,
                    build=lambda: build_nodes(options.free_running))


if __name__ == '__main__':
    sys.exit(main())
