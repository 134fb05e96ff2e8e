"""
The pure parts of workers on many machines (issue 12), without DDS (but the last test).

Worker namespaces under a prefix (``mjopd sim --prefix``), the service-list
selection of ``workers: [auto]``, its configuration and the bad-input texts; and
the tuner's message when ``workers: [auto]`` finds too few workers (one DDS node).
"""

from mjopd_ros.cli import tune as tune_cli
from mjopd_ros.cli.args import ArgumentParser, UsageError
from mjopd_ros.cli.sim import sim_main
from mjopd_ros.config.tuner import PARAMETERS, RESULT_PARAMETERS, tuner_config
from mjopd_ros.config.values import ParameterError
from mjopd_ros.graph.bringup import GraphBringup, node_command, worker_namespaces
from mjopd_ros.interface.names import check_namespace
from mjopd_ros.tuner import pool
import pytest

BAD_PREFIX = ("mjopd sim: error: argument --prefix: '{}' is not a valid ROS namespace "
              '(tokens of letters, digits and _, not starting with a digit, separated by /)')


# -- namespaces ---------------------------------------------------------------------------
@pytest.mark.parametrize('workers, prefix, expected', [
    (1, '', ['']), (2, '', ['/w0', '/w1']), (1, 'hostA', ['/hostA']),
    (3, 'hostB', ['/hostB/w0', '/hostB/w1', '/hostB/w2']), (2, '/site_1/hostA/', [
        '/site_1/hostA/w0', '/site_1/hostA/w1']), (1, '/', [''])])
def test_worker_namespaces_under_a_prefix(workers, prefix, expected):
    assert worker_namespaces(workers, prefix) == expected


@pytest.mark.parametrize('prefix', ['a b', '1host', 'a//b', 'a-b', 'host\nA', ' hostA', 'é'])
def test_bad_prefixes_are_refused(prefix):
    with pytest.raises(ValueError, match='is not a valid ROS namespace'):
        check_namespace(prefix)


def test_the_clock_is_remapped_into_the_prefixed_namespace():
    argv = node_command('plant', '/hostA/w1', params_file='')
    assert argv[argv.index('--ros-args') + 1:] == [
        '-r', '__ns:=/hostA/w1', '-r', '/clock:=/hostA/w1/clock']


def test_graph_bringup_takes_a_prefix():
    bringup = GraphBringup(2, '', prefix='hostA')
    assert bringup.namespaces == ['/hostA/w0', '/hostA/w1']
    assert bringup.node_names[0] == '/hostA/w0/plant'
    assert 'ready: 2 workers (/hostA/w0, /hostA/w1)' in bringup.ready_line()


@pytest.mark.parametrize('prefix', ['a b', '1host', 'a//b'])
def test_mjopd_sim_refuses_a_bad_prefix_in_one_line(prefix, capsys):
    assert sim_main(['--prefix', prefix]) == 2
    err = capsys.readouterr().err
    assert err == BAD_PREFIX.format(prefix) + '\n'


def test_mjopd_sim_refuses_a_prefix_with_a_newline_in_one_line(capsys):
    assert sim_main(['--prefix', 'host\nA']) == 2
    err = capsys.readouterr().err
    assert err.count('\n') == 1 and "'host\\nA' is not a valid ROS namespace" in err


# -- finding workers ----------------------------------------------------------------------
def _services(*namespaces, missing=None):
    out = []
    for ns in namespaces:
        for service in pool.WORKER_SERVICES + ('plant/get_parameters', 'plant/metrics'):
            if (ns, service) != missing:
                out.append((f'{ns}/{service}', ['some/srv/Type']))
    return out


def test_graph_workers_needs_all_three_services():
    services = _services('', '/hostA/w0', '/hostA/w1', '/hostB',
                         missing=('/hostA/w1', 'pd_controller/set_parameters'))
    services += [('/tuner/describe_parameters', ['x']), ('/other/plant/reset', ['x'])]
    assert pool.graph_workers(services) == ['', '/hostA/w0', '/hostB']
    assert pool.graph_workers([name for name, _ in services]) == ['', '/hostA/w0', '/hostB']
    assert pool.graph_workers([]) == []


def test_scan_changes_new_and_vanished():
    workers = [pool.Worker('/hostA', None, state='free'),
               pool.Worker('/hostB', None, state='busy'),
               pool.Worker('/hostC', None, state='probation')]
    new, vanished = pool.scan_changes(workers, ['/hostB', '/hostD'])
    assert new == ['/hostD']
    assert vanished == [workers[0]]  # busy: its rollout tells; probation: probed already


# -- configuration ------------------------------------------------------------------------
def test_workers_auto_config():
    config = tuner_config(dict(PARAMETERS, workers=['auto'], min_workers=2))
    assert (config.auto, config.workers, config.min_workers) == (True, (), 2)
    assert config.values['workers'] == ['auto'] and config.values['min_workers'] == 2
    explicit = tuner_config(PARAMETERS)
    assert (explicit.auto, explicit.workers, explicit.min_workers) == (
        False, ('/w0', '/w1'), 1)
    assert 'min_workers' not in RESULT_PARAMETERS


@pytest.mark.parametrize('value, message', [
    (['auto', '/w0'], "workers: 'auto' must be the only entry (it uses every worker graph in "
                      "the domain), got ['auto', '/w0']"),
    (['/hostA', 'auto'], "workers: 'auto' must be the only entry (it uses every worker graph "
                         "in the domain), got ['/hostA', 'auto']"),
])
def test_auto_mixed_with_names_is_refused(value, message):
    with pytest.raises(ParameterError) as error:
        tuner_config(dict(PARAMETERS, workers=value))
    assert str(error.value) == message


def test_min_workers_must_be_positive():
    with pytest.raises(ParameterError, match='min_workers'):
        tuner_config(dict(PARAMETERS, workers=['auto'], min_workers=0))


def _tune_args(argv):
    parser = ArgumentParser(prog='mjopd tune')
    tune_cli.add_arguments(parser)
    return parser.parse_args(argv)


def test_workers_from_graph_needs_the_graph_backend():
    with pytest.raises(UsageError,
                       match='--workers-from-graph: not allowed here; expected --backend graph'):
        tune_cli.main(_tune_args(['--workers-from-graph']))


def test_workers_from_graph_runs_the_tuner_on_auto(monkeypatch):
    from mjopd_ros.tuner import run

    seen = {}

    def fake_run_tuner(parameters, **kwargs):
        seen.update(parameters)
        return 1, None

    def no_graphs(*args, **kwargs):
        raise AssertionError('no local graphs with --workers-from-graph')

    monkeypatch.setattr(run, 'run_tuner', fake_run_tuner)
    monkeypatch.setattr(run, 'run_with_graphs', no_graphs)
    args = _tune_args(['--backend', 'graph', '--workers-from-graph', '--workers', '2'])
    assert tune_cli.main(args) == 1
    assert seen['workers'] == ['auto'] and seen['min_workers'] == 2
    assert seen['backend'] == 'graph'


def test_bench_hosts_says_why_it_cannot_run(monkeypatch, capsys):
    from mjopd_ros.bench import hosts as bench_hosts
    from mjopd_ros.graph import netns

    monkeypatch.setattr(netns, 'netns_hosts_available', lambda: 'not running as root')
    assert bench_hosts.hosts_main(['--pings', '10']) == 1
    assert capsys.readouterr().err == 'mjopd bench hosts: not running as root\n'
    assert bench_hosts.hosts_main(['--pings', '0']) == 2
    assert capsys.readouterr().err.count('\n') == 1


@pytest.mark.ros
def test_auto_without_workers_stops_after_ready_timeout(capfd):
    from mjopd_ros.tuner.run import run_tuner

    status, _ = run_tuner({'workers': ['auto'], 'min_workers': 3, 'ready_timeout': 1.0})
    assert status == 1
    err = capfd.readouterr().err
    assert 'workers [auto]: found 0 worker graphs (none) within 1 s, min_workers is 3 (start ' \
        'them with mjopd sim --prefix NAME, in the same ROS_DOMAIN_ID, with discovery that ' \
        'reaches this host)' in err, err
