"""
A robot's hardware profile (docs/design.md section 10): the rate and sensing it is tuned on.

A :class:`Profile` is the control period plus the section-7 sensing values and whether
the robot adds gravity compensation itself (:class:`~mjopd_ros.core.sensing.Sensing`).
Every shipped robot has one (``robots/<name>.profile.yaml``, with its sources); a
user's URDF gets :func:`typical`; the paper's arm keeps the ideal plant. A profile is
written and read as a flat mapping of :data:`KEYS` (``--profile FILE``, ``mjopd
robots --json``, ``mjopd tune --json``).
"""

from dataclasses import dataclass, field, replace
import math

from mjopd_ros.core.sensing import preset, Sensing

SENSING_KEYS = ('encoder_counts', 'position_noise', 'velocity_estimate', 'velocity_filter_hz',
                'command_delay', 'torque_rate_limit', 'gravity_compensation')
KEYS = ('control_period',) + SENSING_KEYS
"""The keys of a profile, in the order they are printed."""
MAX_CONTROL_PERIOD = 1.0
"""Largest control period a profile may name (s)."""
DEFAULT_CONTROL_PERIOD = 0.001
"""The control period of the paper's arm and of a URDF without a profile (s)."""


@dataclass(frozen=True)
class Profile:
    """
    The hardware a robot is tuned on.

    Attributes
    ----------
    control_period : float
        The controller's period (s).
    sensing : Sensing
        Encoder, velocity estimate, delay, torque rate limit and gravity compensation.
    name : str
        What the profile is called in messages ('ideal', 'typical', a robot's name or
        a file).
    source : str
        Where its numbers come from (one line).

    """

    control_period: float = DEFAULT_CONTROL_PERIOD
    sensing: Sensing = field(default_factory=Sensing)
    name: str = 'ideal'
    source: str = ''

    def __post_init__(self):
        """Validate the control period (ValueError naming it and what is allowed)."""
        period = self.control_period
        if isinstance(period, bool) or not isinstance(period, (int, float)) \
                or not math.isfinite(period) or not 0 < period <= MAX_CONTROL_PERIOD:
            raise ValueError(f'control_period must be a number of seconds in (0, '
                             f'{MAX_CONTROL_PERIOD:g}], got {period!r}')
        object.__setattr__(self, 'control_period', float(period))

    def as_dict(self):
        """Return the flat JSON-ready mapping of :data:`KEYS` (:func:`profile_dict`)."""
        return profile_dict(self)

    def with_sensing(self, sensing):
        """Return this profile with other sensing values."""
        return replace(self, sensing=sensing)


def profile_dict(hardware):
    """
    Return the ``"profile"`` JSON of what is applied: ``{control_period, ...}`` (:data:`KEYS`).

    ``hardware`` is a :class:`Profile` or anything with ``control_period`` and ``sensing``
    (a :class:`~mjopd_ros.core.rollout.Task`: the period and sensing it runs on). The one
    mapping of ``mjopd robots --json``, ``mjopd margins --json`` and ``mjopd tune --json``.
    """
    values = hardware.sensing.as_dict()
    return {'control_period': float(hardware.control_period),
            **{key: values[key] for key in SENSING_KEYS}}


def ideal(control_period=DEFAULT_CONTROL_PERIOD):
    """Return the ideal plant (every stage off, no gravity compensation)."""
    return Profile(control_period=control_period, sensing=Sensing(), name='ideal',
                   source="the paper's ideal plant: exact state, no delay, no rate limit")


def typical(control_period=DEFAULT_CONTROL_PERIOD):
    """Return the ``typical`` plant of a robot whose maker publishes no profile."""
    return Profile(control_period=control_period, sensing=preset('typical'), name='typical',
                   source='typical values (docs/design.md section 7): a 2^17-count encoder, '
                          'differenced velocity low-passed at 100 Hz, one period of delay, '
                          '1000 N m/s rate limit, no gravity compensation')


def from_mapping(values, name='profile', source='', base=None):
    """
    Return the :class:`Profile` of a mapping of :data:`KEYS`.

    Keys left out keep the value of ``base`` (default :func:`typical`).

    Raises
    ------
    ValueError
        A key not in :data:`KEYS` or a value out of its range (the message names it).

    """
    if not isinstance(values, dict):
        raise ValueError(f'a profile is a mapping of {", ".join(KEYS)}, got '
                         f'{type(values).__name__}')
    unknown = sorted(str(k) for k in values if k not in KEYS)
    if unknown:
        raise ValueError(f'unknown profile key {unknown[0]!r}; expected some of '
                         f'{", ".join(KEYS)}')
    base = typical() if base is None else base
    period = values.get('control_period', base.control_period)
    sensing_values = {k: values[k] for k in SENSING_KEYS if k in values}
    try:
        sensing = replace(base.sensing, **sensing_values)
    except (TypeError, ValueError) as exc:
        raise ValueError(f'profile {exc}') from None
    return Profile(control_period=period, sensing=sensing, name=name, source=source)
