"""
Robust tuning's sampled plants and aggregates, and ``mjopd robustness`` (issue 19).

The S sampled plants are the same for every candidate of a tuning run and change
with the seed; the aggregates on constructed costs; ``mjopd robustness`` draws
other plants than tuning, its JSON shape, its chatter rule; bad values are one
line and exit 2; and a short GA that ends worse than its initial gains says so
(``improved``), which ``--seed-initial`` fixes.
"""

from dataclasses import replace
import json
import math
import os
from types import SimpleNamespace

from mjopd_ros.cli.command import main
from mjopd_ros.core import robust
from mjopd_ros.core import tuning as tuning_mod
from mjopd_ros.core.gains import preset as gains_preset
from mjopd_ros.core.robust import aggregate, sample_plants, sampled_task
from mjopd_ros.core.tuning import TuningSettings
from mjopd_ros.report import robustness as report
from mjopd_ros.robots.models import paper_task
import numpy as np
import pytest

SHORT = ['--duration', '0.2']
"""A 201-sample task keeps the command-line runs short."""


def _run(capsys, argv):
    status = main(argv)
    out, err = capsys.readouterr()
    return status, out, err


# -- the sampled plants of robust tuning -------------------------------------------------
def _plants_seen(monkeypatch, seed):
    """Run a small robust tuning; return per candidate the plants its rollouts ran on."""
    seen = []
    simulate = tuning_mod.simulate

    def spy(task, kp, kd, *rest):
        seen.append((tuple(task.robot.viscous), task.seed, kp, kd))
        return simulate(task, kp, kd, *rest)

    monkeypatch.setattr(tuning_mod, 'simulate', spy)
    settings = TuningSettings(population=2, generations=1, robust_samples=3, robust_seed=seed)
    tuning_mod.tune_inprocess(paper_task(duration=0.2), settings)
    assert len(seen) % 3 == 0
    return [tuple(s[:2] for s in seen[i:i + 3]) for i in range(0, len(seen), 3)]


def test_the_sampled_plants_are_the_same_for_every_candidate(monkeypatch):
    per_candidate = _plants_seen(monkeypatch, seed=7)
    # The reference (one per plant) and 2 joints x 2 candidates: 5 batches of 3.
    assert len(per_candidate) == 5
    assert len(set(per_candidate)) == 1
    expected = tuple((tuple(sampled_task(paper_task(duration=0.2), p).robot.viscous), p.seed)
                     for p in sample_plants(paper_task().robot, 3, 7))
    assert per_candidate[0] == expected
    assert len(set(expected)) == 3  # Three different plants.


def test_the_sampled_plants_differ_with_the_seed(monkeypatch):
    first = _plants_seen(monkeypatch, seed=0)[0]
    second = _plants_seen(monkeypatch, seed=1)[0]
    assert not set(first) & set(second)
    assert sample_plants(paper_task().robot, 3, 0) == sample_plants(paper_task().robot, 3, 0)


def test_evaluation_plants_are_never_a_tuning_seeds():
    robot = paper_task().robot
    evaluation = report.evaluation_plants(robot, 4, 0)
    assert evaluation == sample_plants(robot, 4, 2 ** 32)
    for seed in (0, 1, 2 ** 32 - 1):
        assert evaluation != sample_plants(robot, 4, seed)


# -- aggregates ---------------------------------------------------------------------------
@pytest.mark.parametrize('size, worst_count', [(5, 1), (10, 2), (16, 4)])
def test_cvar_is_the_mean_of_the_worst_fifth(size, worst_count):
    costs = [float(v) for v in range(1, size + 1)]
    expected = sum(costs[-worst_count:]) / worst_count
    assert aggregate(costs[::-1], 'cvar') == pytest.approx(expected)
    assert worst_count == max(1, math.ceil(0.2 * size))


def test_mean_worst_and_an_infinite_cost():
    costs = [3.0, 1.0, 2.0, 6.0]
    assert aggregate(costs, 'mean') == pytest.approx(3.0)
    assert aggregate(costs, 'worst') == 6.0
    assert aggregate([4.0], 'cvar') == 4.0
    for how in robust.AGGREGATES:
        assert aggregate(costs + [math.inf], how) == math.inf
    with pytest.raises(ValueError, match='at least one cost'):
        aggregate([], 'mean')
    with pytest.raises(ValueError, match='must be one of mean, cvar, worst'):
        aggregate(costs, 'median')


def test_percentile_equals_numpy_and_takes_infinities():
    values = [5.0, 1.0, 3.0, 2.0, 8.0, 13.0]
    for q in (0, 50, 90, 100):
        assert report.percentile(values, q) == pytest.approx(np.percentile(values, q))
    assert report.percentile([1.0, 2.0, math.inf], 50) == 2.0
    assert report.percentile([1.0, 2.0, math.inf], 90) == math.inf
    assert report.percentile([1.0, math.inf, math.inf], 90) == math.inf


def test_saturated_chatter_rule():
    n = 100
    flat = np.full((n, 2), 1.0)
    bang = np.where(np.arange(n) % 2 == 0, 15.0, -15.0)  # joint2 at +-15 N m every step
    tau = np.column_stack([np.full(n, 10.0), bang])
    limits = (150.0, 15.0)
    assert report.saturated_chatter(SimpleNamespace(tau=tau), limits) == [False, True]
    assert report.saturated_chatter(SimpleNamespace(tau=flat), limits) == [False, False]
    few = tau.copy()
    few[10:, 1] = 1.0  # at the limit and flipping on 10 % of the samples only ...
    assert report.saturated_chatter(SimpleNamespace(tau=few), limits) == [False, True]
    fewer = tau.copy()
    fewer[4:, 1] = 1.0  # ... but not on 4 %
    assert report.saturated_chatter(SimpleNamespace(tau=fewer), limits) == [False, False]
    held = tau.copy()
    held[:, 1] = 15.0  # at the limit without changing sign: saturated, not chatter
    assert report.saturated_chatter(SimpleNamespace(tau=held), limits) == [False, False]
    assert report.saturated(SimpleNamespace(tau=held), limits) == [False, True]


# -- mjopd robustness ----------------------------------------------------------------------
def test_robustness_json_shape(capsys, tmp_path):
    gains = tmp_path / 'g.yaml'
    assert main(['tune', '--population', '2', '--generations', '1', '--quiet',
                 '--out', str(gains), *SHORT]) == 0
    capsys.readouterr()
    out_dir = tmp_path / 'out'
    status, out, err = _run(capsys, [
        'robustness', '--samples', '4', '--seed', '3', '--gains-file', str(gains),
        '--gains', 'zn-pd-paper', '--kp', '9000,200', '--kd', '400,20', '--sensing',
        'typical', '--json', '--out', str(out_dir), *SHORT])
    assert status == 0, err
    data = json.loads(out)
    assert data['samples'] == 4 and data['plant_seed'] == 3 + 2 ** 32
    assert data['sensing']['encoder_counts'] == 2 ** 17
    assert [s['label'] for s in data['sets']] == [str(gains), 'zn-pd-paper', 'kp/kd']
    assert data['reference'] == str(gains)
    for s in data['sets']:
        assert set(s['gains']) == {'joint1', 'joint2'} and set(s['gains']['joint1']) == {
            'p', 'd'}
        assert isinstance(s['diverged'], int) and isinstance(s['saturated_chatter'], int)
        assert isinstance(s['saturated'], int) and s['saturated'] >= s['saturated_chatter']
        for joint in ('joint1', 'joint2'):
            assert set(s['cost'][joint]) == {'nominal', 'median', 'p90', 'worst'}
            assert set(s['metrics'][joint]) == set(report.METRICS)
            assert set(s['metrics'][joint]['jerk_max']) == set(report.STATS)
    reference = data['sets'][0]['cost']['joint1']
    assert reference['nominal'] == pytest.approx(11.11) == reference['worst']
    assert data['sets'][2]['gains']['joint2'] == {'p': 200.0, 'd': 20.0}
    assert sorted(os.listdir(out_dir)) == sorted(
        ['robustness.md', 'robustness.json', 'robustness_cost.png', 'robustness_metrics.png'])


def test_robustness_default_sets_and_text(capsys):
    status, out, err = _run(capsys, ['robustness', '--samples', '2', '--quiet', *SHORT])
    assert status == 0, err
    assert '| zn-pd-paper | joint1 | cost (Eq. 14) | unitless | 11.11 |' in out
    assert '| mj-opd-paper |' in out


def test_robustness_is_seeded(capsys):
    runs = []
    for seed in ('5', '5', '6'):
        status, out, _ = _run(capsys, ['robustness', '--samples', '3', '--seed', seed,
                                       '--gains', 'zn-pd-paper', '--json', *SHORT])
        assert status == 0
        runs.append(json.loads(out))
    assert runs[0] == runs[1]
    assert runs[0]['plants'] != runs[2]['plants']


# -- bad values: one line, exit 2 ----------------------------------------------------------
@pytest.mark.parametrize('argv, match', [
    (['robustness', '--samples', '0'], r'argument --samples: 0 is too small; expected an '
                                       r'integer from 1 to 256'),
    (['robustness', '--samples', '257'], r'argument --samples: 257 is too large'),
    (['robustness', '--samples', 'nan'], r"argument --samples: 'nan' is not an integer"),
    (['robustness', '--seed', '-1'], r'argument --seed: -1 is too small'),
    (['robustness', '--encoder-counts', '-1'], r'argument --encoder-counts: -1 is too small'),
    (['robustness', '--velocity-filter-hz', 'nan'],
     r"argument --velocity-filter-hz: 'nan' is not finite"),
    (['robustness', '--duration', '0.01', '--command-delay', '20'],
     r'argument --command-delay: command_delay 20 periods is not shorter than the rollout'),
    (['robustness', '--kp', '1,2'], r'argument --kd: missing; expected both'),
    (['robustness', '--kp', '1,2', '--kd', '1,2', '--kp', '3,4', '--kd', '1,1'],
     r'argument --kp: given 2 times; expected one --kp/--kd set'),
    (['robustness', '--kp', '1,2,3', '--kd', '1,2,3'],
     r'argument --kp: 3 values given; expected 2'),
    (['robustness', '--gains-file', '/nonexistent.yaml'],
     r'argument --gains-file: /nonexistent.yaml: cannot read'),
    (['robustness', '--gains', 'nope'], r"argument --gains: 'nope' is not a choice"),
    (['robustness', '--robot', 'ur5e', '--gains', 'zn-pd-paper'],
     r"argument --gains: zn-pd-paper is the paper arm's"),
    (['tune', '--robust-samples', '257'],
     r'argument --robust-samples: 257 is too large; expected an integer from 0 to 256'),
    (['tune', '--robust-samples', '-1'], r'argument --robust-samples: -1 is too small'),
])
def test_bad_values_are_one_line_and_exit_2(argv, match, capsys):
    with pytest.raises(SystemExit) as exit_info:
        status = main(argv)
        raise SystemExit(status)
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert err.count('\n') == 1 and err.startswith(f'mjopd {argv[0]}: error: ')
    assert __import__('re').search(match, err), err


# -- never worse than where it started (issue 19 item 5) ----------------------------------
NOT_IMPROVED_SEED = 7
"""A seed whose GA (population 6, 3 generations) ends worse than the initial gains on both
joints. Of seeds 0 to 39, 22 end no better on some joint; with --seed-initial 8 of those still
do: seed 8 on joint2 (its best is the initial gains, equal cost, not below), 7 on joint1, whose
initial gains beside the tuned joint2 already cost more than the reference rollout (seed 0:
11.1147 against 11.11), the cost ``improved`` compares with."""


def test_a_short_ga_says_it_did_not_improve_and_seed_initial_fixes_it(capsys):
    argv = ['tune', '--population', '6', '--generations', '3', '--seed',
            str(NOT_IMPROVED_SEED), '--json']
    status, out, _ = _run(capsys, argv)
    assert status == 0
    assert json.loads(out)['improved'] == {'joint2': False, 'joint1': False}
    status, out, _ = _run(capsys, argv + ['--seed-initial'])
    assert status == 0
    assert json.loads(out)['improved'] == {'joint2': True, 'joint1': True}


def test_robustness_on_a_urdf_robot_samples_its_payload(capsys):
    status, out, err = _run(capsys, ['robustness', '--robot', 'ur5e', '--samples', '3',
                                     '--json', *SHORT])
    assert status == 0, err
    data = json.loads(out)
    assert data['robot'] == 'ur5e' and [s['label'] for s in data['sets']] == ['holding']
    assert len(data['sets'][0]['cost']) == 6
    payloads = [p['payload_kg'] for p in data['plants']]
    assert len(set(payloads)) == 3 and all(0 <= m <= 5 for m in payloads)
    # Each set's margins: the worst over the nominal plant and every sampled one.
    from mjopd_ros.core.joint_margins import task_margins
    from mjopd_ros.core.rollout import for_robot
    from mjopd_ros.robots.models import robot_model
    from mjopd_ros.robots.profiles import robot_profile

    profile = robot_profile('ur5e')
    task = for_robot(robot_model('ur5e'), control_period=profile.control_period,
                     sensing=profile.sensing, duration=float(SHORT[1]))
    gains = data['sets'][0]['gains']
    kp, kd = ([gains[j][k] for j in task.joints] for k in 'pd')
    plants = report.evaluation_plants(task.robot, 3, 0)
    each = [task_margins(t, kp, kd) for t in [task] + [sampled_task(task, p) for p in plants]]
    for joint, m in data['sets'][0]['margins'].items():
        assert m['pm_deg'] == min(e[joint].pm_deg for e in each)
        assert m['gm_db'] == min(e[joint].gm_db for e in each)
        assert m['stable'] == all(e[joint].stable for e in each)


def test_a_pid_gains_file_runs_with_its_integral(capsys, tmp_path):
    path = tmp_path / 'pid.yaml'
    path.write_text('/**/pd_controller:\n  ros__parameters:\n    gains:\n'
                    '      joint1: {p: 8550.0, i: 100.0, d: 415.0}\n'
                    '      joint2: {p: 160.0, i: 10.0, d: 15.0}\n')
    status, out, err = _run(capsys, ['robustness', '--samples', '2', '--gains', 'zn-pd-paper',
                                     '--gains-file', str(path), '--json', *SHORT])
    assert status == 0, err
    pid = json.loads(out)['sets'][1]
    assert pid['gains']['joint1'] == {'p': 8550.0, 'd': 415.0, 'i': 100.0,
                                      'i_clamp_max': 150.0, 'i_clamp_min': -150.0}
    pd = json.loads(out)['sets'][0]
    assert pid['cost']['joint1']['nominal'] != pd['cost']['joint1']['nominal']


def test_out_naming_a_file_is_one_line(capsys, tmp_path):
    path = tmp_path / 'file'
    path.write_text('x')
    with pytest.raises(SystemExit) as exit_info:
        main(['robustness', '--out', str(path / 'sub')])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert err.count('\n') == 1 and 'argument --out: ' in err and 'is not a directory' in err


def test_the_papers_gains_chatter_at_1_ms(capsys):
    """Check the rule on real rollouts: the paper's joint2 Kd is past the 1 ms limit."""
    status, out, err = _run(capsys, ['robustness', '--samples', '2', '--gains', 'zn-pd-paper',
                                     '--gains', 'mj-opd-paper', '--json'])
    assert status == 0, err
    zn, mj = json.loads(out)['sets']
    assert (zn['saturated_chatter'], zn['diverged']) == (0, 0)
    assert mj['saturated_chatter'] == 2 and mj['saturated_chatter_joints'] == {
        'joint1': 0, 'joint2': 2}


class _Diverging(report.GainsSet):
    """A gains set whose sampled rollouts are marked diverged (the nominal one is not)."""

    def run(self, task):
        record = super().run(task)
        return record if task.seed == 0 else replace(record, status='diverged')


def test_diverged_rollouts_have_infinite_costs_and_json_nulls():
    task = paper_task(duration=0.2)
    zn = report.GainsSet('zn', *gains_preset('zn-pd-paper'))
    bad = _Diverging('bad', *gains_preset('zn-pd-paper'))
    data, samples = report.evaluate(task, [zn, bad], 3, 0)
    assert data['reference_diverged'] == 0
    second = data['sets'][1]
    assert second['diverged'] == 3 and second['nominal_status'] == 'completed'
    assert second['cost']['joint1'] == {'nominal': pytest.approx(11.11), 'median': math.inf,
                                        'p90': math.inf, 'worst': math.inf}
    assert second['metrics']['joint1']['jerk_max']['median'] is None  # no completed rollout
    assert samples[1]['joint1']['jerk_max'] == []
    strict = json.loads(json.dumps(report.json_ready(data), allow_nan=False))
    assert strict['sets'][1]['cost']['joint1']['worst'] is None
    # The reference diverging on every plant: every set's sampled costs are infinite.
    data, _ = report.evaluate(task, [bad, zn], 3, 0)
    assert data['reference_diverged'] == 3
    assert data['sets'][1]['cost']['joint2']['median'] == math.inf
    assert data['sets'][1]['diverged'] == 0
