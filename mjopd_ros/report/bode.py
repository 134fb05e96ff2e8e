"""
Bode plots of joint loops at their worst configuration (docs/design.md section 10).

:func:`bode_curve` evaluates a joint's loop gain ``L`` at the configuration and payload
whose margins are the worst (:func:`mjopd_ros.core.joint_margins.joint_margins`), from
the margins' lowest frequency ``W_MIN`` with the phase unwrapped along w as the margins
are computed, and keeps the part from two decades below its lowest crossover to the
Nyquist frequency. :func:`write_bode_png` draws one pair of panels per joint (magnitude
in dB and phase in degrees against frequency in Hz, log axis), with the gain crossover
and its phase margin, and the phase crossover and its gain margin, marked and labelled
(matplotlib, Agg, no pyplot).
"""

from dataclasses import dataclass
import math

from mjopd_ros.core.margins import frequency_grid, loop_response, W_MIN
import numpy as np

PLOT_POINTS = 3000
"""Geometric points of the evaluation from W_MIN to the Nyquist frequency."""
DECADES_BELOW = 2.0
"""The plot starts this many decades below the lowest crossover (Hz)."""


@dataclass(frozen=True)
class BodeCurve:
    """
    One joint's loop gain at its worst configuration, ready to draw.

    Attributes
    ----------
    joint : str
        The joint.
    hz : numpy.ndarray
        Frequencies (Hz), increasing.
    magnitude_db, phase_deg : numpy.ndarray
        ``20 log10 |L|`` and the unwrapped phase of ``L`` (deg).
    margins : mjopd_ros.core.margins.LoopMargins
        The margins of that loop (its PM, GM and their frequencies).
    sample : int
        The configuration's sample.
    payload_kg : float
        The payload.
    inertia : float
        ``J`` (kg m^2).
    joint_pm_deg, joint_gm_db : float or None
        The joint's lowest margins over all its loops (they may come from other
        configurations than this one).

    """

    joint: str
    hz: np.ndarray
    magnitude_db: np.ndarray
    phase_deg: np.ndarray
    margins: object
    sample: int
    payload_kg: float
    inertia: float
    joint_pm_deg: object = None
    joint_gm_db: object = None


def bode_curve(loops, margins, kp, kd, ki=0.0):
    """
    Return the :class:`BodeCurve` of one joint at its worst loop.

    Parameters
    ----------
    loops : mjopd_ros.core.joint_margins.JointLoops
        The joint's loops (damping, period, sensing).
    margins : mjopd_ros.core.joint_margins.JointMargins
        Its margins for the gains (the worst loop's inertia, sample and payload).
    kp, kd, ki : float
        The gains.

    """
    ctrl = loops.controller(kp, kd, ki)
    worst = margins.worst
    marks = [f * 2.0 * math.pi for f in (worst.crossover_hz, worst.gm_hz) if f is not None]
    w_end = math.pi / ctrl.dt * (1.0 - 1e-9)
    w = np.unique(np.concatenate([np.geomspace(W_MIN, w_end, PLOT_POINTS),
                                  frequency_grid(ctrl.dt, ctrl.delay), marks]))
    response = loop_response(margins.worst_inertia, loops.damping, ctrl, w)
    with np.errstate(divide='ignore'):
        magnitude = 20.0 * np.log10(np.abs(response))
    phase = np.degrees(np.unwrap(np.angle(response)))
    low = min(marks, default=w_end / 100.0) / 10.0 ** DECADES_BELOW
    keep = w >= max(low, W_MIN)
    return BodeCurve(loops.joint, w[keep] / (2.0 * math.pi), magnitude[keep], phase[keep],
                     worst, margins.worst_sample, margins.worst_payload_kg,
                     margins.worst_inertia, margins.pm_deg, margins.gm_db)


def _phase_at(curve, hz):
    return float(np.interp(hz, curve.hz, curve.phase_deg))


def _magnitude_at(curve, hz):
    return float(np.interp(hz, curve.hz, curve.magnitude_db))


def _draw_pm(magnitude, phase, curve):
    """Mark the gain crossover and its phase margin (a bar from -180 + 360 m)."""
    m = curve.margins
    if m.crossover_hz is None:
        magnitude.text(0.98, 0.80, 'no gain crossover: no PM limit', ha='right', va='top',
                       transform=magnitude.transAxes, fontsize=7)
        return
    fc = m.crossover_hz
    for axis in (magnitude, phase):
        axis.axvline(fc, color='tab:green', linestyle='--', linewidth=0.8)
    at = _phase_at(curve, fc)
    base = at - m.pm_deg
    phase.plot([fc, fc], [base, at], color='tab:green', linewidth=2.0)
    phase.plot([fc], [base], marker='o', color='tab:green', markersize=3)
    phase.annotate(f'PM {m.pm_deg:.1f} deg\nat {fc:.3g} Hz', (fc, 0.5 * (base + at)),
                   xytext=(4, 0), textcoords='offset points', fontsize=7, color='tab:green',
                   va='center')


def _draw_gm(magnitude, phase, curve):
    """Mark the phase crossover and its gain margin (a bar from |L| up to 0 dB)."""
    m = curve.margins
    if m.gm_hz is None:
        phase.text(0.02, 0.06, 'no phase crossover below 0 dB: no GM limit', ha='left',
                   va='bottom', transform=phase.transAxes, fontsize=7)
        return
    fg = m.gm_hz
    for axis in (magnitude, phase):
        axis.axvline(fg, color='tab:red', linestyle=':', linewidth=0.9)
    level = -m.gm_db
    magnitude.plot([fg, fg], [level, 0.0], color='tab:red', linewidth=2.0)
    magnitude.annotate(f'GM {m.gm_db:.1f} dB\nat {fg:.3g} Hz', (fg, 0.5 * level),
                       xytext=(-4, 0), textcoords='offset points', fontsize=7,
                       color='tab:red', ha='right', va='center')


def _phase_levels(phase, curve):
    """Draw the phase-crossover levels -180 + 360 m within the plotted range."""
    low, high = float(np.min(curve.phase_deg)), float(np.max(curve.phase_deg))
    for m in range(math.ceil((low + 180.0) / 360.0), math.floor((high + 180.0) / 360.0) + 1):
        phase.axhline(-180.0 + 360.0 * m, color='0.5', linewidth=0.7)


def _text(value, unit):
    return 'none' if value is None else f'{value:.1f} {unit}'


def _draw_joint(magnitude, phase, curve):
    """Draw one joint's pair of panels."""
    magnitude.semilogx(curve.hz, curve.magnitude_db, color='tab:blue', linewidth=1.0)
    magnitude.axhline(0.0, color='0.5', linewidth=0.7)
    phase.semilogx(curve.hz, curve.phase_deg, color='tab:blue', linewidth=1.0)
    _phase_levels(phase, curve)
    _draw_pm(magnitude, phase, curve)
    _draw_gm(magnitude, phase, curve)
    finite = curve.magnitude_db[np.isfinite(curve.magnitude_db)]
    if finite.size:
        top = max(float(np.max(finite)), 10.0)
        bottom = min(max(float(np.min(finite)), -120.0), -10.0 - (curve.margins.gm_db or 0.0))
        magnitude.set_ylim(bottom - 5.0, top + 5.0)
    stable = 'stable' if curve.margins.stable else 'UNSTABLE'
    over = ', '.join(f'{name} {_text(value, unit)}' for name, value, unit in (
        ('PM', curve.joint_pm_deg, 'deg'), ('GM', curve.joint_gm_db, 'dB')))
    magnitude.text(0.98, 0.96, f'over the task: {over}', ha='right', va='top', fontsize=7,
                   transform=magnitude.transAxes,
                   bbox={'facecolor': 'white', 'edgecolor': '0.7', 'linewidth': 0.5})
    magnitude.set_title(f'{curve.joint}: |L| ({stable}; worst: sample {curve.sample}, '
                        f'payload {curve.payload_kg:g} kg, J {curve.inertia:.3g} kg m^2)',
                        fontsize=8, loc='left')
    phase.set_title(f'{curve.joint}: angle L', fontsize=8, loc='left')
    magnitude.set_ylabel('magnitude (dB)', fontsize=7)
    phase.set_ylabel('phase (deg)', fontsize=7)
    for axis in (magnitude, phase):
        axis.set_xlim(curve.hz[0], curve.hz[-1])
        axis.grid(True, which='both', linewidth=0.3, alpha=0.5)
        axis.tick_params(labelsize=7)


def bode_figure(curves, title=''):
    """Return a matplotlib Figure: per joint (a row) magnitude left, phase right."""
    from matplotlib.figure import Figure
    rows = max(len(curves), 1)
    figure = Figure(figsize=(12.0, 1.0 + 2.4 * rows), layout='constrained')
    axes = figure.subplots(rows, 2, squeeze=False)
    for (magnitude, phase), curve in zip(axes, curves):
        _draw_joint(magnitude, phase, curve)
    for axis in axes[-1]:
        axis.set_xlabel('frequency (Hz)', fontsize=7)
    if title:
        figure.suptitle(title, fontsize=9)
    return figure


def write_bode_png(path, curves, title=''):
    """Write :func:`bode_figure` of ``curves`` to the PNG file ``path``."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    figure = bode_figure(curves, title)
    FigureCanvasAgg(figure)
    figure.savefig(path, format='png', dpi=110)
