"""
Bags that viewers (ros2 bag info, Foxglove, PlotJuggler) show right.

``ros_distro: jazzy``; log times offset by the run's wall-clock start (not
1970) while every stamp mjopd reads is sim time and every result unchanged;
numeric Float64MultiArray twins of the candidate and progress records; the
layouts in ``layouts/`` name topics a tuner bag has.
"""

import json
from pathlib import Path
import re
import types
import xml.etree.ElementTree as ElementTree

from test_bag import write_run_bag
from tuner_fixtures import QUIET

from mjopd_ros import bag  # noqa: I100 - the test helpers first
from mjopd_ros.bag import writer as bag_writer
from mjopd_ros.core.metrics import metrics
from mjopd_ros.core.paper import JOINT_NAMES
from mjopd_ros.interface.messages import metrics_labels, metrics_values
from mjopd_ros.report.evaluate import evaluate_bag
import numpy as np
import pytest
from rosbags.rosbag2 import Reader, StoragePlugin, Writer
import yaml

ROOT = Path(__file__).resolve().parents[1]
LAYOUTS = ROOT / 'layouts'
YEAR_2020_NS = 1577836800 * bag.NS_PER_S
TINY = {'population': 2, 'generations': 1, 'task.duration': 0.1}


@pytest.fixture(scope='module')
def tuner_bag(tmp_path_factory):
    """Return the path of a bag the in-process tuner wrote."""
    from mjopd_ros.tuner.run import run_tuner

    path = tmp_path_factory.mktemp('viewers') / 'bag'
    status, _ = run_tuner(dict(TINY, backend='inprocess', bag=str(path)), log_level=QUIET)
    assert status == 0
    return path


def _info(path):
    return yaml.safe_load((path / 'metadata.yaml').read_text())['rosbag2_bagfile_information']


# -- metadata ---------------------------------------------------------------------------
@pytest.mark.ros
def test_metadata_says_jazzy_and_stays_version_9(tuner_bag):
    info = _info(tuner_bag)
    assert info['ros_distro'] == 'jazzy'
    assert info['version'] == 9 and info['storage_identifier'] == 'mcap'
    assert info['custom_data'] == {'mjopd_layout': bag.LAYOUT}
    data = (tuner_bag / 'bag.mcap').read_bytes()  # The copy in the MCAP metadata record.
    assert b'ros_distro: jazzy' in data and b'ros_distro: rosbags' not in data
    with Reader(tuner_bag) as reader:  # rosbags (as ros2 bag info) parses it.
        assert reader.message_count == info['message_count'] > 0


@pytest.mark.ros
def test_recovered_metadata_says_jazzy(tmp_path):
    path = tmp_path / 'bag'
    write_run_bag(path, tune=False)
    (path / 'metadata.yaml').unlink()
    assert bag.recover(path)['action'] == 'metadata'
    assert _info(path)['ros_distro'] == 'jazzy'


# -- time -------------------------------------------------------------------------------
@pytest.mark.ros
def test_log_times_are_the_wall_clock_start_plus_sim_time(tuner_bag):
    info = _info(tuner_bag)
    with bag.BagReader(tuner_bag) as reader:
        offset = reader.settings[bag.OFFSET_KEY]
        assert offset == reader.log_time_offset_ns
        assert offset % bag.NS_PER_S == 0 and offset > YEAR_2020_NS
        # ros2 bag info / viewers: the start is the run's date, not 1970.
        assert info['starting_time']['nanoseconds_since_epoch'] == offset
        first = next(reader.messages())
        assert first[0] == bag.SETTINGS_TOPIC and first[2] == 0  # Sim time to readers.
        sim = [(t, ts) for t, _, ts, _ in reader.messages(['/inprocess/joint_states'])]
        run = reader.read()
    # Message contents keep sim time: header stamp == sim timestamp == log time - offset.
    with Reader(tuner_bag) as raw:
        connections = [c for c in raw.connections if c.topic == '/inprocess/joint_states']
        pairs = [(log_time, bag.deserialize(c.msgtype, data).header.stamp)
                 for c, log_time, data in raw.messages(connections)]
    assert [log - offset for log, _ in pairs] == [ts for _, ts in sim]
    assert all(log - offset == s.sec * bag.NS_PER_S + s.nanosec for log, s in pairs)
    assert all(r['record'] is not None for r in run.rollouts)
    assert run.rollouts[0]['start_ns'] < 100 * bag.NS_PER_S  # Sim time, not epoch.


def _old_layout_copy(source, target):
    """Rewrite ``source`` as an ``mjopd-bag/1`` bag: no offset, no values topics."""
    with bag.BagReader(source) as reader:
        messages = list(reader.messages())
    store = bag.typestore()
    with Writer(target, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        writer.set_custom_data('mjopd_layout', 'mjopd-bag/1')
        connections = {}
        for topic, msgtype, stamp, data in messages:
            if msgtype == bag.FLOAT64_ARRAY:
                continue
            if topic == bag.SETTINGS_TOPIC:
                settings = json.loads(bag.deserialize(msgtype, data).data)
                del settings[bag.OFFSET_KEY]
                settings['layout'] = 'mjopd-bag/1'
                data = bag.serialize(msgtype, {'data': json.dumps(settings)})
            if topic not in connections:
                connections[topic] = writer.add_connection(topic, msgtype, typestore=store)
            writer.write(connections[topic], stamp, data)


def _same_run(a, b):
    assert a.candidates == b.candidates and a.progress == b.progress
    assert a.checkpoints == b.checkpoints and a.status == b.status
    assert len(a.rollouts) == len(b.rollouts)
    for x, y in zip(a.rollouts, b.rollouts):
        assert {k: v for k, v in x.items() if k != 'record'} == \
            {k: v for k, v in y.items() if k != 'record'}
        for field in ('q', 'qd', 'tau', 'q_des', 'qd_des'):
            assert np.array_equal(getattr(x['record'], field), getattr(y['record'], field))


@pytest.mark.ros
def test_the_offset_changes_no_result_and_old_bags_read(tmp_path, monkeypatch):
    now = tmp_path / 'now'
    write_run_bag(now)
    monkeypatch.setattr(bag_writer, 'time', types.SimpleNamespace(time_ns=lambda: 0))
    zero = tmp_path / 'zero'
    write_run_bag(zero)
    assert _info(zero)['starting_time']['nanoseconds_since_epoch'] == 0
    assert _info(now)['starting_time']['nanoseconds_since_epoch'] > YEAR_2020_NS
    old = tmp_path / 'old'
    _old_layout_copy(zero, old)
    runs = [bag.read_run(p) for p in (now, zero, old)]
    assert runs[2].settings['layout'] == 'mjopd-bag/1'
    for run in runs[1:]:
        _same_run(runs[0], run)
    results = [evaluate_bag(p, tmp_path / f'report-{p.name}')[2] for p in (now, zero, old)]
    assert results[0] == results[1] == results[2]
    tables = [json.loads((tmp_path / f'report-{p.name}' / 'tables.json').read_text())
              for p in (now, zero, old)]
    assert tables[0] == tables[1] == tables[2]


@pytest.mark.parametrize('offset', [-1, True, 'x'])
def test_a_bad_offset_is_refused(tmp_path, offset):
    with pytest.raises((bag.BagError, ValueError, TypeError)):
        bag.BagRecorder(tmp_path / 'bag', {}, log_time_offset_ns=offset)


# -- numbers ----------------------------------------------------------------------------
@pytest.mark.ros
@pytest.mark.parametrize('topic, keys', [(bag.CANDIDATES_TOPIC, bag.CANDIDATE_VALUE_KEYS),
                                         (bag.PROGRESS_TOPIC, bag.PROGRESS_VALUE_KEYS)])
def test_float64_arrays_round_trip_the_records(tuner_bag, topic, keys):
    values_topic = bag.VALUES_TOPICS[topic][0]
    with bag.BagReader(tuner_bag) as reader:
        assert reader.topics[values_topic][0] == 'std_msgs/msg/Float64MultiArray'
        records = reader._statuses(topic)
        numbers = reader.values(topic)
        raw = [bag.deserialize(m, d) for _, m, _, d in reader.messages([values_topic])]
    assert len(numbers) == len(records) > 0
    for msg in raw:
        assert [d.label for d in msg.layout.dim] == list(keys)
        assert len(msg.data) == len(keys)
    for record, number in zip(records, numbers):
        assert number['stamp_ns'] == record['stamp_ns']
        joint = record.get('joint') or ''
        assert number['joint_index'] == (JOINT_NAMES.index(joint) + 1
                                         if joint in JOINT_NAMES else 0)
        for key in keys:
            if key == 'joint_index':
                continue
            value = record.get(key)
            if isinstance(value, (bool, int, float)):
                assert number[key] == float(value), key
            else:
                assert np.isnan(number[key]), key


@pytest.mark.ros
def test_resume_copies_rewrite_the_values_of_kept_records(tuner_bag, tmp_path):
    from mjopd_ros.tuner import resume

    target = tmp_path / 'copy'
    with bag.BagRecorder(target, {'task': bag.read_run(tuner_bag).task}) as recorder:
        resume.copy_records(tuner_bag, recorder, 1, True, {'joint2': 1, 'joint1': 0})
    with bag.BagReader(target) as reader:
        for topic in (bag.CANDIDATES_TOPIC, bag.PROGRESS_TOPIC):
            records = reader._statuses(topic)
            numbers = reader.values(topic)
            assert [n['stamp_ns'] for n in numbers] == [r['stamp_ns'] for r in records]
            assert {r.get('joint') for r in records} <= {'', 'reference', 'joint2', None}


@pytest.mark.ros
def test_evaluator_metrics_values_name_every_number(tmp_path):
    path = tmp_path / 'bag'
    write_run_bag(path, tune=False)
    run = bag.read_run(path)
    record = run.rollout('mj-opd')['record']
    values = metrics(record)
    msg = metrics_values(JOINT_NAMES, 5, 7, 9, b'\x01', values)
    labels = [d.label for d in msg.layout.dim]
    assert labels == metrics_labels(JOINT_NAMES) and len(msg.data) == len(labels)
    got = dict(zip(labels, msg.data))
    assert (got['start_ns'], got['samples'], got['planned'], got['level']) == (5, 7, 9, 1)
    assert got['joint2.jerk_max'] == values['joint2']['jerk_max']
    assert got['joint1.cost.dT'] == values['joint1']['cost_terms']['dT']
    empty = metrics_values(JOINT_NAMES, 5, 1, 9, 2, None)
    assert len(empty.data) == len(labels) and np.isnan(empty.data[-1])


# -- viewer layouts ---------------------------------------------------------------------
def _bag_topics(path):
    with bag.BagReader(path) as reader:
        topics = {t: m for t, (m, _) in reader.topics.items()}
        names = {}
        for topic, msgtype, _, data in reader.messages():
            if msgtype == bag.JOINT_STATE and topic not in names:
                names[topic] = list(bag.deserialize(msgtype, data).name)
    return topics, names


def _check_field(topic, msgtype, field, names, label=None):
    """Check a ``.position[0]``-style (Foxglove) field of ``topic``; return its meaning."""
    match = re.fullmatch(r'(\w+)\[(\d+)\]', field)
    assert match, f'{topic}: cannot check field {field!r}'
    name, index = match.group(1), int(match.group(2))
    if msgtype == bag.JOINT_STATE:
        assert name in ('position', 'velocity', 'effort'), field
        return f'{name} {names[topic][index]}'
    assert msgtype == bag.FLOAT64_ARRAY and name == 'data', (topic, field)
    keys = {bag.PROGRESS_VALUES_TOPIC: bag.PROGRESS_VALUE_KEYS,
            bag.CANDIDATE_VALUES_TOPIC: bag.CANDIDATE_VALUE_KEYS}[topic]
    return keys[index]


@pytest.mark.ros
def test_foxglove_layout_names_topics_of_a_tuner_bag(tuner_bag):
    layout = json.loads((LAYOUTS / 'foxglove.json').read_text())
    topics, names = _bag_topics(tuner_bag)
    paths = [p for panel in layout['configById'].values() for p in panel.get('paths', ())]
    assert len(paths) >= 10
    meanings = []
    for path in paths:
        topic, _, field = path['value'].partition('.')
        assert topic in topics, f'{topic} is not in a tuner bag ({sorted(topics)})'
        meaning = _check_field(topic, topics[topic], field, names)
        meanings.append(meaning)
        if topics[topic] == bag.FLOAT64_ARRAY:
            assert path['label'] == meaning  # The label says which value it plots.
        else:
            assert path['label'].endswith(meaning.split()[1])  # ... which joint.
    assert {'best_cost', 'mean_cost', 'effort joint1', 'velocity joint2'} <= set(meanings)

    def panels(node):
        if isinstance(node, str):
            return [node]
        return panels(node['first']) + panels(node['second'])
    assert sorted(panels(layout['layout'])) == sorted(layout['configById'])


@pytest.mark.ros
def test_foxglove_3d_panel_shows_the_robot_of_a_tuner_bag(tuner_bag):
    """The 3D panel: the URDF from /robot_description, the frames from /tf_static and /tf."""
    layout = json.loads((LAYOUTS / 'foxglove.json').read_text())
    panels = [k for k in layout['configById'] if k.startswith('3D!')]
    assert len(panels) == 1
    panel = layout['configById'][panels[0]]
    urdf = [layer for layer in panel['layers'].values() if layer['layerId'] == 'foxglove.Urdf']
    assert len(urdf) == 1 and urdf[0]['visible']
    assert urdf[0]['sourceType'] == 'topic' and urdf[0]['topic'] == '/robot_description'
    assert panel['topics']['/robot_description'] == {'visible': False}  # Drawn once.
    assert 'followTf' not in panel  # The root link differs per robot: Foxglove's default.
    topics, _ = _bag_topics(tuner_bag)
    assert topics['/robot_description'] == 'std_msgs/msg/String'
    assert topics['/tf'] == topics['/tf_static'] == 'tf2_msgs/msg/TFMessage'
    with bag.BagReader(tuner_bag) as reader:
        description = [bag.deserialize(t, d).data
                       for _, t, _, d in reader.messages(['/robot_description'])]
        frames = {tf.child_frame_id for _, t, _, d in reader.messages(['/tf', '/tf_static'])
                  for tf in bag.deserialize(t, d).transforms}
    assert len(description) == 1 and '<robot' in description[0]
    links = {link.get('name') for link in ElementTree.fromstring(description[0]).iter('link')}
    assert frames and frames <= links  # Every frame the 3D panel gets is a URDF link.


@pytest.mark.ros
def test_plotjuggler_layout_names_topics_of_a_tuner_bag(tuner_bag):
    root = ElementTree.parse(LAYOUTS / 'plotjuggler.xml').getroot()
    topics, names = _bag_topics(tuner_bag)
    curves = [c.get('name') for c in root.iter('curve')]
    assert len(curves) >= 10
    seen = set()
    for curve in curves:
        topic = max((t for t in topics if curve.startswith(t + '/')), key=len, default=None)
        assert topic is not None, f'{curve} names no topic of a tuner bag'
        rest = curve[len(topic) + 1:]
        if topics[topic] == bag.JOINT_STATE:  # PlotJuggler: <topic>/<joint name>/<field>.
            joint, _, field = rest.partition('/')
            assert joint in names[topic] and field in ('position', 'velocity', 'effort')
            seen.add(f'{field} {joint}')
        else:
            seen.add(_check_field(topic, topics[topic], rest, names))
    assert {'best_cost', 'mean_cost', 'effort joint1', 'position joint2'} <= seen


def test_setup_installs_the_layouts():
    text = (ROOT / 'setup.py').read_text()
    assert "('layouts', 'layouts/*')" in text
    assert sorted(p.name for p in LAYOUTS.iterdir()) == ['foxglove.json', 'plotjuggler.xml']
