"""
Figures 4-9 of the paper as PNG files (matplotlib, Agg, no pyplot state).

Figure 4 is the best cost per GA generation of each joint; Figures 5-9 show
position, velocity, acceleration, jerk and torque of both joints (one subplot
each), desired against actual, ZN-PD against MJ-OPD. Measured acceleration and
jerk come from the sampled velocity exactly as the objective computes them
(:func:`mjopd_ros.core.objective.measured_acceleration_and_jerk`); the desired
ones are exact from the polynomial. Torque has no desired curve.
"""

import math

from mjopd_ros.core.objective import measured_acceleration_and_jerk
from mjopd_ros.core.robot import JOINT_NAMES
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
DPI = 100

# The paper draws the classical controller dashed; keep one style per controller.
STYLES = {
    'desired': {'color': 'black', 'linewidth': 1.0, 'linestyle': '-'},
    'ZN-PD': {'color': 'tab:red', 'linewidth': 1.2, 'linestyle': '--'},
    'MJ-OPD': {'color': 'tab:blue', 'linewidth': 1.2, 'linestyle': '-'},
}


def figure_name(number, quantity):
    """Return the file name of a figure, e.g. ``fig5_position.png``."""
    return f'fig{number}_{quantity}.png'


def figure_names():
    """Return the file names of Figures 4-9 in order."""
    return [COST_FIGURE] + [figure_name(n, q) for n, q, _, _ in SIGNALS]


def signals(record):
    """
    Return ``{quantity: (actual, desired or None)}`` arrays of shape (K, 2) of a record.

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


def cost_series(progress, candidates):
    """
    Return ``{joint: (generations, best cost, mean cost)}`` for Figure 4.

    From ``/mjopd/progress`` when recorded (best cost so far and the mean of
    the generation), else from the candidates (running minimum of the finite
    costs per generation, and their mean).
    """
    series = {}
    if progress:
        for entry in progress:
            joint = entry.get('joint')
            if joint not in JOINT_NAMES:
                continue
            g, best, mean = series.setdefault(joint, ([], [], []))
            g.append(int(entry['generation']))
            best.append(float(entry.get('best_cost', math.nan)))
            mean.append(float(entry.get('mean_cost', math.nan)))
        return series
    costs = {}
    for entry in candidates:
        joint = entry.get('joint')
        if joint not in JOINT_NAMES:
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


def _new_figure(rows=1):
    from matplotlib.figure import Figure

    figure = Figure(figsize=(8.0, 3.0 + 2.5 * rows), layout='constrained')
    return figure, figure.subplots(rows, 1, squeeze=False)[:, 0]


def cost_figure(path, series):
    """Write Figure 4 (best cost per generation per joint) to ``path``."""
    figure, (axes,) = _new_figure(1)
    positive = True
    for joint in JOINT_NAMES:
        if joint not in series:
            continue
        generations, best, mean = series[joint]
        line, = axes.plot(generations, best, marker='o', label=f'{joint} best')
        finite = [(g, m) for g, m in zip(generations, mean) if math.isfinite(m)]
        if finite:
            axes.plot(*zip(*finite), linestyle='--', color=line.get_color(),
                      label=f'{joint} mean')
        values = [v for v in best + [m for _, m in finite] if math.isfinite(v)]
        positive = positive and all(v > 0 for v in values)
    if series:
        if positive:
            axes.set_yscale('log')
        axes.legend()
    else:
        axes.text(0.5, 0.5, 'no GA progress recorded', ha='center', va='center',
                  transform=axes.transAxes)
    from matplotlib.ticker import MaxNLocator

    axes.xaxis.set_major_locator(MaxNLocator(integer=True))
    axes.set_xlabel('generation')
    axes.set_ylabel('cost L (Eq. 14)')
    axes.set_title('Fig. 4: best cost per generation')
    axes.grid(True, alpha=0.3)
    figure.savefig(path, dpi=DPI)


def signal_figure(path, number, quantity, title, unit, records):
    """
    Write one of Figures 5-9: desired against actual of each controller, both joints.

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

    """
    figure, axes = _new_figure(2)
    desired_drawn = False
    for label, record in records.items():
        actual, desired = signals(record)[quantity]
        for j, ax in enumerate(axes):
            if desired is not None and not desired_drawn:
                ax.plot(record.t, desired[:, j], label='desired', **STYLES['desired'])
            ax.plot(record.t[:actual.shape[0]], actual[:, j], label=label,
                    **STYLES.get(label, {'linewidth': 1.0}))
        desired_drawn = desired_drawn or desired is not None
    for j, ax in enumerate(axes):
        ax.set_ylabel(f'{JOINT_NAMES[j]} {quantity} ({unit})')
        ax.grid(True, alpha=0.3)
        if records:
            ax.legend(loc='best')
    if not records:
        axes[0].text(0.5, 0.5, 'no comparison rollouts recorded', ha='center', va='center',
                     transform=axes[0].transAxes)
    axes[-1].set_xlabel('time (s)')
    axes[0].set_title(f'Fig. {number}: {title} of joints 1 and 2')
    figure.savefig(path, dpi=DPI)


def write_figures(outdir, records, series):
    """
    Write Figures 4-9 into ``outdir``; return their file names in order.

    Parameters
    ----------
    outdir : Path
        An existing directory.
    records : dict
        ``{controller label: RolloutRecord}`` for Figures 5-9 (e.g. ZN-PD, MJ-OPD).
    series : dict
        :func:`cost_series` for Figure 4.

    """
    names = figure_names()
    cost_figure(outdir / names[0], series)
    for name, (number, quantity, title, unit) in zip(names[1:], SIGNALS):
        signal_figure(outdir / name, number, quantity, title, unit, records)
    return names
