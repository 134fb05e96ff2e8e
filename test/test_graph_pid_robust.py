"""
PID and robust tuning through the tuner node equal in-process (issues 19 and 20).

``mjopd tune --backend graph --controller pid`` and ``--robust-samples 3`` (paper arm
and UR5e) give exactly the in-process JSON; the node writes ``--ros2-control`` (the same
file as in-process) and prints the same "ended no better" lines; without ``robot`` and
``urdf`` the tuner tunes the robot its first worker describes and refuses a worker
that describes another one, naming it.
"""

import json
import subprocess
import sys

from mjopd_ros import bag
import pytest
from test_bad_input import run_cli
from tuner_fixtures import logged_process, wait_for_line

pytestmark = [pytest.mark.ros, pytest.mark.slow]

SMALL = ['--duration', '0.3', '--population', '4', '--generations', '2']


def _tune(*args, json_out=True, timeout=400):
    """Run ``mjopd tune ARGS`` in a subprocess; return its JSON (or its stdout)."""
    argv = [sys.executable, '-m', 'mjopd_ros.cli', 'tune', *args,
            *(['--json'] if json_out else [])]
    done = subprocess.run(argv, capture_output=True, text=True, timeout=timeout)
    assert done.returncode == 0, done.stderr[-3000:]
    return json.loads(done.stdout) if json_out else done.stdout


def _inprocess(capsys, *args, json_out=True):
    """
    Run the in-process ``mjopd tune ARGS`` in this process; return its JSON (or stdout).

    The oracle of the graph runs: the same command and output as in a subprocess of its
    own, without the 1.5 CPU-s a new interpreter takes to import the package.
    """
    status, out, err = run_cli(['tune', *args, *(['--json'] if json_out else [])], capsys)
    assert status == 0, err[-3000:]
    return json.loads(out) if json_out else out


def test_graph_pid_tuning_equals_inprocess(capsys):
    args = ['--controller', 'pid', *SMALL]
    inprocess = _inprocess(capsys, *args)
    graph = _tune('--backend', 'graph', '--workers', '1', *args)
    assert graph == inprocess
    assert all(g['i'] > 0 for g in graph['gains'].values())


@pytest.mark.parametrize('robot, extra', [
    ('paper_2dof', []),
    ('ur5e', ['--robust-aggregate', 'worst', '--robust-seed', '7']),
])
def test_graph_robust_tuning_equals_inprocess(robot, extra, capsys):
    args = ['--robot', robot, '--robust-samples', '3', *extra, *SMALL]
    inprocess = _inprocess(capsys, *args)
    graph = _tune('--backend', 'graph', '--workers', '2', *args)
    assert graph == inprocess
    assert graph['robust']['samples'] == 3


def test_graph_robust_pid_writes_the_export_and_the_warnings_as_inprocess(tmp_path, capsys):
    args = ['--controller', 'pid', '--robust-samples', '2', '--seed-initial',
            '--controller-name', 'arm_controller', '--position-noise', '1e-5', *SMALL]
    text_in = _inprocess(capsys, *args, '--ros2-control', str(tmp_path / 'in.yaml'), '--bag',
                         str(tmp_path / 'in-bag'), json_out=False)
    text_graph = _tune('--backend', 'graph', '--workers', '2', *args, '--ros2-control',
                       str(tmp_path / 'graph.yaml'), '--bag', str(tmp_path / 'graph-bag'),
                       json_out=False)

    def result(text):  # In-process prints progress lines too (the node logs them).
        return [line for line in text.splitlines()
                if not line.startswith(('reference rollout', 'bag: '))
                and ' generation ' not in line]
    assert result(text_graph) == result(text_in)
    assert (tmp_path / 'graph.yaml').read_text() == (tmp_path / 'in.yaml').read_text()
    assert 'arm_controller:' in (tmp_path / 'graph.yaml').read_text()
    # The bags index each recorded rollout with its Ki, its sampled plant and noise seed.
    entries = {}
    for name in ('in', 'graph'):
        rollouts = bag.read_run(tmp_path / f'{name}-bag').rollouts
        entries[name] = sorted(({key: r.get(key) for key in ('label', 'ki', 'plant', 'seed')}
                                for r in rollouts), key=lambda e: e['label'])
    assert entries['graph'] == entries['in']
    best = [e for e in entries['graph'] if e['label'].startswith('best/')]
    assert best and all(e['plant'] == 0 and e['seed'] is not None and len(e['ki']) == 2
                        for e in best)


def test_graph_warns_when_a_joint_ended_no_better(tmp_path, capsys):
    """
    The tuner's log names each joint whose GA ended no better (issue 19 item 5).

    With the margin constraint (docs/design.md section 10) such a joint keeps its
    reference gains, and both backends say so first.
    """
    args = ['--robot', 'ur5e', '--robust-samples', '3', '--robust-aggregate', 'worst',
            '--robust-seed', '7', '--sweeps', '1', *SMALL]
    expected = [line for line in _inprocess(capsys, *args, json_out=False).splitlines()
                if 'kept its reference gains' in line]
    assert expected
    argv = [sys.executable, '-m', 'mjopd_ros.cli', 'tune', '--backend', 'graph', '--workers',
            '1', *args]
    done = subprocess.run(argv, capture_output=True, text=True, timeout=400)
    assert done.returncode == 0, done.stderr[-3000:]
    assert [line for line in done.stdout.splitlines()
            if 'kept its reference gains' in line] == expected
    for line in expected:
        joint = line.split(':')[0]
        assert f'[tuner]: {joint}: keeps its reference gains' in done.stderr, \
            done.stderr[-3000:]


def test_the_tuner_tunes_the_robot_its_first_worker_describes(tmp_path, capsys):
    """No robot/urdf: the first worker's robot; a worker of another robot is refused."""
    from mjopd_ros.cli.command import build_parser
    from mjopd_ros.cli.tune import tuner_parameters

    args = ['--robot', 'ur5e', *SMALL]
    expected = _inprocess(capsys, *args)
    parameters = tuner_parameters(build_parser().parse_args(['tune', *args]))
    # The robot's own task (its default positions), as a user who names no robot gets it.
    for name in ('robot', 'urdf', 'task.start_positions', 'task.goal_positions'):
        del parameters[name]
    parameters.update(workers=['/a', '/b'], backend='graph', compare=False)
    logs = [tmp_path / 'a.log', tmp_path / 'b.log']
    sims = [[sys.executable, '-m', 'mjopd_ros.cli', 'sim', '--workers', '1', '--prefix',
             prefix, '--robot', robot] for prefix, robot in (('a', 'ur5e'), ('b', 'panda'))]
    script = ('import json, sys; from mjopd_ros.tuner.run import run_tuner; '
              'status, node = run_tuner(json.loads(sys.argv[1])); '
              'print(json.dumps(node.summary)); sys.exit(status)')
    with logged_process(sims[0], logs[0]) as a, logged_process(sims[1], logs[1]) as b:
        wait_for_line(logs[0], 'ready', a, timeout=120.0)
        wait_for_line(logs[1], 'ready', b, timeout=120.0)
        done = subprocess.run([sys.executable, '-c', script, json.dumps(parameters)],
                              capture_output=True, text=True, timeout=400)
    assert done.returncode == 0, done.stderr[-3000:]
    summary = json.loads(done.stdout.strip().splitlines()[-1])
    for key in ('gains', 'history', 'evaluations'):
        assert summary[key] == expected[key], key
    assert 'robot: ur5e (joints' in done.stderr and 'as /a/plant describes it' in done.stderr
    assert '/b/plant simulates the robot panda' in done.stderr, done.stderr[-3000:]
