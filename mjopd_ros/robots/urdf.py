"""
Load a fixed-base serial arm from URDF text into a :class:`~mjopd_ros.core.chain.ChainRobot`.

The text is checked with :mod:`xml.etree` first (Pinocchio's parser prints to stderr and
loads some broken files anyway), so that everything docs/design.md section 6 refuses is one
:class:`UrdfError` line naming the joint or link; the rigid-body model is then built by
``pinocchio.buildModelFromXML`` (fixed joints merged), so Pinocchio is the reference for
parsing. An optional element directly under ``<robot>`` gives the default task and the
rated payload::

    <mjopd task_start="0 0" task_goal="0.78 0.39" task_duration="2.0" payload_kg="5.0"
           description="..."/>

Without it the task starts at 0 (clipped into the limits), moves each joint 0.5 rad
towards the middle of its range over 2 s, and the payload is 0.
"""

import math
import re
import xml.etree.ElementTree as ElementTree

from mjopd_ros.core.chain import ChainRobot, make_arrays
import numpy as np

ACTUATED = ('revolute', 'continuous')
REFUSED = ('prismatic', 'floating', 'planar')
INERTIA_ATTRIBUTES = ('ixx', 'ixy', 'ixz', 'iyy', 'iyz', 'izz')
MAX_SUBSTEPS = 50
"""Most RK4 substeps a URDF's ``<mjopd substeps>`` may ask for (as ``--substeps``)."""
_NUMBER = re.compile(r'^[+-]?(?:(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?|inf|infinity|nan)$',
                     re.IGNORECASE)


class UrdfError(ValueError):
    """A URDF that docs/design.md section 6 refuses; the message is one line naming the element."""


def _fail(message):
    raise UrdfError(f'urdf: {message}')


def _short(text, limit=40):
    text = ' '.join(str(text).split())
    return text if len(text) <= limit else text[:limit] + '...'


def _numbers(element, attribute, count, where, default=None):
    """Return ``count`` finite floats from an attribute (``default`` if it is absent)."""
    text = None if element is None else element.get(attribute)
    if text is None:
        if default is None:
            _fail(f'{where} has no {attribute}')
        return tuple(default)
    parts = text.split()
    if len(parts) != count or not all(_NUMBER.match(p) for p in parts):
        _fail(f"{where}: {attribute}='{_short(text)}' is not {count} number(s)")
    values = tuple(float(p) for p in parts)
    if not all(math.isfinite(v) for v in values):
        _fail(f"{where}: {attribute}='{_short(text)}' is not finite")
    return values


def _number(element, attribute, where, default=None):
    return _numbers(element, attribute, 1, where,
                    None if default is None else (default,))[0]


def _origin(element, where):
    origin = element.find('origin')
    return (_numbers(origin, 'xyz', 3, f'{where} origin', (0.0, 0.0, 0.0)),
            _numbers(origin, 'rpy', 3, f'{where} origin', (0.0, 0.0, 0.0)))


def _named(root, tag):
    named = {}
    for element in root.findall(tag):
        name = element.get('name')
        if not name or not name.strip():
            _fail(f'a <{tag}> has no name')
        if name in named:
            _fail(f"two {tag}s are named '{name}'")
        named[name] = element
    return named


def _check_link(name, link):
    """Check a link's inertial numbers (masses may be zero here; moving bodies later)."""
    inertial = link.find('inertial')
    if inertial is None:
        return
    where = f"link '{name}'"
    _origin(inertial, f'{where} inertial')
    mass = inertial.find('mass')
    if mass is None:
        _fail(f'{where} has an <inertial> without <mass>')
    if _number(mass, 'value', f'{where} mass') < 0:
        _fail(f'{where} has a negative mass')
    inertia = inertial.find('inertia')
    if inertia is None:
        _fail(f'{where} has an <inertial> without <inertia>')
    for attribute in INERTIA_ATTRIBUTES:
        _number(inertia, attribute, f'{where} inertia')


def _check_joint(name, joint, links):
    """Check one joint's type, links and numbers; return (parent, child, type)."""
    where = f"joint '{name}'"
    kind = joint.get('type')
    if kind in REFUSED:
        _fail(f'{where} is {kind}; only revolute and continuous joints are supported')
    if kind not in ACTUATED + ('fixed',):
        _fail(f"{where} has type '{_short(kind)}'; only revolute, continuous and fixed "
              'joints are supported')
    if joint.find('mimic') is not None:
        _fail(f'{where} is a mimic joint; mimic joints are not supported')
    ends = []
    for tag in ('parent', 'child'):
        element = joint.find(tag)
        link = None if element is None else element.get('link')
        if link is None:
            _fail(f'{where} has no <{tag} link=...>')
        if link not in links:
            _fail(f"{where} names a missing {tag} link '{_short(link)}'")
        ends.append(link)
    if ends[0] == ends[1]:
        _fail(f"{where} connects link '{ends[0]}' to itself")
    _origin(joint, where)
    axis = _numbers(joint.find('axis'), 'xyz', 3, f'{where} axis', (1.0, 0.0, 0.0))
    limit = joint.find('limit')
    dynamics = joint.find('dynamics')
    for element, attributes in ((limit, ('effort', 'velocity', 'lower', 'upper')),
                                (dynamics, ('damping', 'friction'))):
        for attribute in attributes:
            if element is not None and element.get(attribute) is not None:
                _number(element, attribute, f'{where} {element.tag}')
    if kind in ACTUATED:
        if math.hypot(*axis) < 1e-9:
            _fail(f'{where} has an axis of zero length')
        if limit is None or limit.get('effort') is None:
            _fail(f'{where} has no effort limit (<limit effort=...>)')
        if _number(limit, 'effort', where) <= 0:
            _fail(f'{where} has an effort limit <= 0')
        if limit.get('velocity') is None:
            _fail(f'{where} has no velocity limit (<limit velocity=...>)')
        if _number(limit, 'velocity', where) <= 0:
            _fail(f'{where} has a velocity limit <= 0')
        lower = _number(limit, 'lower', where, 0.0)
        upper = _number(limit, 'upper', where, 0.0)
        if kind == 'revolute' and lower > upper:
            _fail(f'{where} has lower limit {lower} > upper limit {upper}')
        for attribute in ('damping', 'friction'):
            if _number(dynamics, attribute, where, 0.0) < 0:
                _fail(f'{where} has a negative {attribute}')
    return ends[0], ends[1], kind


def _chain(root):
    """Return the actuated joints base to tip, and the tool link, of a validated tree."""
    links = _named(root, 'link')
    joints = _named(root, 'joint')
    if not links:
        _fail('no <link> in the robot')
    for name, link in links.items():
        _check_link(name, link)
    for kind, named in (('link', links), ('joint', joints)):
        for name, element in named.items():
            for child in element.iter():
                for attribute in ('xyz', 'rpy'):
                    if child.get(attribute) is not None:
                        _numbers(child, attribute, 3, f"{kind} '{name}' <{child.tag}>")
    children = {name: [] for name in links}
    parent_joint = {}
    kinds = {}
    for name, joint in joints.items():
        parent, child, kinds[name] = _check_joint(name, joint, links)
        if child in parent_joint:
            _fail(f"link '{child}' is the child of two joints, '{parent_joint[child][0]}' "
                  f"and '{name}'")
        parent_joint[child] = (name, parent)
        children[parent].append((name, child))
    roots = [name for name in links if name not in parent_joint]
    if len(roots) != 1:
        _fail('no root link (the joints form a cycle)' if not roots
              else f"more than one root link: {', '.join(repr(r) for r in roots[:5])}")
    order = [roots[0]]
    for link in order:
        order.extend(child for _, child in children[link])
    if len(order) != len(links):
        missing = sorted(set(links) - set(order))[0]
        _fail(f"link '{missing}' is not connected to the root link '{roots[0]}' (a cycle)")
    # actuated[link]: the subtree below link has an actuated joint
    actuated = {}
    for link in reversed(order):
        actuated[link] = any(kinds[j] in ACTUATED or actuated[c] for j, c in children[link])
    if not actuated[roots[0]]:
        _fail('no actuated (revolute or continuous) joint')
    chain = []
    link = roots[0]
    while True:
        leading = [(j, c) for j, c in children[link] if kinds[j] in ACTUATED or actuated[c]]
        if len(leading) > 1:
            _fail(f"link '{link}' branches: joints '{leading[0][0]}' and '{leading[1][0]}' "
                  'both lead to actuated joints (only a serial chain is supported)')
        if not leading:
            break
        joint, link = leading[0]
        if kinds[joint] in ACTUATED:
            chain.append((joint, link, kinds[joint]))
    tool = chain[-1][1]
    while len(children[tool]) == 1:
        tool = children[tool][0][1]
    return joints, chain, tool


DEFAULT_DURATION = 2.0
"""Duration of the default task of a URDF without ``<mjopd task_...>`` (s)."""
CONTINUOUS_MOVE = 0.5
"""How far the default task moves a continuous joint (rad)."""
PEAK_VELOCITY = 1.875
"""A minimum-jerk move of D rad over T s peaks at 1.875 D / T rad/s."""


def default_task(limits, velocities, duration=DEFAULT_DURATION):
    """
    Return ``(start, goal)`` of a URDF without a task: a move of every joint.

    Each joint starts at 0 (clipped into its limits) and moves a quarter of its range
    (:data:`CONTINUOUS_MOVE` for a continuous one), no faster than its velocity limit
    allows over ``duration``, in alternating directions (base +, next -, ...); a move
    that would leave the limits goes the other way, else stops at the limit.
    """
    start, goal = [], []
    for j, ((lo, hi), v_max) in enumerate(zip(limits, velocities)):
        s = min(max(0.0, lo), hi)
        span = 0.25 * (hi - lo) if np.isfinite(lo) and np.isfinite(hi) else CONTINUOUS_MOVE
        span = min(span, v_max * duration / PEAK_VELOCITY)
        sign = 1.0 if j % 2 == 0 else -1.0
        if not lo <= s + sign * span <= hi:
            sign = -sign
        start.append(s)
        goal.append(min(max(s + sign * span, lo), hi))
    return np.array(start), np.array(goal)


def _task(root, robot_name, joints, limits, velocities):
    """Return (start, goal, duration, payload, description, substeps) of the <mjopd> element."""
    element = root.find('mjopd')
    n = len(joints)
    lower = np.array([lo for lo, _ in limits])
    upper = np.array([hi for _, hi in limits])
    start, goal = default_task(limits, velocities)
    duration, payload, description, substeps = 2.0, 0.0, '', 4.0
    if element is not None:
        where = f"<mjopd> of robot '{robot_name}'"
        start = np.array(_numbers(element, 'task_start', n, where, tuple(start)))
        goal = np.array(_numbers(element, 'task_goal', n, where, tuple(goal)))
        duration = _number(element, 'task_duration', where, duration)
        payload = _number(element, 'payload_kg', where, payload)
        description = ' '.join(element.get('description', '').split())
        substeps = _number(element, 'substeps', where, substeps)
        if not (substeps == int(substeps) and 1 <= substeps <= MAX_SUBSTEPS):
            _fail(f'{where}: substeps must be an integer from 1 to {MAX_SUBSTEPS}')
        if duration <= 0:
            _fail(f'{where}: task_duration must be > 0')
        if payload < 0:
            _fail(f'{where}: payload_kg must be >= 0')
    for name, s, g, lo, hi in zip(joints, start, goal, lower, upper):
        for label, value in (('start', s), ('goal', g)):
            if not lo <= value <= hi:
                _fail(f"joint '{name}': the default task's {label} {value} is outside its "
                      f'limits [{lo}, {hi}]')
    return (tuple(float(x) for x in start), tuple(float(x) for x in goal), float(duration),
            float(payload), description, int(substeps))


def _model_arrays(model, chain):
    """Return the ChainArrays of a Pinocchio model whose joints are ``chain``."""
    import pinocchio

    names = list(model.names)[1:]
    if names != [joint for joint, _, _ in chain]:
        _fail(f'pinocchio ordered the joints {names}, expected the chain order')
    columns = {key: [] for key in ('rotation', 'translation', 'axis', 'mass', 'com',
                                   'inertia')}
    neutral = pinocchio.neutral(model)
    for index, (joint, link, _) in enumerate(chain, start=1):
        placement = model.jointPlacements[index]
        jmodel = model.joints[index]
        data = jmodel.createData()
        jmodel.calc(data, neutral[jmodel.idx_q:jmodel.idx_q + jmodel.nq])
        subspace = np.array(data.S, dtype=float).reshape(6)
        length = np.linalg.norm(subspace[3:])
        if not (np.isfinite(length) and length > 0.5):
            _fail(f"joint '{joint}': pinocchio could not normalize its axis")
        inertia = model.inertias[index]
        columns['rotation'].append(np.array(placement.rotation))
        columns['translation'].append(np.array(placement.translation))
        columns['axis'].append(subspace[3:] / length)
        columns['mass'].append(float(inertia.mass))
        columns['com'].append(np.array(inertia.lever))
        columns['inertia'].append(np.array(inertia.inertia))
        mass = columns['mass'][-1]
        rotational = columns['inertia'][-1]
        if not all(np.all(np.isfinite(c[-1])) for c in columns.values()):
            _fail(f"link '{link}' (moved by joint '{joint}') has non-finite inertia after "
                  'merging its fixed children')
        if not mass > 0:
            _fail(f"link '{link}' (moved by joint '{joint}') has no positive mass")
        eigenvalues = np.linalg.eigvalsh(0.5 * (rotational + rotational.T))
        if not eigenvalues[0] > 1e-12 * max(eigenvalues[-1], 0.0):
            _fail(f"link '{link}' (moved by joint '{joint}') has an inertia that is not "
                  'positive definite')
    return make_arrays(gravity=np.array(model.gravity.linear), **columns)


def load_urdf(text, name='urdf'):
    """
    Return the :class:`ChainRobot` of URDF text; raise :class:`UrdfError` if refused.

    Parameters
    ----------
    text : str or bytes
        The URDF.
    name : str
        Name of the robot (the URDF's own ``<robot name>`` is not used for it).

    """
    if isinstance(text, bytes):
        try:
            text = text.decode('utf-8')
        except UnicodeDecodeError:
            _fail('not UTF-8 text')
    if not isinstance(text, str):
        _fail(f'expected URDF text, got {type(text).__name__}')
    if '\x00' in text:
        _fail('not XML (a NUL character)')
    try:
        root = ElementTree.fromstring(text)
    except ElementTree.ParseError as error:
        _fail(f'not XML ({error})')
    except ValueError as error:  # e.g. an encoding declaration in a str
        _fail(f'not XML ({_short(error, 80)})')
    if root.tag != 'robot':
        _fail(f'the root element is <{_short(root.tag)}>, not <robot>')
    joints, chain, tool = _chain(root)
    names = tuple(joint for joint, _, _ in chain)
    limits, torque, velocity, viscous, coulomb = [], [], [], [], []
    for joint, _, kind in chain:
        element = joints[joint]
        limit = element.find('limit')
        dynamics = element.find('dynamics')
        torque.append(_number(limit, 'effort', joint))
        velocity.append(_number(limit, 'velocity', joint))
        viscous.append(_number(dynamics, 'damping', joint, 0.0))
        coulomb.append(_number(dynamics, 'friction', joint, 0.0))
        limits.append((-math.inf, math.inf) if kind == 'continuous' else
                      (_number(limit, 'lower', joint, 0.0), _number(limit, 'upper', joint, 0.0)))
    start, goal, duration, payload, description, substeps = _task(root, name, names, limits,
                                                                  velocity)
    import pinocchio

    try:
        model = pinocchio.buildModelFromXML(text)
    except Exception as error:  # noqa: B902 - any parser failure is a refusal
        _fail(f'pinocchio could not parse it ({_short(error, 80)})')
    arrays = _model_arrays(model, chain)
    body = pinocchio.FrameType.BODY  # A link's frame: a joint may have the same name.
    if not model.existFrame(tool, body):
        _fail(f"link '{tool}': pinocchio has no frame of it")
    frame = model.frames[model.getFrameId(tool, body)]
    offset = np.array(frame.placement.translation, dtype=float)
    if frame.parentJoint != len(chain) or not np.all(np.isfinite(offset)):
        _fail(f"link '{tool}': its frame is not on the last joint")
    offset.setflags(write=False)
    return ChainRobot(
        name=name, joints=names, torque_limits=tuple(torque), viscous=tuple(viscous),
        coulomb=tuple(coulomb), position_limits=tuple(limits), velocity_limits=tuple(velocity),
        arrays=arrays, urdf=text, links=tuple(link for _, link, _ in chain), tool_link=tool,
        tool_offset=offset, payload_kg=payload, default_start=start, default_goal=goal,
        default_duration=duration, description=description, default_substeps=substeps)
