"""
The tuner's worker pool decisions without ROS: mjopd_ros.tuner.pool.

Which worker runs which job, retry on another worker with the same gains,
probation of a worker that failed in a suspect way, giving up after two
failures, and the decision that every worker is gone.
"""

from mjopd_ros.core.rollout import FAILED, simulate
from mjopd_ros.robots.models import paper_task
from mjopd_ros.tuner import pool
import numpy as np
import pytest

TASK = paper_task(duration=0.05)
OTHER_TASK = paper_task(duration=0.1)


def workers(*states):
    """Return workers /w0, /w1, ... in ``states``."""
    return [pool.Worker(f'/w{i}', client=None, state=state) for i, state in enumerate(states)]


def job(kp=(100.0, 10.0), kd=(5.0, 1.0), task=TASK, **kwargs):
    return pool.Job(kp, kd, task, **kwargs)


def test_job_and_worker_records():
    j = pool.Job([1, 2], np.array([3, 4]), TASK, label='best/joint2/1')
    assert j.kp == (1.0, 2.0) and j.kd == (3.0, 4.0)
    assert all(isinstance(v, float) for v in j.kp + j.kd)
    assert j.what == 'best/joint2/1'  # Named after its label when not given a name.
    assert pool.Job((1, 2), (3, 4), TASK).what == 'rollout'
    assert pool.Job((1, 2), (3, 4), TASK, what='ZN joint1').what == 'ZN joint1'
    assert (j.tried, j.failures, j.worker, j.window, j.future) == (set(), 0, None, None, None)
    with pytest.raises(TypeError):
        pool.Job((1, 2), (3, 4), TASK, 'label')  # label and the rest are keyword-only
    # Jobs and workers compare by identity (a queue removes exactly the one).
    assert job() != job()
    assert pool.Worker('', None).name == '/' and pool.Worker('/w3', None).name == '/w3'
    assert pool.Worker('/w0', None).state == 'new'


def test_free_worker_in_order_and_one_job_per_worker():
    ws = workers('free', 'busy', 'free', 'free')
    queue = [job(), job(), job(), job()]
    plan = pool.plan_dispatch(queue, ws)
    assert [(queue.index(j), w.namespace) for j, w in plan] == [(0, '/w0'), (1, '/w2'),
                                                                (2, '/w3')]
    assert [w.state for w in ws] == ['free', 'busy', 'free', 'free']  # Nothing changed.
    assert pool.plan_dispatch(queue, workers('busy', 'probation', 'down')) == []


def test_a_worker_that_has_the_task_comes_first():
    ws = workers('free', 'free', 'free')
    ws[0].task = OTHER_TASK
    ws[2].task = TASK
    assert pool.choose_worker(job(), ws) is ws[2]
    assert pool.choose_worker(job(task=OTHER_TASK), ws) is ws[0]
    ws[2].task = None
    assert pool.choose_worker(job(), ws) is ws[0]  # No worker has the task: the first.


def test_a_worker_set_to_the_jobs_plant_comes_next():
    ws = workers('free', 'free', 'free')
    for w in ws:
        w.task = TASK
    ws[1].plant = 3
    ws[2].plant = 5
    assert pool.choose_worker(job(plant=5), ws) is ws[2]
    assert pool.choose_worker(job(plant=3), ws) is ws[1]
    assert pool.choose_worker(job(), ws) is ws[0]  # The nominal plant (None): /w0 has it.
    assert pool.choose_worker(job(plant=7), ws) is ws[0]  # Nobody has it: the first.
    ws[2].task = OTHER_TASK  # The task counts before the plant.
    assert pool.choose_worker(job(plant=5), ws) is ws[0]


def test_a_batch_is_queued_plant_by_plant_in_its_order_within_a_plant():
    class C:
        def __init__(self, sample):
            self.sample = sample

    batch = [C(s) for s in (0, 1, 2, 0, 1, 2, None)]
    assert pool.queue_order(batch) == [6, 0, 3, 1, 4, 2, 5]
    assert pool.queue_order([C(None)] * 4) == [0, 1, 2, 3]  # Nominal: the batch's order.


def test_a_failed_job_is_retried_elsewhere_with_the_same_gains():
    ws = workers('busy', 'free')
    j = job(kp=(1234.5, 67.0), kd=(8.0, 9.0))
    decision = pool.record_failure(j, ws[0], suspect=False)
    assert decision == pool.FailureDecision(worker_state='free', probe=False, retry=True)
    assert ws[0].state == 'free' and j.tried == {'/w0'} and j.failures == 1
    # Both are free: the retry goes to the worker that has not tried it.
    assert pool.plan_dispatch([j], ws) == [(j, ws[1])]
    assert (j.kp, j.kd) == ((1234.5, 67.0), (8.0, 9.0))


def test_a_retry_waits_for_a_busy_untried_worker_rather_than_the_tried_one():
    ws = workers('free', 'busy')
    j = job()
    j.tried.add('/w0')
    assert pool.choose_worker(j, ws) is None
    other = job()
    assert pool.plan_dispatch([j, other], ws) == [(other, ws[0])]  # The next job goes on.
    # With no untried worker left that may become free, a tried one takes it.
    ws[1].state = 'down'
    assert pool.choose_worker(j, ws) is ws[0]


def test_a_worker_taken_in_this_pass_counts_as_busy():
    ws = workers('free', 'free')
    first, retry = job(), job()
    retry.tried.add('/w1')
    # /w0 takes the first job; the retry then waits for /w0 rather than run on /w1 again.
    assert pool.plan_dispatch([first, retry], ws) == [(first, ws[0])]
    # First in the queue, the retry takes /w0 and the other job /w1.
    assert pool.plan_dispatch([retry, first], ws) == [(retry, ws[0]), (first, ws[1])]


def test_a_suspect_failure_puts_the_worker_on_probation():
    w = workers('busy')[0]
    decision = pool.record_failure(job(), w, suspect=True)
    assert decision == pool.FailureDecision(worker_state='probation', probe=True, retry=True)
    assert w.state == 'probation'
    assert pool.plan_dispatch([job()], [w]) == []
    w.task = TASK
    pool.reinstate(w)
    assert (w.state, w.task) == ('free', None)


def test_a_worker_taken_out_meanwhile_keeps_its_state():
    w = workers('down')[0]
    assert pool.record_failure(job(), w, suspect=True) == pool.FailureDecision(
        worker_state='down', probe=False, retry=True)
    assert w.state == 'down'


def test_the_second_failure_gives_up():
    ws = workers('busy', 'busy')
    j = job()
    assert pool.record_failure(j, ws[0], suspect=False).retry
    decision = pool.record_failure(j, ws[1], suspect=True)
    assert decision == pool.FailureDecision(worker_state='probation', probe=True, retry=False)
    assert j.failures == pool.ATTEMPTS == 2 and j.tried == {'/w0', '/w1'}
    assert pool.decide_failure(1, 'busy', False).retry
    assert not pool.decide_failure(2, 'busy', False).retry


def test_success_frees_the_worker_and_names_it_on_the_job():
    w = workers('busy')[0]
    j = job()
    pool.record_success(j, w)
    assert (w.state, w.rollouts, j.worker) == ('free', 1, '/w0')
    pool.record_success(job(), w)
    assert w.rollouts == 2


def test_all_workers_gone_after_ready_timeout():
    ws = workers('probation', 'down')
    since = pool.idle_since(ws, waiting=True, since=None, now=100.0)
    assert since == 100.0
    assert pool.idle_since(ws, waiting=True, since=since, now=130.0) == 100.0  # Kept.
    assert pool.idle_since(ws, waiting=False, since=None, now=130.0) is None  # Nothing waits.
    assert pool.gone_message(ws, since, 159.0, 60.0) is None
    assert pool.gone_message(ws, since, 160.0, 60.0) is None  # Only after more than 60 s.
    assert pool.gone_message(ws, since, 161.4, 60.0) == (
        'all worker graphs are gone: none of /w0, /w1 has answered for 61 s '
        '(ready_timeout 60 s)')
    assert pool.gone_message(ws, None, 1000.0, 60.0) is None
    ws[0].state = 'free'  # One answers again: the clock stops.
    assert pool.idle_since(ws, waiting=True, since=since, now=161.0) is None
    ws[0].state = 'busy'
    assert pool.idle_since(ws, waiting=True, since=since, now=161.0) is None


def test_failed_record_has_the_worst_cost_and_records_compare_exactly():
    record = pool.failed_record(TASK, 'no answer')
    assert record.status == FAILED and record.reason == 'no answer'
    assert record.q.shape == (0, 2)
    a = simulate(TASK, (100.0, 10.0), (5.0, 1.0))
    b = simulate(TASK, (100.0, 10.0), (5.0, 1.0))
    assert pool.records_equal(a, b)
    c = simulate(TASK, (100.0, 10.0), (5.0, 1.0 + 1e-9))
    assert not pool.records_equal(a, c)
    assert not pool.records_equal(a, record)
