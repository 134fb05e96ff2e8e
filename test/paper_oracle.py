"""
The test oracle of the paper's arm: its closed-form equations (docs/design.md section 3).

The package integrates the paper's arm as every robot, from robots/paper_2dof.urdf
(:mod:`mjopd_ros.core.chain`); these are the equations the tests hold it to
(:func:`oracle_of` gives the oracle of a chain model of the arm). The paper's 2-DOF
direct-drive arm is ref. [18], Kelly et al.'s prototype.

``M(q) qdd + C(q, qd) qd + g(q) + f(qd) = tau`` with ``q = 0`` hanging straight
down. The vectorized functions take arrays of shape (..., 2) and broadcast
over any batch of states.

Coulomb friction, off by default, is smoothed as
``fc * tanh(qd / coulomb_velocity)`` (``coulomb_velocity`` = 0.01 rad/s by
default); with it on, use more substeps.
"""

from dataclasses import dataclass, field, fields, replace

import numpy as np

JOINT_NAMES = ('joint1', 'joint2')

#: The friction models of :meth:`RobotModel.with_friction`, the default first.
FRICTION_MODES = ('viscous', 'none', 'coulomb', 'both')


@dataclass(frozen=True)
class RobotModel:
    """
    Link, friction and actuator parameters of the 2-DOF arm.

    Attributes
    ----------
    l1, lc1, lc2 : float
        Link 1 length and centre-of-mass distances (m).
    m1, m2 : float
        Link masses (kg).
    i1, i2 : float
        Link inertias about their centres of mass (kg m^2).
    gravity : float
        Gravitational acceleration (m/s^2).
    viscous : tuple of float
        Viscous friction per joint (N m s/rad).
    coulomb : tuple of float
        Coulomb friction per joint (N m); zero (off) by default.
    coulomb_velocity : float
        Smoothing velocity of the Coulomb term (rad/s).
    torque_limits : tuple of float
        Actuator limits |tau| <= limit (N m).

    """

    l1: float = 0.45
    lc1: float = 0.091
    lc2: float = 0.048
    m1: float = 23.902
    m2: float = 3.880
    i1: float = 1.266
    i2: float = 0.093
    gravity: float = 9.81
    viscous: tuple = field(default=(2.288, 0.175))
    coulomb: tuple = field(default=(0.0, 0.0))
    coulomb_velocity: float = 0.01
    torque_limits: tuple = field(default=(150.0, 15.0))

    def __post_init__(self):
        """Validate every parameter; raise ValueError naming the bad one."""
        for f in fields(self):
            value = getattr(self, f.name)
            values = value if isinstance(value, tuple) else (value,)
            if isinstance(value, tuple) and len(value) != 2:
                raise ValueError(f'{f.name} needs 2 values, got {len(value)}')
            for v in values:
                if not np.isfinite(v) or v < 0:
                    raise ValueError(f'{f.name} must be finite and >= 0, got {value}')
        for name in ('l1', 'm1', 'm2', 'i1', 'i2', 'coulomb_velocity'):
            if getattr(self, name) <= 0:
                raise ValueError(f'{name} must be positive, got {getattr(self, name)}')

    @property
    def name(self):
        """Return the shipped name of this arm, ``paper_2dof``."""
        return 'paper_2dof'

    @property
    def joints(self):
        """Return the joint names, base to tip (``joint1``, ``joint2``)."""
        return JOINT_NAMES

    @property
    def n_joints(self):
        """Return the number of joints (2)."""
        return len(JOINT_NAMES)

    @property
    def payload_kg(self):
        """Return the rated payload (kg): none is published for this prototype, so 0."""
        return 0.0

    def with_friction(self, mode):
        """
        Return a copy with friction ``mode`` in {'viscous', 'none', 'coulomb', 'both'}.

        'viscous' is the default model, 'none' removes all friction,
        'coulomb' keeps only the smoothed Coulomb term and 'both' has both.
        """
        default = RobotModel()
        modes = {
            'viscous': (default.viscous, (0.0, 0.0)),
            'none': ((0.0, 0.0), (0.0, 0.0)),
            'coulomb': ((0.0, 0.0), COULOMB_DEFAULT),
            'both': (default.viscous, COULOMB_DEFAULT),
        }
        if mode not in modes:
            raise ValueError(f'friction must be one of {sorted(modes)}, got {mode!r}')
        viscous, coulomb = modes[mode]
        return replace(self, viscous=viscous, coulomb=coulomb)


COULOMB_DEFAULT = (7.17, 1.734)


def oracle_of(robot):
    """Return the closed-form model of a chain model of the paper's arm (its friction, limits)."""
    assert robot.name == 'paper_2dof', robot.name
    return RobotModel(viscous=tuple(robot.viscous), coulomb=tuple(robot.coulomb),
                      coulomb_velocity=float(robot.coulomb_velocity),
                      torque_limits=tuple(robot.torque_limits))


def chain_hold(robot, q, v, tau, period, substeps):
    """Return ``(q, v)`` after one hold interval of the package's compiled chain integrator."""
    from mjopd_ros.core.chain import make_work
    from mjopd_ros.core.chain_rollout import chain_hold_interval, scratch

    q = np.array(q, dtype=float)
    v = np.array(v, dtype=float)
    n = q.shape[0]
    chain_hold_interval(robot.arrays, np.asarray(robot.viscous, dtype=float),
                        np.asarray(robot.coulomb, dtype=float), float(robot.coulomb_velocity),
                        q, v, np.asarray(tau, dtype=float), period, substeps, scratch(n),
                        make_work(n))
    return q, v


def mass_matrix(model, q):
    """
    Return M(q), shape (..., 2, 2).

    Parameters
    ----------
    model : RobotModel
        Arm parameters.
    q : array_like
        Joint positions, shape (..., 2).

    """
    q = np.asarray(q, dtype=float)
    m = model
    c2 = np.cos(q[..., 1])
    m11 = m.m1 * m.lc1 ** 2 + m.m2 * (m.l1 ** 2 + m.lc2 ** 2 + 2 * m.l1 * m.lc2 * c2) \
        + m.i1 + m.i2
    m12 = m.m2 * (m.lc2 ** 2 + m.l1 * m.lc2 * c2) + m.i2
    m22 = np.full_like(m11, m.m2 * m.lc2 ** 2 + m.i2)
    return np.stack([np.stack([m11, m12], axis=-1), np.stack([m12, m22], axis=-1)], axis=-2)


def coriolis_matrix(model, q, qd):
    """
    Return C(q, qd) such that C qd = [-h (2 qd1 qd2 + qd2^2), h qd1^2], shape (..., 2, 2).

    This factorization makes dM/dt - 2C skew-symmetric.
    """
    q = np.asarray(q, dtype=float)
    qd = np.asarray(qd, dtype=float)
    h = model.m2 * model.l1 * model.lc2 * np.sin(q[..., 1])
    c11 = -h * qd[..., 1]
    c12 = -h * (qd[..., 0] + qd[..., 1])
    c21 = h * qd[..., 0]
    c22 = np.zeros_like(c11)
    return np.stack([np.stack([c11, c12], axis=-1), np.stack([c21, c22], axis=-1)], axis=-2)


def coriolis_torque(model, q, qd):
    """Return C(q, qd) qd, shape (..., 2)."""
    q = np.asarray(q, dtype=float)
    qd = np.asarray(qd, dtype=float)
    h = model.m2 * model.l1 * model.lc2 * np.sin(q[..., 1])
    return np.stack([-h * (2 * qd[..., 0] * qd[..., 1] + qd[..., 1] ** 2),
                     h * qd[..., 0] ** 2], axis=-1)


def gravity_torque(model, q):
    """Return g(q), shape (..., 2)."""
    q = np.asarray(q, dtype=float)
    m = model
    g12 = m.m2 * m.lc2 * m.gravity * np.sin(q[..., 0] + q[..., 1])
    g1 = (m.m1 * m.lc1 + m.m2 * m.l1) * m.gravity * np.sin(q[..., 0]) + g12
    return np.stack([g1, g12], axis=-1)


def potential_energy(model, q):
    """Return the potential energy (zero with the arm hanging straight down), shape (...)."""
    q = np.asarray(q, dtype=float)
    m = model
    y1 = -m.lc1 * np.cos(q[..., 0])
    y2 = -m.l1 * np.cos(q[..., 0]) - m.lc2 * np.cos(q[..., 0] + q[..., 1])
    return m.gravity * (m.m1 * (y1 + m.lc1) + m.m2 * (y2 + m.l1 + m.lc2))


def kinetic_energy(model, q, qd):
    """Return 0.5 qd^T M(q) qd, shape (...)."""
    qd = np.asarray(qd, dtype=float)
    mm = mass_matrix(model, q)
    return 0.5 * np.einsum('...i,...ij,...j->...', qd, mm, qd)


def friction_torque(model, qd):
    """Return f(qd) = fv qd + fc tanh(qd / coulomb_velocity), shape (..., 2)."""
    qd = np.asarray(qd, dtype=float)
    fv = np.asarray(model.viscous)
    fc = np.asarray(model.coulomb)
    return fv * qd + fc * np.tanh(qd / model.coulomb_velocity)


def forward_dynamics(model, q, qd, tau):
    """
    Return qdd = M^-1 (tau - C qd - g - f), shape (..., 2).

    Parameters
    ----------
    model : RobotModel
        Arm parameters.
    q, qd, tau : array_like
        Positions, velocities and applied torques, shape (..., 2).

    """
    rhs = (np.asarray(tau, dtype=float) - coriolis_torque(model, q, qd)
           - gravity_torque(model, q) - friction_torque(model, qd))
    return np.linalg.solve(mass_matrix(model, q), rhs[..., None])[..., 0]
