"""core/planar.py: the planar fast path against Pinocchio, the paper's equations and ABA."""

from dataclasses import replace
import math

from mjopd_ros.core import chain, planar
from mjopd_ros.core import rollout
from mjopd_ros.core.chain_rollout import (chain_accelerations, chain_hold_interval,
                                          chain_rollout_kernel, scratch)
from mjopd_ros.robots.catalog import load_robot, SHIPPED
from mjopd_ros.robots.urdf import load_urdf
import numpy as np
# The closed form of the paper's arm, docs/design.md section 3 (the tests' oracle).
from paper_oracle import forward_dynamics as paper_forward_dynamics, RobotModel
import pinocchio
import pytest
from test_chain import pin_q


def rpy_matrix(r, p, y):
    """Return the URDF rotation ``Rz(y) Ry(p) Rx(r)``."""
    cr, sr, cp, sp, cy, sy = (math.cos(r), math.sin(r), math.cos(p), math.sin(p),
                              math.cos(y), math.sin(y))
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def numbers(values):
    return ' '.join(repr(float(x)) for x in values)


def inertial(rng, mass):
    """Return an ``<inertial>`` with a random frame, centre of mass and full inertia."""
    rotation = rpy_matrix(*rng.uniform(-math.pi, math.pi, 3))
    inertia = rotation @ np.diag(rng.uniform(0.05, 0.09, 3)) @ rotation.T
    i = [[float(x) for x in row] for row in inertia]
    return (f'<inertial><origin xyz="{numbers(rng.uniform(-0.2, 0.2, 3))}" '
            f'rpy="{numbers(rng.uniform(-1.0, 1.0, 3))}"/><mass value="{float(mass)!r}"/>'
            f'<inertia ixx="{i[0][0]!r}" ixy="{i[0][1]!r}" ixz="{i[0][2]!r}" '
            f'iyy="{i[1][1]!r}" iyz="{i[1][2]!r}" izz="{i[2][2]!r}"/></inertial>')


def planar_urdf(rng, n, tilt=0.0):
    """
    Return a random planar URDF of n joints (every axis parallel in the world at q = 0).

    The base origin is rotated, each joint frame turned at random with its axis written
    so that it stays parallel to the previous one (its sign flipped at random), every
    origin has a component along the axis, and a fixed tool link with a mass ends the
    chain. ``tilt`` (rad) turns the last axis out of parallel.
    """
    parts = ['<robot name="planar"><link name="base"/>']
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    for i in range(n):
        rpy = rng.uniform(-math.pi, math.pi, 3)
        if i > 0:
            axis = rng.choice([-1.0, 1.0]) * rpy_matrix(*rpy).T @ axis
        if i == n - 1 and tilt:
            side = np.cross(axis, rng.normal(size=3))
            axis = math.cos(tilt) * axis + math.sin(tilt) * side / np.linalg.norm(side)
        xyz = rng.uniform(-0.4, 0.4, 3) + rng.uniform(-0.3, 0.3) * axis
        kind = 'continuous' if rng.uniform() < 0.5 else 'revolute'
        limits = '' if kind == 'continuous' else ' lower="-3.2" upper="3.2"'
        parent = 'base' if i == 0 else f'l{i - 1}'
        parts.append(
            f'<joint name="j{i}" type="{kind}"><parent link="{parent}"/>'
            f'<child link="l{i}"/><origin xyz="{numbers(xyz)}" rpy="{numbers(rpy)}"/>'
            f'<axis xyz="{numbers(axis)}"/><limit effort="50" velocity="10"{limits}/>'
            f'<dynamics damping="{float(rng.uniform(0, 1))!r}" '
            f'friction="{float(rng.uniform(0, 1))!r}"/>'
            f'</joint><link name="l{i}">{inertial(rng, rng.uniform(0.5, 5.0))}</link>')
    parts.append(f'<joint name="tool_joint" type="fixed"><parent link="l{n - 1}"/>'
                 f'<child link="tool"/><origin xyz="{numbers(rng.uniform(-0.3, 0.3, 3))}" '
                 f'rpy="{numbers(rng.uniform(-1, 1, 3))}"/></joint>'
                 f'<link name="tool">{inertial(rng, 0.7)}</link></robot>')
    return ''.join(parts)


def with_gravity(robot, gravity, planar=True):
    """Return ``robot`` with its arrays rebuilt for ``gravity`` (planar path or not)."""
    a = robot.arrays
    arrays = chain.make_arrays(a.rotation, a.translation, a.axis, a.mass, a.com, a.inertia,
                               gravity, planar=planar)
    return replace(robot, arrays=arrays)


def pin_model(robot, gravity):
    model = pinocchio.buildModelFromXML(robot.urdf)
    model.gravity.linear = np.asarray(gravity, dtype=float)
    return model, model.createData()


def random_gravity(rng, robot):
    """Return a gravity vector of 9.81 m/s^2 with a component along the joint axes."""
    _, axes = planar.world_axes(robot.arrays.rotation, robot.arrays.axis)
    g = rng.normal(size=3)
    g = 9.81 * g / np.linalg.norm(g)
    assert abs(g @ axes[0]) > 0.5
    return g


def planar_qdd(arrays, q, v, tau):
    qdd = np.empty(q.shape[0])
    planar.planar_accelerations(arrays.plane, arrays.plane_gravity, q, v, tau, qdd,
                                chain.make_work(q.shape[0]))
    return qdd


CASES = [(seed, n) for seed, n in enumerate((2, 3, 4, 5, 2, 3, 4, 5))]


def check_against_pinocchio(seed, n):
    """Check a random planar chain's planar path against Pinocchio; return its axis signs."""
    rng = np.random.default_rng(100 + seed)
    for _ in range(20):  # a random draw may put gravity nearly in the plane: redraw
        robot = load_urdf(planar_urdf(rng, n), 'planar')
        try:
            gravity = random_gravity(rng, robot)
            break
        except AssertionError:
            continue
    robot = with_gravity(robot, gravity)
    assert robot.arrays.planar
    signs = robot.arrays.plane[:, planar.SIGN]
    model, data = pin_model(robot, gravity)
    worst = 0.0
    for _ in range(100):
        q = rng.uniform(-3.0, 3.0, n)
        v = rng.normal(0.0, 3.0, n)
        tau = rng.normal(0.0, 20.0, n)
        reference = pinocchio.aba(model, data, pin_q(model, q), v, tau)
        qdd = planar_qdd(robot.arrays, q, v, tau)
        worst = max(worst, np.max(np.abs(qdd - reference)) / np.max(np.abs(reference)))
    assert worst <= 1e-9
    return signs


@pytest.mark.parametrize('seed, n', CASES)
def test_planar_equals_pinocchio(seed, n):
    check_against_pinocchio(seed, n)


def test_random_chains_flip_axis_signs():
    flips = [np.any(check_against_pinocchio(seed, n) < 0) for seed, n in CASES[:4]]
    assert any(flips)


@pytest.mark.parametrize('n', (2, 4))
def test_chain_accelerations_dispatch_equals_pinocchio(n):
    """The rollouts' entry (damping, friction, then the planar path) against Pinocchio."""
    rng = np.random.default_rng(7 + n)
    robot = load_urdf(planar_urdf(rng, n), 'planar')
    assert robot.arrays.planar
    model, data = pin_model(robot, chain.GRAVITY)
    damping, friction = np.array(robot.viscous), np.array(robot.coulomb)
    assert np.all(friction > 0)
    qdd, tau_eff, work = np.empty(n), np.empty(n), chain.make_work(n)
    for _ in range(50):
        q, v, tau = rng.uniform(-3, 3, n), rng.normal(0, 0.02, n), rng.normal(0, 20, n)
        effective = tau - damping * v - friction * np.tanh(v / 0.01)
        reference = pinocchio.aba(model, data, pin_q(model, q), v, effective)
        chain_accelerations(robot.arrays, damping, friction, 0.01, q, v, tau, qdd, tau_eff,
                            work)
        assert np.max(np.abs(qdd - reference)) <= 1e-9 * np.max(np.abs(reference))


def perturbed_out_of_plane(robot, rng):
    """Return ``robot`` with its offsets along the axis and its inertia off the axis changed."""
    a = robot.arrays
    frames, axes = planar.world_axes(a.rotation, a.axis)
    z = axes[0]
    parents = np.concatenate([np.eye(3)[None], frames[:-1]])
    translation = a.translation + np.einsum(
        'nji,j->ni', parents, z) * rng.uniform(-1.0, 1.0, (a.mass.shape[0], 1))
    com = a.com + np.einsum('nji,j->ni', frames, z) * rng.uniform(-1.0, 1.0, (a.mass.shape[0], 1))
    inertia = a.inertia.copy()
    for i in range(a.mass.shape[0]):
        local_z = frames[i].T @ z  # the axis in body i's frame
        e1, e2 = planar.plane_basis(local_z)
        extra = rng.uniform(0.01, 0.05) * (np.outer(e1, local_z) + np.outer(local_z, e1)) \
            + rng.uniform(0.0, 0.2) * np.outer(e2, e2)
        inertia[i] = a.inertia[i] + extra  # products with the axis, a moment off it
    arrays = chain.make_arrays(a.rotation, translation, a.axis, a.mass, com, inertia,
                               a.gravity)
    return replace(robot, arrays=arrays)


def test_offsets_along_the_axis_and_inertia_products_do_not_matter():
    rng = np.random.default_rng(21)
    robot = load_urdf(planar_urdf(rng, 3), 'planar')
    other = perturbed_out_of_plane(robot, rng)
    assert other.arrays.planar
    assert not np.allclose(other.arrays.com, robot.arrays.com)
    assert not np.allclose(other.arrays.inertia, robot.arrays.inertia)
    np.testing.assert_allclose(other.arrays.plane, robot.arrays.plane, rtol=0, atol=1e-12)
    work, qdd, reference = chain.make_work(3), np.empty(3), np.empty(3)
    for _ in range(50):
        q, v, tau = rng.uniform(-3, 3, 3), rng.normal(0, 3, 3), rng.normal(0, 20, 3)
        chain.aba(robot.arrays, q, v, tau, reference, work)
        chain.aba(other.arrays, q, v, tau, qdd, work)  # the physics agrees ...
        assert np.max(np.abs(qdd - reference)) <= 1e-9 * np.max(np.abs(reference))
        fast = planar_qdd(other.arrays, q, v, tau)  # ... and so does the planar path
        assert np.max(np.abs(fast - reference)) <= 1e-9 * np.max(np.abs(reference))


def test_the_moment_about_the_axis_does_matter():
    """The check above can fail: a change the planar dynamics see changes the result."""
    rng = np.random.default_rng(22)
    robot = load_urdf(planar_urdf(rng, 3), 'planar')
    a = robot.arrays
    frames, axes = planar.world_axes(a.rotation, a.axis)
    local_z = frames[1].T @ axes[0]
    inertia = a.inertia.copy()
    inertia[1] += 0.05 * np.outer(local_z, local_z)
    heavier = chain.make_arrays(a.rotation, a.translation, a.axis, a.mass, a.com, inertia,
                                a.gravity)
    assert heavier.plane[1, planar.INERTIA] == pytest.approx(a.plane[1, planar.INERTIA] + 0.05)
    q, v, tau = rng.uniform(-3, 3, 3), rng.normal(0, 3, 3), rng.normal(0, 20, 3)
    assert np.max(np.abs(planar_qdd(heavier, q, v, tau) - planar_qdd(a, q, v, tau))) > 1e-3


def test_paper_arm_urdf_equals_the_closed_form():
    robot = load_robot('paper_2dof')
    assert robot.arrays.planar
    rng = np.random.default_rng(5)
    qdd, tau_eff, work = np.empty(2), np.empty(2), chain.make_work(2)
    for coulomb in ((0.0, 0.0), (7.17, 1.734)):
        arm = RobotModel(coulomb=coulomb)
        damping, friction = np.array(arm.viscous), np.array(arm.coulomb)
        for _ in range(200):
            q, v, tau = rng.uniform(-3, 3, 2), rng.normal(0, 2, 2), rng.normal(0, 20, 2)
            reference = paper_forward_dynamics(arm, q, v, tau)
            chain_accelerations(robot.arrays, damping, friction, 0.01, q, v, tau, qdd,
                                tau_eff, work)
            assert np.max(np.abs(qdd - reference)) <= 1e-9 * np.max(np.abs(reference))


def test_paper_arm_planar_parameters():
    """Both axes +y, the plane's gravity 9.81 m/s^2, the section 3 lengths and masses."""
    plane = load_robot('paper_2dof').arrays
    np.testing.assert_array_equal(plane.plane[:, planar.SIGN], [1.0, 1.0])
    np.testing.assert_allclose(plane.plane[:, planar.MASS], [23.902, 3.880])
    np.testing.assert_allclose(plane.plane[:, planar.INERTIA], [1.266, 0.093])
    np.testing.assert_allclose(np.hypot(plane.plane[:, planar.OFFSET_X],
                                        plane.plane[:, planar.OFFSET_Y]), [0.0, 0.45])
    np.testing.assert_allclose(np.hypot(plane.plane[:, planar.COM_X],
                                        plane.plane[:, planar.COM_Y]), [0.091, 0.048])
    assert np.linalg.norm(plane.plane_gravity) == pytest.approx(9.81)


@pytest.mark.parametrize('name', [s for s in SHIPPED if s != 'paper_2dof'])
def test_shipped_spatial_arms_are_not_planar(name):
    robot = load_robot(name)
    assert not robot.arrays.planar
    assert robot.arrays.plane.shape == (0, planar.PARAMETER_COLUMNS)


def test_an_axis_off_parallel_is_not_planar():
    rng = np.random.default_rng(31)
    text = planar_urdf(rng, 3, tilt=1e-6)
    assert not load_urdf(text, 'tilted').arrays.planar
    assert load_urdf(planar_urdf(np.random.default_rng(31), 3), 'straight').arrays.planar
    assert chain.make_arrays(*load_robot('paper_2dof').arrays[:7], planar=False).plane.shape \
        == (0, planar.PARAMETER_COLUMNS)


def test_ur5e_is_not_planar_but_its_first_two_joints_are_not_either():
    a = load_robot('ur5e').arrays
    assert not planar.is_planar(a.rotation[:2], a.axis[:2])
    assert planar.is_planar(a.rotation[1:3], a.axis[1:3])  # shoulder and elbow: parallel


def on_aba(robot):
    """Return ``robot`` on the general path (the articulated-body algorithm)."""
    return with_gravity(robot, robot.arrays.gravity, planar=False)


def test_paper_rollout_planar_equals_aba():
    robot = load_robot('paper_2dof')
    fast = rollout.simulate(rollout.for_robot(robot), [85500.0, 1600.0], [2000.0, 60.0])
    slow = rollout.simulate(rollout.for_robot(on_aba(robot)), [85500.0, 1600.0],
                            [2000.0, 60.0])
    assert fast.status == slow.status == 'completed'
    assert np.max(np.abs(fast.q - slow.q)) <= 1e-9
    assert np.max(np.abs(fast.tau - slow.tau)) <= 1e-6
    assert np.max(np.abs(fast.q[-1] - fast.q[0])) > 0.3  # it moved


@pytest.mark.parametrize('n', (3, 5))
def test_rollout_of_random_planar_chain_equals_aba(n):
    """3 joints: the rollout compiled for its size; 5: the one of any size."""
    rng = np.random.default_rng(40 + n)
    robot = load_urdf(planar_urdf(rng, n), 'planar').with_payload(0.5)
    assert robot.arrays.planar
    steps = 300
    q_des = np.tile(np.linspace(-0.5, 0.5, n), (steps, 1)) * np.linspace(0, 1, steps)[:, None]
    qd_des = np.gradient(q_des, 1e-3, axis=0)
    results = []
    for arrays in (robot.arrays, on_aba(robot).arrays):
        out = [np.zeros((steps, n)) for _ in range(3)]
        count = chain_rollout_kernel(
            arrays, np.array(robot.viscous), np.array(robot.coulomb), 0.01,
            np.array(robot.torque_limits), q_des, qd_des, np.full(n, 200.0), np.full(n, 20.0),
            np.zeros(n), 1e-3, 4, *out, scratch(n), chain.make_work(n))
        assert count == steps
        results.append(out)
    assert np.max(np.abs(results[0][0] - results[1][0])) <= 1e-9
    assert np.max(np.abs(results[0][0][-1])) > 0.05


@pytest.mark.parametrize('n', (2, 3, 4))
def test_hold_interval_planar_equals_aba(n):
    """2 and 3 joints: the integrator compiled for the size (SIZES); 4: any size."""
    rng = np.random.default_rng(50 + n)
    robot = load_urdf(planar_urdf(rng, n), 'planar')
    general = on_aba(robot)
    damping, friction = np.array(robot.viscous), np.array(robot.coulomb)
    q0, v0, tau = rng.uniform(-2, 2, n), rng.normal(0, 1, n), rng.normal(0, 5, n)
    ends = []
    for arrays in (robot.arrays, general.arrays):
        q, v = q0.copy(), v0.copy()
        for _ in range(50):
            chain_hold_interval(arrays, damping, friction, 0.01, q, v, tau, 1e-3, 4,
                                scratch(n), chain.make_work(n))
        ends.append((q, v))
    assert np.max(np.abs(ends[0][0] - ends[1][0])) <= 1e-9
    assert np.max(np.abs(ends[0][1] - ends[1][1])) <= 1e-7
    assert np.max(np.abs(ends[0][0] - q0)) > 1e-3


def test_payload_keeps_the_planar_parameters_current():
    robot = load_robot('paper_2dof')
    heavy = robot.with_payload(2.0)
    assert heavy.arrays.plane[1, planar.MASS] == pytest.approx(3.880 + 2.0)
    q, v, tau = np.array([0.3, -0.4]), np.array([1.0, 0.5]), np.array([5.0, 1.0])
    reference = np.empty(2)
    chain.aba(heavy.arrays, q, v, tau, reference, chain.make_work(2))
    np.testing.assert_allclose(planar_qdd(heavy.arrays, q, v, tau), reference, rtol=1e-10)
    assert not on_aba(robot).with_payload(2.0).arrays.planar


def test_make_work_fits_a_long_planar_chain():
    n = 120
    assert chain.make_work(n).shape == (n, planar.WORK_COLUMNS + n)
    assert chain.make_work(6).shape == (6, chain.WORK_COLUMNS)
