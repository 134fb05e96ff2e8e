"""
``mjopd compare`` on any arm and for PID (issue 17 item 5, issue 20 item 2).

A URDF robot's tables are named by its joints, without the paper's columns, and its GA is
``mjopd tune``'s (our ZN gives the initial gains and intervals); ``--controller pid``
compares ZN-PID with a PID GA; the paper arm's output is what it was before (the
columns of the four gains, ``tables_json`` of the paper's joints).
"""

import json

from mjopd_ros.cli.zn import run_zn
from mjopd_ros.core import gains as gains_mod
from mjopd_ros.core.metrics import metrics
from mjopd_ros.core.paper import JOINT_NAMES
from mjopd_ros.core.rollout import simulate
from mjopd_ros.core.ziegler_nichols import zn_pid_gains
from mjopd_ros.report.evaluate import tables_json
from mjopd_ros.report.tables import column
from mjopd_ros.robots.models import paper_task
import numpy as np
import pytest
from test_bad_input import run_cli

UR5E = ('shoulder_pan_joint', 'shoulder_lift_joint', 'elbow_joint', 'wrist_1_joint',
        'wrist_2_joint', 'wrist_3_joint')
SMALL = ['--population', '4', '--generations', '2']


def _json(argv, capsys):
    status, out, err = run_cli(argv, capsys)
    assert status == 0, err
    return json.loads(out)


def _rows_by_quantity(data):
    out = {}
    for r in data['rows']:
        out.setdefault((r['table'], r['quantity']), []).append(r['joint'])
    return out


def test_ur5e_tables_have_a_row_per_joint_and_no_paper_columns(capsys):
    data = _json(['compare', '--robot', 'ur5e', *SMALL, '--json'], capsys)
    assert [c['role'] for c in data['columns']] == ['zn-pd', 'mj-opd']
    by_quantity = _rows_by_quantity(data)
    assert len({table for table, _ in by_quantity}) == 6
    for joints in by_quantity.values():
        assert tuple(joints) == UR5E  # 6 rows, chain order, the UR5e's names
    assert data['paper'] == {}
    assert all(r['paper'] == {'ZN-PD': None, 'MJ-OPD': None} for r in data['rows'])
    assert list(data['zn']) == list(UR5E)
    assert 'margins bounds (the margin-feasible region' in data['mj_opd_source']
    # The GA is mjopd tune's: the same gains.
    tuned = _json(['tune', '--robot', 'ur5e', *SMALL, '--json'], capsys)['gains']
    mj = data['columns'][1]
    assert mj['kp'] == [tuned[j]['p'] for j in UR5E]
    assert mj['kd'] == [tuned[j]['d'] for j in UR5E]
    zn = data['columns'][0]
    assert zn['kp'] == [data['zn'][j]['kp'] for j in UR5E]


def test_ur5e_markdown_names_its_joints_without_paper_columns(capsys):
    status, out, err = run_cli(['compare', '--robot', 'ur5e', '--population', '2',
                                '--generations', '1'], capsys)
    assert status == 0, err
    assert out.startswith('# MJ-OPD against ZN-PD on ur5e (the default task)')
    assert 'paper:' not in out and 'as paper' not in out
    assert all(f'| {j} |' in out for j in UR5E)


def test_the_paper_arms_json_is_what_it_was(capsys):
    """The columns and tables as the command built them before it took any arm."""
    data = _json(['compare', *SMALL, '--json'], capsys)
    summary = _json(['tune', *SMALL, '--json'], capsys)
    task = paper_task()
    zn = run_zn(task, type('Args', (), {'step': 0.001})(), gains_mod.preset('zn-pd-paper'))
    tuned = summary['gains']
    controllers = [
        ('ZN-PD (paper gains)', *gains_mod.preset('zn-pd-paper')),
        ('ZN-PD (our ZN)', tuple(zn[j].kp for j in JOINT_NAMES),
         tuple(zn[j].kd for j in JOINT_NAMES)),
        ('MJ-OPD (our GA)', tuple(tuned[j]['p'] for j in JOINT_NAMES),
         tuple(tuned[j]['d'] for j in JOINT_NAMES)),
        ('MJ-OPD (paper gains)', *gains_mod.preset('mj-opd-paper'))]
    columns = [column(label, kp, kd, metrics(simulate(task, kp, kd)))
               for label, kp, kd in controllers]
    expected = json.loads(json.dumps(tables_json(columns)))
    assert {k: data[k] for k in expected} == expected
    assert set(data) == {'mj_opd_source', 'zn', *expected}
    assert data['mj_opd_source'] == (
        'in-process GA: seed 0, population 4, 2 generations, normalization reference, '
        f'fixed bounds (Kp [0, 10000], Kd [0, 1000]), {summary["evaluations"]} evaluations'
        + ('; at the edge of its interval: ' + ', '.join(
            f'{h["joint"]} K{h["gain"]} {h["bound"]}' for h in summary['at_bound'])
           if summary['at_bound'] else ''))


def test_pid_compares_zn_pid_with_a_pid_ga(capsys):
    data = _json(['compare', '--controller', 'pid', *SMALL, '--json'], capsys)
    assert data['controller'] == 'pid'
    labels = [c['label'] for c in data['columns']]
    assert labels == ['ours: paper ZN-PD gains', 'ours: our ZN-PID gains',
                      'ours: MJ-OPD (tuned)', 'ours: paper MJ-OPD gains']
    task = paper_task()
    zn = data['zn']
    table = [zn_pid_gains(type('R', (), zn[j])) for j in JOINT_NAMES]
    zn_col = data['columns'][1]
    assert zn_col['kp'] == pytest.approx([0.6 * zn[j]['ku'] for j in JOINT_NAMES], rel=1e-15)
    assert zn_col['kd'] == [g[2] for g in table]
    limits = task.robot.torque_limits
    assert data['integral']['ours: our ZN-PID gains'] == {
        j: {'i': table[n][1], 'i_clamp_max': limits[n], 'i_clamp_min': -limits[n]}
        for n, j in enumerate(JOINT_NAMES)}
    # Its metrics are the ZN-PID rollout's.
    kp, ki, kd = (np.array([g[m] for g in table]) for m in range(3))
    record = simulate(task, kp, kd, ki, -np.asarray(limits), np.asarray(limits))
    assert zn_col['metrics'] == json.loads(json.dumps(metrics(record)))
    # The GA is mjopd tune --controller pid's.
    tuned = _json(['tune', '--controller', 'pid', *SMALL, '--json'], capsys)['gains']
    assert data['columns'][2]['kp'] == [tuned[j]['p'] for j in JOINT_NAMES]
    assert data['integral']['ours: MJ-OPD (tuned)'] == {
        j: {k: tuned[j][k] for k in ('i', 'i_clamp_max', 'i_clamp_min')} for j in JOINT_NAMES}
    assert 'in-process GA (PID)' in data['mj_opd_source']
    assert 'ZN-PID gains x Kp 0.1-10, Ki 0-10, Kd 0.1-30' in data['mj_opd_source']


def test_pid_on_a_urdf_robot(capsys):
    data = _json(['compare', '--robot', 'ur5e', '--controller', 'pid', '--population', '2',
                  '--generations', '1', '--json'], capsys)
    assert [c['label'] for c in data['columns']] == ['ours: our ZN-PID gains',
                                                     'ours: MJ-OPD (tuned)']
    assert set(data['integral']['ours: MJ-OPD (tuned)']) == set(UR5E)
    assert all(tuple(j) == UR5E for j in _rows_by_quantity(data).values())


@pytest.mark.parametrize('argv, message', [
    (['compare', '--ki', '1,2'],
     'argument --ki: the initial integral term of a PID GA; expected --controller pid'),
    (['compare', '--i-clamp-max', '1,2'],
     'argument --i-clamp-max: the initial integral term of a PID GA; expected --controller '
     'pid'),
    (['compare', '--controller', 'pi'],
     "argument --controller: 'pi' is not a choice; expected one of pd, pid"),
    (['compare', '--robot', 'ur5e', '--gains', 'zn-pd-paper'],
     "argument --gains: zn-pd-paper is the paper arm's; expected --kp/--kd with one value "
     'per joint of ur5e'),
    (['compare', '--robot', 'ur5e', '--kp', '1,2', '--kd', '1,2'],
     'argument --kp: 2 values given; expected 6, one per joint of ur5e'),
    (['compare', '--robot', 'ur5e', '--gains-file', '{tmp}/paper.yaml'],
     'argument --gains-file: {tmp}/paper.yaml has no gains for shoulder_pan_joint'),
    (['compare', '--controller', 'pid', '--zn-source', 'paper'],
     "argument --zn-source: paper is the paper arm's ZN-PD gains; expected ours for PID "
     'tuning'),
])
def test_bad_values_are_one_line_and_exit_2(argv, message, tmp_path, capsys):
    from mjopd_ros.params.gains import write_gains

    write_gains(tmp_path / 'paper.yaml', *gains_mod.preset('mj-opd-paper'))
    argv = [a.format(tmp=tmp_path) for a in argv]
    status, out, err = run_cli(argv, capsys)
    assert status == 2 and out == ''
    assert err.count('\n') == 1
    assert err.startswith(f'mjopd compare: error: {message.format(tmp=tmp_path)}'), err
