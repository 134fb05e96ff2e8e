"""
The start of a free-running rollout is planned from the plant's time, never from its past.

A free-running plant's clock runs from its own start. A trajectory_publisher asked to start
before it has heard that clock (just after bring-up) used to plan from its own clock still
at 0: the rollout started at t = 1 s while the plant was at t = 2.3 s, the plant ignored
the plan as stale and the rollout never ran (test_bringup's free-running test timed out
about one run in five).
"""

from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
import pytest
from std_srvs.srv import Trigger

from mjopd_ros.client import worker  # noqa: I100
from mjopd_ros.interface import names

pytestmark = pytest.mark.ros


@pytest.fixture
def publisher():
    """Yield a builder of trajectory_publisher nodes (in this process, own context)."""
    from graph_fixtures import own_context
    from rclpy.parameter import Parameter

    from mjopd_ros.nodes.trajectory_publisher import TrajectoryPublisher

    with own_context() as (context, nodes):
        def build(lockstep):
            node = TrajectoryPublisher(context=context, parameter_overrides=[
                Parameter('lockstep', value=lockstep), Parameter('use_sim_time', value=True)])
            nodes.append(node)
            return node

        yield build


def start(node):
    """Call the node's ``~/start`` callback; return the response."""
    return node.start_callback(Trigger.Request(), Trigger.Response())


def armed_at(time_ns):
    """Return the plant's ``armed`` status at sim time ``time_ns``."""
    return DiagnosticStatus(message=names.ARMED, values=[
        KeyValue(key='start_ns', value='-1'), KeyValue(key='time_ns', value=str(time_ns))])


def test_a_free_running_start_waits_for_the_plant_time(publisher):
    node = publisher(False)
    response = start(node)
    assert not response.success
    assert response.message == f'rejected: {names.NO_PLANT_TIME}'
    assert any(text in response.message for text in worker._RETRYABLE)  # The client retries.
    node.status_callback(armed_at(2_270_000_000))
    response = start(node)
    assert response.success, response.message
    start_ns, _ = names.parse_start_message(response.message)
    assert start_ns == 3_000_000_000  # The next whole second after 2.27 s + the margin.


def test_the_free_running_start_leaves_a_margin_for_a_clock_behind(publisher):
    node = publisher(False)
    node.status_callback(armed_at(2_900_000_000))  # 0.1 s before a whole second.
    start_ns, _ = names.parse_start_message(start(node).message)
    assert start_ns == 4_000_000_000


def test_a_lockstep_start_plans_from_time_zero(publisher):
    node = publisher(True)  # The plant's time jumps to the plan's start: no wait, no margin.
    node._desired_pub.get_subscription_count = lambda: 1  # A pd_controller listens.
    response = start(node)
    assert response.success, response.message
    assert names.parse_start_message(response.message)[0] == 1_000_000_000
