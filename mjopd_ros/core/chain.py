"""
Rigid-body dynamics of a fixed-base serial chain of revolute joints (docs/design.md section 6).

:class:`ChainArrays` holds the chain as Pinocchio models it after parsing a URDF (fixed
joints merged): per joint ``i`` the placement of its frame in its parent joint's frame,
its unit axis in its own frame and the spatial inertia of its body in that frame.
:func:`aba` is Featherstone's articulated-body algorithm in the conventions of
``pinocchio.aba`` (spatial vectors ordered linear then angular, body frames), compiled
with numba, written in scalar arithmetic over preallocated scratch (:func:`make_work`)
so that one call allocates nothing; it is the general path. For a planar chain (every
joint axis parallel) :func:`make_arrays` also fills the parameters of the faster exact
path of :mod:`mjopd_ros.core.planar`, which the rollouts of
:mod:`mjopd_ros.core.chain_rollout` take. It is rigid body only: :func:`forward_dynamics`
subtracts the joint damping and the smoothed Coulomb friction of section 6 first,
``M qdd + h = tau - damping qd - friction tanh(qd / 0.01)``.

:class:`ChainRobot` is a robot loaded from a URDF (see :mod:`mjopd_ros.robots.urdf`).
"""

from dataclasses import dataclass, replace
import math
from typing import NamedTuple

from mjopd_ros.core.planar import not_planar, planar_parameters
from mjopd_ros.core.planar import WORK_COLUMNS as PLANAR_WORK_COLUMNS
from numba import njit
import numpy as np

GRAVITY = (0.0, 0.0, -9.81)
"""Gravity in the base frame (m/s^2), docs/design.md section 6."""

COULOMB_VELOCITY = 0.01
"""Smoothing velocity of the Coulomb term ``friction tanh(qd / 0.01)`` (rad/s)."""

# Columns of one row of the scratch array of make_work() (one row per joint); every
# spatial quantity is in the base (world) frame at the base origin, like pinocchio.aba.
_R = 0      # world rotation of the joint frame, 9, row-major
_O = 9      # world position of the joint origin, 3
_S = 12     # motion subspace (o x z, z), 6
_V = 18     # spatial velocity (linear, angular), 6
_C = 24     # bias acceleration v x (S qd), 6
_IA = 30    # articulated inertia, 6 x 6 row-major, 36
_PA = 66    # articulated bias force, 6
_U = 72     # U = IA S, 6
_D = 78     # D = S^T U
_UU = 79    # u = tau - S^T pA
_A = 80     # spatial acceleration, 6
WORK_COLUMNS = 86


class ChainArrays(NamedTuple):
    """
    The chain's kinematics and inertias as float64 arrays (n joints, base to tip).

    Attributes
    ----------
    rotation : numpy.ndarray
        (n, 3, 3) rotation of joint i's frame in its parent joint's frame at q = 0.
    translation : numpy.ndarray
        (n, 3) origin of joint i's frame in its parent joint's frame (m).
    axis : numpy.ndarray
        (n, 3) unit joint axis in the joint's own frame.
    mass : numpy.ndarray
        (n,) body masses (kg).
    com : numpy.ndarray
        (n, 3) centres of mass in the joint frames (m).
    inertia : numpy.ndarray
        (n, 3, 3) rotational inertias about the centres of mass, joint-frame axes
        (kg m^2).
    gravity : numpy.ndarray
        (3,) gravity in the base frame (m/s^2).
    plane : numpy.ndarray
        (n, 7) the planar parameters of :func:`mjopd_ros.core.planar.planar_parameters`
        when every joint axis is parallel (the chain is planar), else (0, 7).
    plane_gravity : numpy.ndarray
        (2,) gravity in the plane (zeros if not planar).

    Build it with :func:`make_arrays` (``plane`` is derived from the other fields).

    """

    rotation: np.ndarray
    translation: np.ndarray
    axis: np.ndarray
    mass: np.ndarray
    com: np.ndarray
    inertia: np.ndarray
    gravity: np.ndarray
    plane: np.ndarray
    plane_gravity: np.ndarray

    @property
    def planar(self):
        """Return True for a chain whose joint axes are all parallel (the faster path)."""
        return self.plane.shape[0] > 0


def make_arrays(rotation, translation, axis, mass, com, inertia, gravity=GRAVITY,
                planar=True):
    """
    Return a :class:`ChainArrays` of float64 arrays; ValueError on a bad shape or axis.

    With ``planar`` (the default) a chain whose joint axes are all parallel gets its
    planar parameters (:mod:`mjopd_ros.core.planar`); False keeps it on :func:`aba`.
    """
    fields = [np.ascontiguousarray(a, dtype=np.float64) for a in (
        rotation, translation, axis, mass, com, inertia, gravity)]
    arrays = ChainArrays(*fields, *not_planar())
    n = arrays.mass.shape[0] if arrays.mass.ndim == 1 else -1
    shapes = {'rotation': (n, 3, 3), 'translation': (n, 3), 'axis': (n, 3), 'mass': (n,),
              'com': (n, 3), 'inertia': (n, 3, 3), 'gravity': (3,)}
    for name, shape in shapes.items():
        if getattr(arrays, name).shape != shape or n < 1:
            raise ValueError(f'chain: {name} has shape {getattr(arrays, name).shape}, '
                             f'expected {shape}')
    if not np.allclose(np.linalg.norm(arrays.axis, axis=1), 1.0, rtol=0, atol=1e-12):
        raise ValueError('chain: every joint axis must be a unit vector')
    if not planar:
        return arrays
    return arrays._replace(**dict(zip(('plane', 'plane_gravity'), planar_parameters(*fields))))


def make_work(n):
    """Return the scratch array of :func:`aba`, :func:`rnea_gravity` and the planar path."""
    return np.zeros((n, max(WORK_COLUMNS, PLANAR_WORK_COLUMNS + n)))


@njit(cache=True, inline='always')
def _kinematics(arrays, i, qi, w):
    """
    Write joint i's world rotation, origin and motion subspace into row i of w.

    R_i = R_{i-1} R0_i Rot(axis_i, q_i), o_i = o_{i-1} + R_{i-1} t_i, z_i = R_{i-1} R0_i a_i.
    """
    ax = arrays.axis[i, 0]
    ay = arrays.axis[i, 1]
    az = arrays.axis[i, 2]
    s = math.sin(qi)
    c = math.cos(qi)
    t = 1.0 - c
    # Rodrigues: Rot = c I + t a a^T + s [a]x
    r00 = c + t * ax * ax
    r01 = t * ax * ay - s * az
    r02 = t * ax * az + s * ay
    r10 = t * ax * ay + s * az
    r11 = c + t * ay * ay
    r12 = t * ay * az - s * ax
    r20 = t * ax * az - s * ay
    r21 = t * ay * az + s * ax
    r22 = c + t * az * az
    b = arrays.rotation[i]
    tr = arrays.translation[i]
    for k in range(3):
        if i == 0:
            m0 = b[k, 0]
            m1 = b[k, 1]
            m2 = b[k, 2]
            w[i, _O + k] = tr[k]
        else:
            p0 = w[i - 1, _R + 3 * k]
            p1 = w[i - 1, _R + 3 * k + 1]
            p2 = w[i - 1, _R + 3 * k + 2]
            m0 = p0 * b[0, 0] + p1 * b[1, 0] + p2 * b[2, 0]
            m1 = p0 * b[0, 1] + p1 * b[1, 1] + p2 * b[2, 1]
            m2 = p0 * b[0, 2] + p1 * b[1, 2] + p2 * b[2, 2]
            w[i, _O + k] = w[i - 1, _O + k] + p0 * tr[0] + p1 * tr[1] + p2 * tr[2]
        w[i, _R + 3 * k] = m0 * r00 + m1 * r10 + m2 * r20
        w[i, _R + 3 * k + 1] = m0 * r01 + m1 * r11 + m2 * r21
        w[i, _R + 3 * k + 2] = m0 * r02 + m1 * r12 + m2 * r22
        w[i, _S + 3 + k] = m0 * ax + m1 * ay + m2 * az
    ox = w[i, _O]
    oy = w[i, _O + 1]
    oz = w[i, _O + 2]
    zx = w[i, _S + 3]
    zy = w[i, _S + 4]
    zz = w[i, _S + 5]
    w[i, _S] = oy * zz - oz * zy
    w[i, _S + 1] = oz * zx - ox * zz
    w[i, _S + 2] = ox * zy - oy * zx


@njit(cache=True, inline='always')
def _spatial_inertia(arrays, i, w):
    """
    Write body i's spatial inertia about the world origin into w's articulated inertia.

    Return the body's mass and its first moment ``m c`` (world frame), which the bias
    force reuses.
    """
    m = arrays.mass[i]
    lc = arrays.com[i]
    ic = arrays.inertia[i]
    # world centre of mass c = o + R com, world inertia about it J = R Ic R^T
    cx = w[i, _O] + w[i, _R] * lc[0] + w[i, _R + 1] * lc[1] + w[i, _R + 2] * lc[2]
    cy = w[i, _O + 1] + w[i, _R + 3] * lc[0] + w[i, _R + 4] * lc[1] + w[i, _R + 5] * lc[2]
    cz = w[i, _O + 2] + w[i, _R + 6] * lc[0] + w[i, _R + 7] * lc[1] + w[i, _R + 8] * lc[2]
    for r in range(3):
        # row r of T = R Ic
        t0 = w[i, _R + 3 * r] * ic[0, 0] + w[i, _R + 3 * r + 1] * ic[1, 0] \
            + w[i, _R + 3 * r + 2] * ic[2, 0]
        t1 = w[i, _R + 3 * r] * ic[0, 1] + w[i, _R + 3 * r + 1] * ic[1, 1] \
            + w[i, _R + 3 * r + 2] * ic[2, 1]
        t2 = w[i, _R + 3 * r] * ic[0, 2] + w[i, _R + 3 * r + 1] * ic[1, 2] \
            + w[i, _R + 3 * r + 2] * ic[2, 2]
        for k in range(3):
            w[i, _IA + 6 * (3 + r) + 3 + k] = t0 * w[i, _R + 3 * k] \
                + t1 * w[i, _R + 3 * k + 1] + t2 * w[i, _R + 3 * k + 2]
    cc = cx * cx + cy * cy + cz * cz
    mx = m * cx
    my = m * cy
    mz = m * cz
    # lower-right += m (|c|^2 I - c c^T)
    w[i, _IA + 21] += m * cc - mx * cx
    w[i, _IA + 22] -= mx * cy
    w[i, _IA + 23] -= mx * cz
    w[i, _IA + 27] -= my * cx
    w[i, _IA + 28] += m * cc - my * cy
    w[i, _IA + 29] -= my * cz
    w[i, _IA + 33] -= mz * cx
    w[i, _IA + 34] -= mz * cy
    w[i, _IA + 35] += m * cc - mz * cz
    # upper-left m I, upper-right -m [c]x, lower-left m [c]x
    for k in range(21):
        w[i, _IA + k] = 0.0
    for k in range(3):
        w[i, _IA + 7 * k] = m
    w[i, _IA + 25] = w[i, _IA + 32] = 0.0
    w[i, _IA + 4] = w[i, _IA + 24] = mz
    w[i, _IA + 5] = w[i, _IA + 30] = -my
    w[i, _IA + 9] = w[i, _IA + 19] = -mz
    w[i, _IA + 11] = w[i, _IA + 31] = mx
    w[i, _IA + 15] = w[i, _IA + 20] = my
    w[i, _IA + 16] = w[i, _IA + 26] = -mx
    return m, mx, my, mz


@njit(cache=True, inline='always')
def _bias_force(i, m, mx, my, mz, w):
    """Write body i's bias force ``v x* (I v)`` into w (its inertia written already)."""
    # momentum h = I v: linear m l - m c x o, angular LR o + m c x l; bias v x* h
    lx = w[i, _V]
    ly = w[i, _V + 1]
    lz = w[i, _V + 2]
    ox = w[i, _V + 3]
    oy = w[i, _V + 4]
    oz = w[i, _V + 5]
    hx = m * lx - (my * oz - mz * oy)
    hy = m * ly - (mz * ox - mx * oz)
    hz = m * lz - (mx * oy - my * ox)
    nx = w[i, _IA + 21] * ox + w[i, _IA + 22] * oy + w[i, _IA + 23] * oz \
        + my * lz - mz * ly
    ny = w[i, _IA + 27] * ox + w[i, _IA + 28] * oy + w[i, _IA + 29] * oz \
        + mz * lx - mx * lz
    nz = w[i, _IA + 33] * ox + w[i, _IA + 34] * oy + w[i, _IA + 35] * oz \
        + mx * ly - my * lx
    w[i, _PA] = oy * hz - oz * hy
    w[i, _PA + 1] = oz * hx - ox * hz
    w[i, _PA + 2] = ox * hy - oy * hx
    w[i, _PA + 3] = oy * nz - oz * ny + ly * hz - lz * hy
    w[i, _PA + 4] = oz * nx - ox * nz + lz * hx - lx * hz
    w[i, _PA + 5] = ox * ny - oy * nx + lx * hy - ly * hx


@njit(cache=True, inline='always')
def _body(arrays, i, w):
    """Write body i's spatial inertia (world origin) and bias force v x* (I v) into w."""
    m, mx, my, mz = _spatial_inertia(arrays, i, w)
    _bias_force(i, m, mx, my, mz, w)


@njit(cache=True, inline='always')
def _velocity(i, qi, w):
    """Write body i's spatial velocity and bias acceleration ``v x (S qd)`` into w."""
    for k in range(6):
        sk = w[i, _S + k] * qi
        w[i, _C + k] = sk  # S qd, crossed below
        w[i, _V + k] = sk if i == 0 else w[i - 1, _V + k] + sk
    lx = w[i, _V]
    ly = w[i, _V + 1]
    lz = w[i, _V + 2]
    ox = w[i, _V + 3]
    oy = w[i, _V + 4]
    oz = w[i, _V + 5]
    sx = w[i, _C]
    sy = w[i, _C + 1]
    sz = w[i, _C + 2]
    tx = w[i, _C + 3]
    ty = w[i, _C + 4]
    tz = w[i, _C + 5]
    # c = v x (S qd) = (o x s + l x t, o x t)
    w[i, _C] = oy * sz - oz * sy + ly * tz - lz * ty
    w[i, _C + 1] = oz * sx - ox * sz + lz * tx - lx * tz
    w[i, _C + 2] = ox * sy - oy * sx + lx * ty - ly * tx
    w[i, _C + 3] = oy * tz - oz * ty
    w[i, _C + 4] = oz * tx - ox * tz
    w[i, _C + 5] = ox * ty - oy * tx


@njit(cache=True, inline='always')
def _project(i, tau_i, w):
    """Write joint i's ``U = IA S``, ``D = S^T U`` and ``u = tau - S^T pA`` into w."""
    s0 = w[i, _S]
    s1 = w[i, _S + 1]
    s2 = w[i, _S + 2]
    s3 = w[i, _S + 3]
    s4 = w[i, _S + 4]
    s5 = w[i, _S + 5]
    u = tau_i - (s0 * w[i, _PA] + s1 * w[i, _PA + 1] + s2 * w[i, _PA + 2]
                 + s3 * w[i, _PA + 3] + s4 * w[i, _PA + 4] + s5 * w[i, _PA + 5])
    for k in range(6):
        j = _IA + 6 * k
        e = (w[i, j] * s0 + w[i, j + 1] * s1 + w[i, j + 2] * s2 + w[i, j + 3] * s3
             + w[i, j + 4] * s4 + w[i, j + 5] * s5)
        w[i, _U + k] = e
    u0 = w[i, _U]
    u1 = w[i, _U + 1]
    u2 = w[i, _U + 2]
    u3 = w[i, _U + 3]
    u4 = w[i, _U + 4]
    u5 = w[i, _U + 5]
    d = s0 * u0 + s1 * u1 + s2 * u2 + s3 * u3 + s4 * u4 + s5 * u5
    w[i, _D] = d
    w[i, _UU] = u


@njit(cache=True, inline='always')
def _add_to_parent(i, w):
    """Add body i's articulated inertia and bias force, through joint i, into body i - 1's."""
    u0 = w[i, _U]
    u1 = w[i, _U + 1]
    u2 = w[i, _U + 2]
    u3 = w[i, _U + 3]
    u4 = w[i, _U + 4]
    u5 = w[i, _U + 5]
    u = w[i, _UU]
    d = w[i, _D]
    inv_d = 1.0 / d
    c0 = w[i, _C]
    c1 = w[i, _C + 1]
    c2 = w[i, _C + 2]
    c3 = w[i, _C + 3]
    c4 = w[i, _C + 4]
    c5 = w[i, _C + 5]
    # Ia = IA - U U^T / D; pa = pA + Ia c + U u / D
    uc = (u0 * c0 + u1 * c1 + u2 * c2 + u3 * c3 + u4 * c4 + u5 * c5) * inv_d
    ud = u * inv_d - uc
    for r in range(6):
        j = _IA + 6 * r
        ur = w[i, _U + r]
        g = ur * inv_d
        e0 = w[i, j] - g * u0
        e1 = w[i, j + 1] - g * u1
        e2 = w[i, j + 2] - g * u2
        e3 = w[i, j + 3] - g * u3
        e4 = w[i, j + 4] - g * u4
        e5 = w[i, j + 5] - g * u5
        w[i - 1, j] += e0
        w[i - 1, j + 1] += e1
        w[i - 1, j + 2] += e2
        w[i - 1, j + 3] += e3
        w[i - 1, j + 4] += e4
        w[i - 1, j + 5] += e5
        w[i - 1, _PA + r] += w[i, _PA + r] + ur * ud + (
            w[i, j] * c0 + w[i, j + 1] * c1 + w[i, j + 2] * c2 + w[i, j + 3] * c3
            + w[i, j + 4] * c4 + w[i, j + 5] * c5)


@njit(cache=True)
def aba(arrays, q, v, tau, qdd, work):
    """
    Write into ``qdd`` the joint accelerations of the rigid chain (like ``pinocchio.aba``).

    Parameters
    ----------
    arrays : ChainArrays
        The chain.
    q, v, tau : numpy.ndarray
        (n,) joint angles (rad), velocities (rad/s) and joint torques (N m).
    qdd : numpy.ndarray
        (n,) output (rad/s^2).
    work : numpy.ndarray
        Scratch from :func:`make_work`; nothing is allocated.

    """
    n = q.shape[0]
    w = work
    # Pass 1, base to tip: poses, velocities, bias accelerations, body inertias and forces.
    for i in range(n):
        _kinematics(arrays, i, q[i], w)
        _velocity(i, v[i], w)
        _body(arrays, i, w)
    # Pass 2, tip to base: articulated inertias and bias forces, added into the parent's.
    for i in range(n - 1, -1, -1):
        _project(i, tau[i], w)
        if i > 0:
            _add_to_parent(i, w)
    # Pass 3, base to tip: accelerations (the base accelerates at -gravity).
    g = arrays.gravity
    for i in range(n):
        s = 0.0
        for k in range(6):
            if i == 0:
                a = w[0, _C + k] - g[k] if k < 3 else w[0, _C + k]
            else:
                a = w[i - 1, _A + k] + w[i, _C + k]
            w[i, _A + k] = a
            s += w[i, _U + k] * a
        acc = (w[i, _UU] - s) / w[i, _D]
        qdd[i] = acc
        for k in range(6):
            w[i, _A + k] += w[i, _S + k] * acc


@njit(cache=True)
def rnea_gravity(arrays, q, out, work):
    """
    Write into ``out`` the gravity torques g(q) of the chain (``pinocchio.rnea(q, 0, 0)``).

    Parameters
    ----------
    arrays : ChainArrays
        The chain.
    q : numpy.ndarray
        (n,) joint angles (rad).
    out : numpy.ndarray
        (n,) output (N m).
    work : numpy.ndarray
        Scratch from :func:`make_work`.

    """
    n = q.shape[0]
    w = work
    g = arrays.gravity
    for i in range(n):
        _kinematics(arrays, i, q[i], w)
    # F = sum over the bodies from i to the tip of (-m g, c x (-m g)), at the world origin
    f0 = 0.0
    f1 = 0.0
    f2 = 0.0
    n0 = 0.0
    n1 = 0.0
    n2 = 0.0
    for i in range(n - 1, -1, -1):
        m = arrays.mass[i]
        lc = arrays.com[i]
        cx = w[i, _O] + w[i, _R] * lc[0] + w[i, _R + 1] * lc[1] + w[i, _R + 2] * lc[2]
        cy = w[i, _O + 1] + w[i, _R + 3] * lc[0] + w[i, _R + 4] * lc[1] + w[i, _R + 5] * lc[2]
        cz = w[i, _O + 2] + w[i, _R + 6] * lc[0] + w[i, _R + 7] * lc[1] + w[i, _R + 8] * lc[2]
        gx = -m * g[0]
        gy = -m * g[1]
        gz = -m * g[2]
        f0 += gx
        f1 += gy
        f2 += gz
        n0 += cy * gz - cz * gy
        n1 += cz * gx - cx * gz
        n2 += cx * gy - cy * gx
        out[i] = (w[i, _S] * f0 + w[i, _S + 1] * f1 + w[i, _S + 2] * f2
                  + w[i, _S + 3] * n0 + w[i, _S + 4] * n1 + w[i, _S + 5] * n2)


def _per_joint(name, values, n):
    """Return ``values`` (a scalar or n numbers) as a tuple of n floats."""
    array = np.broadcast_to(np.asarray(values, dtype=float), (n,)) \
        if np.ndim(values) == 0 else np.asarray(values, dtype=float)
    if array.shape != (n,):
        raise ValueError(f'{name} needs {n} values, got {array.size}')
    if not np.all(np.isfinite(array)) or np.any(array < 0):
        raise ValueError(f'{name} must be finite and >= 0, got {array.tolist()}')
    return tuple(float(x) for x in array)


@dataclass(frozen=True, eq=False)
class ChainRobot:
    """
    A fixed-base serial arm of revolute joints, loaded from a URDF.

    ``joints`` are the actuated joint names base to tip and ``links`` their child links;
    per joint: ``torque_limits`` (``<limit effort>``, N m), ``viscous`` (``<dynamics
    damping>``, N m s/rad), ``coulomb`` (``<dynamics friction>``, N m),
    ``position_limits`` ((lower, upper) rad, +-inf for a continuous joint) and
    ``velocity_limits`` (rad/s). ``arrays`` is the rigid-body model (:func:`aba`),
    ``urdf`` the URDF text, ``tool_link`` the last link of the chain (after trailing
    fixed joints) and ``tool_offset`` (3,) its origin in the last joint's frame (m).
    ``payload_kg`` is the rated payload (0.0 if unknown); ``default_start``,
    ``default_goal`` (rad) and ``default_duration`` (s) the default task;
    ``coulomb_velocity`` the smoothing velocity of the Coulomb term (rad/s);
    ``description`` one line about the robot and its task; ``default_substeps`` the
    RK4 substeps of its default task (the convergence check of docs/benchmarks.md).
    """

    name: str
    joints: tuple
    torque_limits: tuple
    viscous: tuple
    coulomb: tuple
    position_limits: tuple
    velocity_limits: tuple
    arrays: ChainArrays
    urdf: str
    links: tuple
    tool_link: str
    tool_offset: np.ndarray
    payload_kg: float
    default_start: tuple
    default_goal: tuple
    default_duration: float
    coulomb_velocity: float = COULOMB_VELOCITY
    description: str = ''
    default_substeps: int = 4

    @property
    def n_joints(self):
        """Return the number of actuated joints."""
        return len(self.joints)

    def with_friction_scale(self, viscous_scale, coulomb_scale):
        """Return a copy with damping and friction multiplied per joint (or by a scalar)."""
        n = self.n_joints
        fv = _per_joint('viscous_scale', viscous_scale, n)
        fc = _per_joint('coulomb_scale', coulomb_scale, n)
        return replace(self, viscous=tuple(a * b for a, b in zip(self.viscous, fv)),
                       coulomb=tuple(a * b for a, b in zip(self.coulomb, fc)))

    def with_payload(self, mass):
        """Return a copy with a point mass (kg) at the tool point added to the last body."""
        mass = float(mass)
        if not np.isfinite(mass) or mass < 0:
            raise ValueError(f'payload mass must be finite and >= 0, got {mass}')
        if mass == 0:
            return self
        a = self.arrays
        m = a.mass[-1]
        c = a.com[-1]
        tool = np.asarray(self.tool_offset, dtype=float)
        total = m + mass
        com = (m * c + mass * tool) / total

        def shift(mass_, d):
            return mass_ * (d @ d * np.eye(3) - np.outer(d, d))

        inertia = a.inertia[-1] + shift(m, c - com) + shift(mass, tool - com)
        masses, coms, inertias = a.mass.copy(), a.com.copy(), a.inertia.copy()
        masses[-1], coms[-1], inertias[-1] = total, com, inertia
        arrays = make_arrays(a.rotation, a.translation, a.axis, masses, coms, inertias,
                             a.gravity, planar=a.planar)
        return replace(self, arrays=arrays)


def forward_dynamics(robot, q, qd, tau):
    """
    Return qdd of one state: ``M qdd + h = tau - damping qd - friction tanh(qd / 0.01)``.

    Parameters
    ----------
    robot : ChainRobot
        The arm.
    q, qd, tau : array_like
        (n,) positions (rad), velocities (rad/s) and applied torques (N m).

    """
    n = robot.n_joints
    q, qd, tau = (np.ascontiguousarray(x, dtype=np.float64).reshape(n) for x in (q, qd, tau))
    tau_eff = (tau - np.asarray(robot.viscous) * qd
               - np.asarray(robot.coulomb) * np.tanh(qd / robot.coulomb_velocity))
    qdd = np.empty(n)
    aba(robot.arrays, q, qd, tau_eff, qdd, make_work(n))
    return qdd
