"""
Resuming a tuning run from its bag without ROS: mjopd_ros.tuner.resume.

A temporary bag is written with the bag writer the way the tuner writes it
(settings, candidates, progress and a checkpoint per generation, recorded
rollouts with their synthesized streams), then read back as a resume would.
"""

import json
import re
from types import SimpleNamespace

from mjopd_ros import bag
from mjopd_ros.config.tuner import PARAMETERS, RESULT_PARAMETERS, tuner_config
from mjopd_ros.core.rollout import simulate
from mjopd_ros.core.tuning import SequentialTuning
from mjopd_ros.robots.models import paper_task
from mjopd_ros.tuner import resume
from mjopd_ros.tuner.errors import TunerError
from mjopd_ros.tuner.pool import Window
from mjopd_ros.tuner.streams import synthesized_streams
import pytest

CONFIG = tuner_config(dict(PARAMETERS, population=4, generations=3, **{'task.duration': 0.05},
                           backend='inprocess'))
TASK = paper_task(duration=0.05)
NS = '/inprocess'


def write_tuner_bag(path, batches=None, close=True):
    """
    Write a tuner bag of a real in-process tuning; return the checkpoints written.

    ``batches`` stops after that many batches (reference + generations). Each
    generation's best is recorded as ``best/<joint>/<generation>`` with its streams.
    """
    settings = CONFIG.settings
    tuning = SequentialTuning(settings)
    recorder = bag.BagRecorder(path, {'task': TASK, 'tuner': CONFIG.values,
                                      'tuning': settings, 'backend': 'inprocess',
                                      'workers': [NS], 'record': 'best',
                                      'resumed_from': None, 'resume_count': 0})
    stamp = 0
    start_ns = 1_000_000_000
    dt_ns = bag.dt_ns_of(TASK)
    states = []
    count = 0
    while not tuning.done and (batches is None or count < batches):
        batch = tuning.ask()
        records = [simulate(TASK, c.kp, c.kd) for c in batch]
        results = tuning.tell(records)
        for result in results:
            stamp += 1
            recorder.candidate(bag.candidate_values(result, worker=NS), stamp)
        first = batch[0]
        if first.kind != 'reference':
            label = f'best/{first.joint}/{first.generation}'
            best = min(range(len(results)), key=lambda i: results[i].evaluation.cost)
            for topic, msgtype, data, ns in synthesized_streams(NS, start_ns, records[best],
                                                                TASK.trajectory):
                recorder.write_raw(topic, msgtype, data, ns)
            samples = records[best].q.shape[0]
            end_ns = start_ns + (samples - 1) * dt_ns
            recorder.rollout(label, NS, start_ns, end_ns, samples, records[best].status,
                             batch[best].kp, batch[best].kd)
            start_ns = (end_ns // 1_000_000_000 + 1) * 1_000_000_000
            stamp += 1
            recorder.progress({'joint': first.joint, 'generation': first.generation}, stamp)
        stamp += 1
        state = tuning.state()
        recorder.checkpoint(state, stamp)
        states.append(json.loads(json.dumps(bag.json_ready(state))))
        count += 1
    if close:
        recorder.close('interrupted', 'test')
    return states


@pytest.fixture(scope='module')
def tuner_bag(tmp_path_factory):
    """Return a bag of the reference rollout and joint2 generations 1 and 2, and its states."""
    path = tmp_path_factory.mktemp('resume') / 'bag'
    states = write_tuner_bag(path, batches=3)
    return path, states


def test_done_generations_of_the_last_checkpoint(tuner_bag):
    path, states = tuner_bag
    run = resume.read_resume_run(path)
    state = resume.last_checkpoint(run)
    assert state == states[-1]
    assert resume.resume_point(state, CONFIG.settings) == (True, {'joint2': 2, 'joint1': 0})
    assert resume.resume_point(states[0], CONFIG.settings) == (True, {'joint2': 0,
                                                                      'joint1': 0})
    assert resume.resume_point(None, CONFIG.settings) == (False, {'joint2': 0, 'joint1': 0})
    done_joint2 = dict(states[-1], joint_index=1, solver={'generation': 1})
    assert resume.done_generations(done_joint2, CONFIG.settings) == (
        True, {'joint2': 3, 'joint1': 1})


def test_the_recovered_state_continues_as_the_uninterrupted_run(tuner_bag):
    path, _ = tuner_bag
    state = resume.last_checkpoint(resume.read_resume_run(path))
    resumed = SequentialTuning(CONFIG.settings).restore(state)
    while not resumed.done:
        batch = resumed.ask()
        resumed.tell([simulate(TASK, c.kp, c.kd) for c in batch])
    uninterrupted = SequentialTuning(CONFIG.settings)
    while not uninterrupted.done:
        batch = uninterrupted.ask()
        uninterrupted.tell([simulate(TASK, c.kp, c.kd) for c in batch])
    assert resumed.summary() == uninterrupted.summary()


def test_an_interrupted_recording_is_rebuilt_then_read(tmp_path):
    path = tmp_path / 'bag'
    states = write_tuner_bag(path, batches=2)
    (path / 'metadata.yaml').unlink()  # As a killed tuner leaves it.
    rebuilt = []
    run = resume.read_resume_run(path, rebuilt.append)
    assert [done['action'] for done in rebuilt] == ['metadata']
    assert resume.last_checkpoint(run) == states[-1]
    assert (path / 'metadata.yaml').exists()


def test_unreadable_bags_raise_one_line(tmp_path):
    empty = tmp_path / 'empty'
    empty.mkdir()
    with pytest.raises(TunerError, match=f'^resume: {re.escape(str(empty))}: not a rosbag2 '
                                         r'bag \(no metadata.yaml\)$'):
        resume.read_resume_run(empty)
    # resume_parameters reports the error of the recovery (the last one).
    with pytest.raises(TunerError, match=f'^{re.escape(str(empty))}: expected one .mcap file '
                                         'to recover from'):
        resume.resume_parameters(empty)
    with pytest.raises(TunerError, match=f'^{re.escape(str(tmp_path / "none"))}: no such bag '
                                         'directory$'):
        resume.resume_parameters(tmp_path / 'none')
    with pytest.raises(resume.UnreadableBag) as caught:
        resume.read_recovering(empty, bag.read_run)
    assert 'no metadata.yaml' in str(caught.value.first)
    assert str(caught.value) == str(caught.value.last) != str(caught.value.first)


def test_resume_parameters_are_the_result_changing_ones(tuner_bag, tmp_path):
    path, _ = tuner_bag
    values = resume.resume_parameters(path)
    assert list(values) == list(RESULT_PARAMETERS)
    assert values['population'] == 4 and values['generations'] == 3
    assert 'workers' not in values and 'bag' not in values
    other = tmp_path / 'other'
    with bag.BagRecorder(other, {'task': TASK}):
        pass
    with pytest.raises(TunerError, match=f'^{re.escape(str(other))}: not a tuner bag \\(its '
                                         r'settings have no tuner parameters\)$'):
        resume.resume_parameters(other)


def test_check_resumable_names_the_first_difference(tuner_bag):
    path, _ = tuner_bag
    run = resume.read_resume_run(path)
    task = bag.task_settings(TASK)
    resume.check_resumable(run, path, CONFIG.values, task)  # Same: no error.
    resume.check_resumable(run, path, dict(CONFIG.values, workers=['/w9'], bag='x'), task)
    with pytest.raises(TunerError, match=re.escape(
            f'resume: {path} was recorded with seed=0, this run has seed=7')):
        resume.check_resumable(run, path, dict(CONFIG.values, seed=7), task)
    with pytest.raises(TunerError, match=f'^resume: {re.escape(str(path))} was recorded on '
                                         'another task or plant'):
        resume.check_resumable(run, path, CONFIG.values,
                               bag.task_settings(paper_task(duration=0.06)))
    run.settings = dict(run.settings, tuner={})
    with pytest.raises(TunerError, match=re.escape(
            f'resume: {path} has no tuner setting joint_order; not a tuner bag?')):
        resume.check_resumable(run, path, CONFIG.values, task)


def test_records_up_to_the_checkpoint_are_copied_under_a_part_namespace(tuner_bag, tmp_path):
    path, _ = tuner_bag
    # A longer bag: the checkpoint after joint2 generation 2 is not its last one.
    full = tmp_path / 'full'
    write_tuner_bag(full)
    old = bag.read_run(full)
    assert [r['label'] for r in old.rollouts] == [
        'best/joint2/1', 'best/joint2/2', 'best/joint2/3',
        'best/joint1/1', 'best/joint1/2', 'best/joint1/3']
    done = {'joint2': 2, 'joint1': 0}
    target = tmp_path / 'target'
    recorder = bag.BagRecorder(target, old.settings)
    copied, last_ns = resume.copy_records(full, recorder, 1, True, done)
    recorder.close()
    new = bag.read_run(target)
    assert [r['label'] for r in new.rollouts] == ['best/joint2/1', 'best/joint2/2']
    assert {r['namespace'] for r in new.rollouts} == {'/part1/inprocess'}
    for entry, before in zip(new.rollouts, old.rollouts):
        assert entry['record'] is not None and entry['executed'] == 'match'
        assert (entry['record'].q == before['record'].q).all()
    assert [(c['joint'], c['generation']) for c in new.candidates] == (
        [('', 0)] + [('joint2', 1)] * 4 + [('joint2', 2)] * 3)
    assert [(p['joint'], p['generation']) for p in new.progress] == [
        ('joint2', 1), ('joint2', 2)]
    assert len(new.checkpoints) == len(old.checkpoints) == 7  # Checkpoints are all kept.
    streams = [t for t in new.topics if bag.split_stream_topic(t)]
    assert streams and all(t.startswith('/part1/inprocess/') for t in streams)
    assert copied == sum(count for topic, (_, count) in new.topics.items()
                         if topic not in (bag.SETTINGS_TOPIC, bag.STATUS_TOPIC))
    with bag.BagReader(full) as reader:
        assert last_ns == max(stamp for _, _, stamp, _ in reader.messages())


def test_best_windows_point_at_the_old_recordings():
    rollouts = [
        {'label': 'best/joint2/1', 'namespace': '/w0', 'start_ns': 10, 'end_ns': 20,
         'samples': 11, 'status': 'completed'},
        {'label': 'best/joint2/2', 'namespace': '/part0/w1', 'start_ns': 30, 'end_ns': 40,
         'samples': 11, 'status': 'diverged'},
        {'label': 'best/joint2/3', 'namespace': '/w0', 'start_ns': 50, 'end_ns': 60,
         'samples': 11, 'status': 'completed'},
        {'label': 'candidate/joint2/1/0', 'namespace': '/w0', 'start_ns': 70, 'end_ns': 80,
         'samples': 11, 'status': 'completed'},
    ]
    assert resume.best_windows(rollouts, 2, {'joint2': 2, 'joint1': 0}) == {
        'joint2': Window('/part0/w1', 30, 40, 11, 'diverged')}
    assert resume.best_windows(rollouts, 2, {'joint2': 1}) == {
        'joint2': Window('/part2/w0', 10, 20, 11, 'completed')}
    assert resume.best_windows(rollouts, 2, {'joint2': 0}) == {}


@pytest.mark.parametrize('entry, kept', [
    ('reference', True), ('best/joint2/2', True), ('best/joint2/3', False),
    ('candidate/joint2/2/5', True), ('candidate/joint1/1/0', False), ('zn-pd', False),
    ({'joint': '', 'generation': 0}, True), ({'joint': 'joint2', 'generation': 2}, True),
    ({'joint': 'joint2', 'generation': 3}, False), ({'joint': 'joint1', 'generation': 1}, False),
    ({'joint': 'joint2', 'generation': 1.0}, False),
])
def test_keep_what_the_checkpoint_covers(entry, kept):
    assert resume.keep(entry, True, {'joint2': 2, 'joint1': 0}) is kept
    if entry in ('reference', {'joint': '', 'generation': 0}):
        assert resume.keep(entry, False, {'joint2': 2}) is False


def test_part_namespace_and_resumed_path(tmp_path):
    assert resume.part_namespace('/w0', 1) == '/part1/w0'
    assert resume.part_namespace('w0', 1) == '/part1/w0'
    assert resume.part_namespace('', 3) == '/part3'
    assert resume.part_namespace('/part0/w0', 3) == '/part0/w0'  # Moved once only.
    base = tmp_path / 'run'
    assert resume.resumed_path(base) == tmp_path / 'run-resumed-1'
    (tmp_path / 'run-resumed-1').mkdir()
    (tmp_path / 'run-resumed-2').mkdir()
    assert resume.resumed_path(base) == tmp_path / 'run-resumed-3'
    assert resume.resumed_path(tmp_path / 'run-resumed-2') == tmp_path / 'run-resumed-3'


def test_a_bag_from_before_the_search_intervals_resumes_with_their_defaults(tmp_path):
    config = tuner_config(PARAMETERS)
    old = {k: v for k, v in config.values.items() if k not in resume.ADDED_PARAMETERS}
    run = SimpleNamespace(settings={'tuner': old, 'task': {'t': 1}})
    resume.check_resumable(run, tmp_path, config.values, {'t': 1})  # No error.
    changed = tuner_config(dict(PARAMETERS, bounds='zn'))
    with pytest.raises(TunerError, match=r"recorded with bounds='fixed', this run has "
                                         r"bounds='zn'"):
        resume.check_resumable(run, tmp_path, changed.values, {'t': 1})
