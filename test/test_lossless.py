"""
Lossless recording (issue 10): the tuner in its own process records every sample under load.

The ``tuner`` node runs as its own process against ``mjopd sim`` (1 and 2
workers) with ``record: all`` while two CPU-burning processes compete for the
machine. Every writer keeps a whole rollout for a reliable reader, so the
capture never misses a sample: no rollout is run again for incomplete streams
(``stream_retries`` 0 in the bag status) and the bag holds every sample of
every rollout, counted from the bag.
"""

import collections
import signal
import subprocess
import sys

from mjopd_ros.bag import read_run
from mjopd_ros.bag.reader import BagReader
from mjopd_ros.graph.bringup import child_environment
from mjopd_ros.interface import names
from mjopd_ros.tuner.streams import header_stamp_ns
import pytest
from tuner_fixtures import logged_process, tuner_command

pytestmark = [pytest.mark.ros, pytest.mark.slow]

SETTINGS = {'population': 8, 'generations': 5, 'task.duration': 0.5, 'record': 'all',
            'compare': False}
"""Per run at least 60 recorded rollouts of 501 samples (the reference, then 8 + 4 x 7
per joint)."""

BURN = 'while True:\n    pass\n'
"""The program of a CPU-burning process."""

PER_STEP = ('joint_states', 'desired_joint_states', 'joint_commands')


def rss_kib(pid):
    """Return the resident set size (KiB) of the process ``pid`` (0 if it is gone)."""
    try:
        with open(f'/proc/{pid}/status') as handle:
            for line in handle:
                if line.startswith('VmRSS:'):
                    return int(line.split()[1])
    except OSError:
        pass
    return 0


def node_rss(sim_pid):
    """Return {node command tail: RSS KiB} of the node processes under ``sim_pid``."""
    out = subprocess.run(['ps', '-ww', '-o', 'pid=,args=', '--ppid', str(sim_pid)],
                         capture_output=True, text=True).stdout
    found = {}
    for line in out.splitlines():
        pid, _, args = line.strip().partition(' ')
        if 'mjopd_ros.nodes.' in args:
            node = args.split('mjopd_ros.nodes.')[1].split()[0]
            ns = [a for a in args.split() if a.startswith('__ns:=')]
            found[f'{ns[0][6:] if ns else "/"} {node}'] = rss_kib(int(pid))
    return found


def count_samples(bag_path):
    """Return (rollout entries, {label: {stream: samples found}}) counted from the bag."""
    run = read_run(bag_path)
    stamps = collections.defaultdict(set)  # topic -> header stamps
    with BagReader(bag_path) as reader:
        for topic, _, _, data in reader.messages():
            if names.split_stream_topic(topic) is not None:
                stamps[topic].add(header_stamp_ns(data))
    dt_ns = int(round(run.task.trajectory.dt * names.NS_PER_S))
    counts = {}
    for entry in run.rollouts:
        ns, start, samples = entry['namespace'], entry['start_ns'], entry['samples']
        expected = set(range(start, start + samples * dt_ns, dt_ns))
        found = {name: len(expected & stamps[names.stream_topic(ns, name)])
                 for name in PER_STEP}
        for name in ('planned_trajectory', 'executed_trajectory'):
            found[name] = int(start in stamps[names.stream_topic(ns, name)])
        found['expected'] = samples
        counts[entry['label']] = found
    return run, counts


@pytest.mark.parametrize('workers', [1, 2])
def test_tuner_process_records_every_sample_under_load(workers, tmp_path, record_property):
    sim_log = open(tmp_path / 'sim.log', 'w')
    sim = subprocess.Popen([sys.executable, '-m', 'mjopd_ros.cli', 'sim', '--workers',
                            str(workers)], env=child_environment(), stdout=subprocess.PIPE,
                           stderr=sim_log, text=True)
    burners = []
    try:
        ready = sim.stdout.readline()
        assert ready.startswith(f'ready: {workers} worker'), ready
        burners = [subprocess.Popen([sys.executable, '-c', BURN]) for _ in range(2)]
        namespaces = ['/'] if workers == 1 else ['/w0', '/w1']
        bag = tmp_path / 'bag'
        values = dict(SETTINGS, bag=str(bag),
                      workers='[' + ', '.join(f"'{ns}'" for ns in namespaces) + ']')
        with logged_process(tuner_command(values), tmp_path / 'tuner.log') as tuner:
            rss_before = node_rss(sim.pid)
            assert tuner.wait(900) == 0, (tmp_path / 'tuner.log').read_text()[-3000:]
            rss_after = node_rss(sim.pid)
            rss_after['tuner'] = 0
        log = (tmp_path / 'tuner.log').read_text()
        assert 'streams incomplete' not in log, log[-3000:]
    finally:
        for burner in burners:
            burner.kill()
            burner.wait()
        sim.send_signal(signal.SIGINT)
        try:
            sim.wait(60)
        except subprocess.TimeoutExpired:
            sim.kill()
            sim.wait()
        sim.stdout.close()
        sim_log.close()
    run, counts = count_samples(bag)
    assert run.status['state'] == 'completed', run.status
    assert run.status['stats']['stream_retries'] == 0, run.status['stats']
    assert len(counts) >= 60, sorted(counts)
    for label, found in counts.items():
        samples = found.pop('expected')
        assert found == {'joint_states': samples, 'desired_joint_states': samples,
                         'joint_commands': samples, 'planned_trajectory': 1,
                         'executed_trajectory': 1}, (label, found)
    assert all(entry['executed'] == 'match' for entry in run.rollouts)
    record_property('rollouts', len(counts))
    record_property('rss_kib_idle', rss_before)
    record_property('rss_kib_after', rss_after)
    print(f'{workers} worker(s): {len(counts)} rollouts; node RSS KiB at start '
          f'{rss_before}, at the end {rss_after}')
