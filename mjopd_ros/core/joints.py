"""
Joint order: values given in one joint order, wanted in another.

Pure Python and numpy (no numba), so that every node can use it cheaply.
"""

import numpy as np


def reorder_joints(names, values, joints):
    """
    Return ``values``, given in the order of ``names``, in the order of ``joints``.

    Parameters
    ----------
    names : sequence of str
        The joint of each value (a message's ``name`` or ``joint_names``).
    values : sequence or numpy.ndarray
        One value per name; of an array, the last axis is indexed by ``names``.
    joints : sequence of str
        The wanted order.

    Returns
    -------
    sequence or numpy.ndarray
        ``values`` itself when ``names`` already equals ``joints``; else a list
        (an array for an array) of the values in the order of ``joints``.

    Raises
    ------
    ValueError
        If ``names`` are not the joints of ``joints`` (in any order); the
        message reads ``joints [names] differ from [joints]``.

    """
    names = list(names)
    joints = list(joints)
    if names == joints:
        return values
    if sorted(names) != sorted(joints):
        raise ValueError(f'joints {names} differ from {joints}')
    order = [names.index(joint) for joint in joints]
    if isinstance(values, np.ndarray):
        return values[..., order]
    return [values[i] for i in order]
