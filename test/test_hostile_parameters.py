"""
Hostile SetParameters requests to a live pd_controller, plant and trajectory_publisher.

A hypothesis property sends random requests (every ParameterValue type,
NOT_SET, out-of-range, NaN, infinities, huge numbers, empty arrays, unknown
and read-only names) to the three nodes of one graph. Every parameter is
accepted or rejected with a reason, the processes stay alive, and the values
the nodes hold are always valid. Afterwards a rollout with known gains still
matches the in-process core rollout.
"""

import math

from graph_fixtures import graph, ros_node  # noqa: F401
from hypothesis import event, given, HealthCheck, settings
from hypothesis import strategies as st
import numpy as np
import pytest

from rcl_interfaces.msg import Parameter as ParameterMsg  # noqa: I100
from rcl_interfaces.msg import ParameterType
from rcl_interfaces.msg import ParameterValue
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient

from mjopd_ros.config import plant as plant_node  # noqa: I100
from mjopd_ros.config import trajectory as publisher_node
from mjopd_ros.config.controller import check_clamp_value, check_gain_value, default_pid
from mjopd_ros.config.controller import ff_parameter_names, gain_parameter_names
from mjopd_ros.config.controller import pid_parameter_names
from mjopd_ros.config.values import to_float, to_float_list
from mjopd_ros.core import gains as core_gains
from mjopd_ros.core.rollout import simulate
from mjopd_ros.interface.names import DEFAULT_JOINTS
from mjopd_ros.robots.models import paper_task

pytestmark = [pytest.mark.ros, pytest.mark.slow]

GRAPH_WORKERS = 1

GAIN_NAMES = sorted(gain_parameter_names(DEFAULT_JOINTS))
PID_NAMES = sorted(pid_parameter_names(DEFAULT_JOINTS))
FF_NAMES = sorted(ff_parameter_names(DEFAULT_JOINTS))
PLANT_NAMES = sorted(plant_node.PARAMETERS)
PUBLISHER_NAMES = sorted(publisher_node.PARAMETERS)
NODE_NAMES = {
    'pd_controller': GAIN_NAMES + PID_NAMES + FF_NAMES + ['command_interfaces',
                                                          'state_interfaces'],
    'plant': PLANT_NAMES,
    'trajectory_publisher': PUBLISHER_NAMES,
}
HOSTILE_NAMES = ['joints', 'lockstep', 'gains.joint3.p', 'gains.joint1.q', 'no_such_parameter',
                 'link.l3', 'friction', 'duration.', '.duration']

_INT64 = st.integers(min_value=-2 ** 63, max_value=2 ** 63 - 1)
_HUGE = st.sampled_from([math.nan, math.inf, -math.inf, 1e308, -1e308, 5e-324, 0.0, -0.0,
                         1e4, 2.0 ** 63])
_PLAUSIBLE = st.floats(min_value=0.0, max_value=1e4)
_DOUBLE = st.one_of(st.floats(allow_nan=True, allow_infinity=True), _HUGE, _PLAUSIBLE)
_TEXT = st.text(max_size=12)
_ARRAY = {'max_size': 5}


def _values():
    """Strategy of ParameterValue messages covering every type (NOT_SET included)."""
    kinds = [
        st.just(ParameterValue(type=ParameterType.PARAMETER_NOT_SET)),
        st.booleans().map(lambda v: ParameterValue(type=ParameterType.PARAMETER_BOOL,
                                                   bool_value=v)),
        _INT64.map(lambda v: ParameterValue(type=ParameterType.PARAMETER_INTEGER,
                                            integer_value=v)),
        _DOUBLE.map(lambda v: ParameterValue(type=ParameterType.PARAMETER_DOUBLE,
                                             double_value=v)),
        _TEXT.map(lambda v: ParameterValue(type=ParameterType.PARAMETER_STRING,
                                           string_value=v)),
        st.binary(**_ARRAY).map(lambda v: ParameterValue(
            type=ParameterType.PARAMETER_BYTE_ARRAY, byte_array_value=[bytes([b]) for b in v])),
        st.lists(st.booleans(), **_ARRAY).map(lambda v: ParameterValue(
            type=ParameterType.PARAMETER_BOOL_ARRAY, bool_array_value=v)),
        st.lists(_INT64, **_ARRAY).map(lambda v: ParameterValue(
            type=ParameterType.PARAMETER_INTEGER_ARRAY, integer_array_value=v)),
        st.lists(_DOUBLE, **_ARRAY).map(lambda v: ParameterValue(
            type=ParameterType.PARAMETER_DOUBLE_ARRAY, double_array_value=v)),
        st.lists(_PLAUSIBLE, min_size=2, max_size=2).map(lambda v: ParameterValue(
            type=ParameterType.PARAMETER_DOUBLE_ARRAY, double_array_value=v)),
        st.lists(_TEXT, **_ARRAY).map(lambda v: ParameterValue(
            type=ParameterType.PARAMETER_STRING_ARRAY, string_array_value=v)),
    ]
    return st.one_of(kinds)


def _requests():
    """Strategy of (node, [ParameterMsg]) requests of 1..4 parameters."""
    def for_node(node):
        names = st.sampled_from(NODE_NAMES[node] + HOSTILE_NAMES)
        parameter = st.builds(lambda n, v: ParameterMsg(name=n, value=v), names, _values())
        return st.tuples(st.just(node), st.lists(parameter, min_size=1, max_size=4))
    return st.sampled_from(sorted(NODE_NAMES)).flatmap(for_node)


_PARAMETER_CLIENTS = {}


def _parameter_client(ros, client, node):
    """Return rclpy's AsyncParameterClient of ``node`` (every parameter service, atomic too)."""
    key = (id(ros), node)
    if key not in _PARAMETER_CLIENTS:
        parameters = AsyncParameterClient(ros.node, f'{client.namespace}/{node}')
        assert ros.spin_until(parameters.services_are_ready, 30), node
        _PARAMETER_CLIENTS[key] = parameters
    return _PARAMETER_CLIENTS[key]


def _get(ros, parameter_client, names):
    response = ros.wait(parameter_client.get_parameters(names), 30.0)
    assert response is not None and len(response.values) == len(names)
    return {name: Parameter.from_parameter_msg(ParameterMsg(name=name, value=value))
            for name, value in zip(names, response.values)}


def assert_values_valid(ros, client):
    """Assert every node holds only valid values (and its read-only ones unchanged)."""
    interfaces = ['command_interfaces', 'state_interfaces']
    controller = _get(ros, client.controller_parameters,
                      ['joints'] + GAIN_NAMES + PID_NAMES + FF_NAMES + interfaces)
    assert list(controller['joints'].value) == list(DEFAULT_JOINTS)
    for name in GAIN_NAMES + [n for n in PID_NAMES if n.endswith('.i')]:
        check_gain_value(controller[name].type_.value, controller[name].value, name)
    for name in PID_NAMES:
        check_clamp_value(controller[name].type_.value, controller[name].value, name)
    for joint in DEFAULT_JOINTS:
        low = controller[f'gains.{joint}.i_clamp_min'].value
        assert low <= controller[f'gains.{joint}.i_clamp_max'].value, joint
    assert all(controller[name].value == 0.0 for name in FF_NAMES)
    assert list(controller['command_interfaces'].value) == ['effort']
    assert list(controller['state_interfaces'].value) == ['position', 'velocity']

    plant = _get(ros, client.plant_parameters, ['joints', 'lockstep'] + PLANT_NAMES)
    assert list(plant['joints'].value) == list(DEFAULT_JOINTS)
    assert plant['lockstep'].value is True
    plant_node.plant_config({name: p.value for name, p in plant.items()})

    publisher = _get(ros, client.publisher_parameters, ['joints'] + PUBLISHER_NAMES)
    assert list(publisher['joints'].value) == list(DEFAULT_JOINTS)
    for name in PUBLISHER_NAMES:
        value = publisher[name].value
        if isinstance(publisher_node.PARAMETERS[name], list):
            to_float_list(value, name, len(DEFAULT_JOINTS))
        else:
            to_float(value, name)


def assert_alive(graph):  # noqa: F811
    dead = {name: p.poll() for name, p in graph.children.items() if p.poll() is not None}
    assert not dead, f'nodes died: {dead}; log: {graph.log_path.read_text()[-3000:]}'


@pytest.fixture(scope='module')
def client(graph, ros_node):  # noqa: F811
    """Yield the WorkerClient of the graph, its services up."""
    worker = ros_node.client('')
    assert ros_node.spin_until(worker.services_ready, 30)
    yield worker


@settings(max_examples=40, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(request=_requests())
def test_random_set_parameters_are_answered_and_leave_valid_values(graph, ros_node,  # noqa
                                                                   client, request):
    node, parameters = request
    parameter_client = _parameter_client(ros_node, client, node)
    response = ros_node.wait(parameter_client.set_parameters(parameters), 30.0)
    assert response is not None, f'{node} did not answer'
    assert len(response.results) == len(parameters)
    for parameter, result in zip(parameters, response.results):
        event(f'{node}: {"accepted" if result.successful else "rejected"}')
        if not result.successful:
            assert result.reason.strip(), (node, parameter)
    # What was accepted is what the node holds (the last accepted value of a name wins).
    accepted = {p.name: p for p, r in zip(parameters, response.results)
                if r.successful and p.value.type != ParameterType.PARAMETER_NOT_SET}
    held = _get(ros_node, parameter_client, sorted(accepted)) if accepted else {}
    for name, parameter in accepted.items():
        sent = Parameter.from_parameter_msg(parameter).value
        value = held[name].value
        if isinstance(sent, list) or hasattr(sent, 'tolist'):
            assert list(value) == list(sent), (node, name)
        else:
            assert value == sent, (node, name)
    assert_alive(graph)
    assert_values_valid(ros_node, client)


def test_after_the_barrage_a_known_rollout_matches_core(graph, ros_node, client):  # noqa: F811
    assert_alive(graph)
    limits = plant_node.PARAMETERS['torque_limits']
    restore = {
        'pd_controller': [Parameter(n, value=float(v))
                          for n, v in default_pid(DEFAULT_JOINTS, limits).items()],
        'plant': [Parameter(n, value=v) for n, v in plant_node.PARAMETERS.items()],
        'trajectory_publisher': [Parameter(n, value=v)
                                 for n, v in publisher_node.PARAMETERS.items()],
    }
    for node, parameters in restore.items():
        response = ros_node.wait(
            _parameter_client(ros_node, client, node).set_parameters_atomically(parameters),
            30.0)
        assert response.result.successful, (node, response.result.reason)
    client._task = None  # The publisher parameters changed behind the client.
    kp, kd = core_gains.preset('mj-opd-paper')
    record = ros_node.wait(client.rollout_async(kp, kd, timeout=60.0), 70.0)
    reference = simulate(paper_task(), kp, kd)
    assert record.status == reference.status == 'completed', record.reason
    for name in ('q', 'qd', 'tau', 'q_des', 'qd_des'):
        assert np.array_equal(getattr(record, name), getattr(reference, name)), name
    assert_alive(graph)
