"""
Integration tests of the node graph.

Rollouts through plant, pd_controller and trajectory_publisher processes match
the in-process core rollout to the bit.

One two-worker graph (/w0, /w1) serves the whole module.
"""

import math

from graph_fixtures import graph, ros_node  # noqa: F401
import numpy as np
import pytest

from rclpy.parameter import Parameter  # noqa: I100
from rclpy.parameter_client import AsyncParameterClient
from sensor_msgs.msg import JointState

from mjopd_ros.core import gains  # noqa: I100
from mjopd_ros.core.rollout import simulate
from mjopd_ros.interface.names import BURST_DEPTH, format_ns, stamp_ns
from mjopd_ros.interface.qos import reliable
from mjopd_ros.robots.models import paper_task

pytestmark = [pytest.mark.ros, pytest.mark.slow]

GRAPH_WORKERS = 2
TOLERANCE = 1e-9
DT_NS = 1_000_000


def random_stable_gains(seed=20240611):
    """Return a random (kp, kd) pair whose in-process rollout completes."""
    rng = np.random.default_rng(seed)
    while True:
        kp = (float(rng.uniform(1000, 9000)), float(rng.uniform(50, 1500)))
        kd = (float(rng.uniform(100, 900)), float(rng.uniform(5, 400)))
        if simulate(paper_task(), kp, kd).ok:
            return kp, kd


GAIN_CASES = {
    'zn-pd-paper': gains.preset('zn-pd-paper'),
    'mj-opd-paper': gains.preset('mj-opd-paper'),
    'random-stable': random_stable_gains(),
}


class StateRecorder:
    """Collects joint_states of one worker by stamp (the last copy of a re-sent state)."""

    def __init__(self, ros, namespace):
        self.ros = ros
        self.states = {}
        self.subscription = ros.node.create_subscription(
            # As deep as the writer (a whole rollout): this slow reader may lag that much.
            JointState, f'{namespace}/joint_states', self.callback, reliable(BURST_DEPTH))
        assert ros.spin_until(lambda: self.subscription.get_publisher_count() >= 1, 30)

    def callback(self, msg):
        self.states[stamp_ns(msg.header.stamp)] = (
            tuple(msg.position), tuple(msg.velocity), tuple(msg.effort))

    def arrays(self, start_ns, samples):
        """Return q, qd, effort arrays of the samples stamped start_ns + k dt."""
        # The rollout can end before this (slower) subscriber has taken every sample.
        stamps = [start_ns + k * DT_NS for k in range(samples)]
        assert self.ros.spin_until(lambda: all(s in self.states for s in stamps), 30), \
            f'missing {sum(s not in self.states for s in stamps)} of {samples} joint_states'
        rows = [self.states[start_ns + k * DT_NS] for k in range(samples)]
        return (np.array([r[0] for r in rows]), np.array([r[1] for r in rows]),
                np.array([r[2] for r in rows]))


@pytest.fixture(scope='module')
def recorders(graph, ros_node):  # noqa: F811
    """Yield {namespace: StateRecorder} for /w0 and /w1."""
    yield {ns: StateRecorder(ros_node, ns) for ns in graph.namespaces}


def max_diff(a, b):
    return float(np.max(np.abs(np.asarray(a) - np.asarray(b))))


def assert_matches(record, reference, label):
    """Assert a graph record equals the in-process reference within TOLERANCE."""
    assert record.status == reference.status, (label, record.status, record.reason)
    assert record.q.shape == reference.q.shape, label
    diffs = {name: max_diff(getattr(record, name), getattr(reference, name))
             for name in ('q', 'qd', 'tau', 'q_des', 'qd_des')}
    print(f'{label}: max abs diff {diffs}')
    assert max(diffs.values()) <= TOLERANCE, (label, diffs)
    return diffs


def assert_states_match(recorder, start_ns, reference, label):
    """Assert the joint_states messages of a rollout equal the reference samples."""
    samples = reference.q.shape[0]
    q, qd, effort = recorder.arrays(start_ns, samples)
    applied = np.vstack([np.zeros((1, 2)), reference.tau[:-1]])
    diffs = {'q': max_diff(q, reference.q), 'qd': max_diff(qd, reference.qd),
             'effort': max_diff(effort, applied)}
    print(f'{label} joint_states: max abs diff {diffs}')
    assert max(diffs.values()) <= TOLERANCE, (label, diffs)


@pytest.mark.parametrize('case', sorted(GAIN_CASES))
def test_rollout_matches_core(ros_node, recorders, case):  # noqa: F811
    kp, kd = GAIN_CASES[case]
    reference = simulate(paper_task(), kp, kd)
    client = ros_node.client('/w0')
    record = ros_node.wait(client.rollout_async(kp, kd, timeout=60.0), 70.0)
    assert record.ok
    assert record.q.shape == (2001, 2)
    assert_matches(record, reference, case)
    assert_states_match(recorders['/w0'], client.last_start_ns, reference, case)


def _set(ros, client, parameters):
    return ros.wait(client.set_parameters(parameters), 30.0).results


def _get_gains(ros, client):
    names = ['gains.joint1.p', 'gains.joint2.p', 'gains.joint1.d', 'gains.joint2.d']
    values = ros.wait(client.get_parameters(names), 30.0).values
    return [Parameter.from_parameter_msg(params_msg(n, v)).value for n, v in zip(names, values)]


def params_msg(name, value):
    from rcl_interfaces.msg import Parameter as ParameterMsg
    return ParameterMsg(name=name, value=value)


def test_integer_and_double_gains_change_the_next_rollout(ros_node, recorders):  # noqa: F811
    controller = AsyncParameterClient(ros_node.node, '/w0/pd_controller')
    assert ros_node.spin_until(controller.services_are_ready, 30)
    results = _set(ros_node, controller, [
        Parameter('gains.joint1.p', Parameter.Type.INTEGER, 5000),
        Parameter('gains.joint2.p', Parameter.Type.DOUBLE, 900.5),
        Parameter('gains.joint1.d', Parameter.Type.INTEGER, 700),
        Parameter('gains.joint2.d', Parameter.Type.DOUBLE, 120.25)])
    assert all(r.successful for r in results), [r.reason for r in results]
    assert _get_gains(ros_node, controller) == [5000, 900.5, 700, 120.25]
    client = ros_node.client('/w0')
    record = ros_node.wait(client.rollout_async(timeout=60.0), 70.0)  # gains as set above
    reference = simulate(paper_task(), (5000.0, 900.5), (700.0, 120.25))
    assert_matches(record, reference, 'integer/double gains')
    assert_states_match(recorders['/w0'], client.last_start_ns, reference, 'int/double')


BAD_GAINS = [
    ('negative', Parameter.Type.DOUBLE, -1.0),
    ('nan', Parameter.Type.DOUBLE, math.nan),
    ('inf', Parameter.Type.DOUBLE, math.inf),
    ('negative integer', Parameter.Type.INTEGER, -3),
    ('string', Parameter.Type.STRING, '5000'),
    ('array', Parameter.Type.DOUBLE_ARRAY, [1.0, 2.0]),
    ('bool', Parameter.Type.BOOL, True),
]


def test_rejected_gains_leave_the_gains_in_use(ros_node):  # noqa: F811
    controller = AsyncParameterClient(ros_node.node, '/w0/pd_controller')
    assert ros_node.spin_until(controller.services_are_ready, 30)
    kp, kd = gains.preset('mj-opd-paper')
    client = ros_node.client('/w0')
    ros_node.wait(client.set_gains_async(kp, kd), 30.0)
    before = _get_gains(ros_node, controller)
    for label, kind, value in BAD_GAINS:
        for name in ('gains.joint1.p', 'gains.joint2.d'):
            (result,) = _set(ros_node, controller, [Parameter(name, kind, value)])
            assert not result.successful, (label, name)
            assert result.reason, (label, name)
            assert name in result.reason, (label, result.reason)
    assert _get_gains(ros_node, controller) == before
    record = ros_node.wait(client.rollout_async(timeout=60.0), 70.0)
    assert_matches(record, simulate(paper_task(), kp, kd), 'after rejections')


def test_two_workers_at_once_match_their_own_reference(ros_node, recorders):  # noqa: F811
    cases = {'/w0': GAIN_CASES['random-stable'], '/w1': GAIN_CASES['zn-pd-paper']}
    futures = {ns: ros_node.client(ns).rollout_async(*cases[ns], timeout=90.0)
               for ns in cases}
    for ns, future in futures.items():
        record = ros_node.wait(future, 100.0)
        reference = simulate(paper_task(), *cases[ns])
        assert_matches(record, reference, ns)
        assert_states_match(recorders[ns], ros_node.client(ns).last_start_ns, reference, ns)


def test_back_to_back_and_reset_mid_rollout(ros_node, recorders):  # noqa: F811
    client = ros_node.client('/w0')
    recorder = recorders['/w0']
    starts = []
    for case in ('zn-pd-paper', 'mj-opd-paper', 'random-stable'):
        record = ros_node.wait(client.rollout_async(*GAIN_CASES[case]), 70.0)
        assert_matches(record, simulate(paper_task(), *GAIN_CASES[case]), f'back-to-back {case}')
        starts.append(client.last_start_ns)
    assert starts == sorted(starts) and len(set(starts)) == 3

    # Abort a rollout with plant/reset 30 ms to 2 s after its start is answered: a partial,
    # failed record. A 20 s task (20001 steps, the most) so that the reset lands mid-way however
    # fast the lock-step loop runs. A reset that reaches the plant before the plan does
    # aborts nothing (the rollout then runs to the end), one that comes with the first
    # sample aborts an empty record: try again later in the rollout, at most 5 times.
    kp, kd = GAIN_CASES['zn-pd-paper']
    ros_node.wait(client.set_task_parameters_async(duration=20.0), 30.0)
    try:
        for delay in (0.03, 0.1, 0.3, 1.0, 2.0):
            previous = client.last_start_ns
            future = client.rollout_async(kp, kd, timeout=60.0)
            assert ros_node.spin_until(lambda: client.last_start_ns != previous, 60)
            ros_node.spin_until(lambda: False, delay)  # Some steps in, however fast.
            reset = ros_node.wait(client.reset_async(), 30.0)
            assert reset.success, reset.message
            aborted = ros_node.wait(future, 60.0)
            ours = (f'aborted the running rollout started at '
                    f't={format_ns(client.last_start_ns)} s')
            if 'aborted' in reset.message and ours not in reset.message:
                # A start re-sent after REQUEST_RETRY_PERIOD without an answer (a stalled
                # machine) can start a second rollout after ours: not what this checks.
                print(f'the reset aborted another rollout than ours: {reset.message}')
                continue
            if ours in reset.message and aborted.q.shape[0] > 0:
                break
        else:
            pytest.fail('no reset landed in the middle of a rollout in 5 tries')
    finally:
        ros_node.wait(client.set_task_parameters_async(duration=2.0), 30.0)
    assert aborted.status == 'failed' and 'aborted' in aborted.reason
    partial = aborted.q.shape[0]
    assert 1 <= partial < 20001
    reference = simulate(paper_task(duration=20.0), kp, kd)
    assert max_diff(aborted.q, reference.q[:partial]) <= TOLERANCE
    assert max_diff(aborted.tau, reference.tau[:partial]) <= TOLERANCE

    # The rollout right after the reset is clean: nothing of the aborted one leaks in.
    kp2, kd2 = GAIN_CASES['mj-opd-paper']
    record = ros_node.wait(client.rollout_async(kp2, kd2, timeout=60.0), 70.0)
    reference2 = simulate(paper_task(), kp2, kd2)
    assert_matches(record, reference2, 'after reset')
    assert_states_match(recorder, client.last_start_ns, reference2, 'after reset')


def test_start_refused_while_running(ros_node):  # noqa: F811
    client = ros_node.client('/w1')
    # A 10 s task so the second start surely comes while the first rollout runs.
    ros_node.wait(client.set_task_parameters_async(duration=10.0), 30.0)
    try:
        future = client.rollout_async(*GAIN_CASES['zn-pd-paper'], timeout=60.0)
        previous = client.last_start_ns
        assert ros_node.spin_until(lambda: client.last_start_ns not in (None, previous), 30)
        answer = ros_node.wait(client.start_async(), 30.0)
        assert not answer.success and 'running' in answer.message
        assert ros_node.wait(future, 60.0).ok
    finally:
        ros_node.wait(client.set_task_parameters_async(duration=2.0), 30.0)


def test_task_parameters_change_the_plan(ros_node):  # noqa: F811
    client = ros_node.client('/w1')
    task = paper_task(start=(0.1, -0.2), goal=(0.5, 0.3), duration=1.0)
    ros_node.wait(client.set_task_parameters_async(start=task.start, goal=task.goal,
                                                   duration=task.duration), 30.0)
    try:
        kp, kd = GAIN_CASES['mj-opd-paper']
        record = ros_node.wait(client.rollout_async(kp, kd, timeout=60.0), 70.0)
        assert record.q.shape == (1001, 2)
        assert_matches(record, simulate(task, kp, kd), 'custom task')
        bad = ros_node.wait(client.publisher_parameters.set_parameters(
            [Parameter('duration', Parameter.Type.DOUBLE, 0.0)]), 30.0).results[0]
        assert bad.successful  # Typed right; the plan is checked at start:
        answer = ros_node.wait(client.start_async(), 30.0)
        assert not answer.success and 'invalid plan' in answer.message
    finally:
        default = paper_task()
        ros_node.wait(client.set_task_parameters_async(start=default.start, goal=default.goal,
                                                       duration=default.duration), 30.0)


def test_clock_topics_are_per_worker(graph, ros_node):  # noqa: F811
    node = ros_node.node
    for ns in graph.namespaces:
        publishers = {f'{i.node_namespace}/{i.node_name}'.replace('//', '/')
                      for i in node.get_publishers_info_by_topic(f'{ns}/clock')}
        subscribers = {f'{i.node_namespace}/{i.node_name}'.replace('//', '/')
                       for i in node.get_subscriptions_info_by_topic(f'{ns}/clock')}
        assert publishers == {f'{ns}/plant'}
        assert subscribers == {f'{ns}/pd_controller', f'{ns}/trajectory_publisher'}
    assert not node.get_publishers_info_by_topic('/clock')
    assert not node.get_subscriptions_info_by_topic('/clock')
