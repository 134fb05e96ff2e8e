"""
The one way from a robot's name or URDF text to the model the core integrates.

Every robot, the paper's arm (``paper_2dof``, the default) included, is a
:class:`~mjopd_ros.core.chain.ChainRobot` loaded from its URDF with Pinocchio; the
paper arm's shipped URDF gives the closed-form M, C and g of docs/design.md section 3
to 1e-12 (test/test_urdf.py). Its friction model is the robot's
(:attr:`mjopd_ros.core.paper.RobotTraits.friction`) unless a mode is asked for.
"""

import functools

from mjopd_ros.core.paper import PAPER, traits

FRICTION_MODES = ('viscous', 'none', 'coulomb', 'both')
"""The friction modes: which of a URDF's ``<dynamics damping friction>`` terms stay on."""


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
        One of :data:`FRICTION_MODES`: which of the URDF's ``<dynamics>`` terms stay on
        (``viscous``: damping only, ``coulomb``: friction only, ``none``, ``both``; None:
        the robot's own model, :attr:`~mjopd_ros.core.paper.RobotTraits.friction`).
    urdf_name : str or None
        The name given to a robot loaded from ``urdf`` (default ``urdf``). The paper arm's
        shipped URDF text gives the robot ``paper_2dof``, its traits included.

    Raises
    ------
    ValueError
        For an unknown name, a friction mode not in the list, or a URDF that
        :func:`mjopd_ros.robots.urdf.load_urdf` refuses (one line naming the element).

    """
    if friction is not None and friction not in FRICTION_MODES:
        raise ValueError(f'friction must be one of {list(FRICTION_MODES)}, got {friction!r}')
    from mjopd_ros.robots.catalog import load_robot, shipped_text

    if urdf is not None and urdf.strip() == shipped_text(PAPER).strip():
        urdf, name = None, PAPER
    if urdf is not None:
        from mjopd_ros.robots.urdf import load_urdf
        robot = load_urdf(urdf, name=urdf_name or 'urdf')
    else:
        robot = load_robot(name or PAPER)
    return with_friction(robot, friction or traits(robot).friction)


def with_friction(robot, mode):
    """Return ``robot`` with the friction terms of ``mode`` (:data:`FRICTION_MODES`) kept."""
    if mode == 'both':
        return robot
    n = robot.n_joints
    keep_viscous = 1.0 if mode in ('viscous', 'both') else 0.0
    keep_coulomb = 1.0 if mode == 'coulomb' else 0.0
    return robot.with_friction_scale((keep_viscous,) * n, (keep_coulomb,) * n)


@functools.lru_cache(maxsize=None)
def paper_robot(friction=None):
    """Return the paper's arm (``robots/paper_2dof.urdf``) with its friction model (once)."""
    return robot_model(PAPER, friction=friction)


def paper_task(**overrides):
    """Return the paper's task on its arm (:func:`mjopd_ros.core.rollout.for_robot`)."""
    from mjopd_ros.core.rollout import for_robot
    return for_robot(overrides.pop('robot', None) or paper_robot(), **overrides)
