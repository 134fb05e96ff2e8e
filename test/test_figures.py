"""
Figures: every file written and non-empty; what each figure draws.

Figure 4 has the reference cost line, Figures 5-9 the tracking error of every
rollout (one far off the others' scale in a column of its own), the cost
landscape every candidate, the search box and the marked gains.
"""

import math

from matplotlib.image import imread
from mjopd_ros.core import gains
from mjopd_ros.core.paper import JOINT_NAMES
from mjopd_ros.core.rollout import simulate
from mjopd_ros.report import figures
from mjopd_ros.report.tables import LABELS
from mjopd_ros.robots.models import paper_task
import numpy as np
import pytest

PNG = b'\x89PNG\r\n\x1a\n'
TASK = paper_task(duration=0.3)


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
    chatter = LABELS['mj-opd-paper']
    for j, joint in enumerate(JOINT_NAMES):
        drawn = [{line.get_label(): line.get_ydata() for line in ax.get_lines()
                  if len(line.get_ydata()) > 2} for ax in axes[j]]
        assert set(drawn[1]) == {LABELS['zn-pd-paper'], LABELS['mj-opd']}
        record = records[LABELS['mj-opd']]
        actual, desired = figures.signals(record)['jerk']
        np.testing.assert_array_equal(drawn[1][LABELS['mj-opd']], actual[:, j] - desired[:, j])
        # Its error is in the third column, on its own scale; named where it is left out.
        actual, desired = figures.signals(records[chatter])['jerk']
        np.testing.assert_array_equal(drawn[2][chatter], actual[:, j] - desired[:, j])
        assert any('paper MJ-OPD gains' in t.get_text() for t in axes[j, 1].texts)
    calm = {k: v for k, v in records.items() if k != chatter}
    figure = figures.signal_figure(tmp_path / 'p.png', 5, 'position', 'Position', 'rad', calm)
    assert len(figure.axes) == 4  # Nothing off scale: two columns.


@pytest.mark.parametrize('peaks, apart', [
    ({'a': 1.0, 'b': 2.0, 'c': 7.9}, []),  # Within 8x of its neighbour: one scale.
    ({'a': 1.0, 'b': 1.5, 'c': 20.0}, ['c']),
    ({'a': 1e-4, 'b': 2e-4, 'e': 3e-4, 'c': 0.01, 'd': 0.012}, ['c', 'd']),  # Two of five.
    ({'a': 1e-4, 'b': 2e-4, 'c': 0.01, 'd': 0.012}, []),  # Half: no common scale to keep.
    ({'a': 1e-4, 'c': 0.01}, []),
    ({'desired': 1.0, 'a': 0.05, 'b': 0.9}, []),  # The desired scale is never apart.
    ({'a': 0.0, 'b': 0.0}, []), ({'a': 3.0}, []),
])
def test_off_scale_by_measured_peaks(peaks, apart):
    """Check a curve is set apart by the largest jump of the panel's peaks, over 8x."""
    curves = [(label, np.array([0.0, -peak, peak / 2])) for label, peak in peaks.items()]
    assert sorted(figures.off_scale(curves)) == apart


def test_a_curve_on_the_common_scale_stays_in_its_panel(tmp_path, records):
    """Check a rollout off scale in one joint's error stays where its scale is common."""
    figure = figures.signal_figure(tmp_path / 'v.png', 6, 'velocity', 'Velocity', 'rad/s',
                                   records)
    columns = figure.axes[0].get_gridspec().ncols
    axes = np.array(figure.axes).reshape(-1, columns)
    for row in axes:
        for ax in row[:2]:
            drawn = {line.get_label() for line in ax.get_lines() if len(line.get_xdata())}
            named = ' '.join(t.get_text() for t in ax.texts)
            assert all(label in drawn or label.replace('ours: ', '') in named
                       for label in records)  # Each rollout drawn, or named as apart.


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


def test_a_rollout_not_drawn_is_named(tmp_path, records):
    """Check Figs. 5-9 name the comparison rollouts they could not draw, and why."""
    figure = figures.signal_figure(tmp_path / 'p.png', 5, 'position', 'Position', 'rad',
                                   records, left_out=['our ZN gains (diverged)'])
    assert figure.get_suptitle().endswith('\nnot drawn: our ZN gains (diverged)')
