"""
Sensing and actuation of a real joint (docs/design.md section 7), off by default.

:class:`Sensing` holds the settings and checks them; :func:`preset` gives the
``ideal`` plant (every stage off: the paper's, bit-identical to the plain
rollout) and the ``typical`` one of a robot. The stages themselves run inside
the compiled closed loop (:mod:`mjopd_ros.core.closed_loop`), whose per-step
functions the plant node calls too, so the graph equals in-process.

Per joint at each sample ``t_k`` with true state ``(q_k, qd_k)``:

- ``qm_k = D round(q_k / D) + n_k``, ``D = 2 pi / encoder_counts`` (0 = exact),
  ``n_k ~ Normal(0, position_noise)`` drawn as
  ``numpy.random.default_rng(seed).normal(0.0, position_noise, size=(N + 1, n))``
  (row k, column j) with the rollout's ``seed``;
- velocity ``exact`` (``qd_k``) or ``difference``: ``r_k = (qm_k - qm_{k-1}) / dt``
  (``r_0 = 0``), ``v_k = v_{k-1} + a (r_k - v_{k-1})``, ``a = 1 - exp(-2 pi f dt)``
  (``velocity_filter_hz`` f, 0 = no filter: a = 1), ``v_{-1} = 0``;
- the command of sample ``k - command_delay`` is applied over ``[t_k, t_k+1)``
  (zero before the first one arrives);
- ``u_k = sat(u_{k-1} + clip(c - u_{k-1}, -R dt, R dt))`` with ``R`` =
  ``torque_rate_limit`` (0 = none: ``u_k = sat(c)``), ``u_{-1} = 0``.
"""

from dataclasses import asdict, dataclass, replace
import math
import numbers

import numpy as np

VELOCITY_ESTIMATES = ('exact', 'difference')
PRESETS = ('ideal', 'typical')
MAX_COUNTS = 2 ** 40
"""Largest encoder resolution (counts per revolution)."""
MAX_DELAY = 1000
"""Largest command delay (control periods)."""
MAX_NOISE = 1.0
"""Largest position noise standard deviation (rad)."""
MAX_FILTER_HZ = 1e6
MAX_RATE = 1e9
"""Largest torque rate limit (N m/s)."""

# Typical values, with their sources (shared/notes/robots-and-ros2-control.md).
TYPICAL_COUNTS = 2 ** 17
"""A 17-bit absolute encoder on the joint (131072 counts/rev), common on direct-drive and
harmonic-drive joints; no maker of our three arms publishes the joint encoder's resolution."""
TYPICAL_FILTER_HZ = 100.0
"""libfranka's low-pass default cutoff (``lowpass_filter.h``: kDefaultCutoffFrequency 100 Hz);
backward difference plus first-order low-pass is the usual estimate (Chawda, Celik and
O'Malley, J. Dyn. Sys. Meas. Control 2015)."""
TYPICAL_DELAY = 1
"""ros2_control runs read -> update -> write: the command is applied one cycle later."""
TYPICAL_RATE = 1000.0
"""Franka FCI's torque rate limit, 1000 N m/s (libfranka ``rate_limiting.h`` kMaxTorqueRate);
used for the other arms too, whose makers publish none."""


def _number(value, name, low, high, integer=False):
    kind = 'an integer' if integer else 'a number'
    if isinstance(value, bool) or not isinstance(value, numbers.Real) \
            or (integer and not isinstance(value, numbers.Integral)):
        raise ValueError(f'{name} must be {kind} from {low:g} to {high:g}, got {value!r}')
    if not (math.isfinite(value) and low <= value <= high):
        raise ValueError(f'{name} must be {kind} from {low:g} to {high:g}, got {value!r}')
    return int(value) if integer else float(value)


@dataclass(frozen=True)
class Sensing:
    """
    What the controller sees and what the actuator applies (all off by default).

    Attributes
    ----------
    encoder_counts : int
        Counts per revolution of the position encoder (0 = exact position).
    position_noise : float
        Standard deviation of the position noise (rad, 0 = none).
    velocity_estimate : str
        'exact' or 'difference'.
    velocity_filter_hz : float
        Cutoff of the first-order low-pass on the differenced velocity (0 = none;
        unused with the exact velocity).
    command_delay : int
        Control periods between a command and its application.
    torque_rate_limit : float
        Largest torque change per second (N m/s, 0 = none).
    gravity_compensation : bool
        The robot adds ``g(q)`` of the true state to the applied torque itself
        (docs/design.md section 10; libfranka's torque interface does).

    """

    encoder_counts: int = 0
    position_noise: float = 0.0
    velocity_estimate: str = 'exact'
    velocity_filter_hz: float = 0.0
    command_delay: int = 0
    torque_rate_limit: float = 0.0
    gravity_compensation: bool = False

    def __post_init__(self):
        """Validate every setting (ValueError naming it and what is allowed)."""
        set_ = object.__setattr__
        set_(self, 'encoder_counts', _number(self.encoder_counts, 'encoder_counts', 0,
                                             MAX_COUNTS, integer=True))
        set_(self, 'position_noise', _number(self.position_noise, 'position_noise', 0,
                                             MAX_NOISE))
        if self.velocity_estimate not in VELOCITY_ESTIMATES:
            raise ValueError(f'velocity_estimate must be one of {", ".join(VELOCITY_ESTIMATES)}'
                             f', got {self.velocity_estimate!r}')
        set_(self, 'velocity_filter_hz', _number(self.velocity_filter_hz, 'velocity_filter_hz',
                                                 0, MAX_FILTER_HZ))
        set_(self, 'command_delay', _number(self.command_delay, 'command_delay', 0, MAX_DELAY,
                                            integer=True))
        set_(self, 'torque_rate_limit', _number(self.torque_rate_limit, 'torque_rate_limit', 0,
                                                MAX_RATE))
        if not isinstance(self.gravity_compensation, (bool, np.bool_)):
            raise ValueError(f'gravity_compensation must be true or false, got '
                             f'{self.gravity_compensation!r}')
        set_(self, 'gravity_compensation', bool(self.gravity_compensation))

    @property
    def ideal(self):
        """Return True when every stage is off (the paper's plant)."""
        return self == Sensing()

    def filter_coefficient(self, dt):
        """Return ``a = 1 - exp(-2 pi f dt)`` (1 without a filter)."""
        if self.velocity_filter_hz == 0:
            return 1.0
        return 1.0 - math.exp(-2.0 * math.pi * self.velocity_filter_hz * dt)

    def encoder_step(self):
        """Return ``D = 2 pi / counts`` (0 for an exact position)."""
        return 0.0 if self.encoder_counts == 0 else 2.0 * math.pi / self.encoder_counts

    def as_dict(self):
        """Return the settings as a JSON-ready dict."""
        return asdict(self)

    def check_task(self, n_samples):
        """Raise ValueError if the delay is not shorter than a rollout of ``n_samples``."""
        if self.command_delay >= n_samples:
            raise ValueError(f'command_delay {self.command_delay} periods is not shorter than '
                             f'the rollout ({n_samples} samples); expected at most '
                             f'{n_samples - 1}')


def preset(name, robot_name='paper_2dof'):
    """
    Return the :class:`Sensing` preset ``name`` ('ideal' or 'typical') of a robot.

    ``typical``: a 2^17-count encoder, the velocity differenced and low-passed at
    100 Hz, one period of command delay and a 1000 N m/s torque rate limit (the
    constants above give each source). The Panda's filter and rate limit are its
    maker's (libfranka); for the UR5e and the paper arm no maker value is published
    and the same typical values are used (``robot_name`` selects per-robot values
    where a maker publishes others).
    """
    if name not in PRESETS:
        raise ValueError(f'sensing preset must be one of {", ".join(PRESETS)}, got {name!r}')
    if name == 'ideal':
        return Sensing()
    return Sensing(encoder_counts=TYPICAL_COUNTS, velocity_estimate='difference',
                   velocity_filter_hz=TYPICAL_FILTER_HZ, command_delay=TYPICAL_DELAY,
                   torque_rate_limit=TYPICAL_RATE)


def with_overrides(sensing, **values):
    """Return ``sensing`` with the given (non-None) settings replaced."""
    return replace(sensing, **{k: v for k, v in values.items() if v is not None})
