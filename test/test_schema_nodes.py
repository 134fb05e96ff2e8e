"""
The nodes' typed declarations from the parameter schema (issue 28 item 3), in-process.

Each node declares its schema parameters typed (no dynamic typing) with the schema's
description and, where both bounds are closed, its range; ``ros2 param set`` of an
integer for a double still works, and a refused value answers the schema's one line,
the same text a bad override ends the node with.
"""

import re

import pytest
import rclpy
from rclpy.parameter import Parameter

from mjopd_ros.config import schema  # noqa: I100
from mjopd_ros.config.values import ParameterError
from mjopd_ros.nodes.evaluator import Evaluator
from mjopd_ros.nodes.pd_controller import PdController
from mjopd_ros.nodes.plant import Plant
from mjopd_ros.nodes.trajectory_publisher import TrajectoryPublisher
from mjopd_ros.tuner.node import Tuner

pytestmark = pytest.mark.ros

GAINS = tuple(schema.for_joint(g, j) for j in ('joint1', 'joint2') for g in schema.GAINS)
NODES = {'plant': (Plant, schema.PLANT + schema.SENSING + (schema.LOCKSTEP,)),
         'pd_controller': (PdController, GAINS + schema.JTC),
         'trajectory_publisher': (TrajectoryPublisher, schema.TRAJECTORY + (schema.LOCKSTEP,)),
         'evaluator': (Evaluator, schema.EVALUATOR + schema.TRAJECTORY + schema.SENSING),
         'tuner': (lambda: Tuner(parameter_overrides=[Parameter('backend', value='inprocess')]),
                   schema.TUNER)}


def _node(make, args=()):
    rclpy.init(args=['--ros-args', *args])
    try:
        return make()
    except BaseException:
        rclpy.try_shutdown()
        raise


def _close(node):
    node.destroy_node()
    rclpy.try_shutdown()


@pytest.mark.parametrize('name', sorted(NODES))
def test_schema_parameters_are_declared_typed_with_their_descriptors(name):
    make, params = NODES[name]
    node = _node(make)
    try:
        for param in params:
            described = node.describe_parameter(param.name)
            fields = schema.descriptor_fields(param)
            assert not described.dynamic_typing, param.name
            assert described.description == fields['description'], param.name
            ranges = described.floating_point_range or described.integer_range
            expected = fields.get('floating_point_range') or fields.get('integer_range')
            assert (tuple((r.from_value, r.to_value) for r in ranges)
                    == ((expected,) if expected else ())), param.name
    finally:
        _close(node)


@pytest.mark.parametrize('name, parameter, value, reason', [
    ('plant', 'control_period', 5000, 'control_period must be at most 3600 s, got 5000.0'),
    ('plant', 'sensing.command_delay', 3000,
     'sensing.command_delay must be an integer from 0 to 1000, got 3000'),
    ('trajectory_publisher', 'duration', 'two', "duration must be a number, got 'two'"),
    ('evaluator', 'timeout', 0.0, 'timeout must be positive, got 0.0'),
    ('pd_controller', 'gains.joint1.p', 'x',
     "gains.joint1.p must be an integer or double, got 'x'"),
    ('tuner', 'population', 1, 'population must be >= 2, got 1'),
])
def test_a_refused_set_answers_the_schemas_reason(name, parameter, value, reason):
    make, _ = NODES[name]
    node = _node(make)
    try:
        before = node.get_parameter(parameter).value
        result, = node.set_parameters([Parameter(parameter, value=value)])
        assert (result.successful, result.reason) == (False, reason)
        assert node.get_parameter(parameter).value == before
    finally:
        _close(node)
    with pytest.raises(ParameterError, match=f'^{re.escape(reason)}$'):
        value_text = repr(value) if isinstance(value, float) else str(value)
        _close(_node(make, ['-p', f'{parameter}:={value_text}']))


@pytest.mark.parametrize('name, parameter', [('plant', 'control_period'),
                                             ('pd_controller', 'gains.joint2.d'),
                                             ('trajectory_publisher', 'duration'),
                                             ('evaluator', 'timeout'),
                                             ('tuner', 'rollout_timeout')])
def test_an_integer_is_taken_for_a_double(name, parameter):
    make, _ = NODES[name]
    node = _node(make, ['-p', f'{parameter}:=2'])
    try:
        assert node.get_parameter(parameter).value == 2.0
        result, = node.set_parameters([Parameter(parameter, value=1)])
        assert result.successful, result.reason
        value = node.get_parameter(parameter).value
        assert value == 1.0 and isinstance(value, float)
    finally:
        _close(node)
