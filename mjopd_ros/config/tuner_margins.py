"""
The tuner's margin-constraint parameters (docs/design.md section 10; no rclpy).

``min_phase_margin`` (deg) and ``min_gain_margin`` (dB): a value from 0 to 90 deg (40
dB) is the limit; a negative value (the default) is the robot's default (45 deg and 6
dB for a URDF robot, none for the paper's arm); NaN (``.nan`` in YAML) is no limit on
that margin. The paper's arm is tuned with a constraint only when one of them is set
to a limit or NaN. With a constraint, ``bounds: margins`` searches the margin-feasible
region (:meth:`~mjopd_ros.core.constraint.MarginConstraint.search_bounds`).
"""

import math

from mjopd_ros.cli.args import bad
from mjopd_ros.config.values import is_number, ParameterError, to_float
from mjopd_ros.core.constraint import DEFAULT_MIN_GM_DB, DEFAULT_MIN_PM_DEG

MARGIN_PARAMETERS = {'min_phase_margin': -1.0, 'min_gain_margin': -1.0}
"""The parameters and their defaults (the robot's defaults)."""
LIMITS = {'min_phase_margin': (90.0, 'deg', DEFAULT_MIN_PM_DEG),
          'min_gain_margin': (40.0, 'dB', DEFAULT_MIN_GM_DB)}


def check_limit(value, name):
    """Return one limit parameter as a float (NaN: none; negative: the robot's default)."""
    high, unit, _ = LIMITS[name]
    if is_number(value) and math.isnan(float(value)):
        return math.nan
    value = to_float(value, name)
    if value > high:
        raise ParameterError(f'{name} must be from 0 to {high:g} {unit} (negative: the '
                             f"robot's default; NaN: none), got {value!r}")
    return value


def _limit(value, name):
    """Return ``(given, limit or None)`` of one parameter; ``given`` False for the default."""
    value = check_limit(value, name)
    if math.isnan(value):
        return True, None
    if value < 0:
        return False, None
    return True, value


def limit_flag(name):
    """Return the argparse type of a limit's flag: a number from 0 to its high, or none."""
    high, unit, _ = LIMITS[name]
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


def margin_limits_of(values, by_default, bounds='fixed'):
    """
    Return ``(min_pm_deg, min_gm_db)`` of the parameters, or None for no constraint.

    ``values`` holds both parameters; ``by_default`` says the robot has a margin
    constraint unless told otherwise (:attr:`mjopd_ros.core.paper.RobotTraits.
    margin_constraint`); ``bounds`` the ``bounds`` parameter (``margins`` needs a
    constraint).
    """
    paper = not by_default
    given = {name: _limit(values[name], name) for name in MARGIN_PARAMETERS}
    if paper and not any(g for g, _ in given.values()):
        if bounds == 'margins':
            raise ParameterError('bounds: margins is the region that meets the margin '
                                 'constraint; expected min_phase_margin or min_gain_margin '
                                 'set (a URDF robot has them by default)')
        return None
    return tuple(limit if g or paper else LIMITS[name][2]
                 for name, (g, limit) in given.items())


def margin_values(values):
    """Return the parameters in canonical form (floats)."""
    return {name: float(values[name]) for name in MARGIN_PARAMETERS}


def margin_parameters(limits):
    """Return the parameter values of ``(min_pm_deg, min_gm_db)`` limits (None: NaN)."""
    if limits is None:
        return {}
    return {name: math.nan if limit is None else float(limit)
            for name, limit in zip(MARGIN_PARAMETERS, limits)}
