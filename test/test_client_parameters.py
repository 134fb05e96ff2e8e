"""client.parameters.NodeParameters answers as rclpy's AsyncParameterClient, with 2 clients."""

from graph_fixtures import own_context
from mjopd_ros.client.parameters import NodeParameters
import pytest
from rcl_interfaces.msg import SetParametersResult
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient

pytestmark = pytest.mark.ros


def _wait(executor, future, timeout=20.0):
    executor.spin_until_future_complete(future, timeout_sec=timeout)
    assert future.done(), 'no answer'
    return future.result()


def test_get_and_set_answer_as_async_parameter_client():
    with own_context() as (context, nodes):
        server = Node('mjopd_test_parameter_server', context=context)
        nodes.append(server)
        server.declare_parameter('gain', 2.5)

        def only_positive(changes):
            bad = [c for c in changes if c.name == 'gain' and c.value < 0]
            return SetParametersResult(successful=not bad,
                                       reason='gain must be >= 0' if bad else '')
        server.add_on_set_parameters_callback(only_positive)
        caller = Node('mjopd_test_parameter_caller', context=context)
        nodes.append(caller)
        before = len(list(caller.clients))
        ours = NodeParameters(caller, '/mjopd_test_parameter_server')
        assert len(list(caller.clients)) - before == 2
        theirs = AsyncParameterClient(caller, '/mjopd_test_parameter_server')
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(server)
        executor.add_node(caller)
        try:
            assert theirs.wait_for_services(20.0)
            for _ in range(200):
                if ours.services_are_ready():
                    break
                executor.spin_once(timeout_sec=0.05)
            assert ours.services_are_ready()
            assert _wait(executor, ours.get_parameters(['gain'])) == \
                _wait(executor, theirs.get_parameters(['gain']))
            for value in (-1.0, 4.0):
                parameter = Parameter('gain', value=value)
                answer = _wait(executor, ours.set_parameters([parameter]))
                assert answer.results == _wait(executor, theirs.set_parameters([parameter]))\
                    .results
                assert answer.results[0].successful == (value >= 0)
            # A message goes as it is; the value set is read back.
            _wait(executor, ours.set_parameters([Parameter('gain', value=7.0)
                                                 .to_parameter_msg()]))
            assert _wait(executor, ours.get_parameters(['gain'])).values[0].double_value == 7.0
            assert server.get_parameter('gain').value == 7.0
        finally:
            executor.shutdown()
