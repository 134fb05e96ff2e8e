"""
The one parameter schema (issue 28 item 3): flags, node checks and descriptors from it.

Each group of :mod:`mjopd_ros.config.schema` gives the CLI's flags (their types and
defaults), the nodes' checks (the messages of :mod:`mjopd_ros.config.values`) and the
fields of the nodes' typed descriptors; one rule, one message.
"""

import argparse
import pathlib

from mjopd_ros.cli.args import ArgumentParser
from mjopd_ros.cli.sensing_options import add_sensing_arguments, FLAGS
from mjopd_ros.config import schema
from mjopd_ros.config.plant import sensing_of, SENSING_PARAMETERS
from mjopd_ros.config.values import ParameterError
from mjopd_ros.core import sensing as sensing_mod
import pytest


def _parser(add):
    parser = ArgumentParser(prog='x')
    add(parser)
    return parser


def test_every_parameter_is_well_formed():
    for group in (schema.SENSING, schema.GA, schema.SEARCH):
        for param in group:
            assert param.kind in schema.TYPES, param
            assert param.description and param.name, param
            if param.kind in ('double', 'integer', 'bool') or param.choices:
                assert schema.check(param, param.default) == param.default, param


def test_sensing_flags_and_node_parameters_come_from_one_declaration():
    args = _parser(add_sensing_arguments).parse_args([])
    for param in schema.SENSING:
        assert hasattr(args, param.dest), param.flag
        assert getattr(args, param.dest) == param.cli_value
    assert SENSING_PARAMETERS == {p.name: p.default for p in schema.SENSING}
    assert set(FLAGS) == {'encoder_counts', 'position_noise', 'velocity_estimate',
                          'velocity_filter_hz', 'command_delay', 'torque_rate_limit'}
    assert sensing_of(SENSING_PARAMETERS) == (sensing_mod.Sensing(), 0)


@pytest.mark.parametrize('flag, value, message', [
    ('--encoder-counts', '-1', 'argument --encoder-counts: -1 is too small; expected an '
                               f'integer from 0 to {sensing_mod.MAX_COUNTS}'),
    ('--position-noise', '2', 'argument --position-noise: 2 is too large; expected a number '
                              'of radians from 0 to 1'),
    ('--velocity-estimate', 'fast', "argument --velocity-estimate: 'fast' is not a choice; "
                                    'expected one of exact, difference'),
    ('--gravity-compensation', 'yes', "argument --gravity-compensation: 'yes' is not a "
                                      'choice; expected one of on, off'),
])
def test_a_bad_sensing_flag_is_one_line(capsys, flag, value, message):
    with pytest.raises(SystemExit) as exit_info:
        _parser(add_sensing_arguments).parse_args([flag, value])
    assert exit_info.value.code == 2
    assert capsys.readouterr().err == f'x: error: {message}\n'


@pytest.mark.parametrize('name, value, message', [
    ('sensing.command_delay', -1, r'^sensing.command_delay must be >= 0, got -1$'),
    ('sensing.command_delay', 1001, r'^sensing.command_delay must be an integer from 0 to '
                                    r'1000, got 1001$'),
    ('sensing.position_noise', 'a', r"^sensing.position_noise must be a number, got 'a'$"),
    ('sensing.seed', 2 ** 63, r'^sensing.seed must be below 2\^63, got 9223372036854775808$'),
    ('sensing.velocity_estimate', 'fast', r'^sensing.velocity_estimate must be one of '
                                          r"\['exact', 'difference'\], got 'fast'$"),
])
def test_node_checks_name_the_parameter(name, value, message):
    with pytest.raises(ParameterError, match=message):
        sensing_of(dict(SENSING_PARAMETERS, **{name: value}))


def test_an_integer_is_a_double():
    param = schema.by_name(schema.SENSING)['sensing.position_noise']
    assert schema.check(param, 0) == 0.0 and isinstance(schema.check(param, 0), float)
    assert schema.coerce(param, 0) == 0.0 and isinstance(schema.coerce(param, 0), float)
    factors = schema.by_name(schema.SEARCH)['kp_factors']
    assert schema.coerce(factors, [1, 2]) == [1.0, 2.0]


def test_descriptors_carry_the_closed_ranges_only():
    sensing = schema.by_name(schema.SENSING)
    fields = schema.descriptor_fields(sensing['sensing.command_delay'])
    assert fields['type'] == 'integer' and fields['integer_range'] == (0, 1000)
    assert fields['description'].endswith('[periods]')
    noise = schema.descriptor_fields(sensing['sensing.position_noise'])
    assert noise['floating_point_range'] == (0.0, 1.0)
    choice = schema.descriptor_fields(sensing['sensing.velocity_estimate'])
    assert 'floating_point_range' not in choice and 'one of exact, difference' in \
        choice['description']


def test_cli_types_are_argparse_types():
    for group in (schema.SENSING, schema.GA, schema.SEARCH):
        for param in group:
            parse = schema.cli_type(param)
            if param.kind == 'string_array' and parse is schema.joint_names:
                assert parse('a,b') == ('a', 'b')
                with pytest.raises(argparse.ArgumentTypeError):
                    parse('a,,b')


def test_the_zn_source_rule_has_one_message():
    assert schema.zn_source_error('ours', True, 'ur5e') is None
    assert schema.zn_source_error('paper', False) is None
    assert schema.zn_source_error('paper', True) == \
        "paper is the paper arm's ZN-PD gains; expected ours for PID tuning"
    assert schema.zn_source_error('paper', False, 'ur5e') == \
        "paper is the paper arm's ZN-PD gains; expected ours for the robot ur5e"


def test_the_reference_tables_are_the_schemas():
    path = pathlib.Path(__file__).resolve().parent.parent / 'docs' / 'reference.md'
    text = path.read_text('utf-8')
    for name in schema.GROUPS:
        assert schema.BEGIN.format(name) in text, name
    assert text == schema.render_tables(text), \
        'regenerate: .venv/bin/python -m mjopd_ros.config.schema docs/reference.md'
