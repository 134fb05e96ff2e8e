"""
Closed-loop rollouts: PD law (Eq. 13), zero-order hold and RK4 integration.

At each sample ``t_k`` the state is checked for divergence (non-finite or
``|qd| > 100`` rad/s ends the rollout), ``tau_k`` is computed from the state and
the desired point at ``t_k``, saturated, recorded, and (for ``k < N``) held over
``[t_k, t_k+1)`` while ``substeps`` classical RK4 steps integrate the arm.
``tau_N`` is recorded but not applied.

The hot loops are compiled with numba (:mod:`~mjopd_ros.core.chain_rollout` for every
robot, the paper's arm included, and :mod:`~mjopd_ros.core.closed_loop` when sensing or
the integral term is on).
"""

from dataclasses import dataclass, replace
from functools import cached_property
import math

from mjopd_ros.core.chain import make_work
from mjopd_ros.core.chain_rollout import chain_rollout_kernel, scratch
from mjopd_ros.core.closed_loop import run_closed_loop
from mjopd_ros.core.sensing import Sensing
from mjopd_ros.core.trajectory import plan
import numpy as np

CHAIN_SUBSTEPS = 4
"""RK4 substeps of a URDF robot's task when its URDF names none (docs/benchmarks.md)."""

COMPLETED = 'completed'
DIVERGED = 'diverged'
FAILED = 'failed'


@dataclass(frozen=True)
class Task:
    """
    A tracking task: the MJ trajectory, the arm and the integration settings.

    The defaults are the paper's task: q0 = (0, 0), qf = (pi/4, pi/8) rad, t0 = 0,
    duration 2 s, dt = 1 ms, 4 RK4 substeps; the robot has none
    (:func:`mjopd_ros.robots.models.paper_task` gives the paper's task on its arm).

    Attributes
    ----------
    start, goal : tuple of float
        Boundary positions of the trajectory (rad), one per joint of ``robot``.
    t0, duration, control_period : float
        Trajectory start, length and sample period (s).
    substeps : int
        RK4 steps per control period.
    initial_positions : tuple of float or None
        Plant state at t0 (``start`` when None); velocities start at zero.
    robot : ChainRobot
        The arm, loaded from its URDF (:mod:`mjopd_ros.core.chain`); :func:`for_robot`
        gives its default task.
    sensing : Sensing
        Encoder, velocity estimate, delay and torque-rate limit (docs/design.md section 7;
        default all off, the paper's ideal plant).
    seed : int
        Seed of the position noise (used only when ``sensing.position_noise`` > 0).

    """

    start: tuple = (0.0, 0.0)
    goal: tuple = (math.pi / 4, math.pi / 8)
    t0: float = 0.0
    duration: float = 2.0
    control_period: float = 0.001
    substeps: int = 4
    initial_positions: tuple = None
    robot: object = None
    sensing: Sensing = Sensing()
    seed: int = 0

    def __post_init__(self):
        """Validate the settings (ValueError naming the bad one)."""
        if not hasattr(self.robot, 'arrays'):
            raise ValueError(f'robot must be a ChainRobot (mjopd_ros.robots.models.robot_model), '
                             f'got {type(self.robot).__name__}')
        if not isinstance(self.sensing, Sensing):
            raise ValueError(f'sensing must be a Sensing, got {type(self.sensing).__name__}')
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)) \
                or not 0 <= self.seed < 2 ** 63:
            raise ValueError(f'seed must be an integer from 0 to 2^63 - 1, got {self.seed!r}')
        n = self.robot.n_joints
        if len(self.start) != n or len(self.goal) != n:
            raise ValueError(f'start and goal need {n} values, got {len(self.start)} '
                             f'and {len(self.goal)}')
        if self.initial_positions is not None and len(self.initial_positions) != n:
            raise ValueError(f'initial_positions needs {n} values, got '
                             f'{len(self.initial_positions)}')
        for what, values in (('start', self.start), ('goal', self.goal)):
            check_position_limits(self.robot, values, what)
        if isinstance(self.substeps, bool) or not isinstance(self.substeps, int) \
                or self.substeps < 1:
            raise ValueError(f'substeps must be a positive integer, got {self.substeps!r}')
        self.sensing.check_task(self.trajectory.n_samples)  # Validates duration and period.

    @cached_property
    def trajectory(self):
        """Return the sampled MJ trajectory, computed once."""
        return plan(self.start, self.goal, t0=self.t0, duration=self.duration,
                    dt=self.control_period)

    @property
    def joints(self):
        """Return the robot's joint names, base to tip."""
        return tuple(self.robot.joints)

    @property
    def x0(self):
        """Return the initial state (positions, then zero velocities)."""
        q = self.start if self.initial_positions is None else self.initial_positions
        return np.array([float(v) for v in q] + [0.0] * len(q), dtype=float)

    @cached_property
    def chain_parameters(self):
        """Return the arrays the chain kernel reads."""
        r = self.robot
        return (r.arrays, np.asarray(r.viscous, dtype=float),
                np.asarray(r.coulomb, dtype=float), float(r.coulomb_velocity),
                np.asarray(r.torque_limits, dtype=float))


def check_position_limits(robot, values, what):
    """
    Raise ValueError if a position of ``values`` lies outside its joint's limits.

    A joint's limits come from its URDF ``<limit>`` (a continuous joint has none).
    """
    limits = getattr(robot, 'position_limits', None)
    if limits is None:
        return
    for joint, value, (low, high) in zip(robot.joints, values, limits):
        if not low <= float(value) <= high:
            raise ValueError(f'{what} of {joint} {float(value):g} rad is outside its '
                             f'limits [{low:g}, {high:g}]')


def for_robot(robot, **overrides):
    """Return the default :class:`Task` of ``robot`` (its URDF's task), with ``overrides``."""
    values = {'start': tuple(robot.default_start), 'goal': tuple(robot.default_goal),
              'duration': float(robot.default_duration),
              'substeps': int(getattr(robot, 'default_substeps', CHAIN_SUBSTEPS))}
    values.update(overrides)
    return Task(robot=robot, **values)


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
    joints : tuple of str or None
        The joint of each column (None: ``joint<i>``, i from 1; see :attr:`joint_names`).
    qm, qdm : numpy.ndarray or None
        What the controller saw (measured position, estimated velocity), when
        sensing is on (None: the true state).
    command : numpy.ndarray or None
        The controller's command c_k, when it differs from ``tau`` by more than the
        saturation (a delay or a rate limit; None otherwise).
    seed : int or None
        The position noise seed of the rollout, when it had noise.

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
    joints: tuple = None
    qm: np.ndarray = None
    qdm: np.ndarray = None
    command: np.ndarray = None
    seed: int = None

    @property
    def joint_names(self):
        """Return the joint of each column, in chain order."""
        if self.joints is not None:
            return tuple(self.joints)
        return tuple(f'joint{i + 1}' for i in range(self.q.shape[1]))

    @property
    def diverged(self):
        """Return True when the rollout diverged."""
        return self.status == DIVERGED

    @property
    def ok(self):
        """Return True when every planned sample was produced."""
        return self.status == COMPLETED

    @classmethod
    def from_closed_loop(cls, task, count, q, qd, tau, qm, qdm, command):
        """Build the record of :func:`~mjopd_ros.core.closed_loop.run_closed_loop`."""
        traj = task.trajectory
        sensing = task.sensing
        status = COMPLETED if count == traj.n_samples else DIVERGED
        record = cls.from_arrays(traj, q[:count], qd[:count], tau[:count], status=status,
                                 joints=task.joints)
        sensed = not sensing.ideal
        actuated = sensing.command_delay > 0 or sensing.torque_rate_limit > 0
        return replace(record, qm=qm[:count] if sensed else None,
                       qdm=qdm[:count] if sensed else None,
                       command=command[:count] if actuated else None,
                       seed=task.seed if sensing.position_noise > 0 else None)

    @classmethod
    def from_arrays(cls, trajectory, q, qd, tau, status=COMPLETED, reason='', joints=None):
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
        joints : tuple of str or None
            The joint names (see :attr:`joint_names`).

        """
        n = trajectory.position.shape[1]
        q = np.asarray(q, dtype=float).reshape(-1, n)
        k = q.shape[0]
        return cls(t=trajectory.t[:k], q=q, qd=np.asarray(qd, dtype=float).reshape(-1, n),
                   tau=np.asarray(tau, dtype=float).reshape(-1, n),
                   q_des=trajectory.position[:k], qd_des=trajectory.velocity[:k],
                   qdd_des=trajectory.acceleration[:k], jerk_des=trajectory.jerk[:k],
                   dt=trajectory.dt, status=status, n_planned=trajectory.n_samples,
                   reason=reason, joints=None if joints is None else tuple(joints))


def _gain_vector(values, name, joints):
    values = np.asarray(values, dtype=float).reshape(-1)
    if values.size != len(joints):
        raise ValueError(f'{name} needs {len(joints)} values ({", ".join(joints)}), '
                         f'got {values.size}')
    if not np.all(np.isfinite(values)) or np.any(values < 0):
        raise ValueError(f'{name} must be finite and >= 0, got {values.tolist()}')
    return values


def simulate(task, kp, kd, ki=None, i_clamp_min=None, i_clamp_max=None):
    """
    Run one in-process rollout of ``task`` with per-joint gains.

    Parameters
    ----------
    task : Task
        The tracking task.
    kp, kd : sequence of float
        Proportional and derivative gains, one per joint in chain order.
    ki : sequence of float or None
        Integral gains (None: PD, Eq. 13; docs/design.md section 9).
    i_clamp_min, i_clamp_max : sequence of float or None
        The integral state's clamps (N m; default minus and plus the torque limits).

    Returns
    -------
    RolloutRecord
        The samples up to the end of the rollout or the divergence.

    """
    joints = task.joints
    kp = _gain_vector(kp, 'kp', joints)
    kd = _gain_vector(kd, 'kd', joints)
    if ki is not None or not task.sensing.ideal:
        gains = pid_gains(task, kp, kd, ki, i_clamp_min, i_clamp_max)
        return RolloutRecord.from_closed_loop(task, *run_closed_loop(task, gains, ki is not None))
    traj = task.trajectory
    n = traj.n_samples
    q = np.empty((n, len(joints)))
    qd = np.empty((n, len(joints)))
    tau = np.empty((n, len(joints)))
    arrays, damping, friction, velocity, limits = task.chain_parameters
    k = chain_rollout_kernel(arrays, damping, friction, velocity, limits, traj.position,
                             traj.velocity, kp, kd, task.x0[:len(joints)],
                             task.control_period, task.substeps, q, qd, tau,
                             scratch(len(joints)), make_work(len(joints)))
    status = COMPLETED if k == n else DIVERGED
    return RolloutRecord.from_arrays(traj, q[:k], qd[:k], tau[:k], status=status,
                                     joints=joints)


def pid_gains(task, kp, kd, ki, i_clamp_min, i_clamp_max):
    """Return the (5, n) gains matrix of the closed loop: Kp, Ki, Kd, clamp min, clamp max."""
    joints = task.joints
    limits = np.asarray(task.robot.torque_limits, dtype=float)
    ki = np.zeros(len(joints)) if ki is None else _gain_vector(ki, 'ki', joints)
    low = -limits if i_clamp_min is None else np.asarray(i_clamp_min, dtype=float).reshape(-1)
    high = limits if i_clamp_max is None else np.asarray(i_clamp_max, dtype=float).reshape(-1)
    for name, values in (('i_clamp_min', low), ('i_clamp_max', high)):
        if values.size != len(joints) or np.any(np.isnan(values)):
            raise ValueError(f'{name} needs {len(joints)} numbers ({", ".join(joints)}), got '
                             f'{values.tolist()}')
    if np.any(low > high):
        raise ValueError(f'i_clamp_min must be <= i_clamp_max, got {low.tolist()} and '
                         f'{high.tolist()}')
    return np.stack([kp, ki, kd, low, high])


def simulate_many(task, kps, kds):
    """Run :func:`simulate` for each pair of gain vectors; return a list of records."""
    return [simulate(task, kp, kd) for kp, kd in zip(kps, kds)]
