"""
The paper's claims (Tables II-V) as ratios MJ-OPD / ZN-PD, and the verdict rule.

The eight claims are four metrics of :mod:`mjopd_ros.core.metrics` for each
joint, keyed ``'<metric>.<joint>'``. The paper's ratio of a claim is its
MJ-OPD value over its ZN-PD value in the same table. A claim *holds* for a
reading when our median ratio (over seeds) goes the paper's way:

* paper ratio below 0.95 (a reduction): ours below 0.95;
* paper ratio within [0.95, 1.05] (no change: the peak torques): ours within
  [0.95, 1.05];
* paper ratio above 1.05 (an increase; none in the paper): ours above 1.05.

A non-finite ratio never holds.
"""

import math

from mjopd_ros.core.paper import JOINT_NAMES, PAPER_TABLES

METRICS = ('accel_sq_error', 'jerk_max', 'jerk_sq_error', 'torque_max')
"""The metrics of the paper's claims, in table order."""
CLAIMS = tuple(f'{metric}.{joint}' for metric in METRICS for joint in JOINT_NAMES)
"""Claim keys ``'<metric>.<joint>'``."""
LOW, HIGH = 0.95, 1.05
"""Ratios within [LOW, HIGH] count as 'no change'."""

PAPER_VALUES = {metric: PAPER_TABLES[metric] for metric in METRICS}
"""(ZN-PD, MJ-OPD) values of each claim in the paper's Tables II-V (core.paper)."""

PAPER_RATIOS = {f'{metric}.{joint}': PAPER_VALUES[metric][joint][1]
                / PAPER_VALUES[metric][joint][0]
                for metric in METRICS for joint in JOINT_NAMES}
"""The paper's ratio MJ-OPD / ZN-PD of each claim."""


def verdict(paper_ratio, ratio):
    """
    Return True when ``ratio`` goes the way of ``paper_ratio`` (the module's rule).

    Parameters
    ----------
    paper_ratio : float
        The paper's MJ-OPD / ZN-PD ratio.
    ratio : float or None
        Ours (the median over seeds); None or non-finite never holds.

    """
    if ratio is None or not math.isfinite(ratio):
        return False
    if paper_ratio < LOW:
        return ratio < LOW
    if paper_ratio <= HIGH:
        return LOW <= ratio <= HIGH
    return ratio > HIGH


def ratios(ours, zn):
    """
    Return ``{claim: ours / zn}`` from two ``{joint: {metric: value}}`` metric dicts.

    A zero or non-finite denominator, or a non-finite numerator, gives NaN.
    """
    out = {}
    for metric in METRICS:
        for joint in JOINT_NAMES:
            a, b = ours[joint][metric], zn[joint][metric]
            ok = math.isfinite(a) and math.isfinite(b) and b != 0
            out[f'{metric}.{joint}'] = a / b if ok else math.nan
    return out
