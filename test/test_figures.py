"""
Figures: every file written and non-empty; what each figure draws.

Figure 4 has the reference cost line, Figures 5-9 the tracking error of every
rollout (one far off the others' scale in a column of its own), the cost
landscape every candidate, the search box and the marked gains.
"""

import math

from matplotlib.image import imread
from mjopd_ros.core import gains
from mjopd_ros.core.robot import JOINT_NAMES
from mjopd_ros.core.rollout import simulate, Task
from mjopd_ros.report import figures
from mjopd_ros.report.tables import LABELS
import numpy as np
import pytest

PNG = b'\x89PNG\r\n\x1a\n'
TASK = Task(duration=0.3)


@pytest.fixture(scope='module')
def records():
    """Return completed rollouts of the short task: ZN-PD, tuned and the paper's MJ-OPD."""
    return {LABELS['zn-pd-paper']: simulate(TASK, *gains.preset('zn-pd-paper')),
            LABELS['mj-opd']: simulate(TASK, (9000.0, 5000.0), (900.0, 40.0)),
            LABELS['mj-opd-paper']: simulate(TASK, *gains.preset('mj-opd-paper'))}


def candidates():
    """Return constructed candidates: cost = a bowl around (6000, 500), one diverged."""
    rng = np.random.default_rng(1)
    out = []
    for joint in JOINT_NAMES:
        for i in range(40):
            kp, kd = rng.uniform(0, 1e4), rng.uniform(0, 1e3)
            cost = 1.0 + ((kp - 6000) / 1e4) ** 2 + ((kd - 500) / 1e3) ** 2
            out.append({'joint': joint, 'generation': 1 + i // 20, 'index': i % 20,
                        'kp': kp, 'kd': kd, 'cost': cost})
        out.append({'joint': joint, 'generation': 2, 'index': 20, 'kp': 1e4, 'kd': 1.0,
                    'cost': math.inf})
    return out


def test_every_figure_is_written_and_not_empty(tmp_path, records):
    series = {'joint2': ([1, 2], [3.0, 2.0], [5.0, 4.0]),
              'joint1': ([1, 2], [9.0, 8.0], [12.0, 10.0])}
    landscape = {'candidates': candidates(), 'box': {'kp': (0.0, 1e4), 'kd': (0.0, 1e3)},
                 'marks': {LABELS['mj-opd']: {'joint1': (9000.0, 900.0),
                                              'joint2': (5000.0, 40.0)}}}
    reference = {'joint1': 11.11, 'joint2': 11.11}
    names = figures.write_figures(tmp_path, records, series, reference, landscape)
    assert names == figures.figure_names() and names[-1] == 'cost_landscape.png'
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(names)
    for name in names:
        data = (tmp_path / name).read_bytes()
        assert data[:8] == PNG, name
        image = imread(tmp_path / name)
        assert image.shape[0] >= 400 and image.shape[1] >= 600, name
        assert np.ptp(image[..., :3]) > 0.5, name  # Not a blank page.
    assert set(figures.CAPTIONS) == set(names)


def test_fig4_draws_the_reference_cost(tmp_path):
    series = {'joint1': ([1, 2, 3], [10.0, 9.5, 9.3], [20.0, 15.0, 12.0])}
    figure = figures.cost_figure(tmp_path / 'f.png', series, {'joint1': 11.11})
    axes = figure.axes[0]
    reference = [line for line in axes.get_lines()
                 if line.get_label().startswith('reference')]
    assert len(reference) == 1 and list(reference[0].get_ydata()) == [11.11, 11.11]
    assert axes.get_yscale() == 'log'


def test_signal_figures_plot_the_error_and_an_off_scale_rollout_apart(tmp_path, records):
    figure = figures.signal_figure(tmp_path / 'j.png', 8, 'jerk', 'Jerk', 'rad/s^3', records)
    axes = np.array(figure.axes).reshape(2, 3)  # The paper's MJ-OPD gains chatter.
    for j, joint in enumerate(JOINT_NAMES):
        error = {line.get_label(): line.get_ydata() for line in axes[j, 1].get_lines()
                 if len(line.get_ydata()) > 2}
        assert set(error) == {LABELS['zn-pd-paper'], LABELS['mj-opd']}
        record = records[LABELS['mj-opd']]
        actual, desired = figures.signals(record)['jerk']
        np.testing.assert_array_equal(error[LABELS['mj-opd']], actual[:, j] - desired[:, j])
        own = [line.get_label() for line in axes[j, 2].get_lines()]
        assert LABELS['mj-opd-paper'] in own
    calm = {k: v for k, v in records.items() if k != LABELS['mj-opd-paper']}
    figure = figures.signal_figure(tmp_path / 'p.png', 5, 'position', 'Position', 'rad', calm)
    assert len(figure.axes) == 4  # Nothing off scale: two columns.


def test_landscape_has_every_candidate_and_the_box(tmp_path):
    box = {'kp': (0.0, 1e4), 'kd': (0.0, 1e3)}
    marks = {LABELS['mj-opd']: {'joint1': (6000.0, 500.0), 'joint2': (6000.0, 500.0)},
             LABELS['zn-pd']: {'joint1': (58000.0, 259.0), 'joint2': (2800.0, 11.5)}}
    figure = figures.landscape_figure(tmp_path / 'l.png', candidates(), box, marks)
    plots = [ax for ax in figure.axes if ax.get_xlabel().endswith('Kp (N m/rad)')]
    assert len(plots) == 2
    for ax, joint in zip(plots, JOINT_NAMES):
        offsets = [c.get_offsets() for c in ax.collections if hasattr(c, 'get_offsets')
                   and c.get_label().endswith(('candidates', 'failed'))]
        points = np.concatenate(offsets)
        assert len(points) == 41  # 40 finite + 1 diverged, each drawn.
        assert [p.get_label() for p in ax.patches] == ['search box']
        labels = [line.get_label() for line in ax.get_lines()]
        assert 'MJ-OPD (tuned)' in labels
        outside = [label for label in labels if label.startswith('our ZN gains (outside')]
        assert len(outside) == (1 if joint == 'joint1' else 0)
    assert (tmp_path / 'l.png').stat().st_size > 10000


def test_landscape_without_candidates_still_writes(tmp_path):
    figures.landscape_figure(tmp_path / 'l.png', [], {}, {})
    assert (tmp_path / 'l.png').read_bytes()[:8] == PNG
