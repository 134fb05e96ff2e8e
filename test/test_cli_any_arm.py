"""The ``mjopd`` verbs on any serial arm: --robot/--urdf, per-joint flags, robots, tune."""

import csv
import json
import re

from mjopd_ros.core.rollout import for_robot, simulate
from mjopd_ros.core.ziegler_nichols import holding_gains
from mjopd_ros.robots.catalog import robot_path, SHIPPED
from mjopd_ros.robots.models import robot_model
import numpy as np
import pytest
from test_bad_input import run_cli

UR5E = ('shoulder_pan_joint', 'shoulder_lift_joint', 'elbow_joint', 'wrist_1_joint',
        'wrist_2_joint', 'wrist_3_joint')


def test_robots_json_lists_every_shipped_robot(capsys):
    status, out, err = run_cli(['robots', '--json'], capsys)
    assert status == 0 and err == ''
    entries = json.loads(out)
    assert [e['name'] for e in entries] == list(SHIPPED)
    ur5e = entries[SHIPPED.index('ur5e')]
    assert set(ur5e) == {'name', 'urdf', 'joints', 'torque_limits', 'payload_kg',
                         'default_task', 'profile'}
    assert tuple(ur5e['joints']) == UR5E
    assert ur5e['torque_limits'] == [150.0, 150.0, 150.0, 28.0, 28.0, 28.0]
    assert ur5e['payload_kg'] == 5.0 and ur5e['urdf'] == str(robot_path('ur5e'))
    assert set(ur5e['default_task']) == {'start', 'goal', 'duration'}
    assert len(entries[SHIPPED.index('panda')]['joints']) == 7


@pytest.mark.parametrize('argv, match', [
    (['rollout', '--robot', 'ur5e', '--kp', '1,2', '--kd', '1,2'],
     r'argument --kp: 2 values given; expected 6, one per joint of ur5e'),
    (['rollout', '--robot', 'panda', '--start', '0,0'],
     r'argument --start: 2 values given; expected 7, one per joint of panda'),
    (['rollout', '--robot', 'ur5e', '--gains', 'zn-pd-paper'],
     r"argument --gains: zn-pd-paper is the paper arm's"),
    (['rollout', '--robot', 'nosuch'], r"argument --robot: 'nosuch' is not a choice"),
    (['rollout', '--robot', 'ur5e', '--urdf', 'x.urdf'], r'not allowed with argument'),
    (['rollout', '--urdf', '/nonexistent.urdf'], r'argument --urdf: cannot read'),
    (['rollout', '--robot', 'ur5e', '--goal', '9,0,0,0,0,0'],
     r'argument --goal: goal of shoulder_pan_joint 9 rad is outside its limits'),
    (['zn', '--robot', 'ur5e', '--kp', '1,2,3,4,5,6', '--kd', '1'],
     r'argument --kd: 1 values given; expected 6'),
    (['tune', '--robot', 'ur5e', '--joint-order', 'elbow_joint,wrist_1_joint'],
     r'argument --joint-order: elbow_joint,wrist_1_joint does not name every joint once'),
    (['tune', '--robot', 'ur5e', '--zn-source', 'paper'],
     r"argument --zn-source: paper is the paper arm's ZN-PD gains; expected ours"),
    (['rollout', '--kp', '1,2,3', '--kd', '1,2,3'], r'argument --kp: 3 values given'),
    (['bench', 'core', '--urdf', '/nonexistent.urdf'], r'argument --urdf: cannot read'),
    (['bench', 'core', '--robot', 'ur5e', '--urdf', 'x.urdf'], r'not allowed with argument'),
])
def test_per_joint_flags_are_counted_and_checked(argv, match, capsys):
    status, out, err = run_cli(argv, capsys)
    assert status == 2 and out == ''
    verb = ' '.join(argv[:2]) if argv[0] == 'bench' else argv[0]
    assert err.count('\n') == 1 and err.startswith(f'mjopd {verb}: error: ')
    assert re.search(match, err), err


def test_a_bad_urdf_file_is_one_line_naming_the_element(tmp_path, capsys):
    path = tmp_path / 'arm.urdf'
    path.write_text(robot_path('ur5e').read_text().replace('type="revolute"',
                                                           'type="prismatic"', 1))
    status, out, err = run_cli(['rollout', '--urdf', str(path)], capsys)
    assert status == 2 and out == '' and err.count('\n') == 1
    assert 'argument --urdf:' in err and 'prismatic' in err and "'shoulder_pan_joint'" in err


def test_rollout_csv_and_json_name_the_urdf_joints(tmp_path, capsys):
    path = tmp_path / 'r.csv'
    status, out, _ = run_cli(['rollout', '--robot', 'ur5e', '--duration', '0.2', '--json',
                              '--sensing', 'ideal', '--csv', str(path)], capsys)
    assert status == 0
    report = json.loads(out)
    assert tuple(report['joints']) == UR5E and tuple(report['metrics']) == UR5E
    assert tuple(report['gains']) == UR5E
    with open(path, newline='') as f:
        rows = list(csv.reader(f))
    signals = ('q', 'qd', 'tau', 'q_des', 'qd_des')
    assert rows[0] == ['t'] + [f'{s}_{j}' for s in signals for j in UR5E]
    task = for_robot(robot_model('ur5e'), duration=0.2, control_period=0.002)  # its profile's
    record = simulate(task, *holding_gains(task))
    assert len(rows) == 1 + record.t.size
    assert np.array_equal(np.array(rows[-1][1:7], dtype=float), record.q[-1])


def test_the_same_urdf_by_file_and_by_name_gives_the_same_rollout(capsys):
    by_name = run_cli(['rollout', '--robot', 'panda', '--duration', '0.2', '--json'], capsys)
    # A user's URDF gets the typical profile unless --profile names one: the Panda's.
    profile = robot_path('panda').with_suffix('.profile.yaml')
    by_file = run_cli(['rollout', '--urdf', str(robot_path('panda')), '--duration', '0.2',
                       '--profile', str(profile), '--json'], capsys)
    assert by_name[0] == by_file[0] == 0
    a, b = json.loads(by_name[1]), json.loads(by_file[1])
    assert a.pop('robot') == 'panda' and b.pop('robot') == 'panda'
    assert a == b


def test_tune_any_arm_in_process_gives_gains_for_every_joint(tmp_path, capsys):
    out_file = tmp_path / 'g.yaml'
    argv = ['tune', '--robot', 'ur5e', '--duration', '0.3', '--population', '4',
            '--generations', '2', '--json', '--out', str(out_file),
            '--joint-order', ','.join(UR5E[::-1][:3] + UR5E[:3])]
    status, out, err = run_cli(argv, capsys)
    assert status == 0, err
    summary = json.loads(out)
    assert tuple(summary['gains']) == UR5E
    assert list(summary['history']) == list(UR5E[::-1][:3] + UR5E[:3])
    assert set(summary['improved']) == set(UR5E)
    status, out, _ = run_cli(['rollout', '--robot', 'ur5e', '--duration', '0.3',
                              '--gains-file', str(out_file), '--json'], capsys)
    assert status == 0
    assert json.loads(out)['gains'] == {j: {'p': g['p'], 'd': g['d']}
                                        for j, g in summary['gains'].items()}
