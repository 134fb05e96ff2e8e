"""
``mjopd demo --robot NAME | --urdf FILE`` and ``mjopd bench graph --robot``: their flags.

The demo's graph run of another arm takes the tuner parameters of ``mjopd tune --backend
graph --mode zn+ga`` with the same robot and flags (so its GA equals the in-process one);
the paper arm's demo keeps its defaults. No ROS graph runs here.
"""

import argparse

import pytest

from mjopd_ros import demo  # noqa: I100
from mjopd_ros.bench import graph as bench_graph
from mjopd_ros.cli import tune as tune_cli
from mjopd_ros.cli.options import task_from_args


def _tune_parameters(flags):
    parser = argparse.ArgumentParser()
    tune_cli.add_arguments(parser)
    args = parser.parse_args(flags)
    return tune_cli.tuner_parameters(args, task_from_args(args))


def test_paper_arm_is_not_another_robot():
    args = demo.demo_parser().parse_args([])
    assert not demo.other_robot(args)
    assert args.duration is None and args.zn_source is None
    assert not demo.other_robot(demo.demo_parser().parse_args(['--robot', 'paper_2dof']))


def test_ur5e_run_takes_tune_parameters():
    args = demo.demo_parser().parse_args(['--robot', 'ur5e', '--seed', '3'])
    assert demo.other_robot(args)
    parameters, reading, robot = demo.robot_run(args)
    assert robot == 'ur5e'
    assert parameters == _tune_parameters(['--robot', 'ur5e', '--mode', 'zn+ga', '--seed', '3'])
    assert parameters['robot'] == 'ur5e' and parameters['mode'] == 'zn+ga'
    # The UR5e's profile (500 Hz); its intervals are the margin region (docs/design.md
    # section 10).
    assert reading == {'control_period': 0.002, 'substeps': 1, 'bounds': 'margins',
                       'normalization': 'reference'}


def test_ur5e_run_passes_the_given_flags():
    args = demo.demo_parser().parse_args(
        ['--robot', 'ur5e', '--duration', '0.5', '--population', '4', '--generations', '2',
         '--kp-factors', '0.5,4', '--normalization', 'none'])
    parameters, reading, _ = demo.robot_run(args)
    assert parameters == _tune_parameters(
        ['--robot', 'ur5e', '--mode', 'zn+ga', '--duration', '0.5', '--population', '4',
         '--generations', '2', '--kp-factors', '0.5,4', '--normalization', 'none'])
    assert parameters['task.duration'] == 0.5 and reading['normalization'] == 'none'


def test_urdf_file_run(tmp_path):
    from mjopd_ros.robots.models import robot_model

    path = tmp_path / 'arm.urdf'
    path.write_text(robot_model('ur5e').urdf)
    args = demo.demo_parser().parse_args(['--urdf', str(path)])
    parameters, _, robot = demo.robot_run(args)
    assert parameters == _tune_parameters(['--urdf', str(path), '--mode', 'zn+ga'])
    assert parameters['urdf'] == str(path) and robot


def test_paper_zn_source_refused_for_ur5e():
    from mjopd_ros.cli.args import UsageError

    args = demo.demo_parser().parse_args(['--robot', 'ur5e', '--zn-source', 'paper'])
    with pytest.raises(UsageError, match='zn-source'):
        demo.robot_run(args)
    assert demo.demo_main(['--robot', 'ur5e', '--zn-source', 'paper']) == 2


def test_demo_section_names_another_robot():
    info = {'robot': 'ur5e', 'workers': 2, 'seed': 0, 'population': 20, 'generations': 15,
            'record': 'best', 'rollouts': 10, 'retries': 0, 'failed': 0,
            'timings': {'total': 1.0}}
    assert '`mjopd demo`: ur5e, 2 worker graphs' in demo.demo_section(info)
    info['robot'] = demo.PAPER
    assert '`mjopd demo`: 2 worker graphs' in demo.demo_section(info)


def test_bench_graph_robot_flag():
    args, _ = bench_graph.parse_args(bench_graph.bench_parser(), ['--robot', 'ur5e', '--json'])
    assert args.robot == 'ur5e' and args.json
    assert bench_graph.bench_main(['--robot', 'nosuch']) == 2
