"""
Isolation of ROS 2 domains: two graphs on different ROS_DOMAIN_IDs never see each other.

One worker graph (root namespace) runs in the session's domain A and a
two-worker graph (/w0, /w1) in another, free domain B, both at the same time.
An rclpy context per domain checks with the graph API that each sees only its
own nodes and topics for several seconds, rollouts run in both domains at once
and equal the in-process rollout, and each plant's clock stays in its domain.
Last, a second real pytest session (a tiny test in a third domain C, chosen
with MJOPD_TEST_DOMAIN_ID through a copy of test/conftest.py) runs beside them
and neither side ever sees the other.
"""

import os
import pathlib
import shutil
import subprocess
import sys
import textwrap
import time

from domains import reserve_domain
from graph_fixtures import wait_no_node_processes
import pytest

import rclpy  # noqa: I100
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from rosgraph_msgs.msg import Clock

from mjopd_ros.bench.soak import GAIN_SETS, record_differences  # noqa: I100
from mjopd_ros.bench.soak import WORKER_TOPICS
from mjopd_ros.client.worker import WorkerClient
from mjopd_ros.core.rollout import simulate
from mjopd_ros.graph.bringup import GraphBringup
from mjopd_ros.robots.models import paper_task

pytestmark = [pytest.mark.ros, pytest.mark.slow]

WATCH_SECONDS = 5.0
"""How long each side is watched for foreign nodes once it sees its own."""

NAMESPACES_B = ('/w0', '/w1')


class DomainView:
    """An rclpy context, node and executor in one ROS domain."""

    def __init__(self, domain_id, name, namespace='/'):
        self.domain_id = int(domain_id)
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=self.domain_id,
                   signal_handler_options=SignalHandlerOptions.NO)
        self.node = Node(name, namespace=namespace, context=self.context,
                         start_parameter_services=False)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.full_name = self.node.get_fully_qualified_name()
        self.clients = {}

    def client(self, namespace):
        """Return the (cached) WorkerClient of ``namespace`` in this domain."""
        if namespace not in self.clients:
            self.clients[namespace] = WorkerClient(self.node, namespace,
                                                   executor=self.executor)
        return self.clients[namespace]

    def node_names(self):
        """Return the fully qualified names of every node this domain's graph shows."""
        return {f'{ns.rstrip("/")}/{name}'
                for name, ns in self.node.get_node_names_and_namespaces()}

    def topic_names(self):
        """Return the names of every topic this domain's graph shows."""
        return {name for name, _ in self.node.get_topic_names_and_types()}

    def close(self):
        """Destroy the clients, the node and the context."""
        for client in self.clients.values():
            client.destroy()
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def spin_views(views, predicate=None, timeout=30.0, check=None):
    """
    Spin every view's executor in turn until ``predicate()`` or ``timeout``.

    ``check`` (if given) is called after every round; it raises to fail early.
    Returns the last value of ``predicate()`` (True when there is none).
    """
    deadline = time.monotonic() + timeout
    while True:
        for view in views:
            view.executor.spin_once(timeout_sec=0.005)
        if check is not None:
            check()
        if predicate is not None and predicate():
            return True
        if time.monotonic() > deadline:
            return predicate is None


def free_domain(exclude):
    """Return a domain in 1..101, not in ``exclude``, in which no node shows up for 2 s."""
    tried = []
    for _ in range(10):
        domain = reserve_domain(exclude=set(exclude) | set(tried))  # No other session's.
        tried.append(domain)
        probe = DomainView(domain, f'mjopd_isolation_probe_{os.getpid()}')
        try:
            spin_views([probe], timeout=2.0)
            others = probe.node_names() - {probe.full_name}
        finally:
            probe.close()
        if not others:
            return domain
    pytest.fail(f'no free ROS domain among {tried}')


def expected_nodes(bringup, view):
    """Return the node names that belong to one domain: its graph and its view."""
    return set(bringup.node_names) | {view.full_name}


def wait_graph_ready(bringup, view, timeout=120.0):
    """Wait, through ``view`` (the graph's own domain), until every worker is ready."""
    for namespace in bringup.namespaces:
        client = view.client(namespace)

        def ready():
            return client.services_ready() and not bringup._unconnected_topics(
                view.node, namespace)

        def alive():
            exited = bringup.poll()
            assert not exited, f'nodes exited: {exited}'
        assert spin_views([view], ready, timeout, alive), \
            f'domain {view.domain_id}: {namespace or "/"} not ready within {timeout} s'


@pytest.fixture(scope='module')
def domains(tmp_path_factory):
    """Yield {'a': (bringup, view), 'b': (bringup, view)} of two running graphs."""
    domain_a = int(os.environ['ROS_DOMAIN_ID'])
    domain_b = free_domain({domain_a})
    log_dir = tmp_path_factory.mktemp('isolation')
    logs = {key: open(log_dir / f'nodes_{key}.log', 'w') for key in 'ab'}
    env_b = dict(os.environ, ROS_DOMAIN_ID=str(domain_b))
    graphs = {'a': GraphBringup(1, stdout=logs['a'], stderr=subprocess.STDOUT),
              'b': GraphBringup(2, env=env_b, stdout=logs['b'], stderr=subprocess.STDOUT)}
    views = {}
    try:
        for bringup in graphs.values():  # Both graphs come up at the same time.
            bringup.start()
        views['a'] = DomainView(domain_a, 'mjopd_isolation_a')
        views['b'] = DomainView(domain_b, 'mjopd_isolation_b', namespace='/iso_b')
        for key in 'ab':
            wait_graph_ready(graphs[key], views[key])
        print(f'\ndomain A = {domain_a} (session), domain B = {domain_b}')
        yield {key: (graphs[key], views[key]) for key in 'ab'}
    finally:
        for view in views.values():
            view.close()
        codes = {key: bringup.stop() for key, bringup in graphs.items()}
        for handle in logs.values():
            handle.close()
    bad = {key: {name: code for name, code in graph_codes.items() if code != 0}
           for key, graph_codes in codes.items()}
    assert not any(bad.values()), f'nodes exited with non-zero status {bad}'
    assert not wait_no_node_processes(), 'node processes left running'


def foreign(view, own):
    """Return the nodes ``view`` shows that are not in ``own``."""
    return view.node_names() - own


def test_each_domain_sees_only_its_own_nodes(domains):
    (graph_a, view_a), (graph_b, view_b) = domains['a'], domains['b']
    own = {'a': expected_nodes(graph_a, view_a), 'b': expected_nodes(graph_b, view_b)}
    assert not own['a'] & own['b']
    # Discovery is asynchronous: first each side must see every one of its own nodes.
    assert spin_views([view_a, view_b], lambda: own['a'] <= view_a.node_names()
                      and own['b'] <= view_b.node_names(), 30.0), \
        (sorted(own['a'] - view_a.node_names()), sorted(own['b'] - view_b.node_names()))
    topics_a = {f'/{topic}' for topic in WORKER_TOPICS}
    topics_b = {f'{ns}/{topic}' for ns in NAMESPACES_B for topic in WORKER_TOPICS}
    assert topics_a - {'/executed_trajectory'} <= view_a.topic_names()
    assert topics_b - {f'{ns}/executed_trajectory' for ns in NAMESPACES_B} \
        <= view_b.topic_names()
    rounds = [0]

    def no_foreign():
        rounds[0] += 1
        assert not foreign(view_a, own['a']), f'domain A sees {foreign(view_a, own["a"])}'
        assert not foreign(view_b, own['b']), f'domain B sees {foreign(view_b, own["b"])}'
        assert not view_a.topic_names() & topics_b, view_a.topic_names() & topics_b
        assert not view_b.topic_names() & topics_a, view_b.topic_names() & topics_a
        assert not view_a.topic_names() & {'/iso_b/rosout'}
    spin_views([view_a, view_b], timeout=WATCH_SECONDS, check=no_foreign)
    print(f'{rounds[0]} graph checks over {WATCH_SECONDS} s: A sees {sorted(own["a"])}, '
          f'B sees {sorted(own["b"])}')


def test_concurrent_rollouts_with_separate_clocks(domains):
    (_, view_a), (_, view_b) = domains['a'], domains['b']
    task = paper_task()
    # Two rollouts first in A only, so that A's sim time runs 6 s ahead of B's.
    client_a = view_a.client('')
    for _ in range(2):
        future = client_a.rollout_async(*GAIN_SETS['zn-pd-paper'], timeout=60.0)
        assert spin_views([view_a], future.done, 70.0)
        assert future.result().ok
    clocks = {'/clock': [], '/w0/clock': [], '/w1/clock': []}
    subscriptions = []
    for view, topic in ((view_a, '/clock'), (view_b, '/w0/clock'), (view_b, '/w1/clock')):
        subscriptions.append((view, view.node.create_subscription(
            Clock, topic, lambda msg, t=topic: clocks[t].append(
                msg.clock.sec * 1_000_000_000 + msg.clock.nanosec), 1000)))
    # One clock publisher per worker, each only in its own domain.
    assert view_a.node.count_publishers('/clock') == 1
    assert view_b.node.count_publishers('/clock') == 0
    for ns in NAMESPACES_B:
        assert view_b.node.count_publishers(f'{ns}/clock') == 1
        assert view_a.node.count_publishers(f'{ns}/clock') == 0
    cases = {(view_a, ''): 'zn-pd-paper', (view_b, '/w0'): 'mj-opd-paper',
             (view_b, '/w1'): 'moderate'}
    futures = {key: key[0].client(key[1]).rollout_async(*GAIN_SETS[name], timeout=90.0)
               for key, name in cases.items()}
    try:
        assert spin_views([view_a, view_b], lambda: all(f.done() for f in futures.values()),
                          100.0), 'the concurrent rollouts did not finish'
        starts = {}
        for (view, ns), name in cases.items():
            record = futures[(view, ns)].result()
            assert not record_differences(record, simulate(task, *GAIN_SETS[name])), \
                (ns, name, record_differences(record, simulate(task, *GAIN_SETS[name])))
            starts[ns or '/'] = view.client(ns).last_start_ns
        print(f'concurrent rollouts equal simulate() bit for bit; sim start times {starts}')
        # A clock shows the end of its plant's previous rollout (at most 1 s before the
        # start) up to the end of this one: A's window lies after both of B's.
        end = task.duration * 1e9
        windows = {topic: (max(0.0, starts[ns] - 1.5e9), starts[ns] + end + 0.5e9)
                   for topic, ns in (('/clock', '/'), ('/w0/clock', '/w0'),
                                     ('/w1/clock', '/w1'))}
        assert windows['/clock'][0] > max(windows['/w0/clock'][1], windows['/w1/clock'][1])
        spin_views([view_a, view_b], timeout=1.0)
        for topic, (lower, upper) in windows.items():
            assert clocks[topic], f'no {topic} messages'
            assert all(lower <= t <= upper for t in clocks[topic]), \
                (topic, lower, upper, min(clocks[topic]), max(clocks[topic]))
        print(f'clock messages: {({t: len(v) for t, v in clocks.items()})}, each within its '
              f'own rollout')
    finally:
        for view, subscription in subscriptions:
            view.node.destroy_subscription(subscription)


CHILD_TEST = '''
"""A tiny test run as its own pytest session in its own ROS domain."""

import os
import time

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from std_msgs.msg import String


def test_child_session_sees_only_itself():
    assert os.environ['ROS_DOMAIN_ID'] == os.environ['MJOPD_TEST_DOMAIN_ID']
    context = rclpy.Context()
    rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
    node = Node('mjopd_isolation_child', namespace='/child', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    publisher = node.create_publisher(String, '/child/hello', 10)
    try:
        end = time.monotonic() + float(os.environ['CHILD_WATCH_SECONDS'])
        own = {'/child/mjopd_isolation_child', *os.environ['CHILD_DOMAIN_NODES'].split()}
        checks = 0
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.05)
            publisher.publish(String(data='hello'))
            names = {f"{ns.rstrip('/')}/{n}" for n, ns in node.get_node_names_and_namespaces()}
            assert names <= own, names
            topics = {t for t, _ in node.get_topic_names_and_types()}
            assert not {t for t in topics if t.startswith(('/w0/', '/w1/', '/iso_b'))}, topics
            assert '/joint_states' not in topics and '/clock' not in topics, topics
            checks += 1
        print(f'child: {checks} graph checks, only the nodes of its domain')
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
'''


def test_second_pytest_session_in_another_domain(domains, tmp_path):
    (graph_a, view_a), (graph_b, view_b) = domains['a'], domains['b']
    domain_c = free_domain({view_a.domain_id, view_b.domain_id})
    view_c = DomainView(domain_c, 'mjopd_isolation_c')
    session = tmp_path / 'child_session'
    session.mkdir()
    for helper in ('conftest.py', 'domains.py'):
        shutil.copy(pathlib.Path(__file__).with_name(helper), session / helper)
    (session / 'test_child.py').write_text(textwrap.dedent(CHILD_TEST))
    env = dict(os.environ, MJOPD_TEST_DOMAIN_ID=str(domain_c),
               CHILD_WATCH_SECONDS=str(WATCH_SECONDS + 3.0),
               CHILD_DOMAIN_NODES=view_c.full_name)
    env.pop('PYTEST_ADDOPTS', None)
    child_name = '/child/mjopd_isolation_child'
    own = {'a': expected_nodes(graph_a, view_a), 'b': expected_nodes(graph_b, view_b)}
    seen_in_c = []
    child = subprocess.Popen(
        [sys.executable, '-m', 'pytest', '-q', '-s', '-p', 'no:cacheprovider', 'test_child.py'],
        cwd=session, env=env, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT, text=True)
    try:
        def check():
            names_c = view_c.node_names()
            if child_name in names_c:
                seen_in_c.append(time.monotonic())
            assert not names_c & (own['a'] | own['b']), names_c
            assert not foreign(view_a, own['a']), f'domain A sees {foreign(view_a, own["a"])}'
            assert not foreign(view_b, own['b']), f'domain B sees {foreign(view_b, own["b"])}'
        spin_views([view_a, view_b, view_c], lambda: child.poll() is not None, 120.0, check)
    finally:
        if child.poll() is None:
            child.kill()
        output = child.communicate()[0]
        view_c.close()
    print(f'child session (domain {domain_c}): {output.strip().splitlines()[-1:]}')
    assert child.returncode == 0, output
    assert seen_in_c, f'the child session never showed up in its own domain {domain_c}'
    # The graphs of both domains kept running throughout.
    assert not graph_a.poll() and not graph_b.poll()
    assert all(p.poll() is None for p in graph_a.children.values())
    assert all(p.poll() is None for p in graph_b.children.values())
