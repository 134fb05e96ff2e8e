"""
The tuner's parameter validation without ROS: mjopd_ros.config.tuner.

Each error message is pinned whole (``re.escape``), so a changed wording fails here.
"""

import math
import re

from mjopd_ros.config import tuner as config
from mjopd_ros.config.values import ParameterError
from mjopd_ros.core import gains
from mjopd_ros.core.tuning import TuningSettings
from mjopd_ros.robots.models import paper_task
import pytest


def values(**changes):
    """Return the default parameters with ``changes`` (``__`` stands for ``.``)."""
    out = dict(config.PARAMETERS)
    out.update({name.replace('__', '.'): value for name, value in changes.items()})
    return out


@pytest.mark.parametrize('changes, message', [
    ({'population': 1}, 'population must be >= 2, got 1'),
    ({'mode': 'pso'}, "mode must be one of ['ga', 'zn', 'zn+ga'], got 'pso'"),
    ({'record': 3}, "record must be one of ['best', 'all', 'none'], got 3"),
    ({'backend': 'gpu'}, "backend must be one of ['graph', 'inprocess'], got 'gpu'"),
    ({'task__friction': 'sticky'},
     "task.friction must be one of ['viscous', 'none', 'coulomb', 'both'], got 'sticky'"),
    ({'task__friction': 1}, 'task.friction must be a string, got 1'),
    ({'crossover_probability': 1.5}, 'crossover_probability must be in [0, 1], got 1.5'),
    ({'mutation_probability': -0.1}, 'mutation_probability must be in [0, 1], got -0.1'),
    ({'kp_bounds': [10.0, 1.0]}, 'kp_bounds needs low < high, got [10.0, 1.0]'),
    ({'workers': '/w0'}, "workers must be a list of namespaces, got '/w0'"),
    ({'workers': ['/w0', 3]}, 'workers must hold strings, got 3'),
    ({'workers': ['/w0', 'w0']}, "workers: 'w0' is listed twice"),
    ({'workers': ['/0bad']}, "workers: '/0bad' is not a valid namespace"),
    ({'workers': [], 'backend': 'graph'},
     'workers: the graph backend needs at least one namespace'),
    ({'joint_order': ['joint1', 'joint3']},
     "joint_order must name each of ['joint1', 'joint2'] once, got ['joint1', 'joint3']"),
    ({'initial_kp': [1.0, 2.0]},
     'initial_kp: give initial_kp and initial_kd together (or neither)'),
    ({'zn_kp': 5.0, 'zn_kd': []}, 'zn_kp must be a list of 2 gains (or empty), got 5.0'),
    ({'initial_gains': 'pid'},
     f"initial_gains must be one of {sorted(gains.PRESETS)}, got 'pid'"),
    ({'zn_duration': 0.005}, 'zn_duration must be at least 10 control periods, got 0.005'),
    ({'resume': True, 'bag': ''}, 'resume: true needs the bag to resume from (parameter bag)'),
    ({'bag': None}, 'bag must be a string, got None'),
])
def test_bad_values_raise_one_message_naming_the_parameter(changes, message):
    with pytest.raises(ParameterError, match=f'^{re.escape(message)}$'):
        config.tuner_config(values(**changes))


def test_defaults_give_the_paper_settings_and_canonical_values():
    cfg = config.tuner_config(config.PARAMETERS)
    assert cfg.settings == TuningSettings()
    assert cfg.workers == ('/w0', '/w1')
    assert (cfg.start, cfg.goal) == ((0.0, 0.0), (math.pi / 4, math.pi / 8))
    assert paper_task(start=cfg.start, goal=cfg.goal, duration=cfg.duration) == paper_task()
    assert cfg.zn_gains is None and cfg.bag == '' and not cfg.resume
    assert list(cfg.values) == list(config.PARAMETERS)  # Every parameter, in schema order.
    # The preset is resolved into the recorded values.
    kp, kd = gains.preset('zn-pd-paper')
    assert cfg.values['initial_kp'] == list(kp) and cfg.values['initial_kd'] == list(kd)


def test_values_are_converted_and_normalized():
    cfg = config.tuner_config(values(workers=['w0', '/w1/', '/'], population=6, seed=3,
                                     kp_bounds=[1, 100], zn_kp=[1, 2], zn_kd=[3, 4],
                                     task__friction='both', bag='runs/b', backend='graph'))
    assert cfg.workers == ('/w0', '/w1', '')
    assert cfg.settings.population == 6 and cfg.settings.seed == 3
    assert cfg.settings.kp_bounds == (1.0, 100.0)
    assert cfg.zn_gains == ((1.0, 2.0), (3.0, 4.0))
    assert cfg.values['zn_kp'] == [1.0, 2.0] and cfg.values['workers'] == ['/w0', '/w1', '']
    assert cfg.friction == 'both' and cfg.bag == 'runs/b'


def test_initial_gains_given_override_the_preset():
    cfg = config.tuner_config(values(initial_kp=[100.0, 10.0], initial_kd=[5.0, 1.0]))
    assert cfg.settings.initial_kp == (100.0, 10.0)
    assert cfg.settings.initial_kd == (5.0, 1.0)


def test_result_parameters_leave_out_what_does_not_change_the_result():
    assert set(config.RESULT_PARAMETERS) <= set(config.PARAMETERS)
    for name in ('workers', 'bag', 'record', 'backend', 'resume', 'rollout_timeout'):
        assert name not in config.RESULT_PARAMETERS
    for name in ('seed', 'population', 'joint_order', 'weights.alpha', 'task.duration'):
        assert name in config.RESULT_PARAMETERS


def test_override_values_types_lists_and_refuses_unknown_names():
    out = config.override_values({'population': 4, 'kp_bounds': [0, 100], 'workers': ['/w0'],
                                  'zn_kp': [], 'initial_kp': (1, 2.5), 'elitism': False})
    assert out == [('population', 4), ('kp_bounds', [0.0, 100.0]), ('workers', ['/w0']),
                   ('initial_kp', [1.0, 2.5]), ('elitism', False)]
    assert isinstance(out[1][1][0], float)
    with pytest.raises(ParameterError, match=r'^populaton: unknown parameter \(known: \['):
        config.override_values({'populaton': 4})
