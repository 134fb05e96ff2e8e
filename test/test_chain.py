"""core/chain.py against Pinocchio, the paper's equations, energy and gravity balance."""

import math

from mjopd_ros.core import chain
from mjopd_ros.robots.catalog import load_robot, SHIPPED
from mjopd_ros.robots.models import paper_robot
from mjopd_ros.robots.urdf import load_urdf
from numba import njit
import numpy as np
import paper_oracle as paper
import pinocchio
import pytest

CONTINUOUS = """<robot name="c">
  <link name="base"/>
  <joint name="a" type="continuous"><parent link="base"/><child link="l1"/>
    <origin xyz="0.1 0.2 0.3" rpy="0.3 -0.2 0.1"/><axis xyz="0 0.6 0.8"/>
    <limit effort="10" velocity="3"/><dynamics damping="0.4" friction="0.3"/></joint>
  <link name="l1"><inertial><origin xyz="0.05 0 -0.1" rpy="0.1 0.2 0.3"/><mass value="2"/>
    <inertia ixx="0.03" ixy="0.001" ixz="0" iyy="0.02" iyz="0.002" izz="0.01"/></inertial></link>
  <joint name="b" type="revolute"><parent link="l1"/><child link="l2"/>
    <origin xyz="0 0 -0.4" rpy="0 0 0"/><axis xyz="1 0 0"/>
    <limit effort="5" velocity="3" lower="-2" upper="2"/><dynamics damping="0.1"/></joint>
  <link name="l2"><inertial><origin xyz="0 0.1 -0.05"/><mass value="1"/>
    <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.005"/></inertial></link>
  <joint name="c" type="continuous"><parent link="l2"/><child link="l3"/>
    <origin xyz="0 0.3 0"/><axis xyz="0 0 -1"/><limit effort="2" velocity="3"/></joint>
  <link name="l3"><inertial><mass value="0.5"/>
    <inertia ixx="0.002" ixy="0" ixz="0" iyy="0.002" iyz="0" izz="0.001"/></inertial></link>
  <joint name="tip" type="fixed"><parent link="l3"/><child link="tool"/>
    <origin xyz="0 0 0.1"/></joint>
  <link name="tool"><inertial><mass value="0.2"/>
    <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/></inertial></link>
</robot>"""


def robots():
    """Return every shipped robot plus a small one with continuous joints."""
    return [load_robot(name) for name in SHIPPED] + [load_urdf(CONTINUOUS, 'continuous')]


@pytest.fixture(scope='module', params=[*SHIPPED, 'continuous'])
def robot(request):
    if request.param == 'continuous':
        return load_urdf(CONTINUOUS, 'continuous')
    return load_robot(request.param)


def pin_model(robot):
    model = pinocchio.buildModelFromXML(robot.urdf)
    return model, model.createData()


def pin_q(model, q):
    """Return Pinocchio's configuration of angles q (cos, sin for continuous joints)."""
    out = []
    for joint, angle in zip(model.joints[1:], q):
        out.extend((math.cos(angle), math.sin(angle)) if joint.nq == 2 else (angle,))
    return np.array(out)


def random_state(rng, robot):
    n = robot.n_joints
    lower = np.array([max(lo, -math.pi) for lo, _ in robot.position_limits])
    upper = np.array([min(hi, math.pi) for _, hi in robot.position_limits])
    q = rng.uniform(lower, upper)
    v = rng.normal(0.0, 2.0, n)
    tau = rng.uniform(-1.0, 1.0, n) * np.array(robot.torque_limits)
    return q, v, tau


def test_aba_equals_pinocchio(robot):
    model, data = pin_model(robot)
    rng = np.random.default_rng(17)
    work = chain.make_work(robot.n_joints)
    qdd = np.empty(robot.n_joints)
    for _ in range(200):
        q, v, tau = random_state(rng, robot)
        reference = pinocchio.aba(model, data, pin_q(model, q), v, tau)
        chain.aba(robot.arrays, q, v, tau, qdd, work)
        assert np.max(np.abs(qdd - reference)) <= 1e-10 * np.max(np.abs(reference))


def test_rnea_gravity_equals_pinocchio(robot):
    model, data = pin_model(robot)
    rng = np.random.default_rng(3)
    work = chain.make_work(robot.n_joints)
    out = np.empty(robot.n_joints)
    zero = np.zeros(robot.n_joints)
    for _ in range(50):
        q, _, _ = random_state(rng, robot)
        reference = pinocchio.rnea(model, data, pin_q(model, q), zero, zero)
        chain.rnea_gravity(robot.arrays, q, out, work)
        assert np.max(np.abs(out - reference)) <= 1e-10 * np.max(np.abs(reference))


def test_forward_dynamics_subtracts_damping_and_friction(robot):
    model, data = pin_model(robot)
    rng = np.random.default_rng(5)
    robot = robot.with_friction_scale(1.0, 1.0)
    for _ in range(50):
        q, v, tau = random_state(rng, robot)
        v[0] = 0.003  # inside the tanh's smoothing band
        effective = (tau - np.array(robot.viscous) * v
                     - np.array(robot.coulomb) * np.tanh(v / 0.01))
        reference = pinocchio.aba(model, data, pin_q(model, q), v, effective)
        qdd = chain.forward_dynamics(robot, q, v, tau)
        assert np.max(np.abs(qdd - reference)) <= 1e-10 * np.max(np.abs(reference))


def test_paper_arm_urdf_equals_section_3():
    robot = load_robot('paper_2dof')
    model, data = pin_model(robot)
    arm = paper.RobotModel()  # The closed form (the tests' oracle).
    rng = np.random.default_rng(11)
    assert robot.joints == paper.JOINT_NAMES
    assert robot.torque_limits == arm.torque_limits
    assert robot.viscous == arm.viscous and robot.coulomb == paper.COULOMB_DEFAULT
    assert paper_robot().coulomb == (0.0, 0.0)  # The paper's model: viscous only.
    assert robot.default_start == (0.0, 0.0)
    assert robot.default_goal == (math.pi / 4, math.pi / 8)
    assert robot.default_duration == 2.0 and robot.payload_kg == 0.0
    zero = np.zeros(2)
    for _ in range(100):
        q = rng.uniform(-math.pi, math.pi, 2)
        qd = rng.normal(0.0, 3.0, 2)
        pq = pin_q(model, q)
        m = pinocchio.crba(model, data, pq)
        m = np.triu(m) + np.triu(m, 1).T
        np.testing.assert_allclose(m, paper.mass_matrix(arm, q), rtol=0, atol=1e-12)
        g = pinocchio.rnea(model, data, pq, zero, zero)
        np.testing.assert_allclose(g, paper.gravity_torque(arm, q), rtol=0, atol=1e-12)
        cqd = pinocchio.rnea(model, data, pq, qd, zero) - g
        np.testing.assert_allclose(cqd, paper.coriolis_torque(arm, q, qd), rtol=0, atol=1e-12)
        tau = rng.uniform(-10, 10, 2)
        np.testing.assert_allclose(chain.forward_dynamics(robot, q, qd, tau),
                                   paper.forward_dynamics(paper.oracle_of(robot), q, qd, tau),
                                   rtol=1e-12, atol=1e-12)


@njit(cache=True)
def _rk4(arrays, q, v, tau, dt, steps, work):
    """Integrate the rigid chain (constant tau) with classical RK4; return q(t), v(t)."""
    n = q.shape[0]
    qs = np.empty((steps + 1, n))
    vs = np.empty((steps + 1, n))
    k1 = np.empty(n)
    k2 = np.empty(n)
    k3 = np.empty(n)
    k4 = np.empty(n)
    qt = np.empty(n)
    vt = np.empty(n)
    qs[0] = q
    vs[0] = v
    for s in range(steps):
        chain.aba(arrays, q, v, tau, k1, work)
        for i in range(n):
            qt[i] = q[i] + 0.5 * dt * v[i]
            vt[i] = v[i] + 0.5 * dt * k1[i]
        chain.aba(arrays, qt, vt, tau, k2, work)
        v2 = vt.copy()
        for i in range(n):
            qt[i] = q[i] + 0.5 * dt * v2[i]
            vt[i] = v[i] + 0.5 * dt * k2[i]
        chain.aba(arrays, qt, vt, tau, k3, work)
        v3 = vt.copy()
        for i in range(n):
            qt[i] = q[i] + dt * v3[i]
            vt[i] = v[i] + dt * k3[i]
        chain.aba(arrays, qt, vt, tau, k4, work)
        for i in range(n):
            q[i] += dt / 6.0 * (v[i] + 2.0 * v2[i] + 2.0 * v3[i] + vt[i])
            v[i] += dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
        qs[s + 1] = q
        vs[s + 1] = v
    return qs, vs


@pytest.mark.parametrize('name', SHIPPED)
def test_energy_is_conserved_without_friction(name):
    """Zero damping, friction and torque: energy drifts < 1e-6 relative over 2 s (RK4)."""
    robot = load_robot(name)
    model, data = pin_model(robot)
    n = robot.n_joints
    q0 = np.array(robot.default_start) + 0.3
    v0 = np.full(n, 0.5)
    qs, vs = _rk4(robot.arrays, q0.copy(), v0.copy(), np.zeros(n), 0.25e-3, 8000,
                  chain.make_work(n))
    energy = []
    kinetic = []
    for q, v in zip(qs[::50], vs[::50]):
        pq = pin_q(model, q)
        kinetic.append(pinocchio.computeKineticEnergy(model, data, pq, v))
        energy.append(kinetic[-1] + pinocchio.computePotentialEnergy(model, data, pq))
    energy = np.array(energy)
    scale = max(np.max(kinetic), np.max(np.abs(energy)))
    assert np.max(np.abs(energy - energy[0])) < 1e-6 * scale


@pytest.mark.parametrize('name', SHIPPED)
def test_gravity_torque_holds_the_arm_still(name):
    robot = load_robot(name)
    model, data = pin_model(robot)
    n = robot.n_joints
    q0 = np.array(robot.default_goal)
    g = pinocchio.rnea(model, data, pin_q(model, q0), np.zeros(n), np.zeros(n))
    qs, _ = _rk4(robot.arrays, q0.copy(), np.zeros(n), g, 0.25e-3, 4000, chain.make_work(n))
    assert np.max(np.abs(qs - q0)) < 1e-9


def test_payload_and_friction_scale():
    robot = load_robot('ur5e')
    model, data = pin_model(robot)
    heavy = robot.with_payload(5.0)
    assert heavy.arrays.mass[-1] == pytest.approx(robot.arrays.mass[-1] + 5.0)
    assert robot.with_payload(0.0) is robot
    # Reference: the same point mass appended to Pinocchio's last body.
    last = model.njoints - 1
    model.appendBodyToJoint(last, pinocchio.Inertia.FromSphere(5.0, 0.0),
                            pinocchio.SE3(np.eye(3), np.array(robot.tool_offset)))
    data = model.createData()
    rng = np.random.default_rng(2)
    for _ in range(20):
        q, v, tau = random_state(rng, robot)
        np.testing.assert_allclose(chain.forward_dynamics(heavy, q, v, tau),
                                   pinocchio.aba(model, data, q, v, tau), rtol=1e-10,
                                   atol=1e-10)
    panda = load_robot('panda')
    scaled = panda.with_friction_scale(np.linspace(0.5, 1.5, 7), 2.0)
    assert scaled.viscous == pytest.approx(0.003 * np.linspace(0.5, 1.5, 7))
    assert scaled.coulomb == pytest.approx((0.4,) * 7)
    with pytest.raises(ValueError, match='viscous_scale needs 7 values'):
        panda.with_friction_scale((1.0, 2.0), 1.0)
    with pytest.raises(ValueError, match='payload mass'):
        panda.with_payload(-1.0)


def test_aba_allocates_nothing_and_reuses_work():
    robot = load_robot('panda')
    work = chain.make_work(robot.n_joints)
    assert work.shape == (7, chain.WORK_COLUMNS)
    q = np.array(robot.default_start)
    first = np.empty(7)
    second = np.empty(7)
    chain.aba(robot.arrays, q, np.ones(7), np.zeros(7), first, work)
    chain.aba(robot.arrays, q, np.ones(7), np.zeros(7), second, work)
    assert np.array_equal(first, second)
