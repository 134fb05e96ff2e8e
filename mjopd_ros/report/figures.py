"""
Figures 4-9 of the paper and a cost landscape as PNG files (matplotlib, Agg, no pyplot).

Figure 4 is the best cost per GA generation, one subplot per joint, with the
reference cost (the initial gains) as a line. Figures 5-9 show position,
velocity, acceleration, jerk and torque of both joints: on the left desired
against actual of every comparison rollout, as the paper draws them; in the
middle the tracking error actual - desired (torque, which has no desired
curve: its first 0.2 s), where the controllers' curves no longer lie on top of
each other. A curve whose peak is far beyond the others' (the paper's MJ-OPD
gains chatter on this plant) gets a third column on its own scale.
Measured acceleration and jerk come from the sampled velocity exactly as the
objective computes them
(:func:`mjopd_ros.core.objective.measured_acceleration_and_jerk`); the desired
ones are exact from the polynomial.

``cost_landscape.png`` shows, per joint, the cost L of Eq. 14 over (Kp, Kd):
filled contours of log10 L interpolated (Delaunay triangulation,
``tricontourf``) from the GA's own evaluated candidates, no extra rollouts;
the candidates scattered on it, the search box drawn, and the gains of the
comparison rollouts marked.

Any serial arm: a row (landscape: a panel) per joint in chain order, from the data
or ``joints=``; beyond two joints, shorter rows, shared x axes and small fonts.
"""

import math
import textwrap

from mjopd_ros.core.objective import measured_acceleration_and_jerk
from mjopd_ros.core.robot import JOINT_NAMES
from mjopd_ros.report.tables import joints_of, LABELS
import numpy as np

SIGNALS = (
    (5, 'position', 'Position', 'rad'),
    (6, 'velocity', 'Velocity', 'rad/s'),
    (7, 'acceleration', 'Acceleration', 'rad/s^2'),
    (8, 'jerk', 'Jerk', 'rad/s^3'),
    (9, 'torque', 'Torque', 'N m'),
)
"""(figure number, quantity, title, unit) of Figures 5-9."""

COST_FIGURE = 'fig4_cost.png'
LANDSCAPE_FIGURE = 'cost_landscape.png'
DPI = 100
ZOOM_S = 0.2
"""Seconds of the torque zoom (no desired torque to subtract)."""
OFF_SCALE = 5.0
"""A chattering curve whose peak exceeds this many times every other peak is set apart."""
CHATTER = 20.0
"""A curve chatters when its total variation exceeds this many times its range."""

# The paper draws the classical controller dashed red; one style per controller.
STYLES = {
    'desired': {'color': 'black', 'linewidth': 1.0, 'linestyle': '-', 'zorder': 1.5},
    LABELS['zn-pd-paper']: {'color': 'tab:red', 'linewidth': 1.3, 'linestyle': '--',
                            'zorder': 2},
    LABELS['zn-pd']: {'color': 'tab:orange', 'linewidth': 1.2, 'linestyle': '-.', 'zorder': 2},
    LABELS['mj-opd']: {'color': 'tab:blue', 'linewidth': 1.3, 'linestyle': '-', 'zorder': 3},
    LABELS['mj-opd-paper']: {'color': 'tab:green', 'linewidth': 0.8, 'linestyle': ':',
                             'zorder': 1},
}
MARKERS = {LABELS['zn-pd-paper']: 's', LABELS['zn-pd']: 'D', LABELS['mj-opd']: '*',
           LABELS['mj-opd-paper']: '^'}


def figure_name(number, quantity):
    """Return the file name of a figure, e.g. ``fig5_position.png``."""
    return f'fig{number}_{quantity}.png'


def figure_names():
    """Return the file names of Figures 4-9 and the cost landscape, in order."""
    return [COST_FIGURE] + [figure_name(n, q) for n, q, _, _ in SIGNALS] + [LANDSCAPE_FIGURE]


CAPTIONS = dict(zip(figure_names(), (
    ['Fig. 4: best cost per generation, reference cost dotted']
    + [f'Fig. {n}: {t.lower()} and its tracking error' if q != 'torque'
       else f'Fig. {n}: torque, and its first {ZOOM_S:g} s' for n, q, t, _ in SIGNALS]
    + ['Cost landscape: L over (Kp, Kd) from the GA candidates, search box dashed'])))
"""Caption of every figure file (report.md uses them)."""


def signals(record):
    """
    Return ``{quantity: (actual, desired or None)}`` arrays of shape (K, n) of a record.

    Parameters
    ----------
    record : RolloutRecord
        A rollout with at least two samples.

    """
    acceleration, jerk = measured_acceleration_and_jerk(record.qd, record.dt)
    return {
        'position': (record.q, record.q_des),
        'velocity': (record.qd, record.qd_des),
        'acceleration': (acceleration, record.qdd_des),
        'jerk': (jerk, record.jerk_des),
        'torque': (record.tau, None),
    }


def record_joints(records, joints=None):
    """Return ``joints``, else the first record's ``joints``, else names by column count."""
    if joints is None and records:
        record = next(iter(records.values()))
        n = record.q.shape[1]
        joints = getattr(record, 'joints', None) or (
            JOINT_NAMES if n == len(JOINT_NAMES) else [f'joint{i + 1}' for i in range(n)])
    return tuple(JOINT_NAMES if joints is None else joints)


def _compact(joints):
    return len(joints) > len(JOINT_NAMES)  # Beyond the paper's arm: 7 joints must fit.


def _tuned(joint, joints):
    return isinstance(joint, str) and bool(joint) and (joints is None or joint in joints)


def cost_series(progress, candidates, joints=None):
    """
    Return ``{joint: (generations, best cost, mean cost)}`` for Figure 4, in tuning order.

    From ``/mjopd/progress`` when recorded (best cost so far and the mean of
    the generation), else from the candidates (running minimum of the finite
    costs per generation, and their mean); the joints named (or ``joints``).
    """
    series = {}
    if progress:
        for entry in progress:
            joint = entry.get('joint')
            if not _tuned(joint, joints):
                continue
            g, best, mean = series.setdefault(joint, ([], [], []))
            g.append(int(entry['generation']))
            best.append(float(entry.get('best_cost', math.nan)))
            mean.append(float(entry.get('mean_cost', math.nan)))
        return series
    costs = {}
    for entry in candidates:
        joint = entry.get('joint')
        if not _tuned(joint, joints):
            continue
        cost = entry.get('cost')
        if isinstance(cost, float) and math.isfinite(cost):
            costs.setdefault(joint, {}).setdefault(int(entry['generation']), []).append(cost)
    for joint, by_generation in costs.items():
        generations = sorted(by_generation)
        best = np.minimum.accumulate([min(by_generation[g]) for g in generations])
        mean = [float(np.mean(by_generation[g])) for g in generations]
        series[joint] = (generations, [float(b) for b in best], mean)
    return series


def _figure(rows, cols, height=2.6, compact=False, sharex=False):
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


def ga_order(series, joints=()):
    """Return the tuning order of ``series`` (else ``joints`` tip first): 'j2, then j1'."""
    order = list(series) or list(joints)[::-1]
    return ', '.join(order[:-1]) + ', then ' + order[-1] if len(order) > 1 else ''.join(order)


def _message(axes, text):
    axes.text(0.5, 0.5, text, ha='center', va='center', transform=axes.transAxes)


def cost_figure(path, series, reference=None, joints=None):
    """
    Write Figure 4 to ``path`` and return it: best and mean cost per generation per joint.

    Parameters
    ----------
    path : str or Path
        The PNG file.
    series : dict
        :func:`cost_series`, in tuning order (the title names that order).
    reference : dict, optional
        ``{joint: cost of the initial gains}``, drawn as a dotted line.
    joints : sequence of str, optional
        The joints in chain order, a row each when in ``series`` (default: the
        series' joints, base to tip).

    """
    from matplotlib.ticker import MaxNLocator

    reference = reference or {}
    chain = joints_of(joints, tip_first=series)
    joints = [j for j in chain if j in series]
    compact = _compact(joints)
    small = {'fontsize': 8} if compact else {}
    figure, axes = _figure(max(1, len(joints)), 1, 2.4, compact, sharex=True)
    for ax, joint in zip(axes[:, 0], joints):
        generations, best, mean = series[joint]
        ax.plot(generations, best, marker='o', color='tab:blue', label='best so far')
        finite = [(g, m) for g, m in zip(generations, mean) if math.isfinite(m)]
        if finite:
            ax.plot(*zip(*finite), linestyle='--', color='tab:gray', label='generation mean')
        values = [v for v in best + [m for _, m in finite] if math.isfinite(v)]
        ref = reference.get(joint)
        if ref is not None and math.isfinite(ref):
            ax.axhline(ref, color='tab:red', linestyle=':', linewidth=1.5,
                       label=f'reference (initial gains) {ref:.4g}')
            values.append(ref)
        if values and all(v > 0 for v in values):
            ax.set_yscale('log')
        last = best[-1] if best else math.nan
        ax.set_title(f'{joint}: final best cost {last:.4g}', fontsize=8 if compact else 10)
        ax.set_ylabel('cost L (Eq. 14)', **small)
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
        ax.grid(True, which='both', alpha=0.3)
        ax.legend(fontsize=6 if compact else 8)
    if not joints:
        _message(axes[0, 0], 'no GA progress recorded')
    axes[-1, 0].set_xlabel('generation', **small)
    title = f'Fig. 4: best cost per generation (GA order: {ga_order(series, chain)})'
    figure.suptitle(textwrap.fill(title, 90), **({'fontsize': 10} if compact else {}))
    figure.savefig(path, dpi=DPI)
    return figure


def _off_scale(curves):
    """
    Return the labels of curves that chatter far beyond the others' scale.

    Off scale: the peak exceeds :data:`OFF_SCALE` times every other curve's, and
    the curve oscillates (its total variation exceeds :data:`CHATTER` times its
    range). A smooth curve that is merely larger (a weaker controller's error)
    stays on the common axis.
    """
    peaks = {label: float(np.nanmax(np.abs(y))) if y.size else 0.0 for label, y in curves}
    out = []
    for label, y in curves:
        others = [p for other, p in peaks.items() if other != label]
        if not others or max(others) <= 0 or peaks[label] <= OFF_SCALE * max(others):
            continue
        span = float(np.nanmax(y) - np.nanmin(y))
        if span > 0 and float(np.nansum(np.abs(np.diff(y)))) > CHATTER * span:
            out.append(label)
    return out


def _joints_text(joints):
    if tuple(joints) == tuple(JOINT_NAMES):
        return 'joints 1 and 2'
    return f'the {len(joints)} joints, {joints[0]} to {joints[-1]}' if len(joints) > 1 \
        else f'joint {joints[0]}'


def _signal_titles(axes, quantity, title, unit, clipped):
    """Title the columns of a compact signal figure (its rows are named by joint)."""
    titles = [f'{title} ({unit})', f'error actual - desired ({unit})' if quantity != 'torque'
              else f'{title}, first {ZOOM_S:g} s ({unit})',
              f"{', '.join(sorted(clipped))}: own scale ({unit})"]
    for ax, text in zip(axes[0], titles):
        ax.set_title(text, fontsize=8)


def _panel(ax, curves, ylabel, clipped, compact=False):
    """Draw ``curves`` on ``ax``, the ``clipped`` ones only in the legend; scale to the rest."""
    kept = [y for label, _, y in curves if label not in clipped and y.size]
    for label, t, y in curves:
        style = STYLES.get(label, {'linewidth': 1.0})
        ax.plot(*(([], []) if label in clipped else (t, y)), label=label, **style)
    if clipped and kept:
        low = min(float(np.nanmin(y)) for y in kept)
        high = max(float(np.nanmax(y)) for y in kept)
        pad = 0.1 * (high - low) or 1.0
        ax.set_ylim(low - pad, high + pad)
    ax.set_ylabel(ylabel, fontsize=8 if compact else 9)
    ax.grid(True, alpha=0.3)


def signal_figure(path, number, quantity, title, unit, records, joints=None):
    """
    Write one of Figures 5-9 and return it: the signal and its tracking error per joint.

    A controller whose curve is far beyond the others' (:data:`OFF_SCALE`)
    gets a third column of its own scale.

    Parameters
    ----------
    path : str or Path
        The PNG file.
    number : int
        The paper's figure number.
    quantity : str
        A key of :func:`signals`.
    title, unit : str
        Axis labelling.
    records : dict
        ``{controller label: RolloutRecord}`` (desired curves from the first).
    joints : sequence of str, optional
        The names of the records' columns, in chain order (default:
        :func:`record_joints`); a row each.

    """
    joints = record_joints(records, joints)
    compact = _compact(joints)
    panels = []
    clipped = set()
    for j in range(len(joints)):
        curves, right = [], []
        for label, record in records.items():
            actual, desired = signals(record)[quantity]
            t = record.t[:actual.shape[0]]
            if desired is not None and not curves:
                curves.append(('desired', record.t, desired[:, j]))
            curves.append((label, t, actual[:, j]))
            if desired is not None:
                right.append((label, t, actual[:, j] - desired[:actual.shape[0], j]))
            else:
                n = int(np.searchsorted(t, t[0] + ZOOM_S, side='right'))
                right.append((label, t[:n], actual[:n, j]))
        panels.append((curves, right))
        for group in (curves, right):
            clipped |= set(_off_scale([(label, y) for label, _, y in group]))
    figure, axes = _figure(len(joints), 3 if clipped else 2, compact=compact, sharex='col')
    if compact:  # The joint names the row, the column titles the quantity.
        _signal_titles(axes, quantity, title, unit, clipped)
    texts = (f'{quantity} ({unit})', f'error actual - desired ({unit})' if quantity != 'torque'
             else f'{quantity}, first {ZOOM_S:g} s ({unit})', f'{quantity} ({unit}), own scale')
    for j, (joint, (curves, right)) in enumerate(zip(joints, panels)):
        own = [c for c in curves if c[0] in clipped or c[0] == 'desired']
        for col, group, text in zip(range(axes.shape[1]), (curves, right, own), texts):
            _panel(axes[j, col], group, joint if compact else f'{joint} {text}',
                   clipped if col < 2 else set(), compact)
        if quantity != 'torque':
            axes[j, 1].axhline(0.0, color='black', linewidth=0.6)
        if clipped and not compact:
            axes[j, 2].set_title(', '.join(sorted(clipped)) + ": off the others' scale",
                                 fontsize=8)
    if records:
        handles, names = axes[0, 0].get_legend_handles_labels()
        figure.legend(handles, names, loc='outside lower center', ncol=len(names),
                      fontsize=8, frameon=False)
    else:
        _message(axes[0, 0], 'no comparison rollouts recorded')
    for ax in axes[-1]:
        ax.set_xlabel('time (s)')
    where = 'middle' if clipped else 'right'
    figure.suptitle(f'Fig. {number}: {title} of {_joints_text(joints)}'
                    + (f' ({where}: actual - desired)' if quantity != 'torque'
                       else f' ({where}: the first {ZOOM_S:g} s)'),
                    **({'fontsize': 10} if compact else {}))
    figure.savefig(path, dpi=DPI)
    return figure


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
    figure, axes = _figure(rows, cols, 4.6 if rows > 1 else 5.2)
    for ax in axes.flat[len(joints):]:
        ax.remove()
    small = {'fontsize': 8} if _compact(joints) else {}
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
            _message(ax, 'fewer than 3 candidates recorded')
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


def write_figures(outdir, records, series, reference=None, landscape=None, joints=None):
    """
    Write Figures 4-9 and the cost landscape into ``outdir``; return their file names.

    Parameters
    ----------
    outdir : Path
        An existing directory.
    records : dict
        ``{controller label: RolloutRecord}`` for Figures 5-9 (completed rollouts).
    series : dict
        :func:`cost_series` for Figure 4.
    reference : dict, optional
        ``{joint: reference cost}`` for Figure 4.
    landscape : dict, optional
        ``{'candidates', 'box', 'marks'}``, the arguments of :func:`landscape_figure`
        (and its ``joints``).
    joints : sequence of str, optional
        The joints in chain order (default: each figure's from its data).

    """
    names = figure_names()
    cost_figure(outdir / names[0], series, reference, joints)
    for name, (number, quantity, title, unit) in zip(names[1:], SIGNALS):
        signal_figure(outdir / name, number, quantity, title, unit, records, joints)
    landscape = landscape or {}
    landscape_figure(outdir / LANDSCAPE_FIGURE, landscape.get('candidates', []),
                     landscape.get('box', {}), landscape.get('marks', {}),
                     landscape.get('joints', joints))
    return names
