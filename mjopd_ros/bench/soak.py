"""
Soak test of one worker graph (``mjopd bench soak``).

It brings up one worker graph (:class:`~mjopd_ros.graph.bringup.GraphBringup`) and
runs N lock-step rollouts through it, alternating a few fixed gain sets
(:data:`GAIN_SETS`). At a baseline (after rollout 20) and at the end it takes
the resident memory (VmRSS), threads and open file descriptors of every node
process, the publishers, subscribers, services and clients of every node as
the ROS graph API reports them, the publisher and subscriber counts of every
worker topic, the number of node processes, and the entities the client
(tuner) side holds. Every record is compared bit for bit with the first record
of its gain set and with the in-process :func:`mjopd_ros.core.rollout.simulate`.
After the graph is stopped it counts the node processes left.
"""

import os
import subprocess
import sys
import time

from mjopd_ros.cli.args import add_compose_argument, ArgumentParser
from mjopd_ros.cli.args import integer, number
from mjopd_ros.cli.args import parse_args
from mjopd_ros.core.gains import preset
from mjopd_ros.graph.bringup import GraphBringup
from mjopd_ros.graph.bringup import node_processes
from mjopd_ros.interface.names import WORKER_TOPICS

GAIN_SETS = {
    'zn-pd-paper': preset('zn-pd-paper'),
    'mj-opd-paper': preset('mj-opd-paper'),
    'moderate': ((5000.0, 900.5), (700.0, 120.25)),
}
"""(kp, kd) of the gain sets the soak alternates (the two paper presets and one more)."""

RECORD_FIELDS = ('t', 'q', 'qd', 'tau', 'q_des', 'qd_des', 'qdd_des', 'jerk_des')
"""The RolloutRecord arrays compared bit for bit."""

MAX_RSS_GROWTH_PCT = 10.0
"""The allowed growth of a node's resident memory from the baseline to the end."""


TRACE_EVERY = 50
"""The node RSS is also sampled after every TRACE_EVERY-th rollout (``rss_trace``)."""


# -- process figures -------------------------------------------------------------------------

def _status_fields(pid):
    fields = {}
    with open(f'/proc/{pid}/status') as handle:
        for line in handle:
            key, _, value = line.partition(':')
            fields[key] = value.strip()
    return fields


def process_figures(pid):
    """
    Return resident memory, threads and open file descriptors of a process.

    Returns
    -------
    dict
        ``rss_kib`` (psutil's RSS if psutil is installed, else VmRSS of
        /proc/<pid>/status), ``threads`` and ``fds``; None if the process is gone.

    """
    try:
        fields = _status_fields(pid)
        rss_kib = int(fields['VmRSS'].split()[0])
        threads = int(fields['Threads'])
        fds = len(os.listdir(f'/proc/{pid}/fd'))
    except (OSError, KeyError, ValueError):
        return None
    try:
        import psutil
        rss_kib = psutil.Process(pid).memory_info().rss // 1024
    except ImportError:
        pass
    except Exception:  # noqa: B902 - psutil.NoSuchProcess and friends: keep /proc's figure
        pass
    return {'rss_kib': rss_kib, 'threads': threads, 'fds': fds}


# -- graph figures ---------------------------------------------------------------------------

def _split_name(full_name):
    namespace, _, name = full_name.rpartition('/')
    return name, namespace or '/'


def node_entities(node, full_name):
    """
    Return the entity counts of one node as the ROS graph API reports them.

    Returns
    -------
    dict
        ``publishers``, ``subscribers``, ``services`` and ``clients``
        (None each when the node is not in the graph).

    """
    name, namespace = _split_name(full_name)
    queries = {'publishers': node.get_publisher_names_and_types_by_node,
               'subscribers': node.get_subscriber_names_and_types_by_node,
               'services': node.get_service_names_and_types_by_node,
               'clients': node.get_client_names_and_types_by_node}
    counts = {}
    for kind, query in queries.items():
        try:
            counts[kind] = len(query(name, namespace))
        except Exception:  # noqa: B902 - NodeNameNonExistentError: not (or no longer) seen
            counts[kind] = None
    return counts


def topic_counts(node, namespace=''):
    """Return {topic: (publishers, subscribers)} of the worker topics from the graph API."""
    return {f'{namespace}/{topic}': (node.count_publishers(f'{namespace}/{topic}'),
                                     node.count_subscribers(f'{namespace}/{topic}'))
            for topic in WORKER_TOPICS}


def client_entities(node, client):
    """Return the entities the client side (node and WorkerClient) holds."""
    return {
        'publishers': len(list(node.publishers)),
        'subscriptions': len(list(node.subscriptions)),
        'clients': len(list(node.clients)),
        'services': len(list(node.services)),
        'timers': len(list(node.timers)),
        'guards': len(list(node.guards)),
        'pending_rollouts': len(client._waiting),
        'kept_records': len(client._executed) + len(client._terminal)
        + len(client.rollout_info),
    }


# -- record comparison -----------------------------------------------------------------------

def record_differences(record, reference):
    """
    Return what differs between two RolloutRecords ([] when bit-identical).

    The arrays of :data:`RECORD_FIELDS` are compared byte for byte (dtype,
    shape and bits), then status, reason and n_planned.
    """
    import numpy as np
    differences = []
    for name in RECORD_FIELDS:
        a, b = np.asarray(getattr(record, name)), np.asarray(getattr(reference, name))
        if a.dtype != b.dtype or a.shape != b.shape:
            differences.append(f'{name}: {a.dtype}{a.shape} against {b.dtype}{b.shape}')
        elif a.tobytes() != b.tobytes():
            with np.errstate(invalid='ignore'):
                worst = float(np.nanmax(np.abs(a - b))) if a.size else 0.0
            differences.append(f'{name}: max abs diff {worst:.3g}')
    for name in ('status', 'reason', 'n_planned', 'dt'):
        if getattr(record, name) != getattr(reference, name):
            differences.append(f'{name}: {getattr(record, name)!r} against '
                               f'{getattr(reference, name)!r}')
    return differences


# -- the soak --------------------------------------------------------------------------------

def _rss_of(bringup):
    return {name: (process_figures(process.pid) or {}).get('rss_kib')
            for name, process in bringup.children.items()}


def _snapshot(bringup, node, client):
    """
    Return the figures of the graph and the client at one moment.

    Keys: ``processes`` ({node: :func:`process_figures`}), ``entities``
    ({node: :func:`node_entities`}), ``topics`` (:func:`topic_counts`),
    ``nodes_in_graph`` (every node name the graph shows), ``node_processes``
    (node processes descended from this one), ``alive_children``, ``client``
    (:func:`client_entities`) and ``client_rss_kib``.
    """
    processes = {}
    for name, process in bringup.children.items():
        figures = process_figures(process.pid) if process.poll() is None else None
        processes[name] = figures
    return {
        'processes': processes,
        'entities': {name: node_entities(node, name) for name in bringup.node_names},
        'topics': topic_counts(node),
        'nodes_in_graph': sorted(
            f'{ns.rstrip("/")}/{n}' for n, ns in node.get_node_names_and_namespaces()),
        'node_processes': len(node_processes()),
        'alive_children': sum(p.poll() is None for p in bringup.children.values()),
        'client': client_entities(node, client),
        'client_rss_kib': (process_figures(os.getpid()) or {}).get('rss_kib'),
    }


def soak(rollouts=300, duration=None, *, baseline=20, gain_sets=None, timeout=60.0,
         compose=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, progress=None):
    """
    Run the soak and return its figures.

    Parameters
    ----------
    rollouts : int
        Rollouts through the graph.
    duration : float, optional
        Task duration in seconds (default: the graph's own, 2 s).
    baseline : int
        The rollout after which the baseline figures are taken (capped at ``rollouts``).
    gain_sets : dict, optional
        {name: (kp, kd)} alternated in order (default :data:`GAIN_SETS`).
    timeout : float
        Wall seconds per rollout.
    compose : bool
        One process for the worker's three nodes (the default of ``mjopd sim``), or one
        process per node.
    stdout, stderr : optional
        Where the node processes' output goes.
    progress : callable, optional
        Called with a line of text every 50 rollouts.

    Returns
    -------
    dict
        ``rollouts``, ``duration``, ``baseline``, ``compose``, ``wall_s``, ``rollouts_per_s``,
        ``baseline_figures`` and ``end_figures`` (see :func:`_snapshot`),
        ``rss`` ({node process: {baseline_kib, end_kib, growth_pct}}), ``gain_sets``
        ({name: {kp, kd, rollouts, identical, matches_inprocess}}),
        ``rss_trace`` ([(rollout, {node: kib})] at the baseline, every
        :data:`TRACE_EVERY` rollouts and the end), ``mismatches`` ([(rollout,
        gain set, what)]), ``errors`` ([(rollout, gain set, error)]),
        ``exit_codes`` and ``processes_left`` (after the stop).

    """
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    from mjopd_ros.core.rollout import simulate
    from mjopd_ros.robots.models import paper_task
    from mjopd_ros.ros.runner import rclpy_init

    gain_sets = dict(GAIN_SETS if gain_sets is None else gain_sets)
    baseline = max(1, min(int(baseline), int(rollouts)))
    task = paper_task() if duration is None else paper_task(duration=float(duration))
    references = {name: simulate(task, *gain_sets[name]) for name in gain_sets}
    result = {'rollouts': int(rollouts), 'duration': task.duration, 'baseline': baseline,
              'compose': bool(compose),
              'gain_sets': {name: {'kp': list(kp), 'kd': list(kd), 'rollouts': 0,
                                   'identical': True, 'matches_inprocess': True}
                            for name, (kp, kd) in gain_sets.items()},
              'mismatches': [], 'errors': [], 'completed': 0, 'rss_trace': []}
    bringup = GraphBringup(1, stdout=stdout, stderr=stderr, compose=compose)
    context = rclpy.Context()
    try:
        with rclpy_init(context=context, signal_handler_options=SignalHandlerOptions.NO):
            _soak_on_graph(bringup, context, result, gain_sets, references, task,
                           timeout=timeout, set_duration=duration is not None,
                           progress=progress)
    finally:
        result['exit_codes'] = bringup.stop()
        result['processes_left'] = _processes_left(10.0)
    result['rollouts_per_s'] = result['completed'] / result['wall_s'] if result['wall_s'] \
        else 0.0
    result['rss'] = _rss_growth(result, bringup)
    return result


def _soak_on_graph(bringup, context, result, gain_sets, references, task, *, timeout,
                   set_duration, progress):
    """Start the graph and a client in ``context``, run the rollouts, destroy the client."""
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node

    from mjopd_ros.client.worker import WorkerClient

    node = executor = client = None
    try:
        bringup.start()
        bringup.wait_ready(120.0)
        node = Node(f'mjopd_soak_{os.getpid()}', context=context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        client = WorkerClient(node, '', executor=executor)
        if not client.wait_for_services(60.0):
            raise RuntimeError('the worker services did not answer')
        if set_duration:
            client.set_task_parameters(duration=task.duration)
        result['start_figures'] = _snapshot(bringup, node, client)
        begin = time.perf_counter()
        _rollouts(bringup, node, client, result, gain_sets, references, timeout=timeout,
                  begin=begin, progress=progress)
        result['wall_s'] = time.perf_counter() - begin
        result['end_figures'] = _snapshot(bringup, node, client)
    finally:
        if client is not None:
            client.destroy()
        if executor is not None:
            executor.shutdown()
        if node is not None:
            node.destroy_node()


def _rollouts(bringup, node, client, result, gain_sets, references, *, timeout, begin,
              progress):
    """Run the rollouts, alternating the gain sets; take the baseline and the RSS trace."""
    names = list(gain_sets)
    rollouts, baseline = result['rollouts'], result['baseline']
    firsts = {}
    for index in range(rollouts):
        name = names[index % len(names)]
        try:
            record = client.rollout(*gain_sets[name], timeout=timeout)
        except Exception as error:  # noqa: B902 - counted, the soak goes on
            result['errors'].append((index + 1, name, f'{error} (last rollout_status '
                                                      f'{client.last_status!r})'))
            record = None
        if record is not None:
            result['completed'] += 1
            first = firsts.setdefault(name, record)
            _compare_record(result, index + 1, name, record, first, references[name])
        if index + 1 == baseline:
            result['baseline_figures'] = _snapshot(bringup, node, client)
        if index + 1 >= baseline and ((index + 1) % TRACE_EVERY == 0
                                      or index + 1 in (baseline, rollouts)):
            result['rss_trace'].append((index + 1, _rss_of(bringup)))
        if progress is not None and (index + 1) % 50 == 0:
            elapsed = time.perf_counter() - begin
            progress(f'{index + 1}/{rollouts} rollouts, {elapsed:.0f} s')


def _compare_record(result, number, name, record, first, reference):
    """Count rollout ``number`` of gain set ``name``; note where it differs from the others."""
    entry = result['gain_sets'][name]
    entry['rollouts'] += 1
    for what, other, key in (('first', first, 'identical'),
                             ('in-process', reference, 'matches_inprocess')):
        differences = record_differences(record, other)
        if differences:
            entry[key] = False
            result['mismatches'].append(
                (number, name, f'against the {what} record: {"; ".join(differences)}'))


def _processes_left(timeout):
    """Return how many node processes are left once ``timeout`` seconds passed (or none)."""
    left = node_processes()
    deadline = time.monotonic() + timeout
    while left and time.monotonic() < deadline:
        time.sleep(0.1)
        left = node_processes()
    return len(left)


def _rss_growth(result, bringup):
    """Return {node process: {baseline_kib, end_kib, growth_pct}} of a soak's figures."""
    growth = {}
    for name in bringup.children:
        before = (result['baseline_figures']['processes'].get(name) or {}).get('rss_kib')
        after = (result['end_figures']['processes'].get(name) or {}).get('rss_kib')
        pct = 100.0 * (after - before) / before if before and after else None
        growth[name] = {'baseline_kib': before, 'end_kib': after, 'growth_pct': pct}
    return growth


def failures(result, max_growth_pct=MAX_RSS_GROWTH_PCT):
    """Return the soak criteria ``result`` fails ([] when it passes)."""
    found = []
    if result['completed'] != result['rollouts']:
        found.append(f'{result["rollouts"] - result["completed"]} rollouts failed: '
                     f'{result["errors"][:3]}')
    for name, rss in result['rss'].items():
        if rss['growth_pct'] is None:
            found.append(f'{name}: no RSS figure (process gone?)')
        elif rss['growth_pct'] > max_growth_pct:
            found.append(f'{name}: RSS grew {rss["growth_pct"]:.1f} % (> {max_growth_pct} %)')
    before, after = result['baseline_figures'], result['end_figures']
    for key in ('entities', 'topics', 'nodes_in_graph', 'node_processes', 'alive_children',
                'client'):
        if before[key] != after[key]:
            found.append(f'{key} changed: {before[key]} -> {after[key]}')
    if result['mismatches']:
        found.append(f'{len(result["mismatches"])} records differ, first: '
                     f'{result["mismatches"][0]}')
    bad = {name: code for name, code in result['exit_codes'].items() if code != 0}
    if bad:
        found.append(f'nodes exited with {bad}')
    if result['processes_left']:
        found.append(f'{result["processes_left"]} node processes left after the stop')
    return found


def _mib(kib):
    return '-' if kib is None else f'{kib / 1024:.1f}'


def _pair(before, after):
    return f'{before}' if before == after else f'{before}->{after}'


def format_figures(result):
    """Return the soak figures as a short text table."""
    before, after = result['baseline_figures'], result['end_figures']
    lines = [f'soak: {result["completed"]}/{result["rollouts"]} rollouts of '
             f'{result["duration"]:g} s on one worker graph '
             f'({"one process" if result["compose"] else "one process per node"}) in '
             f'{result["wall_s"]:.1f} s '
             f'({result["rollouts_per_s"]:.2f} rollouts/s); baseline after rollout '
             f'{result["baseline"]}, end after rollout {result["rollouts"]}',
             f'{"node (process)":<22} {"RSS base":>9} {"RSS end":>8} {"growth":>7} {"pubs":>5} '
             f'{"subs":>5} {"srvs":>5} {"clis":>5} {"threads":>7} {"fds":>7}']
    # One row per node process (RSS, threads, fds) and per node (entities): the same rows
    # with one process per node; a composed worker's process row, then its nodes' rows.
    for name in dict.fromkeys([*result['rss'], *after['entities']]):
        rss = result['rss'].get(name, {})
        growth = '-' if rss.get('growth_pct') is None else f'{rss["growth_pct"]:+.1f}%'
        entities = [_pair(before['entities'][name][kind], after['entities'][name][kind])
                    if name in after['entities'] else '-'
                    for kind in ('publishers', 'subscribers', 'services', 'clients')]
        threads = fds = '-'
        if name in result['rss']:
            process_before = before['processes'].get(name) or {}
            process_after = after['processes'].get(name) or {}
            threads = _pair(process_before.get('threads'), process_after.get('threads'))
            fds = _pair(process_before.get('fds'), process_after.get('fds'))
        lines.append(f'{name:<22} {_mib(rss.get("baseline_kib")):>6} MiB '
                     f'{_mib(rss.get("end_kib")):>4} MiB {growth:>7} {entities[0]:>5} '
                     f'{entities[1]:>5} {entities[2]:>5} {entities[3]:>5} {threads:>7} '
                     f'{fds:>7}')
    trace = result.get('rss_trace') or []
    if trace:
        lines.append(f'RSS (MiB) after rollouts {", ".join(str(n) for n, _ in trace)}: '
                     + '; '.join(f'{name.lstrip("/")} '
                                 + ' '.join(_mib(sample.get(name)) for _, sample in trace)
                                 for name in result['rss']))
    topics = after['topics']
    same_topics = before['topics'] == topics
    lines.append('topics (publishers/subscribers): ' + ', '.join(
        f'{topic.lstrip("/")} {p}/{s}' for topic, (p, s) in topics.items())
        + (' (same at the baseline)' if same_topics else ' (CHANGED since the baseline)'))
    client_before, client_after = before['client'], after['client']
    lines.append('client side: ' + ', '.join(
        f'{key} {_pair(client_before[key], client_after[key])}' for key in client_after)
        + f'; client RSS {_mib(before["client_rss_kib"])} -> '
          f'{_mib(after["client_rss_kib"])} MiB')
    in_graph = _pair(len(before['nodes_in_graph']), len(after['nodes_in_graph']))
    lines.append(f'node processes: {_pair(before["node_processes"], after["node_processes"])}'
                 f' (nodes in the graph {in_graph}), {result["processes_left"]} left after '
                 f'the stop, exit codes {sorted(set(result["exit_codes"].values()))}')
    sets = result['gain_sets']
    lines.append('records: ' + ', '.join(
        f'{name} {entry["rollouts"]} rollouts '
        f'{"bit-identical" if entry["identical"] else "DIFFERENT"} to the first, '
        f'{"equal to" if entry["matches_inprocess"] else "DIFFERENT from"} simulate()'
        for name, entry in sets.items()))
    return '\n'.join(lines)


def soak_parser():
    """Return the argument parser of ``mjopd bench soak``."""
    parser = ArgumentParser(prog='mjopd bench soak',
                            description='Run many rollouts on one worker graph and report '
                                        'memory, graph entities, processes and whether '
                                        'records repeat bit for bit.')
    parser.add_argument('--rollouts', type=integer(1, 100_000), default=300, metavar='N',
                        help='rollouts (1 to 100000), default 300')
    parser.add_argument('--duration', type=number(0.0, 60.0, low_open=True, unit='seconds'),
                        default=None, metavar='S',
                        help="task duration in seconds (> 0 and <= 60), default the graph's "
                             '(2 s)')
    parser.add_argument('--baseline', type=integer(1, 100_000), default=20, metavar='N',
                        help='take the baseline figures after rollout N (1 to 100000; capped '
                             'at --rollouts), default 20')
    parser.add_argument('--max-growth', type=number(0.0, 1000.0, low_open=True),
                        default=MAX_RSS_GROWTH_PCT, metavar='PCT',
                        help='allowed RSS growth per node process in %% (> 0 and <= 1000), '
                             'default 10')
    add_compose_argument(parser)
    return parser


def soak_main(argv=None):
    """Run ``mjopd bench soak``; return the exit status (1 when a criterion fails)."""
    args, status = parse_args(soak_parser(), argv)
    if args is None:
        return status
    try:
        result = soak(args.rollouts, args.duration, baseline=args.baseline,
                      compose=args.compose, progress=lambda line: print(line, flush=True))
    except Exception as error:  # noqa: B902 - one line, no traceback
        print(f'mjopd bench soak: {error}', file=sys.stderr)
        return 1
    print(format_figures(result))
    found = failures(result, args.max_growth)
    for line in found:
        print(f'FAIL: {line}')
    if not found:
        print(f'PASS: RSS growth <= {args.max_growth:g} % per node process, equal entity '
              f'counts, identical records, no node process left')
    return 1 if found else 0


if __name__ == '__main__':
    sys.exit(soak_main())
