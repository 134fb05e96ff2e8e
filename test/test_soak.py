"""
Soak test: 300 consecutive rollouts on one worker graph (``mjopd bench soak``).

The worker is composed (its three nodes in one process, the default of
``mjopd sim``). After the first 20 rollouts the worker process's resident
memory grows by no more than 10 % up to rollout 300; the publishers,
subscribers, services and clients of every node (ROS graph API), the worker
topics' counts, the node processes and the client side's entities stay the
same; every record is bit-identical to the first record of its gain set and to
the in-process rollout; and no node process is left once the graph is stopped.

The task is the default 2 s one. One process per node (``--no-compose``) took
about 0.6 s per rollout of a 1 s task on an idle 2-core machine (187 s for the
300), a composed worker about a tenth of that. Run with ``pytest -s`` to see the
figures.
"""

import subprocess

from graph_fixtures import wait_no_node_processes
import pytest

from mjopd_ros.bench.soak import failures, format_figures, GAIN_SETS  # noqa: I100
from mjopd_ros.bench.soak import MAX_RSS_GROWTH_PCT, soak

pytestmark = [pytest.mark.ros, pytest.mark.slow]

ROLLOUTS = 300
BASELINE = 20
DURATION = None
"""The graph's own task (2 s)."""


@pytest.fixture(scope='module')
def result(tmp_path_factory):
    """Run the soak once for the module; return its figures."""
    log = tmp_path_factory.mktemp('soak') / 'nodes.log'
    with open(log, 'w') as output:
        figures = soak(ROLLOUTS, DURATION, baseline=BASELINE, compose=True, stdout=output,
                       stderr=subprocess.STDOUT, progress=print)
    figures['log'] = log
    print(f'\n{format_figures(figures)}')
    return figures


def test_every_rollout_completed(result):
    assert result['completed'] == ROLLOUTS, result['errors']
    assert not result['errors']
    assert result['baseline'] == BASELINE


def test_resident_memory_growth_after_the_first_20(result):
    assert list(result['rss']) == ['/worker'], result['rss']
    for name, rss in result['rss'].items():
        assert rss['baseline_kib'] and rss['end_kib'], (name, rss)
        assert rss['growth_pct'] <= MAX_RSS_GROWTH_PCT, (name, rss)


def test_entity_counts_unchanged(result):
    before, after = result['baseline_figures'], result['end_figures']
    for name, entities in after['entities'].items():
        assert None not in entities.values(), (name, entities)
        assert entities == before['entities'][name], name
    assert after['topics'] == before['topics']
    assert after['nodes_in_graph'] == before['nodes_in_graph']
    assert after['client'] == before['client']
    assert after['client']['timers'] == 0 and after['client']['pending_rollouts'] == 0
    assert before['node_processes'] == after['node_processes'] == 1  # the composed worker
    assert before['alive_children'] == after['alive_children'] == 1
    assert len(after['entities']) == 3  # the plant, pd_controller and trajectory_publisher


def test_identical_records(result):
    assert not result['mismatches'], result['mismatches'][:3]
    for name, entry in result['gain_sets'].items():
        assert entry['rollouts'] == ROLLOUTS // len(GAIN_SETS), name
        assert entry['identical'] and entry['matches_inprocess'], name


def test_no_node_process_left(result):
    assert result['processes_left'] == 0
    assert all(code == 0 for code in result['exit_codes'].values()), result['exit_codes']
    assert not wait_no_node_processes()
    assert not failures(result)
