"""
The motion figure (``motion.png``): the tuned rollout drawn as the arm, for any robot.

It renders for the paper arm (its shipped URDF), the UR5e and the Panda (a strip of
poses and the tool error axes, the file written); the tool error is exactly 0 where the
record tracks exactly; the projection plane is the plane of the motion; a bag without
a URDF gets no figure and report.md says why.
"""

from types import SimpleNamespace

import numpy as np
import pytest

from mjopd_ros.core.rollout import for_robot, RolloutRecord, simulate  # noqa: I100
from mjopd_ros.report import evaluate, motion
from mjopd_ros.robots.catalog import load_robot
from mjopd_ros.robots.models import paper_robot

PNG = b'\x89PNG\r\n\x1a\n'
GAINS = {'paper_2dof': ([200.0, 50.0], [20.0, 5.0]), 'panda': ([200.0] * 7, [20.0] * 7),
         'ur5e': ([50536.0, 110678.0, 93060.0, 2634.0, 141.8, 51.8],  # Our ZN gains.
                  [148.3, 316.9, 126.6, 4.19, 0.582, 0.0803])}


def _robot(name):
    return paper_robot() if name == 'paper_2dof' else load_robot(name)


def _task(name):
    return for_robot(_robot(name), duration=0.2)


@pytest.mark.parametrize('name', ['paper_2dof', 'ur5e', 'panda'])
def test_the_motion_figure_renders_for_any_arm(tmp_path, name):
    task = _task(name)
    n = len(task.start)
    record = simulate(task, *GAINS[name])
    assert record.ok
    kinematics, tool, why = motion.motion_source(task.robot, task.joints)
    assert why is None
    path = tmp_path / motion.MOTION_FIGURE
    figure = motion.motion_figure(path, kinematics, record, tool, title=name)
    assert path.read_bytes()[:8] == PNG
    assert len(figure.axes) == motion.POSES + 1
    strip, error = figure.axes[:-1], figure.axes[-1]
    assert [ax.get_title() for ax in strip][0] == 't = 0 s'
    assert error.get_xlabel() == 't (s)' and '(mm)' in error.get_ylabel()
    links = motion.chain_links(kinematics, tool or motion.deepest_link(kinematics))
    assert links[0] == kinematics.root and len(links) >= n + 1
    y = error.lines[0].get_ydata()
    assert len(y) == record.q.shape[0] and np.all(y >= 0) and np.max(y) > 0


@pytest.mark.parametrize('name', ['paper_2dof', 'ur5e', 'panda'])
def test_the_tool_error_is_zero_where_the_record_tracks_exactly(tmp_path, name):
    task = _task(name)
    traj = task.trajectory
    exact = RolloutRecord.from_arrays(traj, traj.position, traj.velocity,
                                      np.zeros_like(traj.position))
    kinematics, tool, _ = motion.motion_source(task.robot, task.joints)
    links = motion.chain_links(kinematics, tool or motion.deepest_link(kinematics))
    actual = motion.chain_points(kinematics, links, exact.q)
    desired = motion.chain_points(kinematics, links, exact.q_des)
    assert np.array_equal(motion.tool_error_mm(actual[:, -1], desired[:, -1]),
                          np.zeros(traj.n_samples))
    figure = motion.motion_figure(tmp_path / 'm.png', kinematics, exact, tool)
    assert np.array_equal(figure.axes[-1].lines[0].get_ydata(), np.zeros(traj.n_samples))
    # The tool point is where Pinocchio puts the tool link.
    k = traj.n_samples // 2
    assert np.allclose(actual[k, -1], kinematics.position(links[-1], exact.q[k]), atol=1e-12)


def test_the_paper_arm_is_drawn_in_its_plane_with_up_as_v():
    task = _task('paper_2dof')
    kinematics, tool, _ = motion.motion_source(task.robot, task.joints)
    record = simulate(task, [200.0, 50.0], [20.0, 5.0])
    links = motion.chain_links(kinematics, tool or motion.deepest_link(kinematics))
    assert links == ['base_link', 'link1', 'link2', 'tool']
    plane = motion.motion_plane(motion.chain_points(kinematics, links, record.q))
    normal = np.cross(plane[0], plane[1])
    assert abs(abs(normal[1]) - 1.0) < 1e-9  # Its joints turn about y: the x-z plane.
    assert np.allclose(plane[1], [0.0, 0.0, 1.0])


def test_a_planar_motion_is_found_by_pca():
    t = np.linspace(0.0, 1.0, 50)
    circle = np.stack([np.cos(t), np.sin(t), np.zeros_like(t)], axis=1)
    points = np.stack([np.zeros_like(circle), 0.5 * circle, circle], axis=1)
    rotation = np.array([[1.0, 0.0, 0.0], [0.0, 0.6, -0.8], [0.0, 0.8, 0.6]])
    plane = motion.motion_plane(points @ rotation.T)
    normal = np.cross(plane[0], plane[1])
    assert np.allclose(np.abs(normal @ rotation[:, 2]), 1.0)
    assert np.allclose(plane @ plane.T, np.eye(2), atol=1e-12)


def test_a_bag_without_a_urdf_gets_no_figure_and_says_why(tmp_path):
    kinematics, tool, why = motion.motion_source(SimpleNamespace(name='old', urdf=None),
                                                 ('a', 'b'))
    assert kinematics is None and 'no URDF' in why
    task = _task('paper_2dof')
    record = simulate(task, [200.0, 50.0], [20.0, 5.0])
    entry = {'label': 'mj-opd', 'record': record, 'gains': {'joint1': {'p': 1, 'd': 2}}}
    old = SimpleNamespace(settings={}, task=SimpleNamespace(robot=SimpleNamespace(urdf=None)),
                          rollout={'mj-opd': entry}.get)
    names, note = evaluate.motion_figure(old, tmp_path)
    assert names == [] and note.startswith("No motion figure: the bag's settings hold no URDF")
    paper = SimpleNamespace(settings={}, task=task, rollout={'mj-opd': entry}.get)
    names, note = evaluate.motion_figure(paper, tmp_path)
    assert names == [motion.MOTION_FIGURE] and note is None
    assert (tmp_path / motion.MOTION_FIGURE).read_bytes()[:8] == PNG
    none = SimpleNamespace(settings={}, task=task, rollout={}.get)
    assert evaluate.motion_figure(none, tmp_path)[1].startswith('No motion figure: the tuned')


@pytest.mark.parametrize('axis, up, words', [
    ((1.0, 0.0, 0.0), False, "along the base's x, m"),
    ((0.0, 0.0, 1.0), True, "up (the base's z), m"),
    ((0.0, -1.0, 0.0), False, "along the base's -y, m"),
    ((-0.06, 0.97, -0.25), False, 'along -0.06 x + 0.97 y - 0.25 z of the base, m'),
])
def test_the_strip_axes_are_named_in_words(axis, up, words):
    assert motion.axis_words(np.array(axis), up) == words


def test_the_legend_is_the_figure_s_and_readable(tmp_path):
    task = _task('paper_2dof')
    kinematics, tool, _ = motion.motion_source(task.robot, task.joints)
    figure = motion.motion_figure(tmp_path / 'm.png', kinematics,
                                  simulate(task, *GAINS['paper_2dof']), tool)
    legend = figure.legends[0]
    assert [t.get_text() for t in legend.get_texts()] == [
        'tool path, desired', 'tool path, actual', 'arm, desired', 'arm, actual',
        'tool point, actual']
    assert min(t.get_fontsize() for t in legend.get_texts()) >= 9
    assert figure.axes[0].get_ylabel() == "up (the base's z), m"
    assert figure.axes[motion.POSES // 2].get_xlabel() == "along the base's x, m"
