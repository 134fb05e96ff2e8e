"""
The plant's ``executed_trajectory`` of a rollout: its arrays and the check against a record.

With sensing on (docs/design.md section 7) ``joint_states`` carries what the controller saw,
and the true state and the applied torque are only in ``executed_trajectory``: the
bag reader rebuilds the record from it (:func:`executed_arrays`); with sensing off it
compares it with the record rebuilt from the per-step streams (:func:`check_executed`).
"""

from mjopd_ros.core.joints import reorder_joints
import numpy as np

FIELDS = ('positions', 'velocities', 'effort')


def _columns(msg, joints):
    """Return the column of each of ``joints`` in ``msg`` (as given if not named so)."""
    order = list(range(len(joints)))
    try:
        order = reorder_joints(msg.joint_names, order, joints)
    except ValueError:
        pass
    return order


def executed_arrays(msg, joints):
    """
    Return ``(q, qd, tau)`` of an ``executed_trajectory`` message, shape (K, n), in joint order.

    Raises
    ------
    ValueError
        When a point lacks a value of a joint, or the message names other joints.

    """
    names = list(msg.joint_names)
    if names and sorted(names) != sorted(joints):
        raise ValueError(f'executed_trajectory names joints {names}, the run has '
                         f'{list(joints)}')
    order = _columns(msg, joints)
    out = []
    for field in FIELDS:
        try:
            out.append(np.array([np.asarray(getattr(p, field), dtype=float)[order]
                                 for p in msg.points], dtype=float).reshape(-1, len(joints)))
        except (IndexError, ValueError):
            raise ValueError(f'executed {field} do not have {len(joints)} values') from None
    return tuple(out)


def check_executed(msg, q, qd, tau, joints):
    """Return 'absent', 'match' or 'mismatch: ...' of ``msg`` against the rebuilt record."""
    if msg is None:
        return 'absent'
    points = msg.points
    if len(points) != q.shape[0]:
        return f'mismatch: {len(points)} executed points, {q.shape[0]} samples rebuilt'
    order = _columns(msg, joints)
    for field, rebuilt in zip(FIELDS, (q, qd, tau)):
        try:
            executed = np.array([getattr(p, field)[order] for p in points], dtype=float)
        except (IndexError, ValueError):
            return f'mismatch: executed {field} do not have {len(joints)} values'
        if not np.array_equal(executed, rebuilt):
            worst = float(np.max(np.abs(executed - rebuilt)))
            return f'mismatch: executed {field} differ by up to {worst:.3g}'
    return 'match'
