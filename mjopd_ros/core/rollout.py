"""
Closed-loop rollouts: PD law (Eq. 13), zero-order hold and RK4 integration.

At each sample ``t_k`` the state is checked for divergence (non-finite or
``|qd| > 100`` rad/s ends the rollout), ``tau_k`` is computed from the state and
the desired point at ``t_k``, saturated, recorded, and (for ``k < N``) held over
``[t_k, t_k+1)`` while ``substeps`` classical RK4 steps integrate the arm.
``tau_N`` is recorded but not applied.

The hot loop is compiled with numba when it is installed (plain float
arithmetic, no fast-math, so the compiled and interpreted paths agree); the
plant node calls the very same :func:`hold_interval` for each control step.
"""

from dataclasses import dataclass, field
from functools import cached_property
import math

from mjopd_ros.core import robot as robot_model
from mjopd_ros.core.trajectory import plan
import numpy as np

try:
    from numba import njit
except ImportError:  # pragma: no cover - exercised only without numba
    def njit(*args, **kwargs):
        """Return the function unchanged (numba is not installed)."""
        if args and callable(args[0]):
            return args[0]
        return lambda function: function

VELOCITY_LIMIT = 100.0
"""Divergence threshold on |qd| at a sample (rad/s)."""

COMPLETED = 'completed'
DIVERGED = 'diverged'
FAILED = 'failed'


@njit(cache=True)
def accelerations(p, q1, q2, v1, v2, tau1, tau2):
    """
    Return (qdd1, qdd2) of the arm for one state and torque (scalar floats).

    Parameters
    ----------
    p : numpy.ndarray
        Packed model, see :func:`mjopd_ros.core.robot.pack`.
    q1, q2, v1, v2 : float
        Positions and velocities.
    tau1, tau2 : float
        Applied torques.

    """
    l1 = p[0]
    lc1 = p[1]
    lc2 = p[2]
    m1 = p[3]
    m2 = p[4]
    g = p[7]
    c2 = math.cos(q2)
    m11 = m1 * lc1 ** 2 + m2 * (l1 ** 2 + lc2 ** 2 + 2.0 * l1 * lc2 * c2) + p[5] + p[6]
    m12 = m2 * (lc2 ** 2 + l1 * lc2 * c2) + p[6]
    m22 = m2 * lc2 ** 2 + p[6]
    h = m2 * l1 * lc2 * math.sin(q2)
    s12 = math.sin(q1 + q2)
    g2 = m2 * lc2 * g * s12
    g1 = (m1 * lc1 + m2 * l1) * g * math.sin(q1) + g2
    f1 = p[8] * v1
    f2 = p[9] * v2
    if p[10] != 0.0 or p[11] != 0.0:
        f1 += p[10] * math.tanh(v1 / p[12])
        f2 += p[11] * math.tanh(v2 / p[12])
    r1 = tau1 + h * (2.0 * v1 * v2 + v2 ** 2) - g1 - f1
    r2 = tau2 - h * v1 ** 2 - g2 - f2
    det = m11 * m22 - m12 * m12
    return (m22 * r1 - m12 * r2) / det, (m11 * r2 - m12 * r1) / det


@njit(cache=True)
def hold_interval(p, q1, q2, v1, v2, tau1, tau2, period, substeps):
    """
    Integrate one hold interval with ``substeps`` classical RK4 steps.

    Parameters
    ----------
    p : numpy.ndarray
        Packed model.
    q1, q2, v1, v2 : float
        State at the start of the interval.
    tau1, tau2 : float
        Torque held constant over the interval (already saturated).
    period : float
        Length of the interval (the control period).
    substeps : int
        Number of equal RK4 steps.

    Returns
    -------
    tuple of float
        (q1, q2, v1, v2) at the end of the interval.

    """
    h = period / substeps
    for _ in range(substeps):
        a1, a2 = accelerations(p, q1, q2, v1, v2, tau1, tau2)
        k1q1, k1q2, k1v1, k1v2 = v1, v2, a1, a2
        y1 = q1 + 0.5 * h * k1q1
        y2 = q2 + 0.5 * h * k1q2
        w1 = v1 + 0.5 * h * k1v1
        w2 = v2 + 0.5 * h * k1v2
        a1, a2 = accelerations(p, y1, y2, w1, w2, tau1, tau2)
        k2q1, k2q2, k2v1, k2v2 = w1, w2, a1, a2
        y1 = q1 + 0.5 * h * k2q1
        y2 = q2 + 0.5 * h * k2q2
        w1 = v1 + 0.5 * h * k2v1
        w2 = v2 + 0.5 * h * k2v2
        a1, a2 = accelerations(p, y1, y2, w1, w2, tau1, tau2)
        k3q1, k3q2, k3v1, k3v2 = w1, w2, a1, a2
        y1 = q1 + h * k3q1
        y2 = q2 + h * k3q2
        w1 = v1 + h * k3v1
        w2 = v2 + h * k3v2
        a1, a2 = accelerations(p, y1, y2, w1, w2, tau1, tau2)
        k4q1, k4q2, k4v1, k4v2 = w1, w2, a1, a2
        q1 = q1 + h / 6.0 * (k1q1 + 2.0 * k2q1 + 2.0 * k3q1 + k4q1)
        q2 = q2 + h / 6.0 * (k1q2 + 2.0 * k2q2 + 2.0 * k3q2 + k4q2)
        v1 = v1 + h / 6.0 * (k1v1 + 2.0 * k2v1 + 2.0 * k3v1 + k4v1)
        v2 = v2 + h / 6.0 * (k1v2 + 2.0 * k2v2 + 2.0 * k3v2 + k4v2)
    return q1, q2, v1, v2


@njit(cache=True)
def saturate(tau, limit):
    """Clip one torque to [-limit, limit]."""
    return min(max(tau, -limit), limit)


@njit(cache=True)
def is_diverged(q1, q2, v1, v2):
    """Return True for a non-finite state or |qd| > VELOCITY_LIMIT."""
    if not (math.isfinite(q1) and math.isfinite(q2) and math.isfinite(v1)
            and math.isfinite(v2)):
        return True
    return abs(v1) > VELOCITY_LIMIT or abs(v2) > VELOCITY_LIMIT


@njit(cache=True)
def _rollout_kernel(p, q_des, qd_des, kp1, kp2, kd1, kd2, x0, period, substeps,
                    q_out, qd_out, tau_out):
    """Run one rollout into the output arrays; return the number of valid samples."""
    q1, q2, v1, v2 = x0[0], x0[1], x0[2], x0[3]
    n = q_des.shape[0]
    for k in range(n):
        if is_diverged(q1, q2, v1, v2):
            return k
        q_out[k, 0] = q1
        q_out[k, 1] = q2
        qd_out[k, 0] = v1
        qd_out[k, 1] = v2
        tau1 = saturate(kp1 * (q_des[k, 0] - q1) + kd1 * (qd_des[k, 0] - v1), p[13])
        tau2 = saturate(kp2 * (q_des[k, 1] - q2) + kd2 * (qd_des[k, 1] - v2), p[14])
        tau_out[k, 0] = tau1
        tau_out[k, 1] = tau2
        if k + 1 < n:
            q1, q2, v1, v2 = hold_interval(p, q1, q2, v1, v2, tau1, tau2, period, substeps)
    return n


@dataclass(frozen=True)
class Task:
    """
    A tracking task: the MJ trajectory, the arm and the integration settings.

    The default is the paper's: q0 = (0, 0), qf = (pi/4, pi/8) rad, t0 = 0,
    duration 2 s, dt = 1 ms, 4 RK4 substeps, viscous friction.

    Attributes
    ----------
    start, goal : tuple of float
        Boundary positions of the trajectory (rad).
    t0, duration, control_period : float
        Trajectory start, length and sample period (s).
    substeps : int
        RK4 steps per control period.
    initial_positions : tuple of float or None
        Plant state at t0 (``start`` when None); velocities start at zero.
    robot : RobotModel
        The arm.

    """

    start: tuple = (0.0, 0.0)
    goal: tuple = (math.pi / 4, math.pi / 8)
    t0: float = 0.0
    duration: float = 2.0
    control_period: float = 0.001
    substeps: int = 4
    initial_positions: tuple = None
    robot: robot_model.RobotModel = field(default_factory=robot_model.RobotModel)

    def __post_init__(self):
        """Validate the settings (ValueError naming the bad one)."""
        if len(self.start) != 2 or len(self.goal) != 2:
            raise ValueError(f'start and goal need 2 values, got {len(self.start)} '
                             f'and {len(self.goal)}')
        if self.initial_positions is not None and len(self.initial_positions) != 2:
            raise ValueError(f'initial_positions needs 2 values, got '
                             f'{len(self.initial_positions)}')
        if isinstance(self.substeps, bool) or not isinstance(self.substeps, int) \
                or self.substeps < 1:
            raise ValueError(f'substeps must be a positive integer, got {self.substeps!r}')
        self.trajectory  # noqa: B018 - validates duration and period

    @cached_property
    def trajectory(self):
        """Return the sampled MJ trajectory, computed once."""
        return plan(self.start, self.goal, t0=self.t0, duration=self.duration,
                    dt=self.control_period)

    @cached_property
    def packed_robot(self):
        """Return the packed model array for the compiled integrator."""
        return robot_model.pack(self.robot)

    @property
    def x0(self):
        """Return the initial state (q1, q2, qd1, qd2)."""
        q = self.start if self.initial_positions is None else self.initial_positions
        return np.array([q[0], q[1], 0.0, 0.0], dtype=float)


@dataclass(frozen=True)
class RolloutRecord:
    """
    What one rollout produced, for samples k = 0..K-1 (K = N+1 unless it ended early).

    Attributes
    ----------
    t : numpy.ndarray
        Sample instants, shape (K,).
    q, qd : numpy.ndarray
        Actual positions and velocities at t_k, shape (K, 2).
    tau : numpy.ndarray
        Saturated torque tau_k (applied over [t_k, t_k+1); tau_N not applied).
    q_des, qd_des, qdd_des, jerk_des : numpy.ndarray
        Desired point at t_k, exact from the polynomial.
    dt : float
        Control period.
    status : str
        'completed', 'diverged' or 'failed' (a graph rollout that did not finish).
    n_planned : int
        N + 1.
    reason : str
        Why a rollout failed (empty otherwise).

    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    tau: np.ndarray
    q_des: np.ndarray
    qd_des: np.ndarray
    qdd_des: np.ndarray
    jerk_des: np.ndarray
    dt: float
    status: str = COMPLETED
    n_planned: int = 0
    reason: str = ''

    @property
    def diverged(self):
        """Return True when the rollout diverged."""
        return self.status == DIVERGED

    @property
    def ok(self):
        """Return True when every planned sample was produced."""
        return self.status == COMPLETED

    @classmethod
    def from_arrays(cls, trajectory, q, qd, tau, status=COMPLETED, reason=''):
        """
        Build a record from actual arrays of K samples and the planned trajectory.

        Parameters
        ----------
        trajectory : SampledTrajectory
            The desired trajectory (N+1 samples, K <= N+1 are used).
        q, qd, tau : array_like
            Actual positions, velocities and saturated torques, shape (K, 2).
        status : str
            'completed', 'diverged' or 'failed'.
        reason : str
            Why the rollout failed, if it did.

        """
        q = np.asarray(q, dtype=float).reshape(-1, 2)
        k = q.shape[0]
        return cls(t=trajectory.t[:k], q=q, qd=np.asarray(qd, dtype=float).reshape(-1, 2),
                   tau=np.asarray(tau, dtype=float).reshape(-1, 2),
                   q_des=trajectory.position[:k], qd_des=trajectory.velocity[:k],
                   qdd_des=trajectory.acceleration[:k], jerk_des=trajectory.jerk[:k],
                   dt=trajectory.dt, status=status, n_planned=trajectory.n_samples,
                   reason=reason)


def _gain_pair(values, name):
    values = np.asarray(values, dtype=float).reshape(-1)
    if values.size != 2:
        raise ValueError(f'{name} needs 2 values (joint1, joint2), got {values.size}')
    if not np.all(np.isfinite(values)) or np.any(values < 0):
        raise ValueError(f'{name} must be finite and >= 0, got {values.tolist()}')
    return values


def simulate(task, kp, kd):
    """
    Run one in-process rollout of ``task`` with per-joint gains.

    Parameters
    ----------
    task : Task
        The tracking task.
    kp, kd : sequence of float
        Proportional and derivative gains (joint1, joint2).

    Returns
    -------
    RolloutRecord
        The samples up to the end of the rollout or the divergence.

    """
    kp = _gain_pair(kp, 'kp')
    kd = _gain_pair(kd, 'kd')
    traj = task.trajectory
    n = traj.n_samples
    q = np.empty((n, 2))
    qd = np.empty((n, 2))
    tau = np.empty((n, 2))
    k = _rollout_kernel(task.packed_robot, traj.position, traj.velocity, kp[0], kp[1],
                        kd[0], kd[1], task.x0, task.control_period, task.substeps,
                        q, qd, tau)
    status = COMPLETED if k == n else DIVERGED
    return RolloutRecord.from_arrays(traj, q[:k], qd[:k], tau[:k], status=status)


def simulate_many(task, kps, kds):
    """Run :func:`simulate` for each pair of gain vectors; return a list of records."""
    return [simulate(task, kp, kd) for kp, kd in zip(kps, kds)]
