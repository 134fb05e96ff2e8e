"""
The tuner's controller, robust and export parameters (no rclpy), and what mjopd tune passes.

Every bad value is one line naming the parameter; ``mjopd tune`` passes ``--controller``,
``--ki``, the robust flags, ``--seed-initial`` and ``--ros2-control`` to the node.
"""

import pytest

from mjopd_ros.cli.command import build_parser  # noqa: I100
from mjopd_ros.cli.tune import tuner_parameters
from mjopd_ros.config.tuner import PARAMETERS, tuner_config
from mjopd_ros.config.values import ParameterError


@pytest.mark.parametrize('values, message', [
    ({'controller': 'pi'}, "controller must be one of ['pd', 'pid'], got 'pi'"),
    ({'robust_samples': 300}, 'robust_samples must be from 0 to 256, got 300'),
    ({'robust_samples': -1}, 'robust_samples'),
    ({'robust_aggregate': 'median'}, 'robust_aggregate must be one of'),
    ({'robust_seed': 2 ** 32}, 'robust_seed must be below 2^32'),
    ({'seed_initial': 1}, 'seed_initial must be true or false'),
    ({'initial_ki': [1.0, 2.0]}, 'initial_ki: the integral gains need controller: pid'),
    ({'controller': 'pid', 'initial_ki': [1.0]}, 'initial_ki'),
    ({'controller': 'pid', 'i_clamp': [-1.0, 1.0]}, 'i_clamp must be >= 0'),
    ({'ros2_control_name': '1arm'}, 'ros2_control_name must be a ROS node name'),
    ({'controller': 'pid', 'bounds': 'zn', 'zn_source': 'paper'},
     "zn_source: paper is the paper arm's ZN-PD gains; expected ours for PID tuning"),
])
def test_bad_values_are_one_line(values, message):
    with pytest.raises(ParameterError) as error:
        tuner_config(dict(PARAMETERS, **values))
    assert message in str(error.value) and '\n' not in str(error.value)


def test_pid_and_robust_settings():
    config = tuner_config(dict(PARAMETERS, controller='pid', robust_samples=3,
                               robust_aggregate='worst', robust_seed=5, seed_initial=True))
    s = config.settings
    assert (s.controller, s.i_clamp, s.robust_samples, s.robust_aggregate, s.robust_seed,
            s.seed_initial) == ('pid', (150.0, 15.0), 3, 'worst', 5, True)
    assert config.zn_first and config.initial_from_zn  # The ZN-PID gains, as in-process.
    assert 'ros2_control_out' not in config.values or config.values['ros2_control_out'] == ''


def test_mjopd_tune_passes_the_flags_to_the_node(tmp_path):
    args = build_parser().parse_args([
        'tune', '--controller', 'pid', '--ki', '1,2', '--robust-samples', '4',
        '--robust-aggregate', 'mean', '--robust-seed', '9', '--seed-initial', '--gains',
        'mj-opd-paper'])
    parameters = tuner_parameters(args)
    assert {k: parameters[k] for k in ('controller', 'initial_ki', 'robust_samples',
                                       'robust_aggregate', 'robust_seed', 'seed_initial',
                                       'zn_hold_gains', 'bounds', 'zn_source')} == {
        'controller': 'pid', 'initial_ki': [1.0, 2.0], 'robust_samples': 4,
        'robust_aggregate': 'mean', 'robust_seed': 9, 'seed_initial': True,
        'zn_hold_gains': 'mj-opd-paper', 'bounds': 'zn', 'zn_source': 'ours'}
    tuner_config(dict(PARAMETERS, **parameters))
