"""
A rollout record rebuilt from what went over the wire (DESIGN.md section 3).

:func:`build_record` is the one definition the bag reader and the live
evaluator share (the one way to reorder a message's per-joint values is
:func:`mjopd_ros.core.joints.reorder_joints`). This module imports only the core
and numpy.
"""

from mjopd_ros.core.rollout import COMPLETED, DIVERGED, FAILED, RolloutRecord
import numpy as np


def build_record(trajectory, torque_limits, q, qd, q_des, qd_des, command, status,
                 joints=None):
    """
    Return the RolloutRecord of K samples rebuilt from what went over the wire.

    This is DESIGN.md's one definition, shared by the bag reader and the live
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

    """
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
