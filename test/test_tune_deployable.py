"""
``mjopd tune`` on a robot's hardware: margins, the final check, what is written.

docs/design.md section 10 as a user meets it: the margin flags refuse what they do not
allow (one line, exit 2); a URDF robot's tuning has its constraint, profile, task,
reference and final check in ``--json`` and its margins met or its reference kept; a
set that fails the final check is not written and the run exits 1 with one line naming
the joints; the paper's arm keeps its reproduction (no constraint unless asked).
"""

import json

import pytest
from test_bad_input import run_cli

from mjopd_ros.core.constraint import MarginConstraint  # noqa: I100
from mjopd_ros.core.hardware_profile import profile_dict
from mjopd_ros.core.rollout import for_robot
from mjopd_ros.robots.models import robot_model
from mjopd_ros.robots.profiles import robot_profile

SMALL = ['--duration', '0.3', '--population', '4', '--generations', '2']


@pytest.mark.parametrize('argv, message', [
    (['--min-phase-margin', 'abc'],
     "argument --min-phase-margin: 'abc' is not a number; expected a number from 0 to 90 "
     'deg, or none'),
    (['--min-phase-margin', '91'], 'argument --min-phase-margin: 91 is out of range'),
    (['--min-phase-margin', 'nan'], 'argument --min-phase-margin: nan is out of range'),
    (['--min-gain-margin', '-1'], 'argument --min-gain-margin: -1 is out of range; expected '
     'a number from 0 to 40 dB, or none'),
    (['--min-gain-margin', '1e400'], 'argument --min-gain-margin: inf is out of range'),
    (['--sweeps', '0'], 'argument --sweeps: 0 is out of range; expected an integer from 1 '
     'to 5'),
    (['--sweeps', '9' * 30], 'argument --sweeps: 9999'),
    (['--sweeps', 'x'], "argument --sweeps: 'x' is not an integer"),
    (['--robot', 'ur5e', '--min-phase-margin', '89', '--min-gain-margin', '39'],
     'argument --min-phase-margin: no gains of the bandwidth rule give shoulder_pan_joint'),
    (['--bounds', 'margins'], 'argument --bounds: margins is the region that meets the '
     'margin constraint'),
    (['--robot', 'ur5e', '--backend', 'graph', '--sweeps', '2'],
     'argument --sweeps: the tuner node runs one sweep'),
])
def test_bad_margin_flags_are_one_line_and_exit_2(argv, message, capsys):
    status, out, err = run_cli(['tune', *argv, *SMALL], capsys)
    assert status == 2 and out == '', err
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith('mjopd tune: error: ') and message in lines[0]


def test_a_urdf_robot_is_tuned_for_its_margins_and_checked_together(tmp_path, capsys):
    out = tmp_path / 'g.yaml'
    status, text, err = run_cli(['tune', '--robot', 'ur5e', *SMALL, '--json', '--out',
                                 str(out)], capsys)
    assert status == 0, err
    summary = json.loads(text)
    profile = robot_profile('ur5e')
    task = for_robot(robot_model('ur5e'), duration=0.3, control_period=profile.control_period,
                     sensing=profile.sensing)
    assert summary['profile'] == profile_dict(task)
    assert summary['task'] == {'start': list(task.start), 'goal': list(task.goal),
                               'duration': 0.3}
    assert summary['constraint'] == {'min_pm_deg': 45.0, 'min_gm_db': 6.0}
    final = summary['final']
    assert final['status'] == 'passed' and out.exists()
    assert final['together']['stable'] and final['plants']['count'] == 16
    constraint = MarginConstraint(task)
    gains = summary['gains']
    for joint in task.joints:
        feasible, _, margins = constraint.check(joint, gains[joint]['p'], gains[joint]['d'])
        assert feasible and final['margins'][joint] == margins.as_dict()
        assert summary['improved'][joint] == (final['cost'][joint]
                                              < final['reference_cost'][joint])
        assert summary['reference'][joint]['source'] in ('zn', 'bandwidth')
    edges = [h for h in summary['at_bound'] if h['bound'] != 'margin']
    assert all(h['bound'] == 'lower' for h in edges)  # never the box's upper edge


def test_a_set_that_fails_the_final_check_is_not_written(tmp_path, capsys):
    out, jtc = tmp_path / 'g.yaml', tmp_path / 'jtc.yaml'
    # Gains with a PM of 60 to 66 deg, asked for 80: the GA finds nothing better in the box.
    gains = ['--kp', '375,1466,445,6.5,0.87,0.2', '--kd', '78,180,62,1.8,0.44,0.014']
    status, text, err = run_cli(['tune', '--robot', 'ur5e', *SMALL, *gains, '--bounds', 'fixed',
                                 '--min-phase-margin', '80', '--sweeps', '1', '--out',
                                 str(out), '--ros2-control', str(jtc), '--quiet'], capsys)
    assert status == 1 and not out.exists() and not jtc.exists()
    errors = [line for line in err.splitlines() if line.startswith('mjopd tune: error:')]
    assert len(errors) == 1 and 'the final check of all joints together failed' in errors[0]
    assert 'no gains file written' in errors[0] and 'shoulder_pan_joint' in errors[0]
    assert 'kept its reference gains' in text.splitlines()[0]


def test_the_paper_arm_has_no_constraint_unless_asked(capsys):
    status, text, _ = run_cli(['tune', *SMALL, '--json'], capsys)
    summary = json.loads(text)
    assert status == 0 and 'constraint' not in summary and summary['final']['margins'] is None
    status, text, _ = run_cli(['tune', *SMALL, '--json', '--min-phase-margin', '30',
                               '--min-gain-margin', 'none'], capsys)
    summary = json.loads(text)
    assert status == 0 and summary['constraint'] == {'min_pm_deg': 30.0, 'min_gm_db': None}


def test_initial_gains_whose_reference_rollout_diverges_are_a_usage_error(capsys):
    wild = ['--kp', '1e6,1e6,1e6,1e6,1e6,1e6', '--kd', '1,1,1,1,1,1', '--bounds', 'fixed']
    status, out, err = run_cli(['tune', '--robot', 'ur5e', *SMALL, *wild], capsys)
    assert status == 2 and out == '' and len(err.splitlines()) == 1
    assert err.startswith('mjopd tune: error: argument --kp: the reference rollout did not '
                          'complete (diverged)')


def test_a_task_that_does_not_move_a_joint_is_refused_unless_allowed(capsys):
    still = ['--robot', 'ur5e', '--start', '0,0,0,0,0,0', '--goal', '0.5,0,0.3,0.3,0.3,0.3']
    status, out, err = run_cli(['rollout', *still, '--duration', '0.1'], capsys)
    assert status == 2 and out == ''
    assert err.strip() == ('mjopd rollout: error: argument --goal: the task moves '
                           'shoulder_lift_joint by 0 rad, less than 0.05 rad; expected a task '
                           'that moves every joint (--start/--goal), or --allow-still '
                           'shoulder_lift_joint')
    status, out, err = run_cli(['rollout', *still, '--duration', '0.1', '--allow-still',
                                'shoulder_lift_joint'], capsys)
    assert status == 0, err
    status, out, err = run_cli(['rollout', *still, '--allow-still', 'elbow'], capsys)
    assert status == 2 and "argument --allow-still: 'elbow' is not a joint of ur5e" in err


def test_rollout_says_where_the_torque_sits_at_its_limit(capsys):
    from mjopd_ros.core.final_check import torque_flags
    from mjopd_ros.core.rollout import simulate
    from mjopd_ros.core.ziegler_nichols import holding_gains

    status, out, _ = run_cli(['rollout', '--robot', 'ur5e', '--duration', '0.3', '--json'],
                             capsys)
    report = json.loads(out)
    profile = robot_profile('ur5e')
    task = for_robot(robot_model('ur5e'), duration=0.3, control_period=profile.control_period,
                     sensing=profile.sensing)
    fraction, chatter = torque_flags(simulate(task, *holding_gains(task)).tau,
                                     task.robot.torque_limits)
    assert status == 0 and report['torque'] == {
        'at_limit_fraction': dict(zip(task.joints, fraction.tolist())),
        'chatter': [j for j, c in zip(task.joints, chatter) if c]}
    assert report['units']['cost_terms'] == {'E': 'rad s', 'J': 'rad/s^2', 'T': 'N m s',
                                             'dT': 'N m'}
    status, out, _ = run_cli(['rollout', '--robot', 'ur5e', '--duration', '0.3'], capsys)
    limited = [f'{j} {100 * f:.1f} % of the samples' for j, f in zip(task.joints, fraction)
               if f > 0]
    assert limited and out.splitlines()[1] == 'torque at its limit: ' + ', '.join(limited)
    assert 'raw term dT      N m ' in out and 'unitless' not in out


@pytest.mark.ros
@pytest.mark.parametrize('controller', ['pd', 'pid'])
def test_the_tuner_node_tunes_and_checks_as_mjopd_tune(controller, capsys):
    from mjopd_ros.cli.args import ArgumentParser
    from mjopd_ros.cli.options import task_from_args
    from mjopd_ros.cli.tune import add_arguments, tuner_parameters
    from mjopd_ros.tuner.run import run_tuner

    argv = ['--robot', 'ur5e', '--population', '6', '--generations', '4',  # a margin hit
            '--controller', controller]
    parser = ArgumentParser()
    add_arguments(parser)
    args = parser.parse_args(argv)
    parameters = tuner_parameters(args, task_from_args(args))
    assert parameters['bounds'] == 'margins' and parameters['min_phase_margin'] == 45.0
    status, node = run_tuner(dict(parameters, backend='inprocess', compare=False))
    cli_status, out, _ = run_cli(['tune', *argv, '--json', '--sweeps', '1'], capsys)
    assert status == cli_status == 0
    assert node.final == json.loads(out)  # the same gains, margins and final check
    assert controller == 'pid' or any(h['bound'] == 'margin' for h in node.final['at_bound'])


@pytest.mark.slow
@pytest.mark.parametrize('robot', ['ur5e', 'panda'])
def test_every_shipped_robots_default_tune_passes_on_every_sampled_plant(robot, capsys):
    status, out, err = run_cli(['tune', '--robot', robot, '--json'], capsys)
    assert status == 0, err
    summary = json.loads(out)
    final = summary['final']
    assert final['status'] == 'passed' and final['together']['stable']
    assert final['plants']['count'] == 16
    assert final['plants']['diverged'] == final['plants']['chatter'] == 0
    assert final['chatter'] == [] and not final['diverged']
    for joint, m in final['margins'].items():
        assert m['stable'] and m['pm_deg'] >= 45.0 and (m['gm_db'] is None or m['gm_db'] >= 6)
        assert final['cost'][joint] <= final['reference_cost'][joint]
