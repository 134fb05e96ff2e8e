"""
The closed loop with sensing, actuation and PID (docs/design.md sections 7 and 9).

:func:`closed_loop_kernel` runs a whole rollout of a robot (a URDF chain,
:mod:`mjopd_ros.core.chain`) with every stage of section 7 and the PID law
of section 9. With every stage off and no integral term it computes exactly what
the plain kernel of :mod:`mjopd_ros.core.chain_rollout` computes (a test holds them
equal), which stays as the fast path of the ideal PD loop.

The per-step stages are separate compiled functions that the plant and the
controller nodes call too (:func:`measure`, :func:`actuate`, :func:`controller_command`),
so a rollout through the graph equals this one to the last bit. The command is
:mod:`mjopd_ros.core.control_law`'s (the compiled twin of the controller type's law).

The start (section 10): the actuator holds the arm. Without the robot's own gravity
compensation ``u_{-1} = g(q_start)`` and every command before the first one arrives is
``g(q_start)`` (:func:`hold_torque`); with it ``u_{-1} = 0`` and the plant applies
``sat(u_k + g(q_k))`` (:func:`gravity`, of the true state).
"""


from mjopd_ros.core import control_law
from mjopd_ros.core.chain import make_work, rnea_gravity
from mjopd_ros.core.chain_rollout import chain_diverged, chain_hold_interval, scratch
from mjopd_ros.core.control_law import command_compiled
from numba import njit
import numpy as np


EXACT_VELOCITY = 0
DIFFERENCE_VELOCITY = 1

# Rows of the per-joint state (see state()): the sensing's, the actuation's, then from
# _LAW the controller type's state (control_law.MAX_STATE rows: PID's integral).
_QM_PREVIOUS, _V_ESTIMATE, _APPLIED, _LAW = range(4)
STATE_ROWS = _LAW + control_law.MAX_STATE


def state(n_joints, delay, hold=None):
    """
    Return ``(joint_state, command_history)`` for a new rollout.

    Everything is zero but the applied torque ``u_{-1}``, which is ``hold`` (the torque
    that holds the arm at its start, :func:`hold_torque`; None: zero).
    """
    joint_state = np.zeros((STATE_ROWS, n_joints))
    if hold is not None:
        joint_state[_APPLIED, :] = hold
    return joint_state, np.zeros((delay + 1, n_joints))


@njit(cache=True)
def gravity(arrays, q, out, work):
    """Write the gravity torques ``g(q)`` of the chain into ``out``."""
    rnea_gravity(arrays, q, out, work)


def hold_torque(arrays, q_start, compensated):
    """
    Return the torque that holds the arm at ``q_start`` before the first command.

    ``g(q_start)`` without the robot's gravity compensation, zeros with it
    (docs/design.md section 10, "The start").
    """
    q = np.asarray(q_start, dtype=float)
    out = np.zeros(q.shape[0])
    if not compensated:
        gravity(arrays, q, out, make_work(q.shape[0]))
    return out


@njit(cache=True)
def measure(k, q, v, noise, step, alpha, velocity_mode, dt, joint_state, qm, vm):
    """
    Write what the controller sees at sample ``k``: ``qm`` and the velocity estimate ``vm``.

    Parameters
    ----------
    k : int
        Sample index (0 starts a rollout: ``r_0 = 0``, ``v_{-1} = 0``).
    q, v : numpy.ndarray
        True positions and velocities at ``t_k``.
    noise : numpy.ndarray
        Position noise of this sample per joint (zeros: none).
    step : float
        Encoder quantum ``D = 2 pi / counts`` (0: exact).
    alpha : float
        Low-pass coefficient ``a`` (1: no filter).
    velocity_mode : int
        :data:`EXACT_VELOCITY` or :data:`DIFFERENCE_VELOCITY`.
    dt : float
        Control period.
    joint_state : numpy.ndarray
        The rollout's per-joint state (:func:`state`), updated.
    qm, vm : numpy.ndarray
        Outputs.

    """
    for j in range(q.shape[0]):
        m = q[j]
        if step > 0.0:
            m = step * np.rint(q[j] / step)
        m = m + noise[j]
        if velocity_mode == EXACT_VELOCITY:
            estimate = v[j]
        else:
            r = 0.0 if k == 0 else (m - joint_state[_QM_PREVIOUS, j]) / dt
            previous = joint_state[_V_ESTIMATE, j]
            estimate = previous + alpha * (r - previous)
            joint_state[_V_ESTIMATE, j] = estimate
        joint_state[_QM_PREVIOUS, j] = m
        qm[j] = m
        vm[j] = estimate


@njit(cache=True)
def controller_command(code, gains, q_des, qd_des, qm, vm, dt, joint_state, command):
    """
    Write the command of the controller type ``code`` (docs/design.md sections 3 and 9).

    ``gains`` is a :data:`mjopd_ros.core.control_law.GAIN_ROWS` matrix (Kp, Ki, Kd,
    i_clamp_min, i_clamp_max); the type's state lives in the rows of ``joint_state`` from
    ``_LAW`` on (PID: ``I_k = clip(I_{k-1} + Ki e_k dt, i_clamp_min, i_clamp_max)``,
    ``c = Kp e + I + Kd ed``; PD: ``c = Kp e + Kd ed``), computed by
    :func:`mjopd_ros.core.control_law.command_compiled`, joint by joint.
    """
    for j in range(qm.shape[0]):
        command[j] = command_compiled(code, gains, joint_state, _LAW, j, q_des[j], qm[j],
                                      qd_des[j], vm[j], dt)


@njit(cache=True)
def actuate(k, command, limits, rate_step, delay, history, joint_state, applied, hold,
            compensation):
    """
    Write the torque applied over ``[t_k, t_k+1)``: delayed, rate-limited, saturated.

    ``rate_step`` is ``R dt`` (0: no rate limit); ``history`` holds the last
    ``delay + 1`` commands (a ring); ``hold`` is the command before the first one
    arrives (:func:`hold_torque`); ``compensation`` the robot's own gravity
    compensation ``g(q_k)`` added before the saturation (zeros without it).
    """
    size = delay + 1
    for j in range(command.shape[0]):
        history[k % size, j] = command[j]
        delayed = history[(k - delay) % size, j] if k >= delay else hold[j]
        if rate_step > 0.0:
            previous = joint_state[_APPLIED, j]
            delayed = previous + min(max(delayed - previous, -rate_step), rate_step)
        u = min(max(delayed, -limits[j]), limits[j])
        joint_state[_APPLIED, j] = u
        if compensation[j] != 0.0:
            u = min(max(u + compensation[j], -limits[j]), limits[j])
        applied[j] = u


@njit(cache=True)
def closed_loop_kernel(arrays, damping, friction, friction_velocity, limits,
                       q_des, qd_des, gains, code, noise, step, alpha, velocity_mode,
                       rate_step, delay, q0, period, substeps, q_out, qd_out, tau_out, qm_out,
                       vm_out, command_out, buf, work, hold, compensated):
    """Run one rollout with every stage; return the number of valid samples."""
    n_samples = q_des.shape[0]
    n = q0.shape[0]
    q = np.empty(n)
    v = np.zeros(n)
    for j in range(n):
        q[j] = q0[j]
    joint_state = np.zeros((STATE_ROWS, n))
    for j in range(n):
        joint_state[_APPLIED, j] = hold[j]
    history = np.zeros((delay + 1, n))
    qm = np.empty(n)
    vm = np.empty(n)
    command = np.empty(n)
    applied = np.empty(n)
    compensation = np.zeros(n)
    for k in range(n_samples):
        if chain_diverged(q, v):
            return k
        measure(k, q, v, noise[k], step, alpha, velocity_mode, period, joint_state, qm, vm)
        controller_command(code, gains, q_des[k], qd_des[k], qm, vm, period, joint_state,
                           command)
        if compensated:
            gravity(arrays, q, compensation, work)
        actuate(k, command, limits, rate_step, delay, history, joint_state, applied, hold,
                compensation)
        for j in range(n):
            q_out[k, j] = q[j]
            qd_out[k, j] = v[j]
            qm_out[k, j] = qm[j]
            vm_out[k, j] = vm[j]
            command_out[k, j] = command[j]
            tau_out[k, j] = applied[j]
        if k + 1 < n_samples:
            chain_hold_interval(arrays, damping, friction, friction_velocity, q, v,
                                applied, period, substeps, buf, work)
    return n_samples


def noise_of(task):
    """
    Return the position noise of a rollout, shape (N + 1, n) (zeros without noise).

    ``numpy.random.default_rng(task.seed).normal(0.0, sigma, size=(N + 1, n))``.
    """
    shape = (task.trajectory.n_samples, len(task.start))
    sigma = task.sensing.position_noise
    if sigma == 0:
        return np.zeros(shape)
    return np.random.default_rng(task.seed).normal(0.0, sigma, size=shape)


def run_closed_loop(task, gains, controller):
    """
    Run :func:`closed_loop_kernel` for ``task`` with the (5, n) ``gains`` matrix.

    ``controller`` is a :class:`~mjopd_ros.core.control_law.ControllerType` or its name;
    True or False (:func:`mjopd_ros.core.rollout.simulate`'s ``ki is not None``) stand for
    PID or PD.

    Returns
    -------
    tuple
        ``(count, q, qd, tau, qm, qdm, command)``: the valid samples and the arrays.

    """
    traj = task.trajectory
    sensing = task.sensing
    n_samples = traj.n_samples
    n = len(task.start)
    arrays, damping, friction, velocity, limits = task.chain_parameters
    out = [np.empty((n_samples, n)) for _ in range(6)]
    mode = DIFFERENCE_VELOCITY if sensing.velocity_estimate == 'difference' \
        else EXACT_VELOCITY
    compensated = sensing.gravity_compensation
    hold = hold_torque(arrays, task.x0[:n], compensated)
    code = _controller(controller).code
    count = closed_loop_kernel(
        arrays, damping, friction, velocity, limits, traj.position,
        traj.velocity, gains, code, noise_of(task), sensing.encoder_step(),
        sensing.filter_coefficient(task.control_period), mode,
        sensing.torque_rate_limit * task.control_period, sensing.command_delay,
        task.x0[:n], task.control_period, task.substeps, *out, scratch(n), make_work(n), hold,
        compensated)
    return (count, *out)


def _controller(controller):
    """Return the ControllerType that ``controller`` (a type, a name, or a bool) means."""
    if isinstance(controller, control_law.ControllerType):
        return controller
    if isinstance(controller, (bool, np.bool_)):
        return control_law.PID if controller else control_law.PD
    return control_law.controller(controller)
