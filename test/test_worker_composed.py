"""
The node-graph tests of ``test_nodes_graph`` on composed workers.

``mjopd sim``, ``tune`` and ``demo`` run each worker's three nodes in one
process (``mjopd_ros.nodes.worker``) by default. Every test of
``test_nodes_graph`` runs here again on such a graph: the rollouts equal the
core's, the gains, task parameters and services behave the same, and a
recorder in another process (this test) gets every ``joint_states`` sample as
standard ``sensor_msgs/JointState``. The last test checks that the graph is
two processes holding the six nodes.
"""

from graph_fixtures import graph, node_processes, ros_node  # noqa: F401
import pytest
from test_nodes_graph import *  # noqa: F401, F403 - the same tests, on composed workers
from test_nodes_graph import recorders  # noqa: F401

pytestmark = [pytest.mark.ros, pytest.mark.slow]

GRAPH_WORKERS = 2
GRAPH_COMPOSE = True


def test_two_workers_are_two_processes_of_three_nodes(graph, ros_node):  # noqa: F811
    assert sorted(graph.children) == ['/w0/worker', '/w1/worker']
    commands = [cmd for cmd in node_processes().values() if 'mjopd_ros.nodes.' in cmd]
    assert len(commands) == 2 and all('mjopd_ros.nodes.worker' in cmd for cmd in commands)
    expected = {(node, ns) for ns in ('/w0', '/w1')
                for node in ('plant', 'pd_controller', 'trajectory_publisher')}
    assert ros_node.spin_until(
        lambda: expected <= set(ros_node.node.get_node_names_and_namespaces()), 30), \
        sorted(ros_node.node.get_node_names_and_namespaces())
