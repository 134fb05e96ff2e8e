"""
Readable figures at 2 and 7 joints: no tick label overlaps another (text bounding boxes).

Every figure of the report is drawn from constructed data for the paper's 2 joints and
for the Panda's 7; matplotlib's window extents of the visible tick labels of every axes
(colour bars included) must not overlap each other anywhere in the figure.
"""

from types import SimpleNamespace

from matplotlib.backends.backend_agg import FigureCanvasAgg
from mjopd_ros.core.paper import JOINT_NAMES
from mjopd_ros.report import figures
from mjopd_ros.report.tables import LABELS
from mjopd_ros.robots.models import paper_robot
import numpy as np
import pytest

PANDA = tuple(f'panda_joint{i}' for i in range(1, 8))
# Search intervals' upper edges: the paper arm's joint1 at 10x our ZN Kp, then the Panda's.
KP = (584839.0, 105606.0, 95252.5, 70385.8, 824.097, 11527.3, 4520.94)
KD = (4060.64, 1710.09, 1773.16, 969.133, 5.99055, 83.2338, 27.2368)


def tick_overlaps(figure):
    """Return the pairs of visible tick labels of ``figure`` whose bounding boxes overlap."""
    FigureCanvasAgg(figure)
    renderer = figure.canvas.get_renderer()
    figure.draw(renderer)
    boxes = []
    for ax in figure.axes:
        for labels, limits, at in ((ax.get_xticklabels(), ax.get_xlim(), 0),
                                   (ax.get_yticklabels(), ax.get_ylim(), 1)):
            low, high = sorted(limits)
            span = (high - low) * 1e-9
            boxes += [(label.get_text(), label.get_window_extent(renderer)) for label in labels
                      if label.get_visible() and label.get_text().strip()
                      and low - span <= label.get_position()[at] <= high + span]
    return [(a, b) for i, (a, box_a) in enumerate(boxes) for b, box_b in boxes[i + 1:]
            if box_a.overlaps(box_b)]


def _record(joints, seed):
    """Return a rollout record of ``joints`` to one goal, its error scaled by ``seed``."""
    t = np.arange(201) * 0.01
    s = t / t[-1]
    goal = np.linspace(0.2, 1.4, len(joints))
    q_des = np.outer(10 * s**3 - 15 * s**4 + 6 * s**5, goal)
    q = q_des + 1e-3 * seed * np.sin(3 * t)[:, None]
    grad = np.gradient
    return SimpleNamespace(t=t, dt=0.01, q=q, qd=grad(q, 0.01, axis=0), q_des=q_des,
                           qd_des=grad(q_des, 0.01, axis=0),
                           qdd_des=grad(grad(q_des, 0.01, axis=0), 0.01, axis=0),
                           jerk_des=grad(grad(grad(q_des, 0.01, axis=0), 0.01, axis=0),
                                         0.01, axis=0),
                           tau=80.0 * np.outer(s, goal) + seed, joints=tuple(joints))


def _landscape(joints):
    """Return GA-like candidates (half near the optimum), boxes and marks of ``joints``."""
    rng = np.random.default_rng(0)
    candidates, box, marks = [], {}, {LABELS['mj-opd']: {}, LABELS['zn-pd']: {}}
    for j, joint in enumerate(joints):
        kp_hi, kd_hi = KP[j % len(KP)], KD[j % len(KD)]
        best = np.array([0.6 * kp_hi, 0.3 * kd_hi])
        for i in range(60):
            kp, kd = (rng.uniform((0.0, 0.0), (kp_hi, kd_hi)) if i < 30
                      else best * (1 + rng.normal(0.0, 0.05, 2)))
            cost = 2.0 + 50 * ((kp - best[0]) / kp_hi) ** 2 + 80 * ((kd - best[1]) / kd_hi) ** 2
            candidates.append({'joint': joint, 'generation': 1 + i // 20, 'kp': kp, 'kd': kd,
                               'cost': cost})
        box[joint] = {'kp': (0.0, kp_hi), 'kd': (0.0, kd_hi)}
        marks[LABELS['mj-opd']][joint] = tuple(best)
        marks[LABELS['zn-pd']][joint] = (kp_hi / 10, kd_hi / 30)
    return candidates, box, marks


@pytest.mark.parametrize('joints', [JOINT_NAMES, PANDA], ids=['2 joints', '7 joints'])
def test_no_tick_labels_overlap(tmp_path, joints):
    records = {LABELS['zn-pd']: _record(joints, 1), LABELS['mj-opd']: _record(joints, 2),
               LABELS['mj-opd-paper']: _record(joints, 60)}  # Far off the others' scale.
    drawn = [figures.landscape_figure(tmp_path / 'l.png', *_landscape(joints), joints)]
    series = {j: ([1, 2, 3], [5.0, 4.0, 3.5], [9.0, 7.0, 6.0]) for j in joints[::-1]}
    drawn.append(figures.cost_figure(tmp_path / 'c.png', series, dict.fromkeys(joints, 6.0),
                                     joints))
    for number, quantity, title, unit in figures.SIGNALS:
        drawn.append(figures.signal_figure(tmp_path / f'{number}.png', number, quantity,
                                           title, unit, records, joints))
    for figure in drawn:
        assert not tick_overlaps(figure), figure.get_suptitle()


@pytest.mark.parametrize('name', ['paper_2dof', 'panda'])
def test_no_tick_labels_overlap_in_the_motion_figure(tmp_path, name):
    from mjopd_ros.core.rollout import for_robot, simulate
    from mjopd_ros.report import motion
    from mjopd_ros.robots.catalog import load_robot

    task = for_robot(paper_robot() if name == 'paper_2dof' else load_robot(name), duration=0.3)
    n = len(task.start)
    record = simulate(task, [2000.0] * n, [50.0] * n)
    kinematics, tool, _ = motion.motion_source(task.robot, task.joints)
    figure = motion.motion_figure(tmp_path / 'm.png', kinematics, record, tool, title=name)
    assert not tick_overlaps(figure)


def test_overlaps_are_found():
    """Check the test can fail: two tick labels forced onto the same place overlap."""
    from matplotlib.figure import Figure

    figure = Figure(figsize=(1.0, 1.0))
    ax = figure.subplots()
    ax.set_xticks([0.0, 0.01], ['100000', '200000'])
    assert tick_overlaps(figure)
