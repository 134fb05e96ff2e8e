"""
The cost landscape, ``cost_landscape.png``: the cost L of Eq. 14 over (Kp, Kd) per joint.

Filled contours of L interpolated in log10 L (Delaunay triangulation,
``tricontourf``) from the GA's own evaluated candidates, no extra rollouts; the colour
bands are quantiles of the candidates' costs (:func:`cost_levels`), so the detail is
where the GA searched, at its optimum. The candidates are scattered on it, the search
box drawn, and the gains of the comparison rollouts marked.
"""

import math

from mjopd_ros.report.style import compact_rows, DPI, figure_grid, MARKERS, message, STYLES
from mjopd_ros.report.tables import joints_of, LABELS
import numpy as np

LANDSCAPE_FIGURE = 'cost_landscape.png'
BANDS = 12
"""Colour bands of the landscape, each about the same share of the candidates."""


def _candidate_points(candidates, joint):
    points = []
    for c in candidates:
        if c.get('joint') != joint:
            continue
        kp = c.get('kp', c.get(f'kp_{joint}'))
        kd = c.get('kd', c.get(f'kd_{joint}'))
        cost = c.get('cost')
        if isinstance(kp, (int, float)) and isinstance(kd, (int, float)) \
                and isinstance(cost, (int, float)):
            points.append((float(kp), float(kd), float(cost), int(c.get('generation', 0))))
    return points


def cost_levels(cost, bands=BANDS):
    """
    Return the colour bands' edges in log10 L: quantiles of the candidates' costs.

    Each band holds about the same share of the candidates, so where the GA looked most,
    near its optimum, the colours change fastest (an even split of log10 L would put
    most candidates in one colour). None when fewer than two distinct edges remain.
    """
    logs = np.log10(np.asarray(cost, dtype=float))
    edges = np.unique(np.quantile(logs, np.linspace(0.0, 1.0, bands + 1)))
    return edges if len(edges) >= 2 else None


def _fill(figure, ax, points, box, compact):
    """Draw the interpolated cost of ``points`` on ``ax`` with its colour bar, if it can."""
    from matplotlib.colors import BoundaryNorm
    from matplotlib.tri import Triangulation

    kp, kd, cost, _ = (np.array(v) for v in zip(*points))
    levels = cost_levels(cost)
    scale = (max(box.get('kp', (0, 1))[1], np.ptp(kp), 1e-12),
             max(box.get('kd', (0, 1))[1], np.ptp(kd), 1e-12))
    if levels is None:
        return kp, kd
    try:  # Triangulate in box-scaled coordinates, draw in gains.
        tri = Triangulation(kp, kd, Triangulation(kp / scale[0], kd / scale[1]).triangles)
        filled = ax.tricontourf(tri, np.log10(cost), levels=levels, cmap='viridis',
                                norm=BoundaryNorm(levels, 256), extend='neither')
    except (ValueError, RuntimeError):
        return kp, kd  # Collinear candidates: scatter only.
    ticks = levels[::max(1, -(-len(levels) // (5 if compact else 8)))]
    bar = figure.colorbar(filled, ax=ax, ticks=ticks, spacing='uniform')
    bar.ax.set_yticklabels([f'{10 ** v:.4g}' for v in ticks])
    bar.ax.tick_params(labelsize=7 if compact else 8)
    bar.set_label('cost L; bands of equal shares of the candidates',
                  fontsize=7 if compact else 9)
    return kp, kd


def _mark(ax, label, gains, box):
    """Mark the gains ``gains`` = (kp, kd) of a comparison rollout (outside: in the legend)."""
    x, y = gains
    inside = not ('kp' in box and 'kd' in box) or (
        box['kp'][0] <= x <= box['kp'][1] and box['kd'][0] <= y <= box['kd'][1])
    style = STYLES.get(label, {})
    text = label.replace('ours: ', '') + ('' if inside else
                                          f' (outside: Kp {x:.4g}, Kd {y:.4g})')
    extra = {'clip_on': False, 'markersize': 16 if label == LABELS['mj-opd'] else 10}
    ax.plot(*((x, y) if inside else ([], [])), linestyle='none',
            marker=MARKERS.get(label, 'o'), markerfacecolor=style.get('color', 'white'),
            markeredgecolor='black', label=text, **(extra if inside else {}))


def _axes_text(ax, joint, compact):
    """Label a panel; few ticks in powers of ten, so 7 panels' labels do not overlap."""
    from matplotlib.ticker import MaxNLocator

    small = {'fontsize': 8} if compact else {}
    for axis in (ax.xaxis, ax.yaxis):
        axis.set_major_locator(MaxNLocator(4 if compact else 6))
    ax.ticklabel_format(style='sci', scilimits=(-2, 4), useMathText=True)
    ax.tick_params(labelsize=7 if compact else 9)
    ax.set_xlabel(f'{joint} Kp (N m/rad)', **small)
    ax.set_ylabel(f'{joint} Kd (N m s/rad)', **small)
    ax.set_title(f'{joint}: cost L of Eq. 14 over (Kp, Kd)', fontsize=8 if compact else 10)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7, loc='upper center', bbox_to_anchor=(0.5, -0.14), ncol=2,
                  frameon=False)


def landscape_figure(path, candidates, box, marks, joints=None):
    """
    Write ``cost_landscape.png``: the cost over (Kp, Kd) per joint, candidates, box.

    Parameters
    ----------
    path : str or Path
        The PNG file.
    candidates : list of dict
        ``/mjopd/candidates`` entries (``joint, kp, kd, cost, generation``).
    box : dict
        ``{'kp': (lo, hi), 'kd': (lo, hi)}``, the search box (may be empty), or
        ``{joint: {'kp': ..., 'kd': ...}}``, each joint's interval.
    marks : dict
        ``{label: {joint: (kp, kd)}}``: gains to mark (the comparison rollouts).
    joints : sequence of str, optional
        The joints in chain order, a panel each (default: those the data names).

    Returns
    -------
    matplotlib.figure.Figure
        The figure written (one axes per joint, then the colour bars).

    """
    from matplotlib.patches import Rectangle

    joints = joints_of(joints, [j for j in box if isinstance(box[j], dict)]
                       + [j for gains in marks.values() for j in gains],
                       [c.get('joint') for c in candidates])
    cols = len(joints) if len(joints) <= 3 else 2 if len(joints) == 4 else 3
    rows = -(-len(joints) // cols)  # Up to 3 panels a row.
    figure, axes = figure_grid(rows, cols, 4.6 if rows > 1 else 5.2)
    for ax in axes.flat[len(joints):]:
        ax.remove()
    compact = compact_rows(joints)
    boxes = box
    for ax, joint in zip(axes.flat, joints):
        box = boxes.get(joint, {}) if any(j in boxes for j in joints) else boxes
        points = _candidate_points(candidates, joint)
        finite = [p for p in points if math.isfinite(p[2]) and p[2] > 0 and p[2] < 1e300]
        if len(finite) >= 3:
            kp, kd = _fill(figure, ax, finite, box, compact)
            ax.scatter(kp, kd, s=7, color='white', edgecolors='black', linewidths=0.4, alpha=0.8,
                       label=f'{len(finite)} evaluated candidates')
        else:
            message(ax, 'fewer than 3 candidates recorded')
        bad = [p for p in points if p not in finite]
        if bad:
            ax.scatter([p[0] for p in bad], [p[1] for p in bad], marker='x', color='red',
                       s=16, label=f'{len(bad)} diverged or failed')
        if 'kp' in box and 'kd' in box:
            (p0, p1), (d0, d1) = box['kp'], box['kd']
            ax.add_patch(Rectangle((p0, d0), p1 - p0, d1 - d0, fill=False, linestyle='--',
                                   edgecolor='black', linewidth=1.2, label='search box'))
            ax.set_xlim(p0 - 0.04 * (p1 - p0), p1 + 0.04 * (p1 - p0))
            ax.set_ylim(d0 - 0.04 * (d1 - d0), d1 + 0.04 * (d1 - d0))
        for label, gains in marks.items():
            if joint in gains:
                _mark(ax, label, gains[joint], box)
        _axes_text(ax, joint, compact)
    figure.suptitle("Cost landscape from the GA's own candidates (interpolated, "
                    'no extra rollouts)')
    figure.savefig(path, dpi=DPI)
    return figure
