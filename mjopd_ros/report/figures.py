"""
Figures 4-9 of the paper, and the cost landscape, as PNG files (matplotlib, Agg, no pyplot).

Figure 4 is the best cost per GA generation, one subplot per joint, with the
reference cost (the initial gains) as a line. Figures 5-9 show position,
velocity, acceleration, jerk and torque of both joints: on the left desired
against actual of every comparison rollout, as the paper draws them; in the
middle the tracking error actual - desired (torque, which has no desired
curve: its first 0.2 s), where the controllers' curves no longer lie on top of
each other. Every rollout has its curve in both columns, or, when its measured peak
is far beyond the others' in that panel (:func:`off_scale`; the paper's MJ-OPD gains
chatter on this plant), in a third column on its own scale: its error (torque: its
torque), named in the panel it left.
Measured acceleration and jerk come from the sampled velocity exactly as the
objective computes them
(:func:`mjopd_ros.core.objective.measured_acceleration_and_jerk`); the desired
ones are exact from the polynomial.

``cost_landscape.png``, the cost over (Kp, Kd) per joint, is drawn by
:mod:`mjopd_ros.report.landscape`.

Any serial arm: a row (landscape: a panel) per joint in chain order, from the data
or ``joints=``; beyond two joints, shorter rows, shared x axes and small fonts.
"""

import math
import textwrap

from mjopd_ros.core.objective import measured_acceleration_and_jerk
from mjopd_ros.core.paper import JOINT_NAMES
from mjopd_ros.report.landscape import LANDSCAPE_FIGURE, landscape_figure
from mjopd_ros.report.style import compact_rows, DPI, figure_grid, message, STYLES
from mjopd_ros.report.tables import joints_of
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
ZOOM_S = 0.2
"""Seconds of the torque zoom (no desired torque to subtract)."""
OFF_SCALE = 8.0
"""Curves above a jump of a panel's peaks by more than this are set apart (see off_scale)."""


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


def ga_order(series, joints=()):
    """Return the tuning order of ``series`` (else ``joints`` tip first): 'j2, then j1'."""
    order = list(series) or list(joints)[::-1]
    return ', '.join(order[:-1]) + ', then ' + order[-1] if len(order) > 1 else ''.join(order)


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
    compact = compact_rows(joints)
    small = {'fontsize': 8} if compact else {}
    figure, axes = figure_grid(max(1, len(joints)), 1, 2.4, compact, sharex=True)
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
        message(axes[0, 0], 'no GA progress recorded')
    axes[-1, 0].set_xlabel('generation', **small)
    title = f'Fig. 4: best cost per generation (GA order: {ga_order(series, chain)})'
    figure.suptitle(textwrap.fill(title, 90), **({'fontsize': 10} if compact else {}))
    figure.savefig(path, dpi=DPI)
    return figure


def off_scale(curves):
    """
    Return the labels of the curves far off a panel's common scale, by measured peaks.

    The peaks ``max |y|`` of the panel's curves, sorted, are split at their largest
    jump between neighbours; when that jump exceeds :data:`OFF_SCALE`, the curves above
    it are off scale, when they are fewer than those below it and ``'desired'`` is not
    among them (else the common scale is theirs and nothing is set apart).

    Parameters
    ----------
    curves : list of (label, array)
        The panel's curves.

    """
    peaks = sorted((float(np.nanmax(np.abs(y))) if np.size(y) else 0.0, label)
                   for label, y in curves)
    if len(peaks) < 2:
        return []
    jumps = [(high / low if low > 0 else (math.inf if high > 0 else 1.0), i + 1)
             for i, ((low, _), (high, _)) in enumerate(zip(peaks, peaks[1:]))]
    jump, at = max(jumps)
    above = [label for _, label in peaks[at:]]
    if jump <= OFF_SCALE or 'desired' in above or 2 * len(above) >= len(peaks):
        return []
    return above


def _joints_text(joints):
    if tuple(joints) == tuple(JOINT_NAMES):
        return 'joints 1 and 2'
    return f'the {len(joints)} joints, {joints[0]} to {joints[-1]}' if len(joints) > 1 \
        else f'joint {joints[0]}'


def _short(label):
    return label.replace('ours: ', '')


def _panel(ax, curves, ylabel, clipped=(), compact=False):
    """Draw ``curves`` on ``ax``, the ``clipped`` ones only in the legend, and name those."""
    for label, t, y in curves:
        style = STYLES.get(label, {'linewidth': 1.0})
        ax.plot(*(([], []) if label in clipped else (t, y)), label=label, **style)
    if clipped:
        ax.text(0.99, 0.02, 'off this scale (right column): '
                + ', '.join(_short(c) for c in sorted(clipped)), transform=ax.transAxes,
                ha='right', va='bottom', fontsize=6 if compact else 7, color='0.25',
                bbox={'facecolor': 'white', 'alpha': 0.8, 'edgecolor': 'none', 'pad': 1.0})
    ax.set_ylabel(ylabel, fontsize=8 if compact else 9)
    ax.grid(True, alpha=0.3)


def _rows(records, quantity, joints):
    """Return per joint ``(curves, right, own)``: signal, error (or zoom), off-scale ones."""
    rows = []
    for j in range(len(joints)):
        curves, right, errors = [], [], []
        for label, record in records.items():
            actual, desired = signals(record)[quantity]
            t = record.t[:actual.shape[0]]
            if desired is not None and not curves:
                curves.append(('desired', record.t, desired[:, j]))
            curves.append((label, t, actual[:, j]))
            if desired is not None:
                errors.append((label, t, actual[:, j] - desired[:actual.shape[0], j]))
            else:
                n = int(np.searchsorted(t, t[0] + ZOOM_S, side='right'))
                errors.append((label, t[:n], actual[:n, j]))
                right.append((label, t, actual[:, j]))
        right = right or errors  # Torque: the off-scale ones on their own, whole time.
        clipped = [set(off_scale([(label, y) for label, _, y in group]))
                   for group in (curves, errors)]
        own = [c for c in right if c[0] in clipped[0] | clipped[1]]
        rows.append(((curves, clipped[0]), (errors, clipped[1]), own))
    return rows


def signal_figure(path, number, quantity, title, unit, records, joints=None, left_out=()):
    """
    Write one of Figures 5-9 and return it: the signal and its tracking error per joint.

    A rollout whose curve is far off a panel's common scale (:func:`off_scale`) is
    drawn, per joint, in a third column of its own scale.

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
    left_out : sequence of str, optional
        Comparison rollouts not drawn and why, named in the title.

    """
    joints = record_joints(records, joints)
    compact = compact_rows(joints)
    rows = _rows(records, quantity, joints)
    apart = any(own for _, _, own in rows)
    figure, axes = figure_grid(len(joints), 3 if apart else 2, compact=compact, sharex='col')
    error = f'error actual - desired ({unit})' if quantity != 'torque' else \
        f'{quantity}, first {ZOOM_S:g} s ({unit})'
    own_text = 'actual - desired' if quantity != 'torque' else quantity
    if compact:  # The joint names the row, the column titles the quantity.
        for ax, text in zip(axes[0], (f'{title} ({unit})', error)):
            ax.set_title(text, fontsize=8)
    for j, (joint, (left, middle, own)) in enumerate(zip(joints, rows)):
        for col, ((group, clipped), text) in enumerate(zip((left, middle),
                                                           (f'{quantity} ({unit})', error))):
            _panel(axes[j, col], group, joint if compact else f'{joint} {text}', clipped,
                   compact)
        if quantity != 'torque':
            axes[j, 1].axhline(0.0, color='black', linewidth=0.6)
        if apart:
            _own_panel(axes[j, 2], own, f'{own_text} ({unit})', compact)
    if records:
        handles, names = axes[0, 0].get_legend_handles_labels()
        figure.legend(handles, names, loc='outside lower center', ncol=len(names),
                      fontsize=8, frameon=False)
    else:
        message(axes[0, 0], 'no comparison rollouts recorded')
    for ax in axes[-1]:
        ax.set_xlabel('time (s)')
    where = 'middle' if apart else 'right'
    figure.suptitle(f'Fig. {number}: {title} of {_joints_text(joints)}'
                    + (f' ({where}: actual - desired' if quantity != 'torque'
                       else f' ({where}: the first {ZOOM_S:g} s')
                    + ('; right: off the common scale, on its own)' if apart else ')')
                    + (f'\nnot drawn: {", ".join(left_out)}' if left_out else ''),
                    **({'fontsize': 10} if compact else {}))
    figure.savefig(path, dpi=DPI)
    return figure


def _own_panel(ax, own, text, compact):
    """Draw the off-scale curves of a row on their own scale (or say there are none)."""
    if not own:
        ax.set_axis_off()
        ax.text(0.5, 0.5, 'every rollout on the common scale', ha='center', va='center',
                transform=ax.transAxes, fontsize=7, color='0.4')
        return
    for label, t, y in own:  # Alone on its axis: opaque, at least 1 pt wide.
        style = dict(STYLES.get(label, {}), alpha=1.0)
        ax.plot(t, y, label=label, **dict(style, linewidth=max(1.0, style.get('linewidth', 1))))
    ax.set_title(', '.join(_short(c[0]) for c in own) + f': {text}, own scale',
                 fontsize=7 if compact else 8)
    ax.grid(True, alpha=0.3)


def write_figures(outdir, records, series, reference=None, landscape=None, joints=None,
                  left_out=()):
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
    left_out : sequence of str, optional
        The comparison rollouts not in ``records`` and why (e.g. 'our ZN gains
        (diverged)'), named under Figures 5-9.

    """
    names = figure_names()
    cost_figure(outdir / names[0], series, reference, joints)
    for name, (number, quantity, title, unit) in zip(names[1:], SIGNALS):
        signal_figure(outdir / name, number, quantity, title, unit, records, joints,
                      left_out)
    landscape = landscape or {}
    landscape_figure(outdir / LANDSCAPE_FIGURE, landscape.get('candidates', []),
                     landscape.get('box', {}), landscape.get('marks', {}),
                     landscape.get('joints', joints))
    return names
