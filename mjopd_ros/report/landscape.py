"""
The cost landscape, ``cost_landscape.png``: the cost L of Eq. 14 over (Kp, Kd) per joint.

Filled contours of log10 L interpolated (Delaunay triangulation, ``tricontourf``)
from the GA's own evaluated candidates, no extra rollouts; the candidates scattered
on it, the search box drawn, and the gains of the comparison rollouts marked.
"""

import math

from mjopd_ros.report.style import compact_rows, DPI, figure_grid, MARKERS, message, STYLES
from mjopd_ros.report.tables import joints_of, LABELS
import numpy as np

LANDSCAPE_FIGURE = 'cost_landscape.png'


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


def landscape_figure(path, candidates, box, marks, joints=None):
    """
    Write ``cost_landscape.png``: log10 cost over (Kp, Kd) per joint, candidates, box.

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
    from matplotlib.tri import Triangulation

    joints = joints_of(joints, [j for j in box if isinstance(box[j], dict)]
                       + [j for gains in marks.values() for j in gains],
                       [c.get('joint') for c in candidates])
    cols = len(joints) if len(joints) <= 3 else 2 if len(joints) == 4 else 3
    rows = -(-len(joints) // cols)  # Up to 3 panels a row.
    figure, axes = figure_grid(rows, cols, 4.6 if rows > 1 else 5.2)
    for ax in axes.flat[len(joints):]:
        ax.remove()
    small = {'fontsize': 8} if compact_rows(joints) else {}
    boxes = box
    for ax, joint in zip(axes.flat, joints):
        box = boxes.get(joint, {}) if any(j in boxes for j in joints) else boxes
        points = _candidate_points(candidates, joint)
        finite = [p for p in points if math.isfinite(p[2]) and p[2] > 0 and p[2] < 1e300]
        if len(finite) >= 3:
            kp, kd, cost, _ = (np.array(v) for v in zip(*finite))
            scale = (max(box.get('kp', (0, 1))[1], np.ptp(kp), 1e-12),
                     max(box.get('kd', (0, 1))[1], np.ptp(kd), 1e-12))
            try:  # Triangulate in box-scaled coordinates, draw in gains.
                tri = Triangulation(kp, kd, Triangulation(kp / scale[0],
                                                          kd / scale[1]).triangles)
                filled = ax.tricontourf(tri, np.log10(cost), levels=14, cmap='viridis')
                figure.colorbar(filled, ax=ax, label='log10 cost L')
            except (ValueError, RuntimeError):
                pass  # Collinear candidates: scatter only.
            ax.scatter(kp, kd, s=10, color='white', edgecolors='black', linewidths=0.5,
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
            if joint not in gains:
                continue
            x, y = gains[joint]
            inside = not ('kp' in box and 'kd' in box) or (
                box['kp'][0] <= x <= box['kp'][1] and box['kd'][0] <= y <= box['kd'][1])
            style = STYLES.get(label, {})
            text = label.replace('ours: ', '') + ('' if inside else
                                                  f' (outside: Kp {x:.4g}, Kd {y:.4g})')
            extra = {'clip_on': False, 'markersize': 16 if label == LABELS['mj-opd'] else 10}
            ax.plot(*((x, y) if inside else ([], [])), linestyle='none',
                    marker=MARKERS.get(label, 'o'), markerfacecolor=style.get('color', 'white'),
                    markeredgecolor='black', label=text, **(extra if inside else {}))
        ax.set_xlabel(f'{joint} Kp (N m/rad)', **small)
        ax.set_ylabel(f'{joint} Kd (N m s/rad)', **small)
        ax.set_title(f'{joint}: cost L of Eq. 14 over (Kp, Kd)', fontsize=8 if small else 10)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7, loc='upper center', bbox_to_anchor=(0.5, -0.12), ncol=2,
                      frameon=False)
    figure.suptitle("Cost landscape from the GA's own candidates (interpolated, "
                    'no extra rollouts)')
    figure.savefig(path, dpi=DPI)
    return figure
