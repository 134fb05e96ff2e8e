"""
What is the paper's, keyed by the robot (docs/design.md section 3).

The paper's arm is a robot like every other: it loads from ``robots/paper_2dof.urdf``
(:func:`mjopd_ros.robots.models.robot_model`) and is integrated by the same chain
dynamics. What the paper adds to that arm lives here and nowhere else: its gains
(Table I, :data:`PRESETS`), its published numbers (Tables I-V, :data:`PAPER_TABLES`),
and the few rules by which the reproduction follows the paper on its own arm
(:class:`RobotTraits`: the reference gains of the ZN experiment, the first gain of
its bracket, the friction model, renamable joints, no default margin constraint).
Every other module asks :func:`traits` of a robot, by its name; none tests for the
paper's arm itself.
"""

from dataclasses import dataclass

PAPER = 'paper_2dof'
"""The shipped name of the paper's arm, the default robot."""

JOINT_NAMES = ('joint1', 'joint2')
"""The paper arm's joints, base to tip (robots/paper_2dof.urdf)."""

PRESETS = {
    'zn-pd-paper': {'kp': (8550.0, 160.0), 'kd': (415.0, 15.0)},
    'mj-opd-paper': {'kp': (5611.43, 1495.46), 'kd': (969.85, 424.93)},
}
"""The paper's Table I: its Ziegler-Nichols (ZN-PD) and tuned (MJ-OPD) gains, joint1 first."""

PAPER_TABLES = {
    'kp': {'joint1': (8550.00, 5611.43), 'joint2': (160.00, 1495.46)},
    'kd': {'joint1': (415.00, 969.85), 'joint2': (15.00, 424.93)},
    'accel_sq_error': {'joint1': (0.0136, 0.0092), 'joint2': (0.0247, 0.0091)},
    'jerk_max': {'joint1': (22.19, 17.51), 'joint2': (26.34, 9.19)},
    'jerk_total': {'joint1': (80.55, 76.21), 'joint2': (131.14, 118.16)},
    'jerk_sq_error': {'joint1': (9.9152, 4.63), 'joint2': (19.2416, 6.68)},
    'torque_max': {'joint1': (29.37, 29.38), 'joint2': (0.83, 0.82)},
    'torque_total': {'joint1': (1022.86, 1023.11), 'joint2': (16.98, 16.95)},
}
"""The paper's published values (ZN-PD, MJ-OPD) of Tables I-V, per quantity and joint."""

LEGACY_ROBOT_ENTRY = {
    'l1': 0.45, 'lc1': 0.091, 'lc2': 0.048, 'm1': 23.902, 'm2': 3.880, 'i1': 1.266,
    'i2': 0.093, 'gravity': 9.81, 'viscous': [2.288, 0.175], 'coulomb': [0.0, 0.0],
    'coulomb_velocity': 0.01, 'torque_limits': [150.0, 15.0]}
"""The robot entry of an older bag of the paper's arm (its closed-form parameters, which
robots/paper_2dof.urdf holds): read by :func:`mjopd_ros.bag.settings.robot_from_settings`."""


@dataclass(frozen=True)
class RobotTraits:
    """
    The rules that differ between the paper's arm and every other robot.

    Attributes
    ----------
    reference_preset : str or None
        The preset that holds the joints during the ZN experiment and is the reference of
        a tuning (the paper's ZN-PD gains); None: gains from the mass matrix
        (:func:`mjopd_ros.core.ziegler_nichols.holding_gains`).
    zn_kp_guess : float or None
        The first gain of the ZN bracket (None: the joint's holding Kp).
    zn_limits : bool
        Whether the ZN experiment counts a P loop at its torque limit as unstable and
        may restart with the holding Kd (the paper's arm: neither, as the paper did).
    friction : str
        The friction model of the robot's default plant (a mode of
        :data:`mjopd_ros.robots.models.FRICTION_MODES`): the paper's model is viscous
        only; another robot's is what its URDF says (both terms).
    renamable_joints : bool
        Whether the nodes may give the joints names of their own (the paper arm's two
        joints have always been renamable; a URDF robot's nodes name its joints).
    margin_constraint : bool
        Whether a tuning constrains the stability margins unless told otherwise
        (docs/design.md section 10; off on the paper's arm, to reproduce the paper).
    paper_tables : bool
        Whether the report puts the paper's published numbers beside ours.

    """

    reference_preset: str = None
    zn_kp_guess: float = None
    zn_limits: bool = True
    friction: str = 'both'
    renamable_joints: bool = False
    margin_constraint: bool = True
    paper_tables: bool = False


PAPER_TRAITS = RobotTraits(reference_preset='zn-pd-paper', zn_kp_guess=1000.0,
                           zn_limits=False, friction='viscous', renamable_joints=True,
                           margin_constraint=False, paper_tables=True)
"""The paper's arm."""

OTHER_TRAITS = RobotTraits()
"""Every other robot (shipped or the user's)."""


def robot_name(robot):
    """Return the name of ``robot``: a name itself, a model's ``name``, or None."""
    return robot if isinstance(robot, str) or robot is None else getattr(robot, 'name', None)


def traits(robot):
    """Return the :class:`RobotTraits` of ``robot`` (a model, or its name)."""
    return PAPER_TRAITS if robot_name(robot) == PAPER else OTHER_TRAITS


def paper_numbers_apply(joints, robot=None):
    """
    Return whether the paper's numbers apply: the paper's joints on the paper's arm.

    Parameters
    ----------
    joints : sequence of str
        The joint names, in chain order.
    robot : str or object, optional
        The robot or its name (None: not recorded, an older bag of the paper's arm).

    """
    name = robot_name(robot)
    return tuple(joints) == JOINT_NAMES and (name is None or traits(name).paper_tables)
