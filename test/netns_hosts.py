"""
The ``netns_hosts`` fixture: simulated hosts (:class:`mjopd_ros.graph.netns.NetnsHosts`).

The harness itself lives in :mod:`mjopd_ros.graph.netns` (``mjopd bench hosts`` uses it
too); this module re-exports it for the tests and adds the fixture.
"""

import os

from mjopd_ros.graph.netns import HOST_INTERFACE, netns_hosts_available, NetnsHosts  # noqa: F401
from mjopd_ros.graph.netns import ping_pong, PREFIX, SUBNET, sweep_stale  # noqa: F401
import pytest


@pytest.fixture
def netns_hosts(request):
    """
    Yield a started :class:`NetnsHosts` (``NETNS_HOSTS`` of the module, default 2).

    Skips with the reason when network namespaces cannot be used here.
    """
    reason = netns_hosts_available()
    if reason:
        pytest.skip(reason)
    hosts = getattr(request.module, 'NETNS_HOSTS', 2)
    env = {k: v for k, v in os.environ.items() if k == 'ROS_DOMAIN_ID'}
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'SUBNET'
    with NetnsHosts(hosts, env) as made:
        yield made
