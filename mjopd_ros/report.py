"""
Tables I-V of the paper as Markdown (and CSV/JSON rows), ours beside the paper's.

A *column* is one controller: a label, its gains and the metrics of its
rollout on the default task (:func:`mjopd_ros.core.metrics.metrics`).
"""

import csv
import io

from mjopd_ros.core.metrics import UNITS
from mjopd_ros.core.robot import JOINT_NAMES

# The paper's published numbers (ZN-PD, MJ-OPD) per joint.
PAPER = {
    'kp': {'joint1': (8550.00, 5611.43), 'joint2': (160.00, 1495.46)},
    'kd': {'joint1': (415.00, 969.85), 'joint2': (15.00, 424.93)},
    'accel_sq_error': {'joint1': (0.0136, 0.0092), 'joint2': (0.0247, 0.0091)},
    'jerk_max': {'joint1': (22.19, 17.51), 'joint2': (26.34, 9.19)},
    'jerk_total': {'joint1': (80.55, 76.21), 'joint2': (131.14, 118.16)},
    'jerk_sq_error': {'joint1': (9.9152, 4.63), 'joint2': (19.2416, 6.68)},
    'torque_max': {'joint1': (29.37, 29.38), 'joint2': (0.83, 0.82)},
    'torque_total': {'joint1': (1022.86, 1023.11), 'joint2': (16.98, 16.95)},
}

TABLES = (
    ('Table I: gains of the joint controllers', (
        ('kp', 'Kp', 'N m/rad'), ('kd', 'Kd', 'N m s/rad'))),
    ('Table II: acceleration squared error', (('accel_sq_error', 'Squared error',
                                               UNITS['accel_sq_error']),)),
    ('Table III: produced jerk', (('jerk_max', 'Maximum', UNITS['jerk_max']),
                                  ('jerk_total', 'Total', UNITS['jerk_total']))),
    ('Table IV: jerk squared error', (('jerk_sq_error', 'Squared error',
                                       UNITS['jerk_sq_error']),)),
    ('Table V: produced torque', (('torque_max', 'Maximum', UNITS['torque_max']),
                                  ('torque_total', 'Total', UNITS['torque_total']))),
    ('Tracking errors', (('pos_err_rms', 'Position RMS', UNITS['pos_err_rms']),
                         ('pos_err_max', 'Position max', UNITS['pos_err_max']),
                         ('vel_err_rms', 'Velocity RMS', UNITS['vel_err_rms']),
                         ('vel_err_max', 'Velocity max', UNITS['vel_err_max']))),
)


def column(label, kp, kd, metrics):
    """
    Return a report column.

    Parameters
    ----------
    label : str
        Controller name shown in the header.
    kp, kd : sequence of float
        Gains of (joint1, joint2).
    metrics : dict
        ``{joint: {metric: value}}`` from :func:`mjopd_ros.core.metrics.metrics`.

    """
    return {'label': label, 'kp': tuple(kp), 'kd': tuple(kd), 'metrics': metrics}


def value(col, key, joint):
    """Return one column's value of ``key`` ('kp', 'kd' or a metric) for a joint."""
    if key in ('kp', 'kd'):
        return col[key][JOINT_NAMES.index(joint)]
    return col['metrics'][joint][key]


def _fmt(x):
    if x is None:
        return '-'
    if abs(x) >= 1000 or x == 0:
        return f'{x:.2f}'
    return f'{x:.4g}'


def rows(columns):
    """Yield ``(table, quantity, unit, joint, [values...], paper_zn, paper_mj)`` rows."""
    for title, quantities in TABLES:
        for key, name, unit in quantities:
            for joint in JOINT_NAMES:
                paper = PAPER.get(key, {}).get(joint, (None, None))
                yield (title, name, unit, joint, [value(c, key, joint) for c in columns],
                       paper[0], paper[1])


def markdown(columns):
    """Return Tables I-V (and tracking errors) as Markdown, the paper's numbers beside."""
    out = []
    current = None
    header = [c['label'] for c in columns] + ['paper ZN-PD', 'paper MJ-OPD']
    for title, name, unit, joint, values, pz, pm in rows(columns):
        if title != current:
            if current is not None:
                out.append('')
            out.append(f'### {title}')
            out.append('')
            out.append('| quantity | unit | joint | ' + ' | '.join(header) + ' |')
            out.append('|' + '---|' * (3 + len(header)))
            current = title
        cells = [_fmt(v) for v in values] + [_fmt(pz), _fmt(pm)]
        out.append(f'| {name} | {unit} | {joint} | ' + ' | '.join(cells) + ' |')
    return '\n'.join(out) + '\n'


def csv_text(columns):
    """Return the same rows as CSV text (full precision)."""
    buffer = io.StringIO()
    writer = csv.writer(buffer)
    writer.writerow(['table', 'quantity', 'unit', 'joint']
                    + [c['label'] for c in columns] + ['paper ZN-PD', 'paper MJ-OPD'])
    for title, name, unit, joint, values, pz, pm in rows(columns):
        writer.writerow([title, name, unit, joint] + [repr(v) for v in values]
                        + ['' if pz is None else pz, '' if pm is None else pm])
    return buffer.getvalue()
