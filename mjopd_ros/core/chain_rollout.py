"""
Compiled rollouts of a URDF chain (:class:`~mjopd_ros.core.chain.ChainRobot`).

The same semantics as the paper arm's kernel in :mod:`mjopd_ros.core.rollout`
(docs/design.md sections 3 and 6), for n joints: at each sample the state is checked
for divergence, ``tau_k`` is the PD law of Eq. 13 (:mod:`mjopd_ros.core.control_law`)
saturated with the joint's effort limit, held over ``[t_k, t_k+1)`` while ``substeps``
classical RK4 steps integrate
``M(q) qdd + h(q, qd) = tau - damping qd - friction tanh(qd / 0.01)`` with the
articulated-body algorithm (:func:`mjopd_ros.core.chain.aba`), or for a planar chain
(every joint axis parallel, ``ChainArrays.plane`` has rows) with the exact and faster
path of :mod:`mjopd_ros.core.planar`.

The path is chosen once per hold interval (:func:`chain_hold_interval`) or per rollout
(:func:`chain_rollout_kernel`); a planar chain of 2 or 3 joints gets an integrator
compiled for its size (:data:`SIZES`). Each integrator is one compiled function with
everything inlined and unchecked divisions (``error_model='numpy'``): for a 2-joint arm
a call passing a dozen arrays, or a ZeroDivisionError branch, costs as much as the
dynamics.

Nothing here allocates inside the loops: the caller passes a scratch buffer
(:func:`scratch`) and the work space (:func:`mjopd_ros.core.chain.make_work`).
"""

import math

from mjopd_ros.core.chain import aba, make_work
from mjopd_ros.core.control_law import pd_law_compiled
from mjopd_ros.core.planar import accelerations
from numba import literally, njit
import numpy as np


VELOCITY_LIMIT = 100.0
"""Divergence threshold on |qd| at a sample (rad/s), as :mod:`mjopd_ros.core.rollout`."""

SIZES = (2, 3)
"""The sizes of planar chain the integrators are compiled for (``numba.literally``): loops
of fixed length, twice as fast as those of any size for 2 joints; each size costs seconds
of compilation, once. (The dispatchers spell them out: a literal is needed.)"""

# Rows of the scratch buffer (see scratch()): an RK4 stage's state, its accelerations, the
# weighted sums of the stages, the effective torque; the rollout's state and torque.
_YQ, _YV, _A, _SUM_V, _SUM_A, _TE, _Q, _V, _TAU = range(9)
SCRATCH_ROWS = 9


def scratch(n_joints):
    """Return the scratch buffer of the kernels for ``n_joints`` joints."""
    return np.zeros((SCRATCH_ROWS, n_joints))


@njit(cache=True, inline='always')
def _planar(n, model, q, v, tau, qdd, work):
    """Write the rigid accelerations of a planar chain, ``model = (plane, plane_gravity)``."""
    accelerations(n, model[0], model[1], q, v, tau, qdd, work)


@njit(cache=True, inline='always')
def _general(n, model, q, v, tau, qdd, work):
    """Write the rigid accelerations of any chain, ``model`` its ChainArrays (ABA)."""
    aba(model, q, v, tau, qdd, work)


@njit(cache=True, inline='always')
def _accelerations(rigid, n, model, damping, friction, friction_velocity, q, v, tau, qdd,
                   tau_eff, work):
    """Write ``qdd``: ``rigid`` (:func:`_planar` or :func:`_general`) of the effective torque."""
    for j in range(n):
        t = tau[j] - damping[j] * v[j]
        if friction[j] != 0.0:  # (0 tanh(x) is 0: skipping it changes no bit)
            t -= friction[j] * math.tanh(v[j] / friction_velocity)
        tau_eff[j] = t
    rigid(n, model, q, v, tau_eff, qdd, work)


@njit(cache=True, error_model='numpy')
def chain_accelerations(arrays, damping, friction, friction_velocity, q, v, tau, qdd,
                        tau_eff, work):
    """
    Write ``qdd`` of the chain for one state and held torque (docs/design.md section 6).

    A planar chain (``arrays.plane`` has rows) takes
    :func:`mjopd_ros.core.planar.planar_accelerations`, any other
    :func:`mjopd_ros.core.chain.aba`.

    Parameters
    ----------
    arrays : tuple
        The chain's :class:`~mjopd_ros.core.chain.ChainArrays`.
    damping, friction : numpy.ndarray
        Per joint ``<dynamics damping friction>`` (N m s/rad, N m).
    friction_velocity : float
        Smoothing velocity of the friction term (rad/s), 0.01.
    q, v, tau : numpy.ndarray
        Positions, velocities and the applied torque.
    qdd : numpy.ndarray
        Output accelerations.
    tau_eff, work : numpy.ndarray
        Scratch: the torque after damping and friction, the work space
        (:func:`~mjopd_ros.core.chain.make_work`).

    """
    n = q.shape[0]
    if arrays.plane.shape[0] != 0:
        _accelerations(_planar, n, (arrays.plane, arrays.plane_gravity), damping, friction,
                       friction_velocity, q, v, tau, qdd, tau_eff, work)
    else:
        _accelerations(_general, n, arrays, damping, friction, friction_velocity, q, v, tau,
                       qdd, tau_eff, work)


@njit(cache=True, inline='always')
def _rk4(rigid, n, model, damping, friction, friction_velocity, q, v, tau, period, substeps,
         buf, work):
    """
    Integrate one hold interval in place with ``rigid``'s accelerations (see below).

    One call site of the accelerations (each inlined copy costs seconds of compilation):
    stage s evaluates ``a_s`` at ``(yq, yv)``, adds ``b_s (yv, a_s)`` (``b = 1, 2, 2, 1``)
    to the sums, then moves ``(yq, yv)`` to ``(q + c_s h yv, v + c_s h a_s)``
    (``c = 1/2, 1/2, 1``): the same operations, in the same order, as the four stages
    written out.
    """
    h = period / substeps
    yq = buf[_YQ]
    yv = buf[_YV]
    a = buf[_A]
    sum_v = buf[_SUM_V]
    sum_a = buf[_SUM_A]
    te = buf[_TE]
    for _ in range(substeps):
        for j in range(n):
            yq[j] = q[j]
            yv[j] = v[j]
        for stage in range(4):
            _accelerations(rigid, n, model, damping, friction, friction_velocity, yq, yv, tau,
                           a, te, work)
            if stage == 0:
                for j in range(n):
                    sum_v[j] = yv[j]
                    sum_a[j] = a[j]
            else:
                weight = 1.0 if stage == 3 else 2.0
                for j in range(n):
                    sum_v[j] = sum_v[j] + weight * yv[j]
                    sum_a[j] = sum_a[j] + weight * a[j]
            if stage < 3:
                step = h if stage == 2 else 0.5 * h
                for j in range(n):
                    yq[j] = q[j] + step * yv[j]
                    yv[j] = v[j] + step * a[j]
        for j in range(n):
            q[j] = q[j] + h / 6.0 * sum_v[j]
            v[j] = v[j] + h / 6.0 * sum_a[j]


@njit(cache=True, error_model='numpy')
def _general_hold(n, model, damping, friction, friction_velocity, q, v, tau, period, substeps,
                  buf, work):
    """:func:`_rk4` with ABA, ``model`` the ChainArrays."""
    _rk4(_general, n, model, damping, friction, friction_velocity, q, v, tau, period,
         substeps, buf, work)


@njit(cache=True, error_model='numpy')
def _planar_hold(n, model, damping, friction, friction_velocity, q, v, tau, period, substeps,
                 buf, work):
    """:func:`_rk4` with the planar path, ``model = (plane, plane_gravity)``, any size."""
    _rk4(_planar, n, model, damping, friction, friction_velocity, q, v, tau, period,
         substeps, buf, work)


@njit(cache=True, error_model='numpy')
def _sized_planar_hold(n, model, damping, friction, friction_velocity, q, v, tau, period,
                       substeps, buf, work):
    """:func:`_planar_hold` compiled for the size ``n`` (a literal): loops of fixed length."""
    literally(n)
    _rk4(_planar, n, model, damping, friction, friction_velocity, q, v, tau, period,
         substeps, buf, work)


@njit(cache=True)
def chain_hold_interval(arrays, damping, friction, friction_velocity, q, v, tau, period,
                        substeps, buf, work):
    """
    Integrate one hold interval in place (``q``, ``v``) with ``substeps`` RK4 steps.

    The stages are those of the paper arm's :func:`mjopd_ros.core.rollout.hold_interval`:
    ``k1 = (v, a(q, v))``, ``k2 = (w1, a(q + h/2 v, w1))`` with ``w1 = v + h/2 a1``, and
    so on; ``q += h/6 (v + 2 w1 + 2 w2 + w3)``, ``v += h/6 (a1 + 2 a2 + 2 a3 + a4)``;
    ``a`` is :func:`chain_accelerations`'s, its path chosen once per interval: ABA, or the
    planar path compiled for the chain's size if it is one of :data:`SIZES`.
    """
    n = q.shape[0]
    if arrays.plane.shape[0] == 0:
        _general_hold(n, arrays, damping, friction, friction_velocity, q, v, tau, period,
                      substeps, buf, work)
        return
    model = (arrays.plane, arrays.plane_gravity)
    if n == 2:
        _sized_planar_hold(2, model, damping, friction, friction_velocity, q, v, tau, period,
                           substeps, buf, work)
    elif n == 3:
        _sized_planar_hold(3, model, damping, friction, friction_velocity, q, v, tau, period,
                           substeps, buf, work)
    else:
        _planar_hold(n, model, damping, friction, friction_velocity, q, v, tau, period,
                     substeps, buf, work)


@njit(cache=True, inline='always')
def _diverged(n, q, v):
    """Return True for a non-finite state or any |qd| > VELOCITY_LIMIT."""
    for j in range(n):
        if not (math.isfinite(q[j]) and math.isfinite(v[j])):
            return True
    for j in range(n):
        if abs(v[j]) > VELOCITY_LIMIT:
            return True
    return False


@njit(cache=True)
def chain_diverged(q, v):
    """Return True for a non-finite state or any |qd| > VELOCITY_LIMIT."""
    return _diverged(q.shape[0], q, v)


@njit(cache=True, inline='always')
def _rollout(hold, n, model, damping, friction, friction_velocity, limits, q_des, qd_des, kp,
             kd, q0, period, substeps, q_out, qd_out, tau_out, buf, work):
    """Run :func:`chain_rollout_kernel`'s loop, ``hold`` integrating each interval."""
    n_samples = q_des.shape[0]
    q = buf[_Q]
    v = buf[_V]
    tau = buf[_TAU]
    for j in range(n):
        q[j] = q0[j]
        v[j] = 0.0
    for k in range(n_samples):
        if _diverged(n, q, v):
            return k
        for j in range(n):
            q_out[k, j] = q[j]
            qd_out[k, j] = v[j]
            command, _ = pd_law_compiled((kp[j], kd[j]), (), q_des[k, j], q[j], qd_des[k, j],
                                         v[j], period)
            tau[j] = min(max(command, -limits[j]), limits[j])
            tau_out[k, j] = tau[j]
        if k + 1 < n_samples:
            hold(n, model, damping, friction, friction_velocity, q, v, tau, period, substeps,
                 buf, work)
    return n_samples


@njit(cache=True, error_model='numpy')
def _general_rollout(model, damping, friction, friction_velocity, limits, q_des, qd_des, kp,
                     kd, q0, period, substeps, q_out, qd_out, tau_out, buf, work):
    """:func:`_rollout` with ABA, ``model`` the ChainArrays."""
    return _rollout(_general_hold, q0.shape[0], model, damping, friction, friction_velocity,
                    limits, q_des, qd_des, kp, kd, q0, period, substeps, q_out, qd_out,
                    tau_out, buf, work)


@njit(cache=True, error_model='numpy')
def _planar_rollout(model, damping, friction, friction_velocity, limits, q_des, qd_des, kp,
                    kd, q0, period, substeps, q_out, qd_out, tau_out, buf, work):
    """:func:`_rollout` with the planar path, ``model = (plane, plane_gravity)``, any size."""
    return _rollout(_planar_hold, q0.shape[0], model, damping, friction, friction_velocity,
                    limits, q_des, qd_des, kp, kd, q0, period, substeps, q_out, qd_out,
                    tau_out, buf, work)


@njit(cache=True, error_model='numpy')
def _sized_planar_rollout(n, model, damping, friction, friction_velocity, limits, q_des,
                          qd_des, kp, kd, q0, period, substeps, q_out, qd_out, tau_out, buf,
                          work):
    """:func:`_planar_rollout` compiled for the size ``n`` (a literal)."""
    literally(n)
    return _rollout(_sized_planar_hold, n, model, damping, friction, friction_velocity,
                    limits, q_des, qd_des, kp, kd, q0, period, substeps, q_out, qd_out,
                    tau_out, buf, work)


@njit(cache=True)
def chain_rollout_kernel(arrays, damping, friction, friction_velocity, limits, q_des, qd_des,
                         kp, kd, q0, period, substeps, q_out, qd_out, tau_out, buf, work):
    """
    Run one rollout into the output arrays; return the number of valid samples.

    The command is :data:`mjopd_ros.core.control_law.PD`'s (Eq. 13), saturated at ``limits``;
    each interval is integrated as :func:`chain_hold_interval` does, the path chosen once.
    """
    n = q0.shape[0]
    if arrays.plane.shape[0] == 0:
        return _general_rollout(arrays, damping, friction, friction_velocity, limits, q_des,
                                qd_des, kp, kd, q0, period, substeps, q_out, qd_out,
                                tau_out, buf, work)
    model = (arrays.plane, arrays.plane_gravity)
    if n == 2:
        return _sized_planar_rollout(2, model, damping, friction, friction_velocity, limits,
                                     q_des, qd_des, kp, kd, q0, period, substeps, q_out,
                                     qd_out, tau_out, buf, work)
    if n == 3:
        return _sized_planar_rollout(3, model, damping, friction, friction_velocity, limits,
                                     q_des, qd_des, kp, kd, q0, period, substeps, q_out,
                                     qd_out, tau_out, buf, work)
    return _planar_rollout(model, damping, friction, friction_velocity, limits, q_des, qd_des,
                           kp, kd, q0, period, substeps, q_out, qd_out, tau_out, buf, work)


def mass_matrix(robot, q):
    """
    Return the joint-space mass matrix M(q) of a chain, shape (n, n).

    Column i of ``M^-1`` is ``aba(q, 0, e_i) - aba(q, 0, 0)`` (the bias forces
    cancel at zero velocity); M is its inverse, symmetrized.
    """
    n = robot.n_joints
    q = np.asarray(q, dtype=float).copy()
    zero = np.zeros(n)
    work = make_work(n)
    bias = np.zeros(n)
    aba(robot.arrays, q, zero, zero, bias, work)
    inverse = np.zeros((n, n))
    column = np.zeros(n)
    for i in range(n):
        unit = np.zeros(n)
        unit[i] = 1.0
        aba(robot.arrays, q, zero, unit, column, work)
        inverse[:, i] = column - bias
    m = np.linalg.inv(inverse)
    return 0.5 * (m + m.T)
