"""
Progress and ETA of a tuning run without ROS: mjopd_ros.tuner.progress.

The ETA counts the rollouts a real in-process tuning still asks for.
"""

import math
from types import SimpleNamespace

from mjopd_ros.core.rollout import simulate
from mjopd_ros.core.tuning import SequentialTuning, TuningSettings
from mjopd_ros.robots.models import paper_task
from mjopd_ros.tuner import progress
import pytest

SMALL = TuningSettings(population=4, generations=3)


@pytest.mark.parametrize('settings, joint_index, generation, record_best, compare, expected', [
    # 2 joints x (first generation: 4, then 2 x 3 with the elite kept) = 20.
    (SMALL, 0, 0, False, False, 20),
    (SMALL, 0, 0, True, False, 26),  # + one recorded best per generation.
    (SMALL, 0, 0, True, True, 30),  # + the 4 comparison rollouts.
    (SMALL, 0, 2, False, False, 3 + 10),
    (SMALL, 0, 3, False, False, 10),
    (SMALL, 1, 1, True, False, 2 * 3 + 2),
    (SMALL, 1, 3, False, True, 4),
    (SMALL, 2, 0, False, False, 0),  # The tuning is done.
    (TuningSettings(population=5, generations=2, elitism=False), 0, 0, False, False, 20),
    (TuningSettings(), 0, 0, False, False, 2 * (20 + 14 * 19)),
    # Sampled plants: each candidate on 16 of them; a recorded best and a comparison once.
    (TuningSettings(robust_samples=16), 0, 0, True, True, 16 * 2 * (20 + 14 * 19) + 30 + 4),
])
def test_remaining_rollouts(settings, joint_index, generation, record_best, compare, expected):
    assert progress.remaining_rollouts(settings, joint_index, generation,
                                       record_best=record_best, compare=compare) == expected


@pytest.mark.parametrize('settings, per_candidate', [
    (SMALL, 1), (TuningSettings(population=4, generations=3, robust_samples=3), 3)])
def test_remaining_rollouts_count_what_a_real_tuning_still_asks(settings, per_candidate):
    task = paper_task(duration=0.05)
    tuning = SequentialTuning(settings)
    tuning.tell([simulate(task, c.kp, c.kd) for c in tuning.ask()])  # The reference rollout.
    counts = []
    left = []
    while not tuning.done:
        left.append(progress.remaining_rollouts(
            settings, tuning.joint_index, tuning.solver.generation if tuning.solver else 0,
            record_best=False, compare=False))
        batch = tuning.ask()
        counts.append(len(batch))
        tuning.tell([simulate(task, c.kp, c.kd) for c in batch])
    assert counts == [n * per_candidate for n in (4, 3, 3, 4, 3, 3)]
    assert left == [sum(counts[i:]) for i in range(len(counts))]


def test_rate_and_eta():
    assert progress.rate_eta(10.0, 25, 30) == (2.5, 12.0)
    assert progress.rate_eta(4.0, 2, 0) == (0.5, 0.0)
    rate, eta = progress.rate_eta(0.0, 5, 30)
    assert rate == 0.0 and math.isnan(eta)
    rate, eta = progress.rate_eta(3.0, 0, 30)
    assert rate == 0.0 and math.isnan(eta)


def test_phase_timer_adds_the_time_of_each_phase():
    timer = progress.PhaseTimer('setup', 100.0)
    timer.enter('ready', 101.5)
    timer.enter('ga', 102.0)
    timer.enter('compare', 110.0)
    timer.enter('ga', 111.0)  # Entered again: the time adds up.
    timer.enter('done', 112.5)
    assert timer.phase == 'done'
    assert timer.timings == {'setup': 1.5, 'ready': 0.5, 'ga': 9.5, 'compare': 1.0}


def tuning_at(joint_index, generation, *, reference=True, done=False, evaluations=0):
    solver = None if generation is None else SimpleNamespace(generation=generation)
    return SimpleNamespace(joint_index=joint_index, solver=solver, done=done,
                           reference_terms={'E': 1.0} if reference else None,
                           evaluations=evaluations)


def test_generations_done_and_where():
    done = progress.tuning_generations_done
    assert done(tuning_at(0, 2), SMALL) == {'joint2': 2, 'joint1': 0}
    assert done(tuning_at(1, None), SMALL) == {'joint2': 3, 'joint1': 0}
    assert done(tuning_at(2, 3, done=True), SMALL) == {'joint2': 3, 'joint1': 3}
    assert progress.where('setup', None, SMALL) == 'phase setup'
    assert progress.where('ga', tuning_at(1, 1, evaluations=15), SMALL) == (
        'phase ga; generations done: joint2 3/3, joint1 1/3; 15 evaluations')


def test_add_timing_accumulates():
    stats = {'rollouts': 0}
    progress.add_timing(stats, 0.5, 501, 200_000_000)
    progress.add_timing(stats, 0.25, 251.0, None)  # No loop time reported.
    progress.add_timing(stats, 0.25, 10, 'n/a')
    assert stats['timing'] == {'rollout_s': 1.0, 'loop_s': 0.2, 'samples': 762}
