"""
The robot of a worker graph's nodes: ``robot`` (a shipped name) or ``robot_description``.

Every node of a worker (plant, pd_controller, trajectory_publisher) declares the two
read-only parameters; :func:`node_robot` turns them into the model the core integrates
(the paper arm's closed form for ``paper_2dof``, its shipped URDF text included, else a
URDF chain), loaded once per process (the composed worker's three nodes share it).
:func:`check_joints` holds a ``joints`` parameter to the robot's joints.
"""

from mjopd_ros.config.values import ParameterError
from mjopd_ros.core.robot import RobotModel
from mjopd_ros.robots.models import PAPER

ROBOT_PARAMETERS = {'robot': '', 'robot_description': ''}
"""The read-only robot parameters of every worker node ('' and '': the paper arm)."""

_CACHE = {}


def paper_description():
    """Return the paper arm's URDF text (robots/paper_2dof.urdf)."""
    from mjopd_ros.robots.catalog import robot_path

    key = ('description', PAPER)
    if key not in _CACHE:
        _CACHE[key] = robot_path(PAPER).read_text()
    return _CACHE[key]


def node_robot(robot='', description=''):
    """
    Return the robot model of the ``robot`` and ``robot_description`` parameters.

    Parameters
    ----------
    robot : str
        A shipped robot's name ('' = the paper arm); with a description, its name.
    description : str
        URDF text ('' = the shipped robot ``robot``). The paper arm's own URDF text
        gives the paper arm's closed-form model.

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

    if description and description.strip() == paper_description().strip():
        model = RobotModel()
    elif description:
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


def is_paper(model):
    """Return True for the paper arm's closed-form model."""
    return isinstance(model, RobotModel)


def description_of(model):
    """Return the URDF text of a robot model (the paper arm's shipped URDF)."""
    return paper_description() if is_paper(model) else model.urdf


def robot_name(model):
    """Return the name of a robot model."""
    return PAPER if is_paper(model) else model.name


def check_joints(given, model, node):
    """
    Return the joints a node uses: ``given`` if it names the robot's joints, else raise.

    The paper arm keeps any two names (its joints have always been renamable); a URDF
    robot's nodes must name exactly its joints (in any order).
    """
    joints = list(given)
    if is_paper(model):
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
