"""
One count of the paper's claims: the report's summary, its Reproduction section, the study.

The tuned column's metrics are the baseline's times constructed ratios, so the study's
rule (:func:`mjopd_ros.study.paper.verdict`) gives the expected count without a rollout.
"""

import re

from mjopd_ros.core.metrics import UNITS
from mjopd_ros.core.paper import JOINT_NAMES
from mjopd_ros.report import claims
from mjopd_ros.report import tables
from mjopd_ros.study import demo, paper
import pytest

BASE = {joint: dict({key: 1.0 + i + 10 * j for i, key in enumerate(UNITS)},
                    cost_terms={'E': 1.0, 'J': 1.0, 'T': 1.0, 'dT': 1.0})
        for j, joint in enumerate(JOINT_NAMES)}


def _columns(claim_ratios, other=0.5):
    tuned = {joint: dict(values) for joint, values in BASE.items()}
    for joint in JOINT_NAMES:
        for key in UNITS:
            tuned[joint][key] = BASE[joint][key] * claim_ratios.get(f'{key}.{joint}', other)
    return [tables.column('zn-pd-paper', (8550.0, 160.0), (415.0, 15.0), BASE),
            tables.column('mj-opd', (1e4, 1e3), (900.0, 40.0), tuned)]


# The case: torque_max.joint2 +0.7 % (within the band: holds), a peak jerk at
# 0.96 (a reduction, but not below 0.95: fails), ratios next to the edges, a rise.
CASES = [
    {'torque_max.joint2': 1.007, 'jerk_max.joint1': 0.96, 'torque_max.joint1': 1.0},
    {'torque_max.joint2': 0.94, 'torque_max.joint1': 1.049, 'jerk_max.joint2': 0.951,
     'accel_sq_error.joint1': 1.3},
    dict.fromkeys(paper.CLAIMS, 0.3),
    dict.fromkeys(paper.CLAIMS, 1.0),
]


@pytest.mark.parametrize('ratios', CASES)
def test_summary_count_equals_the_study_rule(ratios):
    cols = _columns(ratios)
    expected = sum(paper.verdict(paper.PAPER_RATIOS[c], ratios.get(c, 0.5))
                   for c in paper.CLAIMS)
    summary = claims.changes_markdown(cols)
    assert f"**{expected} of the paper's {len(paper.CLAIMS)} claims hold.**" in summary[0]
    marks = [line for line in summary if line.startswith('| Table')]
    assert sum('| ✓ ' in line for line in marks) == expected
    assert sum('not a claim' in line for line in marks) == 12 - len(paper.CLAIMS)
    # The Reproduction section counts the same ratios (from tables.json's columns).
    graph = demo.graph_ratios({'columns': cols})
    section = demo.reproduction_section({'readings': []}, '', 'a choice', graph=graph)
    row = next(line for line in section.splitlines() if line.startswith('| graph run'))
    assert int(re.findall(r'\| (\d+) \|$', row)[0]) == expected


def test_torque_within_the_band_is_the_same_everywhere():
    """Check a +0.7 % peak torque is 'same' in the tables' marks as in the claim."""
    rows = {(r['key'], r['joint']): r for r in tables.rows(_columns({'torque_max.joint2': 1.007}))}
    mark = rows[('torque_max', 'joint2')]['ratios']['zn-pd-paper'][1]
    assert mark == 'yes (both same)'
    assert paper.verdict(paper.PAPER_RATIOS['torque_max.joint2'], 1.007)
