"""
A rollout record rebuilt from what went over the wire (docs/design.md section 3).

:func:`build_record` is the one definition the bag reader and the live
evaluator share (the one way to reorder a message's per-joint values is
:func:`mjopd_ros.core.joints.reorder_joints`). This module imports only the core
and numpy.
"""

from mjopd_ros.core.rollout import COMPLETED, DIVERGED, FAILED, RolloutRecord
import numpy as np


def build_record(trajectory, torque_limits, q, qd, q_des, qd_des, command, status,
                 joints=None, *, sensing=None, seed=None, executed=None):
    """
    Return the RolloutRecord of K samples rebuilt from what went over the wire.

    This is docs/design.md section 2's one definition, shared by the bag reader and the live
    evaluator: q, qd from ``joint_states`` at t_k, the desired point from
    ``desired_joint_states``, desired acceleration and jerk from the core plan,
    and tau_k = the ``joint_commands`` effort stamped t_k saturated with the
    plant's limits (``min(max(tau, -limit), limit)``, as the plant does).

    Parameters
    ----------
    trajectory : SampledTrajectory
        The core plan of the task (N+1 samples, K <= N+1 used).
    torque_limits : sequence of float
        The plant's limits per joint.
    q, qd, q_des, qd_des, command : array_like
        Shape (K, n), in joint order.
    status : str
        The plant's status: completed, diverged, or anything else (failed, aborted).
    joints : sequence of str or None
        The joint names in that order (None: the paper arm's).
    sensing : Sensing or None
        The task's sensing (docs/design.md section 7). None or ideal: the record above.
        On: ``q, qd`` are what ``joint_states`` carried (the measured position and
        the velocity estimate, kept as ``qm, qdm``), the record's true state and
        applied torque are ``executed``, ``command`` is kept as the record's
        command when a delay or a rate limit makes it differ from the torque, and
        ``seed`` is kept when the sensing has position noise, as
        :meth:`RolloutRecord.from_closed_loop` does in-process.
    seed : int or None
        The rollout's position noise seed (with sensing on).
    executed : tuple of array_like or None
        ``(q, qd, tau)`` of shape (K, n): the true state and the applied torque
        (the plant's ``executed_trajectory``); needed with sensing on.

    """
    if sensing is not None and not sensing.ideal:
        return _sensed_record(trajectory, q, qd, q_des, qd_des, command, status, joints,
                              sensing, seed, executed)
    q = np.asarray(q, dtype=float)
    count = q.shape[0]
    limits = np.asarray(torque_limits, dtype=float)
    tau = np.minimum(np.maximum(np.asarray(command, dtype=float), -limits), limits)
    core_status = status if status in (COMPLETED, DIVERGED) else FAILED
    return RolloutRecord(
        t=trajectory.t[:count], q=q, qd=np.asarray(qd, dtype=float), tau=tau,
        q_des=np.asarray(q_des, dtype=float), qd_des=np.asarray(qd_des, dtype=float),
        qdd_des=trajectory.acceleration[:count], jerk_des=trajectory.jerk[:count],
        dt=trajectory.dt, status=core_status, n_planned=trajectory.n_samples,
        reason='' if core_status != FAILED else str(status),
        joints=None if joints is None else tuple(joints))


def _sensed_record(trajectory, qm, qdm, q_des, qd_des, command, status, joints, sensing, seed,
                   executed):
    """Return the record of a sensed rollout: the true state and applied torque of ``executed``."""
    if executed is None:
        raise ValueError('sensing is on: the true state and applied torque (executed) are '
                         'needed')
    q, qd, tau = (np.asarray(a, dtype=float) for a in executed)
    qm = np.asarray(qm, dtype=float)
    count = qm.shape[0]
    if q.shape != qm.shape or qd.shape != qm.shape or tau.shape != qm.shape:
        raise ValueError(f'executed has shapes {q.shape}, {qd.shape}, {tau.shape}; the '
                         f'measured state {qm.shape}')
    core_status = status if status in (COMPLETED, DIVERGED) else FAILED
    actuated = sensing.command_delay > 0 or sensing.torque_rate_limit > 0
    return RolloutRecord(
        t=trajectory.t[:count], q=q, qd=qd, tau=tau,
        q_des=np.asarray(q_des, dtype=float), qd_des=np.asarray(qd_des, dtype=float),
        qdd_des=trajectory.acceleration[:count], jerk_des=trajectory.jerk[:count],
        dt=trajectory.dt, status=core_status, n_planned=trajectory.n_samples,
        reason='' if core_status != FAILED else str(status),
        joints=None if joints is None else tuple(joints), qm=qm,
        qdm=np.asarray(qdm, dtype=float),
        command=np.asarray(command, dtype=float) if actuated else None,
        seed=None if seed is None or sensing.position_noise == 0 else int(seed))
