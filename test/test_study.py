"""
Tests of :mod:`mjopd_ros.study`: verdicts, grid validation, and a small study.

The small study (two readings, two seeds, a short task) must equal the same
GA runs made directly with :func:`~mjopd_ros.core.tuning.tune_inprocess`,
rolled out and measured with :func:`~mjopd_ros.core.metrics.metrics`.
Bad flags exit 2 with one stderr line before any work.
"""

import json
import math
import pathlib
import re

from mjopd_ros.cli import study as command
from mjopd_ros.cli.args import ArgumentParser
from mjopd_ros.core import bounds
from mjopd_ros.core.gains import preset
from mjopd_ros.core.metrics import metrics
from mjopd_ros.core.rollout import simulate
from mjopd_ros.core.tuning import tune_inprocess, TuningSettings
from mjopd_ros.robots.models import paper_task
from mjopd_ros.study import grid, paper, run
import numpy as np
import pytest

SHORT = {'duration': 0.3}


@pytest.mark.parametrize('paper_ratio, ours, holds', [
    (0.5, 0.94, True), (0.5, 0.95, False), (0.5, 1.2, False), (0.5, 0.01, True),
    (1.0, 0.95, True), (1.0, 1.05, True), (1.0, 0.949, False), (1.0, 1.051, False),
    (0.988, 1.0, True), (0.988, 0.5, False), (1.2, 1.06, True), (1.2, 1.0, False),
    (0.5, None, False), (0.5, math.nan, False), (1.0, math.inf, False),
])
def test_verdict_rule(paper_ratio, ours, holds):
    """Check the verdict: below 0.95 for reductions, within [0.95, 1.05] for no change."""
    assert paper.verdict(paper_ratio, ours) is holds


def test_paper_ratios_from_tables():
    """Check the paper's ratios are MJ-OPD / ZN-PD of Tables II-V."""
    assert paper.PAPER_RATIOS['jerk_max.joint2'] == pytest.approx(9.19 / 26.34)
    assert paper.PAPER_RATIOS['accel_sq_error.joint1'] == pytest.approx(0.0092 / 0.0136)
    assert paper.PAPER_RATIOS['torque_max.joint1'] == pytest.approx(29.38 / 29.37)
    assert list(paper.PAPER_RATIOS) == list(paper.CLAIMS) and len(paper.CLAIMS) == 8
    verdicts = {c: paper.verdict(paper.PAPER_RATIOS[c], paper.PAPER_RATIOS[c])
                for c in paper.CLAIMS}
    assert all(verdicts.values())  # The paper agrees with itself.


def test_zn_intervals_of_the_zn_reading():
    """Check a zn reading's settings carry the ZN intervals of the given factors."""
    reading = grid.Reading(0.001, 4, 'zn', 'reference')
    settings = run.settings_for(reading, 3, kp_factors=(0.5, 2.0), kd_factors=(1.0, 4.0))
    assert settings.seed == 3 and settings.normalization == 'reference'
    assert settings.joint_bounds('joint1') == ((4275.0, 17100.0), (415.0, 1660.0))
    assert settings.joint_bounds('joint2') == ((80.0, 320.0), (15.0, 60.0))
    fixed = run.settings_for(grid.Reading(0.001, 4, 'fixed', 'none'), 0)
    assert fixed == TuningSettings(seed=0, normalization='none')


def test_substeps_keep_the_rk4_step():
    """Check the default grid's substeps and the step limit."""
    assert [grid.substeps_for(dt) for dt in grid.DEFAULT_PERIODS] == [4, 2, 1, 1]
    assert grid.substeps_for(0.0003) == 2 and grid.substeps_for(0.00025) == 1
    readings = grid.readings()
    assert len(readings) == 16 and readings[0] == grid.Reading(0.001, 4, 'fixed', 'reference')
    assert all(r.control_period / r.substeps <= grid.MAX_RK4_STEP * (1 + 1e-12)
               for r in readings)


def test_bound_hits_of_tuned_gains_at_both_edges():
    """Check the study's at_bound lists hits at a lower and an upper edge."""
    b = bounds.zn_bounds((100.0, 10.0), (10.0, 1.0), (1.0, 2.0), (1.0, 2.0))
    gains = {'joint1': {'p': 100.5, 'd': 15.0}, 'joint2': {'p': 15.0, 'd': 1.999}}
    assert bounds.bound_hits(gains, b) == [
        {'joint': 'joint1', 'gain': 'p', 'bound': 'lower'},
        {'joint': 'joint2', 'gain': 'd', 'bound': 'upper'}]


def _direct(task, reading, seed):
    """Run one reading's GA directly and return (gains, metrics, at_bound)."""
    t = run.task_for(task, reading)
    tuning = tune_inprocess(t, run.settings_for(reading, seed))
    gains = tuning.summary()['gains']
    kp = tuple(gains[j]['p'] for j in ('joint1', 'joint2'))
    kd = tuple(gains[j]['d'] for j in ('joint1', 'joint2'))
    return gains, metrics(simulate(t, kp, kd)), tuning.at_bound()


def test_pool_never_forks(monkeypatch):
    """Check the study's pool starts its processes with spawn, never fork (DDS threads)."""
    seen = []

    class Pool:
        def __init__(self, max_workers, mp_context, **options):
            seen.append(mp_context.get_start_method())
            raise RuntimeError('stop here')

    monkeypatch.setattr(run, 'ProcessPoolExecutor', Pool)
    with pytest.raises(RuntimeError, match='stop here'):
        run.run_jobs([(paper_task(**SHORT), None)] * 2, workers=2)
    assert seen == ['spawn']


def test_every_process_pool_names_its_start_method():
    """Check no module starts processes with the platform default (fork on Linux < 3.14)."""
    package = pathlib.Path(run.__file__).resolve().parent.parent
    starts = re.compile(r'(^|[^\w.])(ProcessPoolExecutor|Pool|Process)\(|'
                        r'multiprocessing\.(Pool|Process)\(')
    for path in sorted(package.rglob('*.py')):
        for number, line in enumerate(path.read_text().splitlines(), 1):
            if starts.search(line) and 'class ' not in line:
                assert 'mp_context=context' in line or 'context.' in line, (
                    f'{path}:{number}: {line.strip()}')


@pytest.mark.parametrize('workers', [1, 2])
def test_small_study_equals_direct_runs(workers):
    """Check a two-reading, two-seed study equals the same runs made directly."""
    task = paper_task(**SHORT)
    readings = [grid.Reading(0.001, 4, 'fixed', 'reference'),
                grid.Reading(0.0005, 2, 'zn', 'none')]
    seeds = (0, 7)
    data, details = run.run_study(task, readings, seeds, workers=workers)
    assert list(data) == ['paper', 'readings', 'paper_gains']
    assert data['paper'] == paper.PAPER_RATIOS
    for reading, out in zip(readings, data['readings']):
        assert (out['control_period'], out['substeps'], out['bounds'],
                out['normalization']) == (reading.control_period, reading.substeps,
                                          reading.bounds, reading.normalization)
        assert out['seeds'] == list(seeds)
        t = run.task_for(task, reading)
        zn = metrics(simulate(t, *preset('zn-pd-paper')))
        direct = [_direct(task, reading, s) for s in seeds]
        assert out['gains'] == [d[0] for d in direct]
        for claim in paper.CLAIMS:
            metric, joint = claim.split('.')
            values = [d[1][joint][metric] / zn[joint][metric] for d in direct]
            assert out['ratios'][claim] == {'median': float(np.median(values)),
                                            'min': min(values), 'max': max(values)}
            assert out['verdicts'][claim] == paper.verdict(paper.PAPER_RATIOS[claim],
                                                           float(np.median(values)))
        assert out['holds'] == sum(out['verdicts'].values())
        assert out['at_bound'] == [dict(h, seed=s) for s, d in zip(seeds, direct)
                                   for h in d[2]]
    assert [p['control_period'] for p in data['paper_gains']] == [0.001, 0.0005]
    t = run.task_for(task, readings[1])
    mj = metrics(simulate(t, *preset('mj-opd-paper')))
    zn = metrics(simulate(t, *preset('zn-pd-paper')))
    assert data['paper_gains'][1]['ratios']['torque_max.joint1'] == \
        mj['joint1']['torque_max'] / zn['joint1']['torque_max']
    json.dumps(data, allow_nan=False)
    assert len(details['runs']) == 2


def test_memoized_tune_equals_tune_inprocess():
    """Check the study's GA loop (each gain pair rolled out once) equals tune_inprocess."""
    task = paper_task(**SHORT)
    for seed in (0, 1):
        settings = TuningSettings(seed=seed, population=6, generations=4)
        assert run.tune(task, settings).summary() == \
            tune_inprocess(task, settings).summary()


@pytest.mark.parametrize('call, match', [
    (lambda: grid.parse_seeds('0,x'), r"seeds: 'x' is not an integer"),
    (lambda: grid.parse_seeds('1,01'), r'seeds lists a seed twice'),
    (lambda: grid.parse_seeds('-1'), r'seeds: -1 is outside \[0, 4294967295\]'),
    (lambda: grid.parse_seeds(','.join(map(str, range(21)))), r'at most 20 seeds, got 21'),
    (lambda: grid.parse_seeds(''), r'seeds needs a comma-separated list'),
    (lambda: grid.parse_periods('0.001,,0.002'), r'without empty items'),
    (lambda: grid.parse_periods('0.1'), r'0.1 s is outside \[1e-05, 0.01\] s'),
    (lambda: grid.parse_periods('nan'), r'nan s is outside'),
    (lambda: grid.parse_periods('1e-3,0.001'), r'lists a period twice'),
    (lambda: grid.parse_choices('fixed,box', 'bounds', grid.DEFAULT_BOUNDS),
     r"bounds: unknown 'box' \(known: fixed,zn\)"),
    (lambda: grid.check_grid(grid.readings((1e-5,)), (0,), 3.0),
     r'has 300001 samples, more than 200001'),
    (lambda: grid.check_grid(grid.readings((1e-5, 2e-5)), tuple(range(20)), 1.0),
     r'more than the limit 2e\+09'),
])
def test_validators_name_the_bad_value(call, match):
    """Check every validator refuses bad input with a message naming it."""
    with pytest.raises(ValueError, match=match):
        call()


def _main(argv):
    parser = ArgumentParser(prog='mjopd study')
    command.add_arguments(parser)
    return command.main(parser.parse_args(argv))


@pytest.mark.parametrize('argv, match', [
    (['--seeds', '0,a'], "argument --seeds: seeds: 'a' is not an integer"),
    (['--control-periods', '0.5'], 'argument --control-periods: control periods: 0.5 s'),
    (['--bounds', 'zn,zn'], 'argument --bounds: bounds lists an item twice'),
    (['--normalizations', 'max'], "argument --normalizations: normalizations: unknown 'max'"),
    (['--kd-factors', '3'], "argument --kd-factors: 1 values in '3'; expected 2 comma-separated"),
    (['--kp-factors', '0,2e6'], 'argument --kp-factors: HI 2e\\+06 is too large; expected LO,HI'),
    (['--workers', '0'], 'argument --workers: 0 is too small; expected an integer from 1 to 64'),
    (['--control-period', '0.001'], 'argument --control-period: mjopd study runs a grid'),
    (['--duration', '0.0004', '--control-periods', '0.001'],
     'argument --duration/--control-periods'),
    (['--substeps', '5000'],
     'argument --substeps: 5000 is too large; expected an integer from 1 to 50'),
    (['--friction', 'sticky'], "argument --friction: 'sticky' is not a choice; expected one "
     'of viscous, none, coulomb, both'),
    (['--seeds', ','.join(map(str, range(20))), '--control-periods', '1e-5,2e-5', '--duration',
      '1'], 'argument --seeds/--control-periods: the grid needs'),
])
def test_bad_flags_exit_2_with_one_line(argv, match, capsys, monkeypatch):
    """Check bad flags print one stderr line and exit 2 before any GA run."""
    monkeypatch.setattr(run, 'run_jobs', lambda *a, **k: pytest.fail('work started'))
    try:
        status = _main(argv)
    except SystemExit as exc:  # argparse's own errors (choices, types)
        status = exc.code
    captured = capsys.readouterr()
    assert status == 2 and captured.out == ''
    lines = captured.err.splitlines()
    assert len(lines) == 1 and lines[0].startswith('mjopd study: error: ')
    assert re.search(match, lines[0]), lines[0]


def test_out_must_be_a_directory(tmp_path, capsys):
    """Check --out naming a file is refused with one line."""
    path = tmp_path / 'file'
    path.write_text('x')
    assert _main(['--out', str(path)]) == 2
    assert capsys.readouterr().err == (f'mjopd study: error: argument --out: {path} exists '
                                       'and is not a directory\n')


def test_command_writes_outputs(tmp_path, capsys):
    """Check a tiny study writes the Markdown, JSON, heatmap and mechanism figure."""
    out = tmp_path / 'study'
    status = _main(['--seeds', '0', '--control-periods', '0.001', '--bounds', 'fixed',
                    '--normalizations', 'reference', '--duration', '0.3', '--workers', '1',
                    '--out', str(out), '--json', '--quiet'])
    captured = capsys.readouterr()
    assert status == 0 and captured.err == ''
    data = json.loads(captured.out)
    assert json.loads((out / 'study.json').read_text()) == data
    text = (out / 'study.md').read_text()
    assert '| 1 ms, fixed, reference | 4 |' in text and 'Why a claim fails' in text
    for name in (command.OUTPUTS[2], command.OUTPUTS[3]):
        assert (out / name).read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
