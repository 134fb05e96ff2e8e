"""
Unit tests of :mod:`mjopd_ros.core.tuning`, the sequential per-joint MJ-OPD tuning.

Small GAs (population 4, 3 generations) on the default task keep the run
short. The batches a run asks for are recorded with the ``callback`` of
:func:`~mjopd_ros.core.tuning.tune_inprocess`: the reference rollout first,
then joint2's GA, then joint1's, with the other joint on its tuned gains when
it has them (docs/design.md section 3, GA).
"""

from dataclasses import replace
import json
import math

from mjopd_ros.core import rollout, tuning
from mjopd_ros.core.gains import preset
from mjopd_ros.robots.models import paper_robot, paper_task
import numpy as np
import pytest

ZN = preset('zn-pd-paper')
SMALL = {'population': 4, 'generations': 3}


@pytest.fixture(scope='module')
def task():
    """Return the paper's default task."""
    return paper_task()


def _run(task, settings):
    """Run a tuning in process; return it with the list of result batches it produced."""
    batches = []
    tuned = tuning.tune_inprocess(task, settings,
                                  callback=lambda tun, results: batches.append(results))
    return tuned, batches


def _drive(task, tun, n_batches=None):
    """Advance ``tun`` by n batches (all when None) with in-process rollouts."""
    done = 0
    while not tun.done and (n_batches is None or done < n_batches):
        tun.tell([rollout.simulate(task, c.kp, c.kd) for c in tun.ask()])
        done += 1
    return tun


def test_reference_first_then_joint2_then_joint1(task):
    """Check the phase order, batch sizes and the gains of the joint not being tuned."""
    tun, batches = _run(task, tuning.TuningSettings(seed=1, **SMALL))
    assert tun.done and tun.phase == 'done' and tun.current_joint is None
    reference = batches[0]
    assert len(reference) == 1 and reference[0].candidate.kind == 'reference'
    assert reference[0].candidate.kp == ZN[0] and reference[0].candidate.kd == ZN[1]
    assert reference[0].evaluation.cost == pytest.approx(11.11, abs=1e-12)
    joints = [batch[0].candidate.joint for batch in batches[1:]]
    assert joints == ['joint2'] * 3 + ['joint1'] * 3
    assert [len(batch) for batch in batches[1:]] == [4, 3, 3, 4, 3, 3]
    assert [batch[0].candidate.generation for batch in batches[1:]] == [1, 2, 3, 1, 2, 3]
    joint2 = tuple(float(v) for v in tun.results['joint2'].x)
    for batch in batches[1:4]:
        for result in batch:
            c = result.candidate
            assert c.kind == 'candidate' and (c.kp[0], c.kd[0]) == (ZN[0][0], ZN[1][0])
            assert 0 <= c.kp[1] <= 1e4 and 0 <= c.kd[1] <= 1e3
    for batch in batches[4:]:
        for result in batch:
            assert (result.candidate.kp[1], result.candidate.kd[1]) == joint2
    summary = tun.summary()
    assert summary['gains']['joint2'] == {'p': joint2[0], 'd': joint2[1]}
    assert summary['gains']['joint1'] == {'p': float(tun.results['joint1'].x[0]),
                                          'd': float(tun.results['joint1'].x[1])}
    assert list(summary['history']) == ['joint2', 'joint1']
    assert all(len(h) == 3 for h in summary['history'].values())
    assert summary['evaluations'] == tun.evaluations == 20
    # The GA's best is the best cost seen for that joint (the elite is kept).
    for name, group in (('joint2', batches[1:4]), ('joint1', batches[4:])):
        seen = min(r.evaluation.cost for batch in group for r in batch)
        assert tun.results[name].fun == seen == summary['history'][name][-1]


def test_joint_order_and_no_reference_with_normalization_none(task):
    """Check normalization 'none' skips the reference and joint_order is followed."""
    settings = tuning.TuningSettings(seed=2, normalization='none',
                                     joint_order=('joint1', 'joint2'), **SMALL)
    tun, batches = _run(task, settings)
    assert [batch[0].candidate.joint for batch in batches] == ['joint1'] * 3 + ['joint2'] * 3
    assert tun.reference_terms is None
    joint1 = tuple(float(v) for v in tun.results['joint1'].x)
    for batch in batches[:3]:
        assert all((r.candidate.kp[1], r.candidate.kd[1]) == (ZN[0][1], ZN[1][1])
                   for r in batch)
    for batch in batches[3:]:
        assert all((r.candidate.kp[0], r.candidate.kd[0]) == joint1 for r in batch)


def test_same_seed_same_summary_other_seed_other_gains(task):
    """Check a seed fixes the summary and another seed changes the gains."""
    first = tuning.tune_inprocess(task, tuning.TuningSettings(seed=5, **SMALL)).summary()
    second = tuning.tune_inprocess(task, tuning.TuningSettings(seed=5, **SMALL)).summary()
    other = tuning.tune_inprocess(task, tuning.TuningSettings(seed=6, **SMALL)).summary()
    assert first == second
    assert first['gains'] != other['gains']


@pytest.mark.parametrize('after', [0, 1, 2, 4, 5, 6])
def test_state_restore_gives_same_summary(task, after):
    """Check a JSON checkpoint after some batches, restored fresh, ends as uninterrupted."""
    settings = tuning.TuningSettings(seed=3, **SMALL)
    full = tuning.tune_inprocess(task, settings).summary()
    first = _drive(task, tuning.SequentialTuning(settings), after)
    state = json.loads(json.dumps(first.state()))
    resumed = tuning.SequentialTuning(settings).restore(state)
    assert _drive(task, resumed).summary() == full


def test_restore_into_a_used_tuning_before_the_reference(task):
    """Check restoring a checkpoint from before the reference into a used object starts over."""
    settings = tuning.TuningSettings(seed=3, **SMALL)
    full = tuning.tune_inprocess(task, settings).summary()
    checkpoint = json.loads(json.dumps(tuning.SequentialTuning(settings).state()))
    used = tuning.tune_inprocess(task, settings)
    used.restore(checkpoint)
    assert used.phase == 'reference'
    assert _drive(task, used).summary() == full


def test_checkpoint_of_a_finished_run(task):
    """Check a checkpoint of a finished run restores as finished with the same summary."""
    settings = tuning.TuningSettings(seed=4, **SMALL)
    done = tuning.tune_inprocess(task, settings)
    restored = tuning.SequentialTuning(settings).restore(json.loads(json.dumps(done.state())))
    assert restored.done and restored.summary() == done.summary()


def test_diverged_candidates_cost_inf_and_the_run_finishes():
    """Check candidates that diverge (no torque limits) cost inf and never win."""
    task = rollout.Task(robot=replace(paper_robot(), torque_limits=(1e9, 1e9)))
    tun, batches = _run(task, tuning.TuningSettings(seed=0, population=6, generations=2))
    costs = [r.evaluation.cost for batch in batches[1:] for r in batch]
    statuses = [r.evaluation.status for batch in batches[1:] for r in batch]
    assert 'diverged' in statuses
    assert all((s == 'diverged') == (c == math.inf) for s, c in zip(statuses, costs))
    assert tun.done
    assert all(math.isfinite(r.fun) for r in tun.results.values())


def test_diverged_reference_is_refused():
    """Check initial gains whose reference rollout diverges are refused with advice."""
    task = rollout.Task(robot=replace(paper_robot(), torque_limits=(1e9, 1e9)))
    settings = tuning.TuningSettings(initial_kp=(1e4, 1e4), initial_kd=(1e3, 1e3), **SMALL)
    with pytest.raises(ValueError, match=r'the reference rollout did not complete '
                                         r'\(diverged\)'):
        tuning.tune_inprocess(task, settings)


def test_ask_tell_misuse(task):
    """Check tell without ask, a wrong number of records, mid-step checkpoints, asking done."""
    tun = tuning.SequentialTuning(tuning.TuningSettings(**SMALL))
    assert tun.phase == 'reference' and tun.current_joint is None
    with pytest.raises(RuntimeError, match=r'tell\(\) called without ask\(\)'):
        tun.tell([])
    batch = tun.ask()
    assert tun.ask() == batch
    with pytest.raises(RuntimeError, match=r'cannot checkpoint between ask\(\) and tell\(\)'):
        tun.state()
    record = rollout.simulate(task, *ZN)
    with pytest.raises(ValueError, match=r'expected 1 records, got 2'):
        tun.tell([record, record])
    tun.tell([record])
    assert tun.phase == 'ga' and tun.current_joint == 'joint2'
    _drive(task, tun)
    with pytest.raises(StopIteration, match=r'tuning is done'):
        tun.ask()


@pytest.mark.parametrize('kwargs, match', [
    ({'joint_order': ('joint2', 'joint2')},
     r"joint_order must name each of \['joint1', 'joint2'\] once, got \['joint2', 'joint2'\]"),
    ({'joint_order': ('joint2',)}, r'joint_order must name each of'),
    ({'initial_kp': (1.0,)}, r'initial_kp needs 2 finite values >= 0, got \[1\.0\]'),
    ({'initial_kd': (1.0, -2.0)}, r'initial_kd needs 2 finite values >= 0, got \[1\.0, -2\.0\]'),
    ({'initial_kp': (1.0, math.nan)}, r'initial_kp needs 2 finite values >= 0'),
    ({'normalization': 'max'},
     r"normalization must be one of \['reference', 'none'\], got 'max'"),
])
def test_settings_validation(kwargs, match):
    """Check invalid settings raise ValueError saying what is wrong."""
    with pytest.raises(ValueError, match=match):
        tuning.TuningSettings(**kwargs)


@pytest.mark.parametrize('normalization', ['none', 'reference'])
def test_invalid_ga_settings_fail_before_any_rollout(normalization):
    """Check an invalid population is refused when the tuning is built, not after a rollout."""
    with pytest.raises(ValueError, match=r'population must be an integer >= 2, got 1'):
        tuning.SequentialTuning(tuning.TuningSettings(population=1,
                                                      normalization=normalization))


def test_search_box_is_respected(task):
    """Check candidates stay in the configured kp and kd bounds."""
    settings = tuning.TuningSettings(seed=7, kp_bounds=(100.0, 200.0), kd_bounds=(1.0, 2.0),
                                     **SMALL)
    tun, batches = _run(task, settings)
    for batch in batches[1:]:
        j = 1 if batch[0].candidate.joint == 'joint2' else 0
        kps = np.array([r.candidate.kp[j] for r in batch])
        kds = np.array([r.candidate.kd[j] for r in batch])
        assert np.all((kps >= 100.0) & (kps <= 200.0)) and np.all((kds >= 1.0) & (kds <= 2.0))
