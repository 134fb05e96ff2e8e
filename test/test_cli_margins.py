"""``mjopd margins`` (docs/design.md section 10) and the profile of ``mjopd robots --json``."""

import argparse
import contextlib
import dataclasses
import io
import json
import math
import os
import re
import subprocess
import sys
import tempfile

from hypothesis import given, HealthCheck, settings, strategies as st
from mjopd_ros import cli

from mjopd_ros.cli import margins as margins_cli
from mjopd_ros.cli.args import UsageError
from mjopd_ros.cli.command import build_parser
from mjopd_ros.core.chain_rollout import mass_matrix
from mjopd_ros.core.hardware_profile import KEYS, profile_dict
from mjopd_ros.core.joint_margins import configuration_samples, task_loops, task_margins
from mjopd_ros.core.margins import loop_margins
from mjopd_ros.core.rollout import for_robot
from mjopd_ros.core.ziegler_nichols import holding_gains
from mjopd_ros.report.bode import bode_curve
from mjopd_ros.robots.catalog import robot_path, SHIPPED
from mjopd_ros.robots.models import robot_model
from mjopd_ros.robots.profiles import robot_profile
import numpy as np
import pytest
from test_bad_input import run_cli
from test_urdf import edit, mutations as urdf_mutations
import yaml

PNG = b'\x89PNG\r\n\x1a\n'
JOINT_KEYS = ('pm_deg', 'gm_db', 'crossover_hz', 'stable', 'worst')
UR5E_KP = (4.0e3, 1.4e4, 4.5e3, 66.0, 9.0, 1.8)
UR5E_KD = (150.0, 400.0, 120.0, 2.0, 0.3, 0.06)


def profiled_task(name, **overrides):
    """Return the default task of a shipped robot on its hardware profile."""
    profile = robot_profile(name)
    task = for_robot(robot_model(name))
    return dataclasses.replace(task, control_period=profile.control_period,
                               sensing=profile.sensing, **overrides)


def margins_json(argv, capsys):
    status, out, err = run_cli(['margins', '--json', *argv], capsys)
    assert status == 0 and err == '', err
    return json.loads(out)


def joined(values):
    return ','.join(repr(float(v)) for v in values)


def test_json_has_every_joint_with_its_keys_and_types_and_the_profile(capsys):
    task = profiled_task('panda')
    result = margins_json(['--robot', 'panda'], capsys)
    assert set(result) == {'joints', 'profile'}
    assert list(result['joints']) == list(task.joints)
    for joint, entry in result['joints'].items():
        assert set(entry) == set(JOINT_KEYS)
        assert all(isinstance(entry[k], float) for k in ('pm_deg', 'gm_db', 'crossover_hz'))
        assert isinstance(entry['stable'], bool)
        assert set(entry['worst']) == {'sample', 'payload_kg'}
        assert isinstance(entry['worst']['sample'], int)
        assert entry['worst']['payload_kg'] in (0.0, 3.0)
    assert list(result['profile']) == list(KEYS)
    assert result['profile'] == robot_profile('panda').as_dict() == profile_dict(task)
    assert result['profile']['gravity_compensation'] is True


def test_no_crossover_is_null_and_zero_gains_are_unstable(capsys):
    result = margins_json(['--robot', 'ur5e', '--kp', '0,0,0,0,0,0', '--kd', '0,0,0,0,0,0'],
                          capsys)
    for entry in result['joints'].values():
        assert entry['pm_deg'] is None and entry['gm_db'] is None
        assert entry['crossover_hz'] is None and entry['stable'] is False


def _sensing(task, **values):
    return dataclasses.replace(task, sensing=dataclasses.replace(task.sensing, **values))


@pytest.mark.parametrize('name, argv, change', [
    ('ur5e', [], lambda task: task),
    ('panda', ['--sensing', 'ideal'], lambda task: dataclasses.replace(
        task, sensing=type(task.sensing)())),
    ('ur5e', ['--command-delay', '2', '--velocity-filter-hz', '50'],
     lambda task: _sensing(task, command_delay=2, velocity_filter_hz=50.0)),
    ('ur5e', ['--control-period', '0.001', '--duration', '1.5'],
     lambda task: dataclasses.replace(task, control_period=0.001, duration=1.5)),
    ('panda', ['--start', '0,-0.5,0,-2,0,1.5,0.5', '--goal', '0.5,0,0.3,-1.5,0.2,2,0'],
     lambda task: dataclasses.replace(task, start=(0, -0.5, 0, -2, 0, 1.5, 0.5),
                                      goal=(0.5, 0, 0.3, -1.5, 0.2, 2, 0))),
])
def test_numbers_equal_task_margins_called_directly(name, argv, change, capsys):
    task = change(profiled_task(name))
    kp, kd = holding_gains(task)
    kp = [3.0 * v for v in kp]
    result = margins_json(['--robot', name, '--kp', joined(kp), '--kd', joined(kd), *argv],
                          capsys)
    expected = task_margins(task, kp, kd)
    assert result['joints'] == {j: m.as_dict() for j, m in expected.items()}
    assert result['profile'] == profile_dict(task)


def test_integral_gains_and_a_gains_file_give_the_same_margins(tmp_path, capsys):
    task = profiled_task('ur5e')
    ki = [20.0, 50.0, 20.0, 1.0, 0.2, 0.05]
    expected = task_margins(task, UR5E_KP, UR5E_KD, ki)
    flags = margins_json(['--robot', 'ur5e', '--kp', joined(UR5E_KP), '--kd', joined(UR5E_KD),
                          '--ki', joined(ki)], capsys)
    assert flags['joints'] == {j: m.as_dict() for j, m in expected.items()}
    gains = {j: {'p': p, 'd': d, 'i': i}
             for j, p, d, i in zip(task.joints, UR5E_KP, UR5E_KD, ki)}
    path = tmp_path / 'gains.yaml'
    path.write_text(yaml.safe_dump({'joint_trajectory_controller': {'ros__parameters': {
        'joints': list(task.joints), 'gains': gains}}}))
    from_file = margins_json(['--robot', 'ur5e', '--gains-file', str(path)], capsys)
    assert from_file == flags
    pd = task_margins(task, UR5E_KP, UR5E_KD)
    assert flags['joints'] != {j: m.as_dict() for j, m in pd.items()}


def independent_loop_margins(task, kp, kd, payloads):
    """Return ``{joint: {(sample, payload): LoopMargins}}`` from M(q) at every sample."""
    samples = configuration_samples(task.trajectory.n_samples - 1)
    dt = task.control_period
    a = task.sensing.filter_coefficient(dt)
    out = {joint: {} for joint in task.joints}
    for payload in payloads:
        robot = task.robot.with_payload(payload)
        for k in samples:
            diagonal = np.diag(mass_matrix(robot, task.trajectory.position[k]))
            for j, joint in enumerate(task.joints):
                out[joint][(k, payload)] = loop_margins(
                    diagonal[j], task.robot.viscous[j], dt, kp[j], kd[j],
                    delay=task.sensing.command_delay,
                    velocity_estimate=task.sensing.velocity_estimate, filter_coefficient=a)
    return out


def test_the_worst_sample_and_payload_are_those_of_the_lowest_margins(capsys):
    task = profiled_task('ur5e')
    result = margins_json(['--robot', 'ur5e', '--kp', joined(UR5E_KP), '--kd',
                           joined(UR5E_KD)], capsys)
    loops = independent_loop_margins(task, UR5E_KP, UR5E_KD, (0.0, 5.0))
    for joint, entry in result['joints'].items():
        every = loops[joint]
        assert len(every) == 42
        assert entry['stable'] == all(m.stable for m in every.values())
        assert entry['pm_deg'] == pytest.approx(min(m.pm_deg for m in every.values()),
                                                abs=1e-6)
        assert entry['gm_db'] == pytest.approx(min(m.gm_db for m in every.values()), abs=1e-6)
        worst = (entry['worst']['sample'], entry['worst']['payload_kg'])
        assert worst in every
        assert every[worst].pm_deg == pytest.approx(entry['pm_deg'], abs=1e-6)
        assert entry['crossover_hz'] == pytest.approx(every[worst].crossover_hz, rel=1e-6)
        # The first (sample, payload) of the lowest PM; loops whose inertias differ by
        # round-off only (wrist_3's is the same everywhere) are one loop.
        lowest = [key for key, m in every.items() if m.pm_deg <= entry['pm_deg'] + 1e-9]
        assert worst == min(lowest)


def test_payload_flag_analyses_those_payloads_only(capsys):
    task = profiled_task('panda')
    kp, kd = holding_gains(task)
    argv = ['--robot', 'panda', '--kp', joined(kp), '--kd', joined(kd)]
    heavy = margins_json([*argv, '--payload', '2.5'], capsys)
    assert {e['worst']['payload_kg'] for e in heavy['joints'].values()} == {2.5}
    expected = task_margins(task, kp, kd, payloads=(2.5,))
    assert heavy['joints'] == {j: m.as_dict() for j, m in expected.items()}
    both = margins_json([*argv, '--payload', '0,2.5'], capsys)
    assert both['joints'] == {j: m.as_dict() for j, m in
                              task_margins(task, kp, kd, payloads=(0.0, 2.5)).items()}
    default = margins_json(argv, capsys)
    assert default['joints'] == {j: m.as_dict() for j, m in
                                 task_margins(task, kp, kd, payloads=(0.0, 3.0)).items()}


def test_text_output_is_a_table_of_every_joint(capsys):
    status, out, err = run_cli(['margins', '--robot', 'ur5e', '--kp', joined(UR5E_KP), '--kd',
                                joined(UR5E_KD)], capsys)
    assert status == 0 and err == ''
    task = profiled_task('ur5e')
    expected = task_margins(task, UR5E_KP, UR5E_KD)
    lines = out.splitlines()
    header = next(i for i, line in enumerate(lines) if line.startswith('joint '))
    assert lines[header].split() == ['joint', 'PM', 'deg', 'GM', 'dB', 'crossover', 'Hz',
                                     'stable', 'worst', 'sample', 'payload', 'kg']
    rows = [line.split() for line in lines[header + 1:]]
    assert [r[0] for r in rows] == list(task.joints)
    for row, m in zip(rows, expected.values()):
        assert float(row[1]) == pytest.approx(m.pm_deg, abs=0.005)
        assert float(row[2]) == pytest.approx(m.gm_db, abs=0.005)
        assert row[4] == ('yes' if m.stable else 'NO')
        assert (int(row[5]), float(row[6])) == (m.worst_sample, m.worst_payload_kg)
    assert 'payloads 0, 5 kg' in out and '500 Hz' in out


@pytest.mark.parametrize('argv, match', [
    (['--payload', '-1'], r'argument --payload: -1 is too small; expected 1 to 64 '
                          r'comma-separated payloads in kg, each a finite number from 0 to '
                          r'1000$'),
    (['--payload', 'nan'], r"argument --payload: 'nan' is not finite; expected"),
    (['--payload', 'inf'], r"argument --payload: 'inf' is not finite; expected"),
    (['--payload', '1e9'], r'argument --payload: 1e9 is too large; expected'),
    (['--payload', 'heavy'], r"argument --payload: 'heavy' is not a number; expected"),
    (['--payload', '1,,2'], r"argument --payload: '' is not a number"),
    (['--robot', 'ur5e', '--kp', '1e300,1,1,1,1,1', '--kd', '1,1,1,1,1,1'],
     r'argument --kp: kp of shoulder_pan_joint is 1e\+300; expected a gain from 0 to 1e\+12'),
    (['--robot', 'ur5e', '--kp', '1,2', '--kd', '1,2'],
     r'argument --kp: 2 values given; expected 6, one per joint of ur5e'),
    (['--kp', '-1,2', '--kd', '1,1'], r"argument --kp: '-1,2' has a negative gain"),
    (['--kp', '1,2'], r'argument --kd: missing; expected both'),
    (['--ki', '-1,0'], r'argument --ki: \[-1.0, 0.0\] has a negative gain'),
    (['--ki', '1,2,3'], r'argument --ki: 3 values given; expected 2'),
    (['--gains-file', '/nonexistent.yaml'], r'argument --gains-file: /nonexistent.yaml: cannot '
                                            r'read'),
    (['--gains-file', '/nonexistent.yaml', '--kp', '1,2', '--kd', '1,2'],
     r'argument --gains-file: not allowed with --gains/--kp/--kd'),
    (['--gains', 'nosuch'], r"argument --gains: 'nosuch' is not a choice"),
    (['--plot', '/nonexistent/bode.png'], r'argument --plot: no directory /nonexistent'),
    (['--robot', 'ur5e', '--command-delay', '-1'], r'argument --command-delay: -1 is too '
                                                   r'small'),
    (['--robot', 'ur5e', '--velocity-filter-hz', 'nan'], r'argument --velocity-filter-hz'),
    (['--robot', 'nosuch'], r"argument --robot: 'nosuch' is not a choice"),
    (['--control-period', '0'], r'argument --control-period: 0 is too small'),
    (['--json', 'x'], r'unrecognized arguments: x'),
])
def test_bad_input_is_one_line_naming_the_argument_and_exit_2(argv, match, capsys):
    status, out, err = run_cli(['margins', *argv], capsys)
    assert status == 2 and out == ''
    assert err.count('\n') == 1 and err.startswith('mjopd margins: error: ')
    assert re.search(match, err.rstrip('\n').removeprefix('mjopd margins: error: '))


@pytest.mark.parametrize('argv, match', [
    (['--robot', 'panda', '--kp', '1,1,1,1,1,1,1', '--kd', '1,1,1,1,1,1,1e13'],
     r'^argument --kd: kd of panda_joint7 is 1e\+13; expected a gain from 0 to 1e\+12$'),
])
def test_main_raises_a_usage_error_before_any_analysis(argv, match, monkeypatch):
    args = build_parser().parse_args(['margins', *argv])
    monkeypatch.setattr(margins_cli, 'task_loops', lambda *a: pytest.fail('analysed'))
    with pytest.raises(UsageError, match=match):
        margins_cli.main(args)


def test_a_subprocess_with_a_bad_payload_exits_2_without_a_traceback():
    run = subprocess.run([sys.executable, '-m', 'mjopd_ros.cli', 'margins', '--robot', 'panda',
                          '--payload', '-1'], capture_output=True, text=True, timeout=120)
    assert run.returncode == 2 and run.stdout == ''
    assert run.stderr.startswith('mjopd margins: error: argument --payload: -1 is too small')
    assert 'Traceback' not in run.stderr and run.stderr.count('\n') == 1


def test_bad_payload_type_raises_with_what_is_allowed():
    with pytest.raises(argparse.ArgumentTypeError, match=r'-0.5 is too small; expected 1 to 64'):
        margins_cli.payload_list('1,-0.5')
    assert margins_cli.payload_list('0,5,5') == (0.0, 5.0)


@pytest.mark.parametrize('argv', [[], ['--robot', 'panda']])
def test_plot_writes_a_png_of_every_joint(argv, tmp_path, capsys):
    path = tmp_path / 'bode.png'
    status, out, err = run_cli(['margins', *argv, '--plot', str(path)], capsys)
    assert status == 0 and err == ''
    assert f'Bode plots: {path}' in out
    data = path.read_bytes()
    assert data.startswith(PNG) and len(data) > 20_000
    width, height = int.from_bytes(data[16:20], 'big'), int.from_bytes(data[20:24], 'big')
    joints = 7 if argv else 2
    assert width > 1000 and height > 200 * joints


def test_bode_curve_crosses_0_db_at_the_crossover_with_the_phase_of_the_margin():
    task = profiled_task('panda')
    kp, kd = holding_gains(task)
    loops = task_loops(task)
    margins = task_margins(task, kp, kd)
    for j, joint in enumerate(task.joints):
        curve = bode_curve(loops[joint], margins[joint], kp[j], kd[j])
        m = curve.margins
        assert np.all(np.diff(curve.hz) > 0) and curve.hz[-1] < 0.5 / task.control_period
        assert curve.hz[0] < m.crossover_hz / 50.0
        at = np.searchsorted(curve.hz, m.crossover_hz)
        assert curve.hz[at] == pytest.approx(m.crossover_hz, rel=1e-12)
        assert curve.magnitude_db[at] == pytest.approx(0.0, abs=1e-6)
        assert math.remainder(curve.phase_deg[at] + 180.0 - m.pm_deg, 360.0) == \
            pytest.approx(0.0, abs=1e-6)
        if m.gm_hz is not None and m.gm_hz < 0.5 / task.control_period * (1 - 1e-6):
            at = np.searchsorted(curve.hz, m.gm_hz)
            assert -curve.magnitude_db[at] == pytest.approx(m.gm_db, abs=1e-6)
        assert (curve.sample, curve.payload_kg) == (margins[joint].worst_sample,
                                                    margins[joint].worst_payload_kg)


def test_robots_json_has_the_profile_of_every_shipped_robot(capsys):
    status, out, err = run_cli(['robots', '--json'], capsys)
    assert status == 0 and err == ''
    entries = {e['name']: e for e in json.loads(out)}
    assert list(entries) == list(SHIPPED)
    for name, entry in entries.items():
        assert list(entry['profile']) == list(KEYS)
        assert entry['profile'] == profile_dict(robot_profile(name))
    values = yaml.safe_load(robot_path('ur5e').with_name('ur5e.profile.yaml').read_text())
    values.pop('source')
    assert entries['ur5e']['profile'] == values
    assert entries['ur5e']['profile']['control_period'] == 0.002
    assert entries['panda']['profile']['gravity_compensation'] is True
    assert entries['paper_2dof']['profile'] == {
        'control_period': 0.001, 'encoder_counts': 0, 'position_noise': 0.0,
        'velocity_estimate': 'exact', 'velocity_filter_hz': 0.0, 'command_delay': 0,
        'torque_rate_limit': 0.0, 'gravity_compensation': False}


@st.composite
def scaled_arms(draw):
    """Return the two-joint URDF of test_urdf with random masses, inertias and damping."""
    def value():
        return repr(draw(st.floats(1e-4, 1e3)))
    text = edit('<mass value="2"/>', f'<mass value="{value()}"/>')
    text = edit('<mass value="1"/>', f'<mass value="{value()}"/>', text)
    text = edit('iyy="0.02"', f'iyy="{value()}"', text)
    damping = draw(st.sampled_from(['0', '1e-6', '0.5', '300']))
    return edit('damping="0.5"', f'damping="{damping}"', text)


@settings(max_examples=25, deadline=None, derandomize=True,
          suppress_health_check=list(HealthCheck))
@given(st.one_of(scaled_arms(), urdf_mutations()), st.integers(0, 4),
       st.sampled_from(['exact', 'difference']),
       st.sampled_from(['0', '0.01', '50', '1e5']), st.sampled_from(['0', '1e-9', '30', '1e12']),
       st.sampled_from(['0', '0.5', '1000']))
def test_no_traceback_on_random_urdfs_profiles_and_gains(text, delay, velocity, cutoff, gain,
                                                         payload):
    with tempfile.TemporaryDirectory() as folder:
        urdf, png = os.path.join(folder, 'arm.urdf'), os.path.join(folder, 'bode.png')
        with open(urdf, 'w', encoding='utf-8') as f:
            f.write(text)
        argv = ['margins', '--urdf', urdf, '--command-delay', str(delay), '--velocity-estimate',
                velocity, '--velocity-filter-hz', cutoff, '--payload', payload, '--kp',
                f'{gain},{gain}', '--kd', f'{gain},1', '--ki', f'0,{gain}', '--plot', png,
                '--json']
        out, err = io.StringIO(), io.StringIO()
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                status = cli.main(argv)
            except SystemExit as exit_request:
                status = exit_request.code
        if status == 2:
            assert out.getvalue() == '' and err.getvalue().count('\n') == 1
            assert err.getvalue().startswith('mjopd margins: error: argument ')
        else:
            assert status == 0 and err.getvalue() == ''
            joints = json.loads(out.getvalue())['joints']
            assert len(joints) == 2 and all(set(e) == set(JOINT_KEYS) for e in joints.values())
            with open(png, 'rb') as f:
                assert f.read(8) == PNG


def test_bench_core_times_the_margins_and_can_leave_the_ga_out(capsys):
    status, out, err = run_cli(['bench', 'core', '--robot', 'panda', '--rollouts', '1',
                                '--ga-runs', '0', '--margins-runs', '2', '--json'], capsys)
    assert status == 0 and err == ''
    result = json.loads(out)
    assert result['ga_s'] is None and result['ga_evaluations'] is None
    assert len(result['joints']) == 7 and result['margins_ms'] > 0
