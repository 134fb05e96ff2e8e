"""
The classical closed-loop Ziegler-Nichols experiment on the simulated plant.

For the tested joint, derivative gain zero and a small set-point step (the
other joint held at its start position by fixed PD gains): a proportional
gain is *stable* when the amplitude of the error oscillation decays and
*unstable* when it grows or the rollout diverges. The ultimate gain Ku lies
between the two; it exists on this plant because the sampled (zero-order
hold) control adds phase lag that viscous friction must overcome.

How Ku is found (every decision is a deterministic function of one rollout,
so the node graph gives the same Ku as the in-process plant):

1. bracket: from ``kp_guess``, double the gain until it is unstable (or
   halve it until it is stable);
2. bisect the bracket geometrically until ``high / low - 1 < tolerance``;
   Ku is the geometric mean of the final bracket;
3. run one rollout at Ku and take Tu from the times of the error's
   successive extrema (two extrema per period).

The experiment computes no command of its own: each trial is a PD rollout
``simulate_fn(task, kp, kd)``, whose command is :data:`mjopd_ros.core.control_law.PD`'s,
in process (the kernels) or through the node graph (the pd_controller node).

Growth is the least-squares slope of ``log(amplitude)`` against time, where
the amplitudes are half the differences between successive extrema of the
error; fewer than three extrema count as stable (no oscillation). Then
``Kp = 0.8 Ku`` and ``Kd = Kp Tu / 8``.

The other joints are held at their start by fixed PD gains: for the paper arm the
paper's ZN-PD gains (as before); for a URDF robot the gains derived from the robot
by :func:`holding_gains` (each joint a critically damped 10 Hz loop on the diagonal
of the mass matrix at the start pose), and the first gain tried is the tested
joint's holding Kp.

Three rules keep the experiment meaningful on a URDF arm (the paper arm keeps the
experiment as it was). A trial whose tested joint reaches its torque limit counts as
unstable (saturation bounds a growing
oscillation, so it would pass for stable). And a sampled P loop on a joint that
nothing damps (no ``<dynamics damping>``, no friction, no coupling to a damped
joint) is unstable at every gain: when halving reaches :data:`NO_ULTIMATE_FRACTION`
of the first gain, or when the oscillation at the ultimate gain found is slower than
:data:`SLOWEST_PERIOD` of the rollout (none was measured), the experiment starts again
with the tested joint's holding Kd instead of 0 (``experiment_kd`` in the result),
whose loop has an ultimate gain. The paper arm (viscous friction) never needs it.
"""

from dataclasses import dataclass, replace
import math

from mjopd_ros.core.chain_rollout import mass_matrix
from mjopd_ros.core.gains import preset
from mjopd_ros.core.paper import traits
import numpy as np

HOLD_FREQUENCY = 10.0
"""Natural frequency (Hz) of the loops :func:`holding_gains` gives a URDF robot's joints."""
HOLD_DAMPING_RATIO = 1.0
"""Damping ratio of those loops (critically damped)."""
NO_ULTIMATE_FRACTION = 1e-3
"""Below this fraction of the first gain the P loop is taken to have no ultimate gain."""
SLOWEST_PERIOD = 0.25
"""An oscillation at Ku slower than this fraction of the rollout was not measured."""


def holding_gains(task):
    """
    Return ``(kp, kd)`` tuples that hold the robot's joints during the experiment.

    A robot with a reference preset (:mod:`mjopd_ros.core.paper`: the paper's arm) holds
    its joints with it (the paper's ZN-PD gains). Any other robot: per joint
    ``Kp = M_jj w^2`` and ``Kd = 2 zeta M_jj w`` with ``M_jj`` the diagonal of the
    mass matrix at the task's start, ``w = 2 pi`` :data:`HOLD_FREQUENCY` and
    ``zeta =`` :data:`HOLD_DAMPING_RATIO`: each joint alone a critically damped
    10 Hz loop, far from the sampled loop's stability limit (``Kd dt / M_jj`` is
    0.13 at 1 ms, against about 2).
    """
    reference = traits(task.robot).reference_preset
    if reference is not None:
        return preset(reference)
    q0 = task.start if task.initial_positions is None else task.initial_positions
    diagonal = np.diag(mass_matrix(task.robot, q0))
    w = 2.0 * math.pi * HOLD_FREQUENCY
    return (tuple(float(m * w * w) for m in diagonal),
            tuple(float(2.0 * HOLD_DAMPING_RATIO * m * w) for m in diagonal))


@dataclass(frozen=True)
class ZNResult:
    """
    Result of the experiment for one joint.

    Attributes
    ----------
    joint : int
        Joint index in chain order (0 = the base joint).
    ku, tu : float
        Ultimate gain (N m/rad) and period (s).
    kp, kd : float
        ``0.8 Ku`` and ``Kp Tu / 8``.
    rollouts : int
        Rollouts run.
    trials : list
        ``(kp, growth, unstable)`` for every gain tried.
    experiment_kd : float
        The tested joint's derivative gain during the experiment: 0 (the classical
        experiment), or its holding Kd where the P loop has no ultimate gain.

    """

    joint: int
    ku: float
    tu: float
    kp: float
    kd: float
    rollouts: int
    trials: list
    experiment_kd: float = 0.0


def extrema(signal):
    """Return the indices of the strict local extrema of a 1-D signal."""
    d = np.diff(signal)
    s = np.sign(d)
    nz = np.nonzero(s)[0]
    if nz.size < 2:
        return np.array([], dtype=int)
    s = s[nz]
    change = np.nonzero(s[1:] != s[:-1])[0]
    return nz[change + 1]


def oscillation_growth(t, error):
    """
    Return ``(growth, n_extrema)``: slope of log amplitude vs time (1/s).

    A positive growth means the oscillation grows. With fewer than three
    extrema, growth is ``-inf`` (nothing oscillates).
    """
    idx = extrema(error)
    if idx.size < 3:
        return -math.inf, int(idx.size)
    values = error[idx]
    amplitude = 0.5 * np.abs(np.diff(values))
    times = 0.5 * (t[idx][1:] + t[idx][:-1])
    keep = amplitude > 0
    if keep.sum() < 2:
        return -math.inf, int(idx.size)
    slope = np.polyfit(times[keep], np.log(amplitude[keep]), 1)[0]
    return float(slope), int(idx.size)


def oscillation_period(t, error):
    """Return the mean period (s) from the times of successive extrema, NaN if none."""
    idx = extrema(error)
    if idx.size < 3:
        return float('nan')
    return float(2.0 * np.mean(np.diff(t[idx])))


class UltimateGainExperiment:
    """
    Find Ku and Tu of one joint, one rollout at a time (ask / tell).

    Parameters
    ----------
    task : Task
        Base task; the experiment's rollouts use its plant and period with a
        constant set point ``start + step`` on the tested joint, starting at
        ``start``.
    joint : int
        The joint's index in chain order (0 = the base joint).
    step : float
        Set-point step (rad), small enough that the torque stays unsaturated.
    duration : float
        Length of each rollout (s).
    hold_gains : tuple or None
        ``(kp, kd)`` of every joint; the other joints use their entries
        (default: :func:`holding_gains` of the task).
    kp_guess : float or None
        First gain tried (None: 1000 N m/rad for the paper arm, the tested
        joint's holding Kp for a URDF robot).
    tolerance : float
        Relative width of the final bracket.
    max_rollouts : int
        Safety limit.

    """

    def __init__(self, task, joint, *, step=0.001, duration=1.0, hold_gains=None,
                 kp_guess=None, tolerance=1e-3, max_rollouts=80):
        n = len(task.start)
        if isinstance(joint, bool) or not isinstance(joint, (int, np.integer)) \
                or not 0 <= joint < n:
            raise ValueError(f'joint must be an index from 0 to {n - 1}, got {joint}')
        joint = int(joint)
        self.name = task.robot.joints[joint]
        held = hold_gains if hold_gains is not None else holding_gains(task)
        if kp_guess is None:
            kp_guess = traits(task.robot).zn_kp_guess or held[0][joint]
        if not (step > 0 and math.isfinite(step)):
            raise ValueError(f'step must be positive, got {step}')
        if not (kp_guess > 0 and math.isfinite(kp_guess)):
            raise ValueError(f'kp_guess must be positive, got {kp_guess}')
        if not (0 < tolerance < 1):
            raise ValueError(f'tolerance must be in (0, 1), got {tolerance}')
        self.joint = joint
        self.step = float(step)
        start = tuple(float(v) for v in task.start)
        setpoint = list(start)
        setpoint[joint] += self.step
        self.task = replace(task, start=tuple(setpoint), goal=tuple(setpoint),
                            duration=float(duration), initial_positions=start)
        hold_kp, hold_kd = held
        self.hold_kp = tuple(float(v) for v in hold_kp)
        self.hold_kd = tuple(float(v) for v in hold_kd)
        self.experiment_kd = 0.0
        self.kp_guess = float(kp_guess)
        self.tolerance = float(tolerance)
        self.max_rollouts = int(max_rollouts)
        self.low = None
        self.high = None
        self.next_kp = float(kp_guess)
        self.trials = []
        self.ku = None
        self.tu = None
        self.rollouts = 0
        self._measuring = False

    @property
    def done(self):
        """Return True once Tu has been measured."""
        return self.tu is not None

    def gains_for(self, kp):
        """Return ``(kp_vector, kd_vector)`` with ``kp`` on the tested joint and Kd = 0."""
        kps = list(self.hold_kp)
        kds = list(self.hold_kd)
        kps[self.joint] = float(kp)
        kds[self.joint] = self.experiment_kd
        return tuple(kps), tuple(kds)

    def ask(self):
        """Return ``(task, kp_vector, kd_vector)`` of the next rollout to run."""
        if self.done:
            raise StopIteration('the experiment is done')
        if self.rollouts >= self.max_rollouts:
            raise RuntimeError(f'no ultimate gain found for {self.name} within '
                               f'{self.max_rollouts} rollouts')
        kp = self.ku if self._measuring else self.next_kp
        kps, kds = self.gains_for(kp)
        return self.task, kps, kds

    def error(self, record):
        """Return the tested joint's error signal of ``record``."""
        return self.task.start[self.joint] - record.q[:, self.joint]

    def classify(self, record):
        """Return ``(growth, unstable)`` of one rollout."""
        if not record.ok:
            return math.inf, True
        limit = self.task.robot.torque_limits[self.joint]
        if traits(self.task.robot).zn_limits \
                and np.max(np.abs(record.tau[:, self.joint])) >= limit:
            return math.inf, True
        growth, _ = oscillation_growth(record.t, self.error(record))
        return growth, growth > 0.0

    def tell(self, record):
        """Take the rollout asked for last; return True when the experiment is done."""
        self.rollouts += 1
        if self._measuring:
            tu = oscillation_period(record.t, self.error(record))
            if self._can_hold_derivative() and not tu < SLOWEST_PERIOD * self.task.duration:
                self._hold_derivative()  # No oscillation measured: no ultimate gain in P.
                return False
            self.tu = tu
            if not math.isfinite(self.tu):
                raise RuntimeError(f'{self.name} does not oscillate at Ku={self.ku}')
            return True
        kp = self.next_kp
        growth, unstable = self.classify(record)
        self.trials.append((kp, growth, unstable))
        if unstable:
            self.high = kp if self.high is None else min(self.high, kp)
        else:
            self.low = kp if self.low is None else max(self.low, kp)
        if self.high is None:
            self.next_kp = kp * 2.0
        elif self.low is None:
            self.next_kp = kp / 2.0
            if self.next_kp < NO_ULTIMATE_FRACTION * self.kp_guess \
                    and self._can_hold_derivative():
                self._hold_derivative()  # Nothing damps this joint.
        elif self.high / self.low - 1.0 < self.tolerance:
            self.ku = math.sqrt(self.low * self.high)
            self._measuring = True
        else:
            self.next_kp = math.sqrt(self.low * self.high)
        return False

    def _can_hold_derivative(self):
        """Return True if the experiment may still restart with the holding Kd."""
        return self.experiment_kd == 0 and self.hold_kd[self.joint] > 0 \
            and traits(self.task.robot).zn_limits

    def _hold_derivative(self):
        """Start again with the tested joint's holding Kd (the P loop has no Ku)."""
        self.experiment_kd = self.hold_kd[self.joint]
        self.low = self.high = self.ku = None
        self._measuring = False
        self.next_kp = self.kp_guess

    def result(self):
        """Return the :class:`ZNResult` (after the experiment is done)."""
        if not self.done:
            raise RuntimeError('the experiment is not done')
        kp = 0.8 * self.ku
        return ZNResult(joint=self.joint, ku=self.ku, tu=self.tu, kp=kp, kd=kp * self.tu / 8.0,
                        experiment_kd=self.experiment_kd,
                        rollouts=self.rollouts, trials=list(self.trials))


def run(task, joint, simulate_fn, **options):
    """
    Run the experiment for one joint with ``simulate_fn(task, kp, kd) -> record``.

    Returns
    -------
    ZNResult
        Ku, Tu and the tuned gains.

    """
    experiment = UltimateGainExperiment(task, joint, **options)
    while not experiment.done:
        experiment.tell(simulate_fn(*experiment.ask()))
    return experiment.result()


def zn_json(results):
    """
    Return ``{joint: {ku, tu, kp, kd, rollouts}}`` of ZNResults (as ``mjopd zn --json``).

    A joint tested with its holding Kd also has ``experiment_kd``.
    """
    out = {}
    for name, r in results.items():
        out[name] = {'ku': r.ku, 'tu': r.tu, 'kp': r.kp, 'kd': r.kd, 'rollouts': r.rollouts}
        if r.experiment_kd:
            out[name]['experiment_kd'] = r.experiment_kd
    return out


def zn_pid_gains(result):
    """
    Return ``(Kp, Ki, Kd)`` of the classical ZN PID rule from a :class:`ZNResult`.

    The classical closed-loop table: ``Kp = 0.6 Ku``, ``Ki = 2 Kp / Tu`` (``Ti = Tu / 2``)
    and ``Kd = Kp Tu / 8`` (``Td = Tu / 8``).
    """
    kp = 0.6 * result.ku
    return kp, 2.0 * kp / result.tu, kp * result.tu / 8.0
