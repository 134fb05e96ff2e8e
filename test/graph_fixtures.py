"""
Pytest fixtures and helpers for node-graph tests.

Import the fixtures into a test module (``from graph_fixtures import graph,
ros_node  # noqa: F401``); the module sets ``GRAPH_WORKERS`` (default 1) and
optionally ``GRAPH_FREE_RUNNING`` and ``GRAPH_COMPOSE`` (one process per worker;
default one per node). One graph is started per module.
"""

import contextlib
import os
import subprocess
import sys
import time

import pytest

rclpy = pytest.importorskip('rclpy')

from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.signals import SignalHandlerOptions  # noqa: E402

from mjopd_ros.client.worker import WorkerClient  # noqa: E402, I100
from mjopd_ros.graph.bringup import GraphBringup  # noqa: E402
from mjopd_ros.graph.bringup import node_processes  # noqa: E402, F401


@contextlib.contextmanager
def own_context():
    """
    Yield ``(context, nodes)``: an rclpy context of its own in this process.

    The nodes a test appends to ``nodes`` are destroyed, then the context is shut down.
    """
    context = rclpy.Context()
    rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
    nodes = []
    try:
        yield context, nodes
    finally:
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown(context=context)


def wait_no_node_processes(timeout=10.0, root=None):
    """Return the node processes still running after up to ``timeout`` seconds."""
    deadline = time.monotonic() + timeout
    left = node_processes(root)
    while left and time.monotonic() < deadline:
        time.sleep(0.1)
        left = node_processes(root)
    return left


def node_command(module, *ros_args):
    """Return the argv that runs one node module with ``--ros-args ros_args``."""
    return [sys.executable, '-m', f'mjopd_ros.nodes.{module}', '--ros-args', *ros_args]


@pytest.fixture(scope='module')
def graph(request, tmp_path_factory):
    """Yield a running GraphBringup (GRAPH_WORKERS workers) for the module; stop it after."""
    workers = getattr(request.module, 'GRAPH_WORKERS', 1)
    free_running = getattr(request.module, 'GRAPH_FREE_RUNNING', False)
    compose = getattr(request.module, 'GRAPH_COMPOSE', False)
    log = tmp_path_factory.mktemp('graph') / 'nodes.log'
    with open(log, 'w') as output:
        bringup = GraphBringup(workers, free_running=free_running, stdout=output,
                               stderr=subprocess.STDOUT, compose=compose)
        bringup.start()
        try:
            bringup.wait_ready(120.0)
            bringup.log_path = log
            yield bringup
        finally:
            codes = bringup.stop()
    bad = {name: code for name, code in codes.items() if code != 0}
    assert not bad, f'nodes exited with non-zero status {bad}; log: {log.read_text()[-3000:]}'
    assert not wait_no_node_processes(), 'node processes left running'


class RosTestNode:
    """An rclpy context, node and executor private to a test module."""

    def __init__(self, name):
        self.context = rclpy.Context()
        rclpy.init(context=self.context, signal_handler_options=SignalHandlerOptions.NO)
        self.node = Node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._clients = {}

    def client(self, namespace):
        """Return the (cached) WorkerClient of ``namespace`` on this node."""
        if namespace not in self._clients:
            self._clients[namespace] = WorkerClient(self.node, namespace,
                                                    executor=self.executor)
        return self._clients[namespace]

    def spin_until(self, predicate, timeout=30.0):
        """Spin until ``predicate()`` is true; return its last value."""
        deadline = time.monotonic() + timeout
        value = predicate()
        while not value and time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.05)
            value = predicate()
        return value

    def wait(self, future, timeout=60.0):
        """Spin until ``future`` is done; return its result."""
        assert self.spin_until(future.done, timeout), f'no result within {timeout} s'
        return future.result()

    def close(self):
        """Destroy everything and shut the context down."""
        for client in self._clients.values():
            client.destroy()
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


@pytest.fixture(scope='module')
def ros_node(request):
    """Yield a RosTestNode (own context, node, executor) for the module."""
    name = f'mjopd_test_{request.module.__name__.rsplit(".", 1)[-1]}_{os.getpid()}'
    test_node = RosTestNode(name)
    yield test_node
    test_node.close()
