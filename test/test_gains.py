"""
Unit tests of :mod:`mjopd_ros.core.gains`: the paper's Table I presets and gain checks.

The preset values are the ones written in docs/design.md section 3.
"""

import math

from mjopd_ros.core import gains
import pytest


def test_preset_names():
    """Check exactly the two Table I presets exist."""
    assert sorted(gains.PRESETS) == ['mj-opd-paper', 'zn-pd-paper']


@pytest.mark.parametrize('name, kp, kd', [
    ('zn-pd-paper', (8550.0, 160.0), (415.0, 15.0)),
    ('mj-opd-paper', (5611.43, 1495.46), (969.85, 424.93)),
])
def test_preset_values(name, kp, kd):
    """Check each preset returns the paper's (kp, kd) tuples for (joint1, joint2)."""
    got_kp, got_kd = gains.preset(name)
    assert isinstance(got_kp, tuple) and isinstance(got_kd, tuple)
    assert got_kp == kp and got_kd == kd


def test_unknown_preset_lists_valid_names():
    """Check an unknown preset raises ValueError listing the valid names."""
    with pytest.raises(ValueError, match=r"unknown gains preset 'zn'; choose one of "
                                         r"\['mj-opd-paper', 'zn-pd-paper'\]"):
        gains.preset('zn')


@pytest.mark.parametrize('value, expected', [
    (5000, 5000.0), (0, 0.0), (0.0, 0.0), (12.5, 12.5), (1e4, 1e4)])
def test_check_gain_accepts_numbers(value, expected):
    """Check ints and floats >= 0 are accepted and returned as float."""
    got = gains.check_gain(value, 'kp')
    assert type(got) is float and got == expected


@pytest.mark.parametrize('value, match', [
    (True, r'joint1\.p must be a number, got bool True'),
    (False, r'joint1\.p must be a number, got bool False'),
    ('100', r"joint1\.p must be a number, got str '100'"),
    (None, r'joint1\.p must be a number, got NoneType None'),
    ([1.0], r'joint1\.p must be a number, got list \[1\.0\]'),
    (float('nan'), r'joint1\.p must be finite, got nan'),
    (math.inf, r'joint1\.p must be finite, got inf'),
    (-math.inf, r'joint1\.p must be finite, got -inf'),
    (-1, r'joint1\.p must be >= 0, got -1\.0'),
    (-0.5, r'joint1\.p must be >= 0, got -0\.5'),
])
def test_check_gain_rejects_bad_values(value, match):
    """Check bools, strings, NaN, infinities and negatives are rejected naming the gain."""
    with pytest.raises(ValueError, match=match):
        gains.check_gain(value, 'joint1.p')
