"""
The margin constraint flags of ``mjopd tune`` (docs/design.md section 10).

``--min-phase-margin DEG`` and ``--min-gain-margin DB`` (``none``: no limit on that
margin; stability is always asked); defaults 45 deg and 6 dB for a URDF robot, none
for the paper's arm (its reproduction stays as it is): the paper arm is tuned with a
constraint only when one of the flags is given. ``--sweeps N``: how many times the
joints are tuned in turn, each sweep starting from the last one's gains, until the
final check of all joints together passes.
"""

from mjopd_ros.cli.args import bad, UsageError
from mjopd_ros.config.schema import add_arguments, MARGINS
from mjopd_ros.core.constraint import DEFAULT_MIN_GM_DB, DEFAULT_MIN_PM_DEG, MarginConstraint
from mjopd_ros.core.paper import traits

MAX_SWEEPS = 5
DEFAULT_SWEEPS = 2
"""Sweeps of ``mjopd tune`` unless ``--sweeps`` says otherwise (the second only when the
first one's final check fails)."""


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
    add_arguments(group, MARGINS)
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

    None only for a robot without a default constraint (the paper's arm,
    :attr:`~mjopd_ros.core.paper.RobotTraits.margin_constraint`) and without either flag.
    A limit of ``none`` is None.
    """
    pm, gm = getattr(args, 'min_phase_margin', None), getattr(args, 'min_gain_margin', None)
    by_default = traits(task.robot).margin_constraint
    if not by_default and pm is None and gm is None:
        return None
    pm = (DEFAULT_MIN_PM_DEG if by_default else None) if pm is None else pm
    gm = (DEFAULT_MIN_GM_DB if by_default else None) if gm is None else gm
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
