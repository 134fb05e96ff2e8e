"""
Rebuild a core rollout record from a worker's ``executed_trajectory``.

Also :class:`RolloutError`, the error of :class:`mjopd_ros.client.worker.WorkerClient`.
"""

from mjopd_ros.core import rollout as core_rollout
from mjopd_ros.core.joints import reorder_joints
from mjopd_ros.interface import names
from mjopd_ros.interface.messages import executed_arrays


class RolloutError(RuntimeError):
    """A rollout could not be run (service refused, parameters rejected, timeout)."""


def record_from_message(msg, trajectory, joints, status=core_rollout.COMPLETED, reason=''):
    """
    Rebuild a RolloutRecord from an ``executed_trajectory`` message.

    Parameters
    ----------
    msg : trajectory_msgs.msg.JointTrajectory or bytes
        One point per valid sample: positions, velocities, effort (saturated);
        or that message serialized.
    trajectory : SampledTrajectory
        The planned trajectory of that rollout.
    joints : sequence of str
        Column order of the record (the trajectory's joint order).
    status, reason : str
        Record status ('completed', 'diverged' or 'failed') and why it failed.

    """
    try:
        names_, q, qd, tau = executed_arrays(msg)
        order = reorder_joints(names_, list(range(len(joints))), joints)
    except ValueError as error:
        raise RolloutError(f'executed_trajectory {error}') from None
    count = q.shape[0]
    if count > trajectory.n_samples:
        raise RolloutError(f'executed_trajectory has {count} samples, the plan '
                           f'{trajectory.n_samples}')
    if order != list(range(len(joints))):
        q, qd, tau = q[:, order], qd[:, order], tau[:, order]
    # The paper arm's records name no joints (as in-process); any other robot's do.
    named = None if tuple(joints) == tuple(names.DEFAULT_JOINTS) else tuple(joints)
    return core_rollout.RolloutRecord.from_arrays(trajectory, q, qd, tau, status=status,
                                                  reason=reason, joints=named)
