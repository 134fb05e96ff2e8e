"""
What the report's figures share: one style per controller, the grid, the DPI.

The paper draws the classical controller dashed red; every figure draws each
comparison rollout (and its gains on the cost landscape) the same way.
"""

from mjopd_ros.core.paper import JOINT_NAMES
from mjopd_ros.report.tables import LABELS

DPI = 100
"""Dots per inch of every figure."""

STYLES = {
    'desired': {'color': 'black', 'linewidth': 1.0, 'linestyle': '-', 'zorder': 1.5},
    LABELS['zn-pd-paper']: {'color': 'tab:red', 'linewidth': 1.3, 'linestyle': '--',
                            'zorder': 2},
    LABELS['zn-pd']: {'color': 'tab:orange', 'linewidth': 1.2, 'linestyle': '-.', 'zorder': 2},
    LABELS['mj-opd']: {'color': 'tab:blue', 'linewidth': 1.3, 'linestyle': '-', 'zorder': 3},
    LABELS['mj-opd-paper']: {'color': 'tab:green', 'linewidth': 1.0, 'linestyle': ':',
                             'zorder': 1, 'alpha': 0.75},  # It chatters: the others show.
}
MARKERS = {LABELS['zn-pd-paper']: 's', LABELS['zn-pd']: 'D', LABELS['mj-opd']: '*',
           LABELS['mj-opd-paper']: '^'}


def compact_rows(joints):
    """Return whether the figures of ``joints`` need compact rows (beyond the paper's arm)."""
    return len(joints) > len(JOINT_NAMES)


def figure_grid(rows, cols, height=2.6, compact=False, sharex=False):
    """Return ``(figure, axes)``: a constrained grid; compact: shorter rows, small ticks."""
    from matplotlib.figure import Figure

    if compact:  # Shorter rows, shared x axes, small fonts: readable at 7 joints.
        height = max(1.6, 0.7 * height)
    figure = Figure(figsize=(5.2 * cols if cols > 1 else 8.0, 1.2 + height * rows),
                    layout='constrained')
    axes = figure.subplots(rows, cols, squeeze=False, sharex=sharex if compact else False)
    if compact:
        for ax in axes.flat:
            ax.tick_params(labelsize=7)
    return figure, axes


def message(axes, text):
    """Write ``text`` in the middle of ``axes``."""
    axes.text(0.5, 0.5, text, ha='center', va='center', transform=axes.transAxes)
