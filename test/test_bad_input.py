"""
Every bad input of every ``mjopd`` verb: one stderr line, exit 2, no traceback, nothing written.

The table holds every case of the newcomer review (section 1) and one case of
our own per flag. Commands run in-process (``cli.main``); what would be work
(rollouts, the GA, bringing up graphs, starting rclpy, writing a report) is
replaced by a function that fails the test, so a check that comes after the
work shows up. A closed pipe needs a real pipe: that test runs a subprocess.
"""

import subprocess
import sys

from hypothesis import given, HealthCheck, settings
from hypothesis import strategies as st
from mjopd_ros import cli
from mjopd_ros.cli import args as cli_args
from mjopd_ros.cli import options
from mjopd_ros.graph import bringup
import pytest
from test_bag import write_run_bag

# (argv, the argument the message names or None, paths that must not exist afterwards).
# {tmp}: a fresh directory; {bag}: a complete run bag; {file}: an existing plain file.
REVIEW = [
    (['zn', '--step', '10'], '--step', []),
    (['tune', '--seed', '-1'], '--seed', []),
    (['rollout', '--duration', '1e9'], '--duration', []),
    (['rollout', '--duration', '1e5'], '--duration', []),
    (['replay', '{bag}', '--namespace', 'bad name'], '--namespace', []),
    (['demo', '--out', '/proc/x'], '--out', ['/proc/x']),
    (['sim', '--ready-timeout', '-1'], '--ready-timeout', []),
    (['tune', '--population', '1000000000'], '--population', []),
    (['compare', '--population', '1000000000'], '--population', []),
    (['tune', '--output', '/nonexistent/x.yaml'], '--output', ['/nonexistent/x.yaml']),
    (['replay', '{bag}', '--label', 'nosuch'], '--label', []),
    (['tune', '--population', '1'], '--population', []),
    (['tune', '--population', '0'], '--population', []),
    (['sim', '--workers', '0'], '--workers', []),
    (['tune', '--workers', '0'], '--workers', []),
    (['tune', '--jobs', '0'], '--jobs', []),
    (['tune', '--jobs', '33'], '--jobs', []),
    (['tune', '--jobs', 'many'], '--jobs', []),
    (['tune', '--backend', 'graph', '--jobs', '2'], '--jobs', []),
    (['rollout', '--bogus'], None, []),
    (['bench'], 'BENCHMARK', []),
    (['compare', '--gains-fil', 'x'], None, []),  # no abbreviations
]

OWN = [
    # rollout
    (['rollout', '--kp', '-1,2', '--kd', '1,2'], '--kp', []),
    (['rollout', '--kd', '1', '--kp', '1,2'], '--kd', []),
    (['rollout', '--kp', '1,2'], '--kd', []),
    (['rollout', '--gains', 'nosuch'], '--gains', []),
    (['rollout', '--gains', 'zn-pd-paper', '--kp', '1,2', '--kd', '1,2'], '--gains', []),
    (['rollout', '--gains-file', '{tmp}/none.yaml'], '--gains-file', []),
    (['rollout', '--gains-file', '{file}', '--gains', 'zn-pd-paper'], '--gains-file', []),
    (['rollout', '--csv', '{tmp}/no/x.csv'], '--csv', ['{tmp}/no/x.csv']),
    (['rollout', '--csv', '{tmp}'], '--csv', []),
    (['rollout', '--start', '1'], '--start', []),
    (['rollout', '--goal', 'a,b'], '--goal', []),
    (['rollout', '--control-period', '0'], '--control-period', []),
    (['rollout', '--control-period', '1e-5'], '--duration', []),  # 200000 samples
    (['rollout', '--substeps', '51'], '--substeps', []),
    (['rollout', '--friction', 'x'], '--friction', []),
    (['rollout', '--duration=nan'], '--duration', []),
    (['rollout', '--dur', '3'], None, []),
    # zn
    (['zn', '--step', '0'], '--step', []),
    (['zn', '--hold-gains', 'x'], '--hold-gains', []),
    (['zn', '--gains', 'x'], '--gains', []),
    # tune
    (['tune', '--backend', 'x'], '--backend', []),
    (['tune', '--workers', '33'], '--workers', []),
    (['tune', '--mode', 'x'], '--mode', []),
    (['tune', '--mode', 'zn'], '--mode', []),
    (['tune', '--bag', '{tmp}'], '--bag', []),
    (['tune', '--bag', '{tmp}/no/bag'], '--bag', ['{tmp}/no/bag']),
    (['tune', '--bag', '{tmp}/b', '--resume', '{bag}'], '--bag', ['{tmp}/b']),
    (['tune', '--record', 'x'], '--record', []),
    (['tune', '--resume', '{tmp}/none'], '--resume', []),
    (['tune', '--rollout-timeout', '0'], '--rollout-timeout', []),
    (['tune', '--out', '{tmp}'], '--out', []),
    (['tune', '--generations', '1001'], '--generations', []),
    (['tune', '--normalization', 'x'], '--normalization', []),
    (['tune', '--initial-gains', 'x'], '--initial-gains', []),
    (['tune', '--seed', '4294967296'], '--seed', []),
    # compare
    (['compare', '--gains-file', '{tmp}/none.yaml'], '--gains-file', []),
    (['compare', '--step', '1'], '--step', []),
    (['compare', '--seed', 'x'], '--seed', []),
    (['compare', '--kp', '1,2'], '--kd', []),
    # sim
    (['sim', '--workers', '33'], '--workers', []),
    (['sim', '--params-file', '{tmp}/none.yaml'], '--params-file', []),
    (['sim', '--respawn-delay', '-1'], '--respawn-delay', []),
    (['sim', '--bogus'], None, []),
    (['sim', '--compose=yes'], '--compose', []),
    (['tune', '--backend', 'graph', '--no-compose=1'], '--compose', []),
    (['demo', '--compose=0', '--out', '{tmp}/runs'], '--compose', ['{tmp}/runs']),
    (['bench', 'graph', '--compose=no'], '--compose', []),
    (['bench', 'soak', '--compose=1'], '--compose', []),
    # demo
    (['demo', '--workers', '0'], '--workers', ['runs']),
    (['demo', '--seed', '-1', '--out', '{tmp}/runs'], '--seed', ['{tmp}/runs']),
    (['demo', '--population', '1', '--out', '{tmp}/runs'], '--population', ['{tmp}/runs']),
    (['demo', '--generations', '0', '--out', '{tmp}/runs'], '--generations', ['{tmp}/runs']),
    (['demo', '--duration', '0', '--out', '{tmp}/runs'], '--duration', ['{tmp}/runs']),
    (['demo', '--record', 'x', '--out', '{tmp}/runs'], '--record', ['{tmp}/runs']),
    (['demo', '--rollout-timeout', 'inf', '--out', '{tmp}/runs'], '--rollout-timeout',
     ['{tmp}/runs']),
    (['demo', '--out', '{file}/runs'], '--out', []),
    (['demo', '--params-file', '{tmp}/none.yaml', '--out', '{tmp}/runs'], '--params-file',
     ['{tmp}/runs']),
    # evaluate
    (['evaluate'], None, []),
    (['evaluate', '{bag}', '--out', '{file}/report'], '--out', []),
    (['evaluate', '{tmp}/none'], None, []),
    # replay
    (['replay', '{bag}', '--rate', '-1'], '--rate', []),
    (['replay', '{bag}', '--rate', 'x'], '--rate', []),
    (['replay', '{bag}', '--wait-subscribers', '-1'], '--wait-subscribers', []),
    (['replay', '{bag}', '--wait-timeout', '0'], '--wait-timeout', []),
    (['replay', '{bag}', '--namespace', '/1a'], '--namespace', []),
    (['replay', '{tmp}/none'], None, []),
    # bench
    (['bench', 'x'], 'BENCHMARK', []),
    (['bench', 'core', '--rollouts', '0'], '--rollouts', []),
    (['bench', 'core', '--ga-runs', '101'], '--ga-runs', []),
    (['bench', 'graph', '--rollouts', '0'], '--rollouts', []),
    (['bench', 'graph', '--pings', '-1'], '--pings', []),
    (['bench', 'soak', '--rollouts', '0'], '--rollouts', []),
    (['bench', 'soak', '--duration', '0'], '--duration', []),
    (['bench', 'soak', '--baseline', '0'], '--baseline', []),
    (['bench', 'soak', '--max-growth', '0'], '--max-growth', []),
    # the top level
    (['nosuch'], 'COMMAND', []),
]


def _no_work(*args, **kwargs):
    raise AssertionError('the command started its work before refusing its input')


@pytest.fixture(autouse=True)
def no_work(monkeypatch):
    """Make every kind of work fail the test."""
    from mjopd_ros import replay
    from mjopd_ros.report import evaluate
    from mjopd_ros.cli import compare, rollout, tune, zn
    from mjopd_ros.tuner import run

    for module, name in ((rollout, 'simulate'), (zn, 'simulate'), (compare, 'simulate'),
                         (tune, 'tune_inprocess'), (compare, 'tune_inprocess'),
                         (run, 'run_tuner'), (run, 'run_with_graphs'),
                         (bringup.GraphBringup, 'start'), (subprocess, 'Popen'),
                         (replay, 'run'), (evaluate, 'write_report')):
        monkeypatch.setattr(module, name, _no_work)


@pytest.fixture(scope='module')
def paths(tmp_path_factory):
    """Return the placeholders: a run bag and a plain file."""
    root = tmp_path_factory.mktemp('inputs')
    write_run_bag(root / 'bag')
    (root / 'file').write_text('not a directory\n')
    return {'bag': str(root / 'bag'), 'file': str(root / 'file')}


def run_cli(argv, capsys):
    """Run ``mjopd argv`` in-process; return (exit status, stdout, stderr)."""
    try:
        status = cli.main(argv)
    except SystemExit as exit_request:
        status = exit_request.code
    captured = capsys.readouterr()
    return status, captured.out, captured.err


def _fill(text, paths, tmp_path):
    return text.format(tmp=tmp_path, **paths)


@pytest.mark.parametrize('argv, flag, absent', REVIEW + OWN,
                         ids=[' '.join(case[0]) for case in REVIEW + OWN])
def test_bad_input_is_one_line_and_exit_2(argv, flag, absent, paths, tmp_path, capsys,
                                          monkeypatch):
    monkeypatch.chdir(tmp_path)
    argv = [_fill(a, paths, tmp_path) for a in argv]
    status, out, err = run_cli(argv, capsys)
    assert status == 2, (out, err)
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert 'Traceback' not in err
    prog = 'mjopd' if argv[0] == 'nosuch' else ' '.join(['mjopd', *argv[:2]]) \
        if argv[0] == 'bench' and argv[1:] and argv[1] in ('core', 'graph', 'soak') \
        else f'mjopd {argv[0]}'
    assert lines[0].startswith(f'{prog}: error: '), lines[0]
    if flag is not None:
        assert f'argument {flag}' in lines[0], lines[0]
        if flag.startswith('--') and flag != '--params-file' or flag == 'BENCHMARK':
            assert '; expected ' in lines[0], lines[0]
    assert out == ''
    for path in absent:
        assert not (tmp_path / _fill(path, paths, tmp_path)).exists(), path
    assert not list(tmp_path.glob('.mjopd-probe-*'))


def test_one_wording_per_kind_of_mistake(capsys):
    texts = {}
    for argv in (['tune', '--population', '0'], ['tune', '--population', '1'],
                 ['compare', '--population', '1'], ['demo', '--population', '0']):
        _, _, err = run_cli(argv, capsys)
        texts[tuple(argv)] = err.split('error: ', 1)[1]
    assert len(set(texts.values())) == 2, texts  # "0 is too small" and "1 is too small"
    assert {t.split(' is too small; ')[1] for t in texts.values()} == {
        'expected an integer from 2 to 1000\n'}
    _, _, sim_err = run_cli(['sim', '--workers', '0'], capsys)
    _, _, tune_err = run_cli(['tune', '--workers', '0'], capsys)
    assert sim_err.split('error: ')[1] == tune_err.split('error: ')[1] == (
        'argument --workers: 0 is too small; expected an integer from 1 to 32\n')


def test_unknown_flag_names_the_verb(capsys):
    for verb in ('rollout', 'zn', 'tune', 'compare'):
        _, _, err = run_cli([verb, '--bogus'], capsys)
        assert err == f'mjopd {verb}: error: unrecognized arguments: --bogus\n'


def test_help_exits_0(capsys):
    for argv in (['bench', '--help'], ['bench', '-h'], ['sim', '--help'],
                 ['rollout', '--help'], ['bench', 'core', '--help']):
        status, out, err = run_cli(argv, capsys)
        assert status == 0 and err == '', (argv, err)
        assert 'usage:' in out
    _, out, _ = run_cli(['bench', '--help'], capsys)
    assert all(name in out for name in ('core', 'graph', 'soak'))
    _, out, _ = run_cli(['rollout', '--help'], capsys)
    out = ' '.join(out.split())
    assert '<= 60' in out and '100000 samples' in out and '--gains-file' in out
    _, out, _ = run_cli(['tune', '--help'], capsys)
    out = ' '.join(out.split())
    assert '2 to 1000' in out and '--out FILE' in out
    assert '--output' not in out and '--initial-gains' not in out  # hidden old spellings


def test_bench_alone_lists_the_benchmarks(capsys):
    _, _, err = run_cli(['bench'], capsys)
    assert err == ('mjopd bench: error: argument BENCHMARK: missing; expected one of core, '
                   'graph, soak, hosts (mjopd bench --help)\n')


def test_zn_without_ultimate_gain_is_one_line(capsys, monkeypatch):
    monkeypatch.undo()  # The experiment runs: the failure comes from its rollouts.
    status, out, err = run_cli(['zn', '--step', '0.05'], capsys)
    assert status == 2 and out == ''
    assert err.startswith('mjopd zn: error: argument --step: no ultimate gain found for ')
    assert err.count('\n') == 1


def test_output_paths_are_probed_without_leaving_anything(tmp_path):
    assert cli_args.writable_file(str(tmp_path / 'g.yaml')) == str(tmp_path / 'g.yaml')
    assert cli_args.writable_directory(str(tmp_path / 'a' / 'b')) == str(tmp_path / 'a' / 'b')
    assert cli_args.new_directory(str(tmp_path / 'bag')) == str(tmp_path / 'bag')
    assert list(tmp_path.iterdir()) == []


@settings(max_examples=40, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(value=st.integers().filter(lambda v: not 2 <= v <= options.MAX_POPULATION))
def test_population_out_of_range(value, capsys):
    status, out, err = run_cli(['tune', f'--population={value}'], capsys)
    assert status == 2 and out == ''
    assert err == (f'mjopd tune: error: argument --population: {value} is too '
                   f'{"small" if value < 2 else "large"}; expected an integer from 2 to '
                   f'{options.MAX_POPULATION}\n')


@settings(max_examples=40, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(value=st.floats(allow_nan=True, allow_infinity=True)
       .filter(lambda v: not 0 < v <= options.MAX_DURATION))
def test_duration_out_of_range(value, capsys):
    status, out, err = run_cli(['rollout', f'--duration={value!r}'], capsys)
    assert status == 2 and out == ''
    assert err.startswith('mjopd rollout: error: argument --duration: ')
    assert err.endswith('; expected a number of seconds > 0 and <= 60\n')


@settings(max_examples=40, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(verb_flag=st.sampled_from([('tune', '--seed'), ('tune', '--generations'),
                                  ('sim', '--workers'), ('demo', '--workers'),
                                  ('rollout', '--substeps'), ('zn', '--step'),
                                  ('sim', '--ready-timeout'), ('replay', '--rate')]),
       text=st.text(min_size=1, max_size=20).filter(
           lambda t: not t.strip().lstrip('+-').replace('.', '', 1).isdigit()))
def test_numeric_flags_refuse_any_text(verb_flag, text, capsys):
    verb, flag = verb_flag
    argv = [verb, 'BAG'] if verb == 'replay' else [verb]
    status, out, err = run_cli([*argv, f'{flag}={text}'], capsys)
    assert status == 2 and out == ''
    assert err.count('\n') == 1 and 'Traceback' not in err
    assert err.startswith(f'mjopd {verb}: error: argument {flag}: ')


@pytest.mark.parametrize('argv', [['tune', '--population', '4', '--generations', '3'],
                                  ['compare', '--population', '2', '--generations', '1']])
def test_closed_pipe_ends_quietly(argv, monkeypatch):
    monkeypatch.undo()
    process = subprocess.Popen([sys.executable, '-m', 'mjopd_ros.cli', *argv],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    process.stdout.readline()
    process.stdout.close()
    err = process.stderr.read().decode()
    status = process.wait(timeout=120)
    assert status in (0, 141), err
    assert err == ''


def test_tune_gains_flags_become_tuner_parameters():
    from mjopd_ros.cli import command, tune

    parser = command.build_parser()
    for argv, expected in ((['tune'], {'initial_gains': 'zn-pd-paper'}),
                           (['tune', '--initial-gains', 'mj-opd-paper'],
                            {'initial_gains': 'mj-opd-paper'}),
                           (['tune', '--gains', 'mj-opd-paper'],
                            {'initial_gains': 'mj-opd-paper'}),
                           (['tune', '--kp', '1,2', '--kd', '3,4'],
                            {'initial_kp': [1.0, 2.0], 'initial_kd': [3.0, 4.0]})):
        parameters = tune.tuner_parameters(parser.parse_args(argv))
        assert {k: parameters[k] for k in expected} == expected
        assert not ({'initial_gains', 'initial_kp'} - set(expected)) & set(parameters)
