"""
Sensing and actuation on the free-running plant (docs/design.md section 7, ``lockstep: false``).

The free-running plant runs the stages of :mod:`mjopd_ros.core.closed_loop` as one
continuous stream from its start or last reset. Driven by a controller that answers every
``joint_states`` before the next step, it equals the in-process closed loop of the same
seed bit for bit: what ``joint_states`` carries is the closed loop's (qm, vm), and a
recorded rollout (``executed_trajectory``) holds its true state and applied torque. First
the arm's stream alone (:class:`mjopd_ros.ros.arm.SimulatedArm`, no rclpy), then the plant
node in this process, its callbacks called by hand (its timer never fires: no spinning).
"""

from dataclasses import replace
import math

from mjopd_ros.config import robot as robot_config
from mjopd_ros.config.plant import plant_config, robot_defaults
from mjopd_ros.core import closed_loop, control_law
from mjopd_ros.core.gains import preset as gains_preset
from mjopd_ros.core.rollout import for_robot
from mjopd_ros.core.sensing import Sensing
from mjopd_ros.core.ziegler_nichols import holding_gains
from mjopd_ros.robots.models import paper_task, robot_model
from mjopd_ros.ros.arm import SimulatedArm
import numpy as np
import pytest

SENSED = Sensing(encoder_counts=2 ** 17, position_noise=1e-5, velocity_estimate='difference',
                 velocity_filter_hz=100.0, command_delay=2, torque_rate_limit=1000.0)
SEED = 11


def _task(robot, sensing=SENSED, seed=SEED):
    if robot == 'paper_2dof':
        return paper_task(sensing=sensing, seed=seed, duration=0.3)
    return replace(for_robot(robot_model(robot), duration=0.3), sensing=sensing, seed=seed)


def _gains(task):
    """Return the (5, n) PD gains matrix of ``task`` (the paper's ZN-PD on the paper arm)."""
    kp, kd = gains_preset('zn-pd-paper') if len(task.joints) == 2 else holding_gains(task)
    limits = np.asarray(task.robot.torque_limits, dtype=float)
    return np.stack([np.asarray(kp, dtype=float), np.zeros(len(kp)),
                     np.asarray(kd, dtype=float), -limits, limits])


def _plant_values(task, robot):
    """Return the plant parameters (sensing, seed, start, period) of ``task``."""
    values = {f'sensing.{name}': value for name, value in task.sensing.as_dict().items()}
    values.update({'sensing.seed': task.seed, 'initial_positions': list(task.start),
                   'control_period': task.control_period})
    if robot != 'paper_2dof':
        values['robot'] = robot
    return values


class PD:
    """The PD law of the closed loop, fed what the plant published (its own state)."""

    def __init__(self, task):
        self.gains = _gains(task)
        self.trajectory = task.trajectory
        self.period = task.control_period
        n = len(task.joints)
        self.state, _ = closed_loop.state(n, 0)
        self.command = np.empty(n)

    def __call__(self, k, qm, vm):
        closed_loop.controller_command(control_law.PD.code, self.gains,
                                       self.trajectory.position[k],
                                       self.trajectory.velocity[k], np.asarray(qm, dtype=float),
                                       np.asarray(vm, dtype=float), self.period, self.state,
                                       self.command)
        return self.command.tolist()


class FreeArm(SimulatedArm):
    """A free-running arm without a node: the plant's attributes the stream reads."""

    lockstep = False
    _running = False

    def __init__(self, config):
        self._init_arm(len(config.joints))
        self._use_config(config)
        self._set_initial_state()
        self._start_stream()

    def step(self, command):
        """Do what the plant's timer does: actuate, integrate, advance; return the torque."""
        tau = self._stream_actuate(command)
        self._integrate(tau)
        assert not self._diverged()
        self._stream_advance()
        return tau


def _free_arm(task, robot):
    values = dict(robot_config.ROBOT_PARAMETERS, **_plant_values(task, robot))
    model = robot_config.node_robot(robot=values['robot'], description='')
    values = dict(robot_defaults(model), **values)
    values['joints'] = list(task.joints)
    return FreeArm(plant_config(values))


def test_noise_drawn_row_by_row_equals_the_rollout_draw():
    for seed, n, sigma in ((0, 2, 1e-5), (11, 6, 0.3), (2 ** 62, 7, 1.0)):
        whole = np.random.default_rng(seed).normal(0.0, sigma, size=(2001, n))
        rng = np.random.default_rng(seed)
        rows = np.array([rng.normal(0.0, sigma, size=n) for _ in range(2001)])
        assert np.array_equal(rows, whole)


def _pinocchio_gravity(task):
    """Return g(q_start) of a URDF robot by Pinocchio (the reference, rnea at rest)."""
    import pinocchio as pin
    model = pin.buildModelFromXML(task.robot.urdf)
    return pin.rnea(model, model.createData(), np.asarray(task.start, dtype=float),
                    np.zeros(model.nv), np.zeros(model.nv))


@pytest.mark.parametrize('robot', ['paper_2dof', 'ur5e'])
@pytest.mark.parametrize('sensing', [SENSED, Sensing()], ids=['sensed', 'ideal'])
def test_the_arm_stream_equals_the_closed_loop(robot, sensing):
    task = _task(robot, sensing)
    count, q, qd, tau, qm, vm, _ = closed_loop.run_closed_loop(task, _gains(task), False)
    n_samples = task.trajectory.n_samples
    assert count == n_samples
    arm = _free_arm(task, robot)
    law = PD(task)
    got = {name: np.empty((n_samples, len(task.joints)))
           for name in ('q', 'qd', 'tau', 'qm', 'vm')}
    for k in range(n_samples):
        got['qm'][k], got['vm'][k] = arm._measured()
        got['q'][k], got['qd'][k] = arm._positions(), arm._velocities()
        got['tau'][k] = arm.step(law(k, *arm._measured()))
    for name, reference in (('q', q), ('qd', qd), ('tau', tau), ('qm', qm), ('vm', vm)):
        assert np.array_equal(got[name], reference), name
    if sensing.ideal:
        assert np.array_equal(got['qm'], got['q'])
    else:
        assert not np.array_equal(got['qm'], got['q'])
        # The delay of 2: the actuator holds the arm at its start (docs/design.md section 10).
        held = _pinocchio_gravity(task) if robot == 'ur5e' else np.zeros(len(task.joints))
        assert np.allclose(tau[:2], [held, held], rtol=1e-12, atol=1e-9)
        assert robot != 'ur5e' or np.abs(held).max() > 1.0


def test_a_restarted_stream_starts_again_from_zero():
    task = _task('paper_2dof')
    arm = _free_arm(task, 'paper_2dof')
    first = arm._measured()[0].copy()
    for _ in range(5):
        arm.step([40.0, -20.0])
    arm._set_initial_state()
    arm._start_stream()
    assert arm._stream_k == 0
    assert np.array_equal(arm._measured()[0], first)  # noise row 0 again
    assert np.array_equal(arm._measured()[1], [0.0, 0.0])  # r_0 = 0
    assert np.array_equal(arm._history, np.zeros((3, 2)))
    assert arm.step([40.0, -20.0]) == [0.0, 0.0]  # the delay's zeros again


def test_the_stream_restarts_only_when_its_settings_change():
    arm = _free_arm(_task('paper_2dof'), 'paper_2dof')
    for _ in range(3):
        arm.step([1.0, 1.0])
    arm._use_config(replace(arm.config, substeps=8))  # Not a setting of the stream.
    arm._restart_stream_if_changed()
    assert arm._stream_k == 3
    arm._use_config(replace(arm.config, seed=SEED + 1))
    arm._restart_stream_if_changed()
    assert arm._stream_k == 0 and np.array_equal(arm._history, np.zeros((3, 2)))


# -- the plant node in this process -------------------------------------------------------

class Collector:
    """Stands in for a publisher: keeps what the plant publishes, decoded."""

    def __init__(self, message_type):
        self.message_type = message_type
        self.messages = []

    def publish(self, data):
        from rclpy.serialization import deserialize_message
        self.messages.append(deserialize_message(data, self.message_type))


@pytest.fixture
def free_plant():
    """Yield a function that builds a free-running Plant (this process, own context)."""
    from graph_fixtures import own_context
    from rclpy.parameter import Parameter
    from sensor_msgs.msg import JointState
    from trajectory_msgs.msg import JointTrajectory

    from mjopd_ros.nodes.plant import Plant

    with own_context() as (context, nodes):
        def build(values):
            overrides = [Parameter('lockstep', value=False)]
            overrides += [Parameter(name, value=value) for name, value in values.items()]
            plant = Plant(context=context, parameter_overrides=overrides)
            nodes.append(plant)
            plant._state_pub = Collector(JointState)
            plant._publish_bytes = plant._state_pub.publish  # (the per-step publish)
            plant._executed_pub = Collector(JointTrajectory)
            return plant

        yield build


def _reset(plant):
    from std_srvs.srv import Trigger
    response = plant.reset_callback(Trigger.Request(), Trigger.Response())
    assert response.success, response.message


def _command(plant, torques):
    from mjopd_ros.interface import cdr
    plant.command_callback(cdr.joint_state(plant._time_ns, plant.config.joints,
                                           effort=[float(t) for t in torques]))


def _plan(plant, start_ns, samples):
    from mjopd_ros.interface import cdr
    zeros = np.zeros((samples, plant._n))
    plant.plan_callback(cdr.joint_trajectory(start_ns, plant.config.joints, plant._dt_ns,
                                             zeros, zeros))


def _stamp(msg):
    from mjopd_ros.interface import names
    return names.stamp_ns(msg.header.stamp)


def _latest(plant):
    msg = plant._state_pub.messages[-1]
    return np.array(msg.position), np.array(msg.velocity), np.array(msg.effort)


@pytest.mark.ros
@pytest.mark.parametrize('robot', ['paper_2dof', 'ur5e'])
def test_the_free_running_plant_equals_the_closed_loop(free_plant, robot):
    task = _task(robot)
    count, q, qd, tau, qm, vm, _ = closed_loop.run_closed_loop(task, _gains(task), False)
    n_samples = task.trajectory.n_samples
    assert count == n_samples
    plant = free_plant(_plant_values(task, robot))
    for k in range(7):  # Some steps before the reset: the reset starts the stream again.
        _command(plant, 5.0 * np.ones(plant._n))
        plant.free_run_callback()
    states = plant._state_pub.messages
    del states[:]
    _reset(plant)
    t0 = plant._time_ns
    _plan(plant, t0 + plant._dt_ns, n_samples - 1)  # Recorded from stream sample 1 on.
    law = PD(task)
    for k in range(n_samples):
        assert len(states) == k + 1 and _stamp(states[-1]) == t0 + k * plant._dt_ns
        position, velocity, _ = _latest(plant)
        _command(plant, law(k, position, velocity))
        plant.free_run_callback()
    published = states[:n_samples]
    assert np.array_equal([m.position for m in published], qm)
    assert np.array_equal([m.velocity for m in published], vm)
    # Each step publishes the torque applied over the period before it.
    assert np.array_equal([m.effort for m in states[1:]], tau)
    record, = plant._executed_pub.messages
    assert len(record.points) == n_samples - 1
    assert np.array_equal([p.positions for p in record.points], q[1:])
    assert np.array_equal([p.velocities for p in record.points], qd[1:])
    assert np.array_equal([p.effort for p in record.points], tau[1:])


@pytest.mark.ros
def test_free_running_positions_are_encoder_counts(free_plant):
    counts = 4096
    plant = free_plant({'sensing.encoder_counts': counts})
    _reset(plant)
    step = 2 * math.pi / counts
    _plan(plant, plant._time_ns + plant._dt_ns, 150)
    for _ in range(200):
        _command(plant, [60.0, -30.0])
        plant.free_run_callback()
    positions = np.array([m.position for m in plant._state_pub.messages])
    assert np.array_equal(positions, step * np.rint(positions / step))
    assert len(np.unique(positions[:, 0])) > 10  # It moved over many counts.
    record, = plant._executed_pub.messages
    true = np.array([p.positions for p in record.points])
    assert not np.array_equal(true, step * np.rint(true / step))  # The record: the true state.
    assert np.all(np.abs(positions[1:151] - true) <= step / 2)


@pytest.mark.ros
@pytest.mark.parametrize('delay', [0, 3])
def test_free_running_command_delay_lags_the_applied_torque(free_plant, delay):
    plant = free_plant({'sensing.command_delay': delay, 'sensing.seed': 1})
    _reset(plant)
    _plan(plant, plant._time_ns + plant._dt_ns, 20)
    commands = [[0.5 * (k + 1), -0.25 * (k + 1)] for k in range(30)]
    for command in commands:
        _command(plant, command)
        plant.free_run_callback()
    applied = np.array([m.effort for m in plant._state_pub.messages[1:]])  # after each step
    expected = np.array([[0.0, 0.0]] * delay + commands[:len(commands) - delay])
    assert np.array_equal(applied, expected)
    record, = plant._executed_pub.messages
    assert np.array_equal([p.effort for p in record.points], expected[1:21])


@pytest.mark.ros
@pytest.mark.slow
def test_a_free_running_graph_with_an_encoder_publishes_counts():
    import os
    import subprocess

    from graph_fixtures import RosTestNode
    from sensor_msgs.msg import JointState

    from mjopd_ros.graph.bringup import GraphBringup
    from mjopd_ros.interface import qos

    counts = 4096
    step = 2 * math.pi / counts
    graph = GraphBringup(1, free_running=True, compose=True, stdout=subprocess.DEVNULL,
                         stderr=subprocess.DEVNULL,
                         node_parameters={'sensing.encoder_counts': counts,
                                          'sensing.command_delay': 1})
    graph.start()
    ros = None
    try:
        assert graph.wait_ready(60.0)
        ros = RosTestNode(f'mjopd_test_free_sensing_{os.getpid()}')
        states = []
        ros.node.create_subscription(JointState, '/joint_states', states.append, qos.burst())
        record = ros.wait(ros.client('').rollout_async(timeout=30.0), 40.0)
        assert record.ok and record.q.shape == (2001, 2)
        assert np.all(np.abs(record.q[-1] - record.q_des[-1]) < 0.05)
        assert not np.array_equal(record.q, step * np.rint(record.q / step))  # true state
        assert len(states) > 1000
        positions = np.array([m.position for m in states])
        assert np.array_equal(positions, step * np.rint(positions / step))
    finally:
        if ros is not None:
            ros.close()
        codes = graph.stop()
    assert set(codes.values()) == {0}
