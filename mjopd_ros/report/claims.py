"""
The summary's change of every metric, and the one count of the paper's claims.

The summary of ``report.md`` compares the tuned column with a ZN-PD baseline on
every metric of Tables II-V. On the paper's arm it counts the paper's eight claims
(:data:`mjopd_ros.study.paper.CLAIMS`: peak and squared error of the jerk, squared
error of the acceleration, peak torque, per joint) by the study's rule
(:func:`mjopd_ros.study.paper.verdict`), the rule of the report's Reproduction
section and of ``mjopd study``, so the three give the same count for the same ratios.
"""

from mjopd_ros.report.tables import (BASELINES, columns_by_role, LABELS, METRIC_TABLES,
                                     percent, rows, trend, TUNED, with_paper)
from mjopd_ros.study.paper import CLAIMS, HIGH, LOW, verdict as claim_holds


def changes(columns, baseline=None, joints=None, paper=None):
    """
    Return the change of every metric of Tables II-V, tuned against a ZN-PD baseline.

    Parameters
    ----------
    columns : list
        Report columns; the tuned one has role ``mj-opd``.
    baseline : str, optional
        The baseline role; default the first of :data:`BASELINES` present.
    joints, paper : optional
        As :func:`rows` takes them.

    Returns
    -------
    tuple
        (baseline role or None, list of row dicts of :func:`rows` with ``ratio``
        and ``mark`` of that baseline), empty without a tuned or baseline column.

    """
    by_role = columns_by_role(columns)
    if baseline is None:
        baseline = next((role for role in BASELINES if role in by_role), None)
    if TUNED not in by_role or baseline not in by_role:
        return None, []
    out = []
    for row in rows(columns, joints, paper):
        if row['table'].split(':')[0] in METRIC_TABLES:
            r, mark = row['ratios'][baseline]
            out.append(dict(row, ratio=r, mark=mark))
    return baseline, out


def claim_of(row):
    """Return the claim key ``'<metric>.<joint>'`` of a table row, None if it is not one."""
    key = f'{row["key"]}.{row["joint"]}'
    return key if key in CLAIMS else None


def claims_held(changed):
    """
    Return ``(held, claims)``: how many of the paper's claims hold among :func:`changes` rows.

    A claim holds by the study's rule (:func:`mjopd_ros.study.paper.verdict` on the
    paper's ratio and ours), the one rule of the Reproduction section and ``mjopd study``.
    """
    claims = [row for row in changed if claim_of(row) and row['paper_ratio'] is not None]
    return (sum(claim_holds(row['paper_ratio'], row['ratio']) for row in claims), len(claims))


def _claim_mark(row):
    if not claim_of(row):
        return f'not a claim; {row["mark"]}'
    if row['mark'] == '-':
        return '✗ (ratio unknown)'
    return ('✓ ' if claim_holds(row['paper_ratio'], row['ratio']) else '✗ ') + row['mark']


def changes_markdown(columns, joints=None, paper=None):
    """
    Return the summary's '% change of every metric' table (empty list if not possible).

    ``joints`` and ``paper`` as :func:`rows` takes them; without the paper's
    numbers, the table has our change only and counts the rows that went lower.
    """
    joints, paper = with_paper(columns, joints, paper)
    baseline, changed = changes(columns, None, joints, paper)
    if not changed:
        return []
    if not paper:
        lower = sum(trend(row['ratio']) == 'lower' for row in changed)
        known = sum(row['ratio'] is not None for row in changed)
        lines = [f'MJ-OPD (tuned) against {LABELS[baseline]}: the change of every metric '
                 f'of Tables II-V (lower is better). **Lower in {lower} of {known} rows** '
                 f'(lower: a ratio below {LOW:g}).',
                 '', '| metric | unit | joint | ours: change |', '|---|---|---|---|']
        for row in changed:
            name = row['table'].split(':')[0] + ' ' + row['quantity'].lower()
            lines.append(f'| {name} | {row["unit"]} | {row["joint"]} | '
                         f'{percent(row["ratio"])} |')
        return lines
    held, claims = claims_held(changed)
    lines = [f"MJ-OPD (tuned) against {LABELS[baseline]}, the paper's MJ-OPD against its "
             f'ZN-PD: the change of every metric of Tables II-V (lower is better). '
             f"**{held} of the paper's {claims} claims hold.** A claim (peak and squared "
             'error of the jerk, squared error of the acceleration, peak torque, per joint) '
             f"holds when our ratio goes the way of the paper's: below {LOW:g} where the "
             f"paper's is (a reduction), within {LOW:g}-{HIGH:g} where the paper's is (no "
             'change: the peak torques); the same rule as the Reproduction section and '
             '`mjopd study`.', '',
             '| metric | unit | joint | ours: change | paper: change | claim |',
             '|---|---|---|---|---|---|']
    for row in changed:
        name = row['table'].split(':')[0] + ' ' + row['quantity'].lower()
        lines.append(f'| {name} | {row["unit"]} | {row["joint"]} | {percent(row["ratio"])} | '
                     f'{percent(row["paper_ratio"])} | {_claim_mark(row)} |')
    return lines
