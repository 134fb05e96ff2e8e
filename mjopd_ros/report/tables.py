"""
Tables I-V of the paper as Markdown (and CSV/JSON rows), ours beside the paper's.

A *column* is one controller: a role (which gains), its gains and the metrics
of its rollout on the task (:func:`mjopd_ros.core.metrics.metrics`). The
roles are the rollout labels of a run: ``zn-pd-paper`` (the paper's ZN-PD
gains), ``zn-pd`` (our Ziegler-Nichols gains), ``mj-opd`` (our tuned gains)
and ``mj-opd-paper`` (the paper's MJ-OPD gains). Every table puts, beside our
values and the paper's, the ratio MJ-OPD / ZN-PD of the paper and ours
(tuned / each ZN-PD baseline) and whether ours changes in the paper's
direction: lower, the same or higher, by the study's rule
(:mod:`mjopd_ros.study.paper`: a ratio within [0.95, 1.05] is the same). The
summary's change of every metric and its count of the paper's claims are in
:mod:`mjopd_ros.report.claims`.

Any serial arm: a row per joint in chain order, the joints taken from the
columns (their metrics' keys, or ``joints=``). The paper's columns appear only
for the paper's arm (:func:`paper_arm`); ``paper=`` overrides that.
"""

import csv
import io
import math

from mjopd_ros.core.metrics import UNITS
from mjopd_ros.core.paper import JOINT_NAMES, PAPER as PAPER_NAME, PAPER_TABLES
from mjopd_ros.core.paper import paper_numbers_apply
from mjopd_ros.study.paper import HIGH, LOW

PAPER = PAPER_TABLES

LABELS = {
    'zn-pd-paper': 'ours: paper ZN-PD gains',
    'zn-pd': 'ours: our ZN gains',
    'mj-opd': 'ours: MJ-OPD (tuned)',
    'mj-opd-paper': 'ours: paper MJ-OPD gains',
    'maker': "ours: the maker's example gains",
}
"""Column name of each role (rollout label); one scheme in every table and figure."""

PAPER_LABELS = ('paper: ZN-PD', 'paper: MJ-OPD')
PAPER_RATIO = 'paper: MJ-OPD / ZN-PD'
TUNED = 'mj-opd'
BASELINES = {'zn-pd-paper': 'ours: tuned / paper ZN-PD gains',
             'zn-pd': 'ours: tuned / our ZN gains'}
"""ZN-PD baselines of our ratio columns (role: column name), the first the primary."""

_LEGACY = {'ZN-PD (paper gains)': 'zn-pd-paper', 'ZN-PD (our ZN)': 'zn-pd',
           'ZN-PD': 'zn-pd', 'MJ-OPD (our GA)': 'mj-opd', 'MJ-OPD': 'mj-opd',
           'MJ-OPD (paper gains)': 'mj-opd-paper'}

SAME_BAND = (LOW, HIGH)
"""A ratio within this band counts as 'same' (the study's rule; the paper's torques 0.03 %)."""

METRIC_TABLES = ('Table II', 'Table III', 'Table IV', 'Table V')
"""The tables whose rows are metrics the paper compares (lower is better)."""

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

WHY_VALUES_DIFFER = (
    "Absolute values are not comparable with the paper's, only ratios and directions: "
    'the paper gives the duration of the task (t0 = 0, tf = 2 s) but not its start and '
    'goal positions, the control period, the integration method and step, friction or '
    'actuator limits; it does not say whether "Total" and "Squared error" are sums or '
    'means over the samples, prints rad/s^3 for the total jerk (a time integral of jerk '
    'is rad/s^2) and N m for the total torque, and does not say how alpha, beta and '
    'gamma normalize Eq. 14 beyond "roughly the same order of magnitude".')
"""The one sentence on why our absolute values differ from the paper's."""


PAPER_ROBOT = PAPER_NAME
"""The shipped name of the paper's arm (a bag without a robot name is the paper's)."""

paper_arm = paper_numbers_apply
"""Whether the paper's numbers apply (:func:`mjopd_ros.core.paper.paper_numbers_apply`)."""


def joints_of(joints=None, chain=(), tip_first=()):
    """
    Return the joint names, in chain order, of what the data names.

    Parameters
    ----------
    joints : sequence of str, optional
        Explicit joint names; returned as they are.
    chain : iterable of str
        Joint names from data in chain order (metrics keys, per-joint intervals).
    tip_first : iterable of str
        Joint names from data in tuning order, tip to base (GA progress, candidates).

    Returns
    -------
    tuple of str
        ``joints``, else the paper's :data:`JOINT_NAMES` when the data names no
        other joint, else the chain names and then the tuning names reversed.

    """
    if joints is not None:
        return tuple(joints)
    chain = [j for j in chain if isinstance(j, str) and j]
    tip = [j for j in tip_first if isinstance(j, str) and j]
    if set(chain + tip) <= set(JOINT_NAMES):
        return tuple(JOINT_NAMES)
    return tuple(dict.fromkeys(chain + tip[::-1]))


def per_joint(values, joints):
    """Return ``values`` (a ``{joint: value}`` dict or a sequence in joint order) as a tuple."""
    if isinstance(values, dict):
        return tuple(values[j] for j in joints)
    return tuple(values)


def robot_name(settings):
    """
    Return the robot's name a run's settings record, or None (an older bag).

    Looked for in ``task.robot`` (a name or a dict with ``name``),
    ``task.robot_name`` and the top-level or tuner ``robot``.
    """
    settings = settings if isinstance(settings, dict) else {}
    task, tuner = settings.get('task'), settings.get('tuner')
    for holder, key in ((task, 'robot'), (task, 'robot_name'), (settings, 'robot'),
                        (tuner, 'robot')):
        name = holder.get(key) if isinstance(holder, dict) else None
        name = name.get('name') if isinstance(name, dict) else name
        if isinstance(name, str) and name:
            return name
    return None


def pair(gains):
    """Return ``(kp, kd)`` of ``[kp, kd]`` or ``{'p', 'd'}`` (``{'kp', 'kd'}``)."""
    if isinstance(gains, dict):
        return (gains.get('p', gains.get('kp')), gains.get('d', gains.get('kd')))
    return tuple(gains)


def entry_gains(entry, joints):
    """
    Return ``{joint: (kp, kd)}`` of a rollout entry.

    From its ``kp``/``kd`` (lists in joint order or per-joint dicts), else its
    ``gains`` (``{joint: {'p', 'd'}}``).
    """
    kp, kd = entry.get('kp'), entry.get('kd')
    try:
        kp, kd = per_joint(kp, joints), per_joint(kd, joints)
    except (KeyError, TypeError):
        kp = kd = ()
    if len(kp) == len(kd) == len(joints):
        return {name: (kp[j], kd[j]) for j, name in enumerate(joints)}
    gains = entry.get('gains')
    gains = gains if isinstance(gains, dict) else {}
    return {name: pair(gains[name]) for name in joints if isinstance(gains.get(name), dict)}


def role_of(label):
    """Return the role of a column label (a role itself or an older column name), or None."""
    if label in LABELS:
        return label
    return _LEGACY.get(label)


def column(label, kp, kd, metrics, role=None, joints=None):
    """
    Return a report column.

    Parameters
    ----------
    label : str
        A role (``zn-pd-paper``, ``zn-pd``, ``mj-opd``, ``mj-opd-paper``) or a
        column name; a known one is shown as its :data:`LABELS` name.
    kp, kd : sequence of float or dict
        Gains in joint order, or ``{joint: gain}``.
    metrics : dict
        ``{joint: {metric: value}}`` from :func:`mjopd_ros.core.metrics.metrics`.
    role : str, optional
        The role, when ``label`` does not name it.
    joints : sequence of str, optional
        The joint names in chain order (default: the metrics' keys, the paper's
        joints when the metrics name no other joint).

    """
    role = role_of(label) if role is None else role
    joints = joints_of(joints, metrics if isinstance(metrics, dict) else ())
    return {'label': LABELS.get(role, label), 'role': role, 'kp': per_joint(kp, joints),
            'kd': per_joint(kd, joints), 'metrics': metrics, 'joints': joints}


def column_joints(columns):
    """Return the joint names of report columns, in chain order (the paper's if none)."""
    for col in columns:
        if col.get('joints'):
            return tuple(col['joints'])
    return tuple(JOINT_NAMES)


def value(col, key, joint):
    """Return one column's value of ``key`` ('kp', 'kd' or a metric) for a joint."""
    if key in ('kp', 'kd'):
        return col[key][tuple(col.get('joints') or JOINT_NAMES).index(joint)]
    return col['metrics'][joint][key]


def ratio(numerator, denominator):
    """Return ``numerator / denominator``, or None if either is missing or not finite."""
    if numerator is None or denominator is None:
        return None
    if not (math.isfinite(numerator) and math.isfinite(denominator)) or denominator == 0:
        return None
    return numerator / denominator


def trend(r):
    """Return 'lower', 'same' or 'higher' for a ratio (None for None)."""
    if r is None:
        return None
    if LOW <= r <= HIGH:
        return 'same'
    return 'lower' if r < LOW else 'higher'


def as_paper(ours, paper):
    """
    Return the 'direction as the paper' mark of our ratio against the paper's.

    ``yes (both lower)``, ``no (ours higher, paper lower)`` etc., or ``-`` when
    either ratio is unknown.
    """
    a, b = trend(ours), trend(paper)
    if a is None or b is None:
        return '-'
    if a == b:
        return f'yes (both {a})'
    return f'no (ours {a}, paper {b})'


def percent(r):
    """Return a ratio as a signed change in %, e.g. '-48 %' or '+0.3 %' ('-' for None)."""
    if r is None:
        return '-'
    change = 100.0 * (r - 1.0)
    if abs(change) < 10 or 99 < abs(change) < 100:
        return f'{change:+.1f} %'
    return f'{change:+.0f} %'


def fmt_number(x, digits=4, scientific=False):
    """Return ``x`` with ``digits`` significant digits, fixed or scientific notation."""
    if x is None:
        return '-'
    if not math.isfinite(x):
        return str(x)
    if scientific:
        return f'{x:.{digits - 1}e}'
    if x == 0:
        return '0'
    decimals = max(0, digits - 1 - math.floor(math.log10(abs(x))))
    return f'{x:.{decimals}f}'


def fmt_column(values, digits=4):
    """
    Return the values of one table column formatted alike.

    Fixed notation with ``digits`` significant digits when every value lies in
    [1e-4, 1e5), else scientific notation for the whole column.
    """
    present = [abs(v) for v in values if v is not None and math.isfinite(v) and v != 0]
    scientific = any(v < 1e-4 or v >= 1e5 for v in present)
    return [fmt_number(v, digits, scientific) for v in values]


def columns_by_role(columns):
    """Return the columns that have a role, by role."""
    return {c['role']: c for c in columns if c.get('role')}


def with_paper(columns, joints, paper):
    """Return ``(joints, paper)``: the joints (default the columns') and whether the paper's."""
    joints = column_joints(columns) if joints is None else tuple(joints)
    return joints, paper_arm(joints) if paper is None else bool(paper)


def rows(columns, joints=None, paper=None):
    """
    Yield one dict per table row: the values of every column, the paper's, the ratios.

    Keys: ``table, key, quantity, unit, joint, values`` (one per column),
    ``paper`` ((ZN-PD, MJ-OPD) or (None, None)), ``paper_ratio`` and ``ratios``
    ({baseline role: (tuned / baseline, as-paper mark)} for the baselines present).

    Parameters
    ----------
    columns : list
        Report columns (:func:`column`).
    joints : sequence of str, optional
        The rows' joints in chain order (default: the columns').
    paper : bool, optional
        Whether to give the paper's numbers (default: :func:`paper_arm` of the joints).

    """
    joints, paper_numbers = with_paper(columns, joints, paper)
    by_role = columns_by_role(columns)
    tuned = by_role.get(TUNED)
    for title, quantities in TABLES:
        for key, name, unit in quantities:
            for joint in joints:
                paper = (PAPER.get(key, {}).get(joint, (None, None)) if paper_numbers
                         else (None, None))
                paper_ratio = ratio(paper[1], paper[0])
                ratios = {}
                for role in BASELINES:
                    if tuned is not None and role in by_role:
                        r = ratio(value(tuned, key, joint), value(by_role[role], key, joint))
                        ratios[role] = (r, as_paper(r, paper_ratio))
                yield {'table': title, 'key': key, 'quantity': name, 'unit': unit,
                       'joint': joint, 'values': [value(c, key, joint) for c in columns],
                       'paper': paper, 'paper_ratio': paper_ratio, 'ratios': ratios}


def _table(title, table_rows, columns):
    with_paper = any(r['paper'][0] is not None for r in table_rows)
    baselines = [role for role in BASELINES if role in table_rows[0]['ratios']]
    header = ['quantity', 'unit', 'joint'] + [c['label'] for c in columns]
    cells = [[r['quantity'], r['unit'], r['joint']] for r in table_rows]
    data = [[r['values'][i] for r in table_rows] for i in range(len(columns))]
    if with_paper:
        header += list(PAPER_LABELS) + [PAPER_RATIO]
        data += [[r['paper'][0] for r in table_rows], [r['paper'][1] for r in table_rows]]
    for i, column_values in enumerate(data):
        for cell, text in zip(cells, fmt_column(column_values)):
            cell.append(text)
    if with_paper:
        for cell, text in zip(cells, fmt_column([r['paper_ratio'] for r in table_rows], 3)):
            cell.append(text)
    for role in baselines:
        header.append(BASELINES[role])
        texts = fmt_column([r['ratios'][role][0] for r in table_rows], 3)
        for cell, text, r in zip(cells, texts, table_rows):
            cell.append(text)
        if with_paper:
            header.append('as paper')
            for cell, r in zip(cells, table_rows):
                cell.append(r['ratios'][role][1])
    out = [f'### {title}', '', '| ' + ' | '.join(header) + ' |', '|' + '---|' * len(header)]
    out += ['| ' + ' | '.join(cell) + ' |' for cell in cells]
    return out


def markdown(columns, joints=None, paper=None):
    """
    Return Tables I-V (and tracking errors) as Markdown, the paper's numbers and ratios.

    ``joints`` and ``paper`` as :func:`rows` takes them; without the paper's
    numbers, its columns and the 'as paper' marks are left out.
    """
    out = []
    all_rows = list(rows(columns, joints, paper))
    for title, _ in TABLES:
        table_rows = [r for r in all_rows if r['table'] == title]
        if out:
            out.append('')
        out += _table(title, table_rows, columns)
    return '\n'.join(out) + '\n'


def csv_text(columns, joints=None, paper=None):
    """
    Return the same rows as CSV text (full precision), with the paper's and the ratios.

    ``joints`` and ``paper`` as :func:`rows` takes them; without the paper's
    numbers, its columns and the 'as paper' marks are left out.
    """
    joints, paper = with_paper(columns, joints, paper)
    buffer = io.StringIO()
    writer = csv.writer(buffer)
    baselines = [role for role in BASELINES if role in columns_by_role(columns)
                 and TUNED in columns_by_role(columns)]
    marks = ('as paper',) if paper else ()
    writer.writerow(['table', 'quantity', 'unit', 'joint'] + [c['label'] for c in columns]
                    + (list(PAPER_LABELS) + [PAPER_RATIO] if paper else [])
                    + [h for role in baselines for h in (BASELINES[role], *marks)])
    for row in rows(columns, joints, paper):
        pz, pm = row['paper']
        writer.writerow([row['table'], row['quantity'], row['unit'], row['joint']]
                        + [repr(v) for v in row['values']]
                        + (['' if v is None else repr(v) for v in (pz, pm, row['paper_ratio'])]
                           if paper else [])
                        + [x for role in baselines for x in (
                            '' if row['ratios'][role][0] is None
                            else repr(row['ratios'][role][0]), row['ratios'][role][1])
                           [:2 if paper else 1]])
    return buffer.getvalue()
