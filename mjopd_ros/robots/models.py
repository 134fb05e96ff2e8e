"""
The one way from a robot's name or URDF text to the model the core integrates.

``paper_2dof`` (the default) is the paper's arm on the closed-form equations of
docs/design.md section 3 (:class:`~mjopd_ros.core.robot.RobotModel`), so its results
stay bit-identical to the reproduction; its shipped URDF gives the same M, C and
g to 1e-12 (test/test_urdf.py). Every other robot is a
:class:`~mjopd_ros.core.chain.ChainRobot` loaded from its URDF with Pinocchio.
"""

from mjopd_ros.core.robot import FRICTION_MODES, RobotModel

PAPER = 'paper_2dof'
"""The name of the paper's arm, the default robot."""


def robot_model(name=None, urdf=None, friction=None, urdf_name=None):
    """
    Return the robot named ``name`` or described by the URDF text ``urdf``.

    Parameters
    ----------
    name : str or None
        A shipped robot (:data:`mjopd_ros.robots.catalog.SHIPPED`); None: the paper arm.
    urdf : str or None
        URDF text instead of a name.
    friction : str or None
        One of :data:`~mjopd_ros.core.robot.FRICTION_MODES`: for the paper arm the model
        of :meth:`RobotModel.with_friction` (None: viscous); for a URDF robot which of
        its ``<dynamics>`` terms stay on (``viscous``: damping only, ``coulomb``:
        friction only, ``none``, ``both``; None: both, as the URDF says).
    urdf_name : str or None
        The name given to a robot loaded from ``urdf`` (default ``urdf``).

    Raises
    ------
    ValueError
        For an unknown name, a friction mode not in the list, or a URDF that
        :func:`mjopd_ros.robots.urdf.load_urdf` refuses (one line naming the element).

    """
    if friction is not None and friction not in FRICTION_MODES:
        raise ValueError(f'friction must be one of {list(FRICTION_MODES)}, got {friction!r}')
    if urdf is None and name in (None, PAPER):
        return RobotModel().with_friction(friction or 'viscous')
    if urdf is not None:
        from mjopd_ros.robots.urdf import load_urdf
        robot = load_urdf(urdf, name=urdf_name or 'urdf')
    else:
        from mjopd_ros.robots.catalog import load_robot
        robot = load_robot(name)
    if friction in (None, 'both'):
        return robot
    n = robot.n_joints
    keep_viscous = 1.0 if friction == 'viscous' else 0.0
    keep_coulomb = 1.0 if friction == 'coulomb' else 0.0
    return robot.with_friction_scale((keep_viscous,) * n, (keep_coulomb,) * n)
