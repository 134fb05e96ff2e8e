"""
The parameter calls a client makes on one node: ``get_parameters`` and ``set_parameters``.

rclpy's :class:`~rclpy.parameter_client.AsyncParameterClient` makes six service clients
(list, describe, get types and set atomically as well). Every client is an entity that
the caller's executor walks each time it waits: a tuner driving two workers held 40
clients, and one ``spin_once`` of its executor cost 1.6 ms against 0.44 ms for a bare node,
several times per rollout. :class:`NodeParameters` makes the two that a worker client
uses, with the same calls, names and QoS.
"""

from rcl_interfaces.srv import GetParameters
from rcl_interfaces.srv import SetParameters
from rclpy.parameter import Parameter
from rclpy.qos import qos_profile_services_default


class NodeParameters:
    """
    ``get_parameters`` and ``set_parameters`` of the node ``remote_node_name``.

    Parameters
    ----------
    node : rclpy.node.Node
        The caller's node; the two clients are made on it.
    remote_node_name : str
        The fully qualified name of the node whose parameters these are.

    """

    def __init__(self, node, remote_node_name):
        self.remote_node_name = remote_node_name
        self._get = node.create_client(GetParameters, f'{remote_node_name}/get_parameters',
                                       qos_profile=qos_profile_services_default)
        self._set = node.create_client(SetParameters, f'{remote_node_name}/set_parameters',
                                       qos_profile=qos_profile_services_default)

    def services_are_ready(self):
        """Return True when both services are discovered."""
        return self._get.service_is_ready() and self._set.service_is_ready()

    def get_parameters(self, names):
        """Return a Future of the ``GetParameters`` response for ``names``."""
        return self._get.call_async(GetParameters.Request(names=list(names)))

    def set_parameters(self, parameters):
        """Return a Future of the ``SetParameters`` response (Parameter or its message)."""
        return self._set.call_async(SetParameters.Request(parameters=[
            parameter.to_parameter_msg() if isinstance(parameter, Parameter) else parameter
            for parameter in parameters]))
