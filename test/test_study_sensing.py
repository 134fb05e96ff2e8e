"""
The study's sensing axis (issue 19 item 4): ``mjopd study --sensing ideal,typical``.

Each reading of a grid with the axis names its sensing preset and is tuned and
measured on that plant (ZN-PD and the paper's gains too); the default grid (ideal
only) keeps its JSON without the key.
"""

import json
import re

from mjopd_ros.cli import study as command
from mjopd_ros.cli.args import ArgumentParser
from mjopd_ros.core.gains import preset
from mjopd_ros.core.metrics import metrics
from mjopd_ros.core.rollout import simulate
from mjopd_ros.core.sensing import preset as sensing_preset
from mjopd_ros.core.tuning import tune_inprocess
from mjopd_ros.robots.models import paper_task
from mjopd_ros.study import grid, mechanism, report, run
import pytest

SHORT = {'duration': 0.2}


def test_readings_put_sensing_outermost():
    readings = grid.readings((0.001, 0.0005), ('fixed',), ('reference',),
                             sensing=('ideal', 'typical'))
    assert [(r.sensing, r.control_period) for r in readings] == [
        ('ideal', 0.001), ('ideal', 0.0005), ('typical', 0.001), ('typical', 0.0005)]
    assert grid.readings() == grid.readings(sensing=grid.DEFAULT_SENSING)
    assert all(r.sensing == 'ideal' for r in grid.readings())
    assert readings[0].label == '1 ms/fixed/reference'
    assert readings[2].label == '1 ms/fixed/reference/typical'


def test_task_for_sets_the_preset():
    base = paper_task(**SHORT)
    typical = run.task_for(base, grid.Reading(0.001, 4, 'fixed', 'reference', 'typical'))
    assert typical.sensing == sensing_preset('typical')
    assert typical.sensing.command_delay == 1
    assert run.task_for(base, grid.Reading(0.001, 4, 'fixed', 'reference')) == base


def test_sensed_study_equals_direct_runs():
    task = paper_task(**SHORT)
    readings = grid.readings((0.001,), ('fixed',), ('reference',),
                             sensing=('ideal', 'typical'))
    data, details = run.run_study(task, readings, (3,), workers=1)
    assert [r['sensing'] for r in data['readings']] == ['ideal', 'typical']
    assert [(p['control_period'], p['sensing']) for p in data['paper_gains']] == [
        (0.001, 'ideal'), (0.001, 'typical')]
    assert set(details['zn']) == {(0.001, 4), (0.001, 4, 'typical')}
    out = data['readings'][1]
    sensed = run.task_for(task, readings[1])
    direct = tune_inprocess(sensed, run.settings_for(readings[1], 3)).summary()
    assert out['gains'] == [direct['gains']]
    tuned = metrics(simulate(sensed, *run.gain_vectors(direct['gains'])))
    zn = metrics(simulate(sensed, *preset('zn-pd-paper')))
    assert out['ratios']['torque_max.joint1']['median'] == \
        tuned['joint1']['torque_max'] / zn['joint1']['torque_max']
    # The ideal reading is the study without the axis, bar the key.
    plain, _ = run.run_study(task, readings[:1], (3,), workers=1)
    assert 'sensing' not in plain['readings'][0] and 'sensing' not in plain['paper_gains'][0]
    ideal = dict(data['readings'][0])
    assert ideal.pop('sensing') == 'ideal' and ideal == plain['readings'][0]
    text = report.markdown(data, details)
    assert '| 1 ms, fixed, reference, typical | 4 |' in text
    assert '| 1 ms, typical | 4 | completed |' in text
    assert mechanism.default_reading(data) == 0
    json.dumps(data, allow_nan=False)


def _main(argv):
    parser = ArgumentParser(prog='mjopd study')
    command.add_arguments(parser)
    return command.main(parser.parse_args(argv))


def test_command_sensing_axis(capsys):
    status = _main(['--seeds', '0', '--control-periods', '0.001', '--bounds', 'fixed',
                    '--normalizations', 'reference', '--duration', '0.2', '--workers', '1',
                    '--sensing', 'typical', '--json', '--quiet'])
    captured = capsys.readouterr()
    assert status == 0, captured.err
    data = json.loads(captured.out)
    assert [r['sensing'] for r in data['readings']] == ['typical']


@pytest.mark.parametrize('argv, match', [
    (['--sensing', 'ideal,real'], r"argument --sensing: sensing: unknown 'real' \(known: "
                                  r'ideal,typical\); expected a comma-separated subset of '
                                  r'ideal,typical'),
    (['--sensing', 'typical,typical'], r'argument --sensing: sensing lists an item twice'),
    (['--sensing', ''], r'argument --sensing: sensing needs a comma-separated list'),
    (['--encoder-counts', '5'], r'argument --encoder-counts: mjopd study compares sensing '
                                r'presets; expected --sensing ideal,typical'),
    (['--command-delay', '2'], r'argument --command-delay: mjopd study compares'),
    (['--noise-seed', '3'], r'argument --noise-seed: the sensing presets have no position '
                            r'noise; expected 0'),
])
def test_bad_sensing_flags_exit_2_with_one_line(argv, match, capsys, monkeypatch):
    monkeypatch.setattr(run, 'run_jobs', lambda *a, **k: pytest.fail('work started'))
    try:
        status = _main(argv)
    except SystemExit as exc:
        status = exc.code
    captured = capsys.readouterr()
    assert status == 2 and captured.out == ''
    lines = captured.err.splitlines()
    assert len(lines) == 1 and lines[0].startswith('mjopd study: error: ')
    assert re.search(match, lines[0]), lines[0]
