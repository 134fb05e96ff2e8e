"""
Tests of the ZN search intervals outside the core, the bound hits and the demo's study.

The tuner parameters ``bounds``, ``kp_factors``, ``kd_factors`` and ``zn_source``
(:mod:`mjopd_ros.config.tuner`, the params file), the ``mjopd tune`` flags (bad
input: one line, exit 2), a zn tune equal to ``tune_inprocess`` with the same
:class:`~mjopd_ros.core.bounds.SearchBounds`, ``at_bound`` in the tune JSON and
the tuner's warning, the report's per-joint intervals, and the demo's
reproduction section and reading choice.
"""

import json
import re
from types import SimpleNamespace

from mjopd_ros.cli import main as cli_main
from mjopd_ros.config.tuner import PARAMETERS, tuner_config, zn_search_bounds
from mjopd_ros.config.values import ParameterError
from mjopd_ros.core.bounds import fixed_bounds, zn_bounds
from mjopd_ros.core.tuning import tune_inprocess, TuningSettings
from mjopd_ros.params.files import check_params_file, ParamsFileError
from mjopd_ros.report import run as run_report
from mjopd_ros.robots.models import paper_task
from mjopd_ros.study import demo as study_demo
from mjopd_ros.study.paper import CLAIMS, PAPER_RATIOS
import pytest
from tuner_fixtures import tuning_part

SMALL_FLAGS = ['--population', '4', '--generations', '3', '--duration', '0.5']
TINY_KP = ['--bounds', 'zn', '--kp-factors', '0.001,0.002', '--population', '6',
           '--generations', '6', '--duration', '0.5']
"""Kp in [0.001, 0.002] x the ZN Kp: the GA wants more Kp; joint1's Kp ends on the edge."""
TINY_SETTINGS = TuningSettings(population=6, generations=6,
                               bounds=zn_bounds(kp_factors=(0.001, 0.002)))


@pytest.mark.parametrize('changes, message', [
    ({'bounds': 'box'}, "bounds must be one of ['fixed', 'zn', 'margins'], got 'box'"),
    ({'kp_factors': [1.0, 0.5]}, 'kp_factors needs low < high, got [1.0, 0.5]'),
    ({'kd_factors': [-1.0, 2.0]},
     'kd_factors low must be >= 0 (a multiple of a ZN gain), got -1.0'),
    ({'kp_factors': [1.0]}, 'kp_factors needs 2 values, got 1'),
    ({'kd_factors': 'wide'}, "kd_factors must be a list of 2 numbers, got 'wide'"),
    ({'zn_source': 'mine'}, "zn_source must be one of ['paper', 'ours'], got 'mine'"),
    ({'bounds': 'zn', 'zn_source': 'ours'},
     'zn_source: ours takes the intervals of bounds: zn from the ZN phase, so it needs mode '
     'zn+ga, got mode ga'),
])
def test_bad_bounds_parameters_are_named(changes, message):
    with pytest.raises(ParameterError) as info:
        tuner_config(dict(PARAMETERS, **changes))
    assert str(info.value) == message


def test_bounds_parameters_give_the_search_bounds():
    config = tuner_config(PARAMETERS)
    assert config.settings == TuningSettings() and config.bounds == 'fixed'
    assert zn_search_bounds(config) == fixed_bounds()
    config = tuner_config(dict(PARAMETERS, bounds='zn', kp_factors=[0.5, 5.0]))
    assert config.settings.bounds == zn_bounds(kp_factors=(0.5, 5.0))
    assert config.values['kp_factors'] == [0.5, 5.0] and config.values['bounds'] == 'zn'
    ours = tuner_config(dict(PARAMETERS, bounds='zn', zn_source='ours', mode='zn+ga'))
    assert ours.settings.bounds is None
    zn = {'joint1': {'kp': 100.0, 'kd': 10.0}, 'joint2': {'kp': 20.0, 'kd': 2.0}}
    assert zn_search_bounds(ours, zn) == zn_bounds((100.0, 20.0), (10.0, 2.0))
    with pytest.raises(ValueError, match='needs the ZN results'):
        zn_search_bounds(ours)


def test_params_file_accepts_and_checks_the_bounds_keys(tmp_path):
    path = tmp_path / 'tuner.yaml'
    path.write_text('/**/tuner:\n  ros__parameters:\n    bounds: zn\n'
                    '    kp_factors: [0.5, 5.0]\n    kd_factors: [0.1, 30.0]\n'
                    '    zn_source: paper\n')
    values = check_params_file(path, ['tuner'])[0][2]
    assert values['bounds'] == 'zn' and values['kp_factors'] == [0.5, 5.0]
    path.write_text('/**/tuner:\n  ros__parameters:\n    kp_factors: [5.0, 0.5]\n')
    with pytest.raises(ParamsFileError, match=r'kp_factors: needs low < high, got \[5.0, 0.5\]'):
        check_params_file(path, ['tuner'])


def _run(argv, capsys):
    try:
        status = cli_main(argv)
    except SystemExit as exc:
        status = exc.code
    return status, capsys.readouterr()


FACTORS_ALLOWED = 'LO,HI with 0 <= LO < HI <= 1e+06 (multiples of the ZN gain)'


@pytest.mark.parametrize('argv, message', [
    (['--bounds', 'box'],
     "argument --bounds: 'box' is not a choice; expected one of fixed, zn"),
    (['--kp-factors', '1'],
     "argument --kp-factors: 1 values in '1'; expected 2 comma-separated finite numbers"),
    (['--kp-factors', '2,1'], 'argument --kp-factors: LO 2 is not below HI 1; expected '
     + FACTORS_ALLOWED),
    (['--kd-factors', '-1,3'], 'argument --kd-factors: LO -1 is below 0; expected '
     + FACTORS_ALLOWED),
    (['--kd-factors', 'a,b'], "argument --kd-factors: 'a,b' is not a list of numbers; "
     'expected 2 comma-separated finite numbers'),
    (['--zn-source', 'mine'],
     "argument --zn-source: 'mine' is not a choice; expected one of paper, ours"),
    (['--bounds', 'zn', '--zn-source', 'ours'],
     'argument --zn-source: ours takes the intervals from our ZN experiment; expected '
     '--mode zn+ga'),
])
@pytest.mark.parametrize('verb', ['tune', 'compare'])
def test_bad_bounds_flags_exit_2_with_one_line(verb, argv, message, capsys):
    if verb == 'compare' and 'ours' in argv:
        pytest.skip('compare runs our ZN itself: --zn-source ours needs no --mode there')
    status, captured = _run([verb, *argv, *SMALL_FLAGS], capsys)
    assert status == 2 and captured.out == ''
    lines = captured.err.splitlines()
    assert len(lines) == 1 and lines[0].startswith(f'mjopd {verb}: error: '), captured.err
    assert message in lines[0]


def test_tune_zn_bounds_equals_tune_inprocess(capsys):
    status, captured = _run(['tune', '--json', '--bounds', 'zn', '--kd-factors', '0.2,20',
                             *SMALL_FLAGS], capsys)
    assert status == 0
    settings = TuningSettings(population=4, generations=3,
                              bounds=zn_bounds(kd_factors=(0.2, 20.0)))
    expected = tune_inprocess(paper_task(duration=0.5), settings).summary()
    assert tuning_part(json.loads(captured.out)) == tuning_part(expected)
    assert expected['gains'] != tune_inprocess(
        paper_task(duration=0.5), TuningSettings(population=4, generations=3)).summary()['gains']


def test_tune_json_lists_the_bound_hits(capsys):
    status, captured = _run(['tune', '--json', *TINY_KP], capsys)
    assert status == 0
    summary = json.loads(captured.out)
    assert summary['at_bound'] == [{'joint': 'joint1', 'gain': 'p', 'bound': 'upper'}]
    assert summary['gains']['joint1']['p'] == pytest.approx(17.1)
    assert tuning_part(summary) == tuning_part(
        tune_inprocess(paper_task(duration=0.5), TINY_SETTINGS).summary())
    assert summary['final']['status'] == 'passed'


@pytest.mark.ros
def test_tuner_warns_once_per_bound_hit(capfd):
    from mjopd_ros.tuner.run import run_tuner
    from rclpy.logging import LoggingSeverity

    # INFO explicitly: an earlier test of the session may have set the tuner logger to WARN.
    status, node = run_tuner({'population': 6, 'generations': 6, 'task.duration': 0.5,
                              'backend': 'inprocess', 'compare': False, 'bounds': 'zn',
                              'kp_factors': [0.001, 0.002]}, log_level=LoggingSeverity.INFO)
    assert status == 0
    expected = tune_inprocess(paper_task(duration=0.5), TINY_SETTINGS)
    assert node.summary == expected.summary() and node.summary['at_bound']
    err = capfd.readouterr().err
    warnings = [line for line in err.splitlines() if 'of its search interval' in line]
    assert len(warnings) == len(expected.at_bound()) == 1
    kp1 = expected.tuned['joint1'][0]
    assert any(re.search(rf'joint1 Kp = {kp1:.6g} ended at the upper bound 17.1 of its search '
                         r'interval \[8.55, 17.1\] \(zn bounds\)', line) for line in warnings)
    assert 'search intervals (zn, x the paper' in err


def run_with(settings, checkpoints=(), status=None):
    """Return a stand-in for a bag's run with what run_report reads."""
    return SimpleNamespace(settings=settings, checkpoints=list(checkpoints), status=status,
                           rollouts=[], candidates=[], progress=[],
                           rollout=lambda label: None)


def test_report_uses_the_per_joint_intervals_of_the_settings():
    bounds = zn_bounds()
    run = run_with({'bounds': bounds.as_dict(), 'tuning': {'kp_bounds': [0.0, 1e4]}})
    intervals, kind = run_report.search_intervals(run)
    assert kind == 'zn' and intervals['joint2'] == {'kp': (16.0, 1600.0), 'kd': (1.5, 450.0)}
    assert run_report.bound_hits(1599.0, 100.0, intervals['joint2']) == [
        'Kp at the upper bound 1600']
    # zn from our ZN: the intervals come from the recorded ZN gains.
    zn = {'joint1': {'kp': 100.0, 'kd': 10.0}, 'joint2': {'kp': 20.0, 'kd': 2.0}}
    run = run_with({'bounds': {'kind': 'zn', 'zn_source': 'ours', 'kp_factors': [0.1, 10.0],
                               'kd_factors': [0.1, 30.0]}}, checkpoints=[{'zn': zn}])
    intervals, kind = run_report.search_intervals(run)
    assert kind == 'zn' and intervals['joint1'] == {'kp': (10.0, 1000.0), 'kd': (1.0, 300.0)}
    # An older bag: the tuning box for every joint.
    run = run_with({'tuning': {'kp_bounds': [0.0, 1e4], 'kd_bounds': [0.0, 1e3]}})
    assert run_report.search_intervals(run) == (
        {j: {'kp': (0.0, 1e4), 'kd': (0.0, 1e3)} for j in ('joint1', 'joint2')}, 'fixed')


def _reading(dt, bounds, normalization, holds):
    verdicts = {c: i < holds for i, c in enumerate(CLAIMS)}
    return {'control_period': dt, 'substeps': 4, 'bounds': bounds,
            'normalization': normalization, 'seeds': [0, 1],
            'gains': [], 'ratios': {c: {'median': 0.5, 'min': 0.4, 'max': 0.6} for c in CLAIMS},
            'verdicts': verdicts, 'holds': holds, 'at_bound': []}


DATA = {'paper': dict(PAPER_RATIOS), 'paper_gains': [],
        'readings': [_reading(0.001, 'fixed', 'reference', 6),
                     _reading(0.001, 'zn', 'reference', 7),
                     _reading(0.0005, 'zn', 'none', 8)]}


def test_choose_reading_within_the_budget_or_at_1_ms():
    reading, best, seconds, note = study_demo.choose_reading(DATA, lambda dt: 0.15 / dt)
    assert reading is best and best['control_period'] == 0.0005 and seconds == 300.0
    assert reading is not None and note.startswith('the graph GA runs at 0.5 ms, zn, none')
    reading, best, seconds, note = study_demo.choose_reading(DATA, lambda dt: 0.6 / dt)
    assert best['holds'] == 8 and seconds == 1200.0
    assert reading['control_period'] == 0.001 and reading['bounds'] == 'zn'
    assert 'about 1200 s to tune it, 840 s over the 360 s budget' in note
    assert 'runs at 1 ms, zn, reference instead' in note


def test_graph_tuning_estimate():
    # 607 rollouts of 2001 samples and 34 ZN rollouts of 1001, on 2 workers.
    expected = (607 * (2001 * 0.41e-3 + 0.15) + 34 * (1001 * 0.41e-3 + 0.15)) / 2
    assert study_demo.graph_tuning_seconds(0.001, compose=False) == pytest.approx(expected)
    assert study_demo.graph_tuning_seconds(0.001, compose=False) < study_demo.TUNING_BUDGET_S \
        < study_demo.graph_tuning_seconds(0.0005, compose=False)
    # Composed workers (the default): several times faster per step.
    step, overhead = study_demo.COMPOSED_STEP_S, study_demo.COMPOSED_OVERHEAD_S
    expected = (607 * (10001 * step + overhead) + 34 * (5001 * step + overhead)) / 2
    assert study_demo.graph_tuning_seconds(0.0002) == pytest.approx(expected)
    assert study_demo.graph_tuning_seconds(0.001) < study_demo.graph_tuning_seconds(
        0.001, compose=False) / 3
    assert study_demo.graph_rollouts(20, 15) == 573 + 30 + 4


def test_reproduction_section_has_the_table_the_reading_and_the_explanations():
    mechanism_text = ('## Why a claim fails\n\nAt the reading (1 ms, zn, reference) failing: '
                      'jerk_max.joint1.\n\n### jerk_max.joint1: ours 1.03\n\nThe jerk floor.'
                      '\n\n![mechanism](study_mechanism.png)')
    graph = dict.fromkeys(CLAIMS, 0.5)
    text = study_demo.reproduction_section(DATA, mechanism_text, 'the graph GA runs at 1 ms',
                                           graph, 12.0, ['study.md', 'study.json'])
    assert text.startswith('\n## Reproduction\n')
    assert '| 1 ms, zn, reference | 4 |' in text and '| paper (Tables II-V) |' in text
    assert '**The graph run:** the graph GA runs at 1 ms.' in text
    assert '| graph run | ' in text
    assert '### Why a claim fails' in text and '#### jerk_max.joint1: ours 1.03' in text
    assert '![mechanism](study/study_mechanism.png)' in text
    assert '`study/study.md`' in text and 'in 12 s' in text
    none = study_demo.reproduction_section(None, '', 'the graph GA runs at 1 ms, fixed')
    assert 'No study ran' in none
