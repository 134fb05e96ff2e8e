"""
The margin constraint flags of ``mjopd tune`` (docs/design.md section 10).

``--min-phase-margin DEG`` and ``--min-gain-margin DB`` (``none``: no limit on that
margin; stability is always asked); defaults 45 deg and 6 dB for a URDF robot, none
for the paper's arm (its reproduction stays as it is): the paper arm is tuned with a
constraint only when one of the flags is given. ``--sweeps N``: how many times the
joints are tuned in turn, each sweep starting from the last one's gains, until the
final check of all joints together passes.
"""

import math

from mjopd_ros.cli.args import bad, UsageError
from mjopd_ros.core.constraint import DEFAULT_MIN_GM_DB, DEFAULT_MIN_PM_DEG, MarginConstraint
from mjopd_ros.core.robot import RobotModel

MAX_PM_DEG = 90.0
MAX_GM_DB = 40.0
MAX_SWEEPS = 5
DEFAULT_SWEEPS = 2
"""Sweeps of ``mjopd tune`` unless ``--sweeps`` says otherwise (the second only when the
first one's final check fails)."""


def _limit(name, high, unit):
    allowed = f'a number from 0 to {high:g} {unit}, or none'

    def parse(text):
        if text.strip().lower() == 'none':
            return 'none'
        try:
            value = float(text)
        except ValueError:
            raise bad(f'{text[:40]!r} is not a number', allowed) from None
        if not (math.isfinite(value) and 0.0 <= value <= high):
            raise bad(f'{value:g} is out of range', allowed)
        return value
    parse.__name__ = name
    return parse


def _sweeps(text):
    allowed = f'an integer from 1 to {MAX_SWEEPS}'
    try:
        value = int(text)
    except ValueError:
        raise bad(f'{text[:40]!r} is not an integer', allowed) from None
    if not 1 <= value <= MAX_SWEEPS:
        raise bad(f'{value} is out of range', allowed)
    return value


def add_margin_arguments(parser, sweeps=True):
    """Add ``--min-phase-margin``, ``--min-gain-margin`` and (``sweeps``) ``--sweeps``."""
    group = parser.add_argument_group('stability margins (docs/design.md section 10)')
    group.add_argument('--min-phase-margin', type=_limit('min_phase_margin', MAX_PM_DEG, 'deg'),
                       default=None, metavar='DEG',
                       help=f'the least phase margin of every joint loop over the task and '
                            f'payloads (0 to {MAX_PM_DEG:g} deg, or none); default '
                            f"{DEFAULT_MIN_PM_DEG:g} for a URDF robot, none for the paper's arm")
    group.add_argument('--min-gain-margin', type=_limit('min_gain_margin', MAX_GM_DB, 'dB'),
                       default=None, metavar='DB',
                       help=f'the least gain margin (0 to {MAX_GM_DB:g} dB, or none); default '
                            f"{DEFAULT_MIN_GM_DB:g} for a URDF robot, none for the paper's arm")
    if not sweeps:
        return
    group.add_argument('--sweeps', type=_sweeps, default=None, metavar='N',
                       help=f'tune the joints in turn up to N times (1 to {MAX_SWEEPS}), each '
                            'sweep from the last gains, until the final check of all joints '
                            f'together passes; default {DEFAULT_SWEEPS} in-process, 1 (the '
                            'only choice) with the tuner node')


def margin_limits(args, task):
    """
    Return ``(min_pm_deg, min_gm_db)`` of the flags, or None for no constraint.

    None only for the paper's arm without either flag. A limit of ``none`` is None.
    """
    pm, gm = getattr(args, 'min_phase_margin', None), getattr(args, 'min_gain_margin', None)
    if isinstance(task.robot, RobotModel) and pm is None and gm is None:
        return None
    paper = isinstance(task.robot, RobotModel)
    pm = (None if paper else DEFAULT_MIN_PM_DEG) if pm is None else pm
    gm = (None if paper else DEFAULT_MIN_GM_DB) if gm is None else gm
    return tuple(None if v == 'none' else float(v) for v in (pm, gm))


def constraint_from_args(args, task):
    """Return the :class:`MarginConstraint` of the flags, or None (see :func:`margin_limits`)."""
    limits = margin_limits(args, task)
    if limits is None:
        return None
    try:
        return MarginConstraint(task, *limits)
    except ValueError as exc:
        raise UsageError(f'argument --min-phase-margin: {exc}') from None
