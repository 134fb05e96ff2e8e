"""robots/urdf.py refusals (one line naming the element), fuzzing, and the catalog."""

import json
import math
import pathlib
import re
import xml.etree.ElementTree as ElementTree

from hypothesis import given, HealthCheck, settings, strategies as st
from mjopd_ros.core.chain import ChainRobot
from mjopd_ros.robots import catalog
from mjopd_ros.robots.urdf import load_urdf, UrdfError
import numpy as np
import pytest

VALID = """<robot name="two">
  <link name="base"/>
  <joint name="shoulder" type="revolute"><parent link="base"/><child link="upper"/>
    <origin xyz="0 0 0.1" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit effort="50" velocity="2" lower="-3" upper="3"/>
    <dynamics damping="0.5" friction="0.1"/></joint>
  <link name="upper"><inertial><origin xyz="0 0 -0.2" rpy="0 0 0"/><mass value="2"/>
    <inertia ixx="0.02" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.01"/></inertial></link>
  <joint name="elbow" type="revolute"><parent link="upper"/><child link="fore"/>
    <origin xyz="0 0 -0.4"/><axis xyz="0 1 0"/>
    <limit effort="10" velocity="2" lower="-2" upper="2"/></joint>
  <link name="fore"><inertial><origin xyz="0 0 -0.15"/><mass value="1"/>
    <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.005"/></inertial></link>
  <joint name="flange" type="fixed"><parent link="fore"/><child link="tool"/>
    <origin xyz="0 0 -0.3"/></joint>
  <link name="tool"/>
</robot>"""


def edit(old, new, text=VALID):
    assert old in text, old
    return text.replace(old, new, 1)


def test_valid_urdf_loads():
    robot = load_urdf(VALID, 'two')
    assert isinstance(robot, ChainRobot)
    assert robot.joints == ('shoulder', 'elbow')
    assert robot.links == ('upper', 'fore')
    assert robot.tool_link == 'tool'
    np.testing.assert_array_equal(robot.tool_offset, [0, 0, -0.3])
    assert robot.viscous == (0.5, 0.0) and robot.coulomb == (0.1, 0.0)
    assert robot.position_limits == ((-3.0, 3.0), (-2.0, 2.0))
    assert robot.velocity_limits == (2.0, 2.0) and robot.torque_limits == (50.0, 10.0)
    assert robot.default_duration == 2.0 and robot.payload_kg == 0.0
    # No <mjopd> task: every joint moves a quarter of its range, in alternating directions.
    assert robot.default_start == (0.0, 0.0) and robot.default_goal == (1.5, -1.0)
    assert robot.n_joints == 2 and robot.coulomb_velocity == 0.01


def test_a_joint_named_as_the_tool_link_takes_the_links_frame():
    # Found by test_mutated_urdf_loads_or_refuses: pinocchio's getFrameId('tool') matched
    # the joint's frame and the link's and raised a ValueError (a traceback).
    robot = load_urdf(edit('joint name="shoulder"', 'joint name="tool"'), 'two')
    assert robot.joints == ('tool', 'elbow') and robot.tool_link == 'tool'
    np.testing.assert_array_equal(robot.tool_offset, [0, 0, -0.3])


def test_mjopd_element_gives_the_task():
    text = edit('<link name="base"/>', '<mjopd task_start="0.1 0.2" task_goal="1 -1" '
                'task_duration="3" payload_kg="2.5" description="a test"/><link name="base"/>')
    robot = load_urdf(text)
    assert robot.default_start == (0.1, 0.2) and robot.default_goal == (1.0, -1.0)
    assert robot.default_duration == 3.0 and robot.payload_kg == 2.5
    assert robot.description == 'a test'


REFUSALS = [
    ('not xml', 'not XML'),
    ('<robt/>', 'not <robot>'),
    ('<robot name="x"><link name="a"/></robot>', 'no actuated'),
    (edit('type="revolute"><parent link="upper"', 'type="prismatic"><parent link="upper"'),
     "joint 'elbow' is prismatic; only revolute and continuous joints are supported"),
    (edit('type="revolute"><parent link="upper"', 'type="floating"><parent link="upper"'),
     "joint 'elbow' is floating"),
    (edit('type="revolute"><parent link="upper"', 'type="planar"><parent link="upper"'),
     "joint 'elbow' is planar"),
    (edit('type="revolute"><parent link="upper"', 'type="screw"><parent link="upper"'),
     "joint 'elbow' has type 'screw'"),
    (edit('<axis xyz="0 1 0"/>\n    <limit effort="10"',
          '<axis xyz="0 1 0"/><mimic joint="shoulder"/>\n    <limit effort="10"'),
     "joint 'elbow' is a mimic joint"),
    (edit('effort="10" ', ''), "joint 'elbow' has no effort limit"),
    (edit('effort="10"', 'effort="0"'), "joint 'elbow' has an effort limit <= 0"),
    (edit('effort="10"', 'effort="-3"'), "joint 'elbow' has an effort limit <= 0"),
    (edit('velocity="2" lower="-2"', 'lower="-2"'), "joint 'elbow' has no velocity limit"),
    (edit('lower="-2" upper="2"', 'lower="2" upper="-2"'), "joint 'elbow' has lower limit"),
    (edit('<mass value="1"/>', '<mass value="0"/>'),
     "link 'fore' \\(moved by joint 'elbow'\\) has no positive mass"),
    (edit('<mass value="1"/>', '<mass value="-1"/>'), "link 'fore' has a negative mass"),
    (edit('ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.005"',
          'ixx="0.01" ixy="0.5" ixz="0" iyy="0.01" iyz="0" izz="0.005"'),
     "link 'fore' \\(moved by joint 'elbow'\\) has an inertia that is not positive definite"),
    (edit('<mass value="1"/>', '<mass value="nan"/>'), "link 'fore' mass.*not finite"),
    (edit('<origin xyz="0 0 -0.4"/>', '<origin xyz="0 inf -0.4"/>'),
     "joint 'elbow' <origin>: xyz='0 inf -0.4' is not finite"),
    (edit('<origin xyz="0 0 -0.4"/><axis xyz="0 1 0"/>',
          '<origin xyz="0 0 -0.4"/><axis xyz="0 0 0"/>'),
     "joint 'elbow' has an axis of zero length"),
    (edit('<origin xyz="0 0 -0.4"/><axis xyz="0 1 0"/>',
          '<origin xyz="0 0 -0.4"/><axis xyz="0 1 nan"/>'),
     "joint 'elbow' <axis>: xyz='0 1 nan' is not finite"),
    (edit('effort="10"', 'effort="inf"'), "joint 'elbow' limit: effort='inf' is not finite"),
    (edit('damping="0.5"', 'damping="nan"'), "joint 'shoulder' dynamics: damping='nan'"),
    (edit('damping="0.5"', 'damping="-0.5"'), "joint 'shoulder' has a negative damping"),
    (edit('izz="0.005"', 'izz="1e999"'), "link 'fore' inertia: izz='1e999' is not finite"),
    (edit('izz="0.005"', 'izz="abc"'), "link 'fore' inertia: izz='abc' is not 1 number"),
    (edit('<child link="fore"/>', '<child link="nowhere"/>'),
     "joint 'elbow' names a missing child link 'nowhere'"),
    (edit('<parent link="upper"/>', '<parent link="ghost"/>'),
     "joint 'elbow' names a missing parent link 'ghost'"),
    (edit('<link name="tool"/>', '<link name="tool"/><link name="stray"/>'),
     "more than one root link: 'base', 'stray'"),
    (edit('<link name="tool"/>', '<link name="tool"/><link name="side"/>'
          '<joint name="side_joint" type="continuous"><parent link="upper"/>'
          '<child link="side"/><limit effort="1" velocity="1"/></joint>').replace(
        '<link name="side"/>', '<link name="side"><inertial><mass value="1"/><inertia ixx="1" '
        'ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>'),
     "link 'upper' branches: joints 'elbow' and 'side_joint' both lead to actuated joints"),
    (edit('<child link="tool"/>', '<child link="upper"/>'),
     "link 'upper' is the child of two joints, 'shoulder' and 'flange'"),
    (edit('<link name="tool"/>', '<link name="tool"/><link name="tool"/>'),
     "two links are named 'tool'"),
    (edit('<link name="base"/>', '<mjopd task_start="0 9"/><link name="base"/>'),
     "joint 'elbow': the default task's start 9.0 is outside its limits"),
    (edit('<link name="base"/>', '<mjopd task_goal="0"/><link name="base"/>'),
     "task_goal='0' is not 2 number"),
    (edit('<link name="base"/>', '<mjopd task_duration="0"/><link name="base"/>'),
     'task_duration must be > 0'),
    (edit('<link name="base"/>', '<mjopd payload_kg="-1"/><link name="base"/>'),
     'payload_kg must be >= 0'),
]


@pytest.mark.parametrize(('text', 'message'), REFUSALS)
def test_refusals_name_the_element(text, message):
    with pytest.raises(UrdfError, match=message) as caught:
        load_urdf(text)
    text = str(caught.value)
    assert text.startswith('urdf: ') and '\n' not in text


def test_bytes_and_non_text():
    assert load_urdf(VALID.encode()).joints == ('shoulder', 'elbow')
    with pytest.raises(UrdfError, match='not UTF-8'):
        load_urdf(b'\xff\xfe<robot/>')
    with pytest.raises(UrdfError, match='expected URDF text'):
        load_urdf(42)


def _check(text):
    """Load ``text``: a valid ChainRobot or a one-line UrdfError, nothing else."""
    try:
        robot = load_urdf(text)
    except UrdfError as error:
        assert str(error).startswith('urdf: ') and '\n' not in str(error)
        return None
    assert robot.n_joints >= 1
    assert all(t > 0 for t in robot.torque_limits)
    for name in ('mass', 'com', 'inertia', 'rotation', 'translation', 'axis'):
        assert np.all(np.isfinite(getattr(robot.arrays, name)))
    assert np.all(robot.arrays.mass > 0)
    return robot


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.binary(max_size=300))
def test_random_bytes_never_crash(data):
    _check(data)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.text(alphabet='<>/="robt linkjoi ', max_size=200))
def test_random_tag_soup_never_crashes(text):
    _check(text)


_ELEMENTS = list(ElementTree.fromstring(VALID).iter())
_VALUES = ['nan', 'inf', '-inf', '-1', '0', '1e308', '1e400', 'abc', '', '1 2', '0x10', '1_0']


@st.composite
def mutations(draw):
    """Return VALID with 1-3 random edits: an attribute or element deleted or replaced."""
    root = ElementTree.fromstring(VALID)
    for _ in range(draw(st.integers(1, 3))):
        elements = list(root.iter())
        element = draw(st.sampled_from(elements))
        action = draw(st.sampled_from(['delete_attribute', 'set_attribute', 'delete_element',
                                       'set_word']))
        if action == 'delete_element':
            parents = [p for p in root.iter() if element in list(p)]
            if parents:
                parents[0].remove(element)
        elif element.attrib:
            key = draw(st.sampled_from(sorted(element.attrib)))
            if action == 'delete_attribute':
                del element.attrib[key]
            elif action == 'set_attribute':
                words = element.attrib[key].split() or ['']
                index = draw(st.integers(0, len(words) - 1))
                words[index] = draw(st.sampled_from(_VALUES))
                element.attrib[key] = ' '.join(words)
            else:
                element.attrib[key] = draw(st.sampled_from(
                    ['revolute', 'continuous', 'fixed', 'prismatic', 'base', 'upper', 'fore',
                     'tool', 'shoulder']))
    return ElementTree.tostring(root, encoding='unicode')


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(mutations())
def test_mutated_urdf_loads_or_refuses(text):
    _check(text)


@pytest.mark.parametrize('name', catalog.SHIPPED)
def test_shipped_mutations_of_numbers(name):
    """Every number of a shipped URDF set to nan is refused (one at a time, sampled)."""
    text = catalog.robot_path(name).read_text()
    body = text.index('<robot')
    numbers = [m for m in re.finditer(r'(?<=")-?[0-9.e+-]+(?=")', text) if m.start() > body]
    assert len(numbers) > 20
    for match in numbers[::7]:
        mutated = text[:match.start()] + 'nan' + text[match.end():]
        with pytest.raises(UrdfError, match='not finite'):
            load_urdf(mutated)


def test_catalog_and_describe():
    assert catalog.SHIPPED == ('paper_2dof', 'ur5e', 'panda')
    with pytest.raises(ValueError, match='paper_2dof, ur5e, panda'):
        catalog.load_robot('kuka')
    for name in catalog.SHIPPED:
        path = catalog.robot_path(name)
        assert path.is_file() and path.name == f'{name}.urdf'
        entry = json.loads(json.dumps(catalog.describe(name)))
        assert set(entry) == {'name', 'urdf', 'joints', 'torque_limits', 'payload_kg',
                              'default_task'}
        assert set(entry['default_task']) == {'start', 'goal', 'duration'}
        assert pathlib.Path(entry['urdf']).is_absolute()
        n = len(entry['joints'])
        assert len(entry['torque_limits']) == n == len(entry['default_task']['start'])
        assert len(entry['default_task']['goal']) == n
        assert entry['default_task']['duration'] == 2.0
    ur5e = catalog.describe('ur5e')
    assert ur5e['joints'][0] == 'shoulder_pan_joint' and ur5e['payload_kg'] == 5.0
    assert ur5e['torque_limits'] == [150.0, 150.0, 150.0, 28.0, 28.0, 28.0]
    panda = catalog.describe('panda')
    assert panda['joints'] == [f'panda_joint{i}' for i in range(1, 8)]
    assert panda['payload_kg'] == 3.0
    assert catalog.load_robot('panda').tool_link == 'panda_link8'
    assert catalog.load_robot('ur5e').tool_link == 'tool0'


@pytest.mark.parametrize('name', catalog.SHIPPED)
def test_default_tasks_move_every_joint_within_limits(name):
    robot = catalog.load_robot(name)
    for (lo, hi), s, g in zip(robot.position_limits, robot.default_start, robot.default_goal):
        assert lo <= s <= hi and lo <= g <= hi
        assert s != g
    assert all(math.isfinite(v) for v in robot.velocity_limits)


@pytest.mark.parametrize('limits, velocities, start, goal', [
    ([(-3.0, 3.0), (-2.0, 2.0)], [2.0, 2.0], [0.0, 0.0], [1.5, -1.0]),
    # A continuous joint moves 0.5 rad; a slow joint no faster than its velocity limit.
    ([(-math.inf, math.inf), (-2.0, 2.0)], [2.0, 0.1875], [0.0, 0.0], [0.5, -0.2]),
    # A start clipped to the limits; a move that would leave them goes the other way.
    ([(0.5, 2.5), (0.0, 2.0)], [9.0, 9.0], [0.5, 0.0], [1.0, 0.5]),
])
def test_the_default_task_moves_every_joint_within_its_limits(limits, velocities, start, goal):
    from mjopd_ros.robots.urdf import default_task, PEAK_VELOCITY

    s, g = default_task(limits, velocities, duration=2.0)
    np.testing.assert_allclose(s, start)
    np.testing.assert_allclose(g, goal)
    for (lo, hi), v, a, b in zip(limits, velocities, s, g):
        assert lo <= a <= hi and lo <= b <= hi and abs(b - a) > 0
        assert PEAK_VELOCITY * abs(b - a) / 2.0 <= v + 1e-12
