"""
The robot of a worker graph's nodes: ``robot`` (a shipped name) or ``robot_description``.

Every node of a worker (plant, pd_controller, trajectory_publisher) declares the two
read-only parameters; :func:`node_robot` turns them into the model the core integrates
(a URDF chain: ``paper_2dof``, the default, or the shipped URDF text of a robot loads
that robot), loaded once per process (the composed worker's three nodes share it).
:func:`check_joints` holds a ``joints`` parameter to the robot's joints.
"""

from mjopd_ros.config.values import ParameterError
from mjopd_ros.core.paper import PAPER, traits

ROBOT_PARAMETERS = {'robot': '', 'robot_description': ''}
"""The read-only robot parameters of every worker node ('' and '': the paper arm)."""

_CACHE = {}


def node_robot(robot='', description=''):
    """
    Return the robot model of the ``robot`` and ``robot_description`` parameters.

    Parameters
    ----------
    robot : str
        A shipped robot's name ('' = the paper arm); with a description, its name.
    description : str
        URDF text ('' = the shipped robot ``robot``). The paper arm's own URDF text
        gives the robot ``paper_2dof`` (its friction model, :mod:`mjopd_ros.core.paper`).

    Raises
    ------
    ParameterError
        Naming the parameter (one line).

    """
    if not isinstance(robot, str):
        raise ParameterError(f'robot must be a string, got {robot!r}')
    if not isinstance(description, str):
        raise ParameterError(f'robot_description must be URDF text, got {description!r}')
    key = (robot, description)
    if key in _CACHE:
        return _CACHE[key]
    from mjopd_ros.robots.catalog import SHIPPED
    from mjopd_ros.robots.models import robot_model

    if description:
        try:
            model = robot_model(urdf=description, urdf_name=robot or 'urdf')
        except ValueError as error:
            raise ParameterError(f'robot_description: {error}') from None
    else:
        if robot not in ('',) + SHIPPED:
            raise ParameterError(f"robot must be one of {', '.join(SHIPPED)} (or '' for "
                                 f'{PAPER}), got {robot!r}')
        try:
            model = robot_model(robot or None)
        except (ValueError, OSError) as error:
            raise ParameterError(f'robot: {error}') from None
    _CACHE[key] = model
    return model


def description_of(model):
    """Return the URDF text of a robot model."""
    return model.urdf


def robot_name(model):
    """Return the name of a robot model."""
    return model.name


def check_joints(given, model, node):
    """
    Return the joints a node uses: ``given`` if it names the robot's joints, else raise.

    A robot with :attr:`~mjopd_ros.core.paper.RobotTraits.renamable_joints` (the paper
    arm) keeps any names, one per joint; another robot's nodes must name exactly its
    joints (in any order).
    """
    joints = list(given)
    if traits(model).renamable_joints:
        return joints
    expected = list(model.joints)
    if sorted(joints) != sorted(expected):
        missing = [j for j in expected if j not in joints]
        extra = [j for j in joints if j not in expected]
        parts = []
        if missing:
            parts.append(f'does not name {", ".join(missing)}')
        if extra:
            parts.append(f'names {", ".join(extra)} that the robot has not')
        raise ParameterError(f'joints {joints} of {node} {"; ".join(parts)}: the robot '
                             f'{robot_name(model)} has joints {expected}')
    return joints


def joint_values(model, joints, values):
    """
    Return the per-joint ``values`` of ``model`` (chain order) in the order of ``joints``.

    By name when ``joints`` are the robot's; in chain order when a robot with
    renamable joints (:func:`check_joints`) was given names of its own.
    """
    if sorted(joints) != sorted(model.joints):
        return [float(v) for v in values]
    by_name = dict(zip(model.joints, values))
    return [float(by_name[j]) for j in joints]
