"""
Rigid-body dynamics of a planar serial chain: every joint axis parallel (docs/design.md section 6).

When the world axes of all the joints of a chain are parallel at q = 0 (the same or
the opposite direction ``z``), they stay parallel at every q: each body turns in the
plane normal to ``z`` by ``theta_i = sum_{k<=i} s_k q_k`` (``s_k = +-1`` the sign of
joint k's axis along ``z``). The dynamics then only see the in-plane components of
the joint offsets and centres of mass, the masses, the moments of inertia about the
axis through the centre of mass and the in-plane component of gravity
(:func:`planar_parameters`); the offsets along the axis, the other moments and the
products of inertia do not enter.

:func:`planar_accelerations` is the rigid-body ``qdd`` of one state, like
:func:`mjopd_ros.core.chain.aba`: with the composite mass ``m_i^C``, first moment
``P_i`` and second moment ``Q_i`` (``+ sum I_k``) of bodies i..n-1 about joint i's
origin ``o_i``, ``M_ij = s_i s_j (Q_i + P_i . (o_i - o_j))`` for ``j <= i`` (the
composite formula ``sum_{k>=i} s_i s_j [m_k (c_k - o_i) . (c_k - o_j) + I_k]``); the
bias ``h(q, qd)`` (Coriolis and gravity) is a planar recursive Newton-Euler pass at
``qdd = 0`` (the base accelerating at minus gravity); ``M qdd = tau - h`` is solved by
the square-root-free Cholesky factorization ``M = L^T D L`` taken tip to base (as
Featherstone factors the mass matrix of the composite-rigid-body algorithm), in place and
in the same pass: each row's division overlaps the next row's work. It works in the
scratch rows of :func:`mjopd_ros.core.chain.make_work` (at least ``WORK_COLUMNS + n``
columns) and allocates nothing.
"""

import math

from numba import njit
import numpy as np

PARALLEL_TOLERANCE = 1e-12
"""Largest ``|z_i x z_0|`` of two unit joint axes taken as parallel."""

# Columns of a row of the planar parameters (planar_parameters()), one row per joint.
SIGN, OFFSET_X, OFFSET_Y, COM_X, COM_Y, MASS, INERTIA = range(7)
PARAMETER_COLUMNS = 7

# Columns of the scratch row of joint i in planar_accelerations().
_OX, _OY = 0, 1    # joint origin o_i in the plane
_EX, _EY = 2, 3    # centre of mass minus joint origin, c_i - o_i
_RX, _RY = 4, 5    # joint origin minus the parent's, o_i - o_{i-1}
_FX, _FY = 6, 7    # m_i times the acceleration of c_i at qdd = 0 (base at -gravity)
_M = 8             # row i of L (j < i), 1 / D_i (j = i), D_i L_ji (j > i)
WORK_COLUMNS = _M
"""Scratch columns besides the n of the mass matrix."""


def not_planar():
    """Return the planar parameters and gravity of a chain that is not planar (no rows)."""
    return np.zeros((0, PARAMETER_COLUMNS)), np.zeros(2)


def world_axes(rotation, axis):
    """
    Return the joint frames' world rotations and the world joint axes at q = 0.

    Parameters
    ----------
    rotation : numpy.ndarray
        (n, 3, 3) rotation of each joint frame in its parent's (``ChainArrays.rotation``).
    axis : numpy.ndarray
        (n, 3) unit joint axes in their own frames.

    Returns
    -------
    tuple of numpy.ndarray
        (n, 3, 3) world rotations ``R_i(0)`` and (n, 3) world axes ``R_i(0) a_i``.

    """
    frames = np.empty_like(rotation)
    current = np.eye(3)
    for i in range(rotation.shape[0]):
        current = current @ rotation[i]
        frames[i] = current
    return frames, np.einsum('nij,nj->ni', frames, axis)


def is_planar(rotation, axis):
    """Return True if every world joint axis at q = 0 is parallel to the first (+-)."""
    _, axes = world_axes(rotation, axis)
    cross = np.cross(axes, axes[0])
    return bool(np.all(np.linalg.norm(cross, axis=1) <= PARALLEL_TOLERANCE))


def plane_basis(z):
    """Return unit vectors ``(e1, e2)`` with ``(e1, e2, z)`` a right-handed frame."""
    seed = np.zeros(3)
    seed[int(np.argmin(np.abs(z)))] = 1.0
    e1 = seed - (seed @ z) * z
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(z, e1)


def planar_parameters(rotation, translation, axis, mass, com, inertia, gravity):
    """
    Return the planar parameters of a chain and its in-plane gravity, or no rows if not planar.

    Parameters
    ----------
    rotation, translation, axis, mass, com, inertia, gravity : numpy.ndarray
        The fields of :class:`mjopd_ros.core.chain.ChainArrays`.

    Returns
    -------
    tuple of numpy.ndarray
        (n, 7) rows ``SIGN, OFFSET_X, OFFSET_Y, COM_X, COM_Y, MASS, INERTIA`` (the axis
        sign along joint 0's world axis ``z``; ``R_{i-1}(0) t_i`` and ``R_i(0) com_i`` in
        the plane basis of :func:`plane_basis`; the mass; ``z^T R_i(0) I_i R_i(0)^T z``)
        and (2,) gravity in that basis; ``(0, 7)`` and zeros for a chain that is not planar.

    """
    if not is_planar(rotation, axis):
        return not_planar()
    frames, axes = world_axes(rotation, axis)
    z = axes[0] / np.linalg.norm(axes[0])
    e1, e2 = plane_basis(z)
    basis = np.stack([e1, e2])
    parents = np.concatenate([np.eye(3)[None], frames[:-1]])
    offsets = np.einsum('nij,nj->ni', parents, translation) @ basis.T
    centres = np.einsum('nij,nj->ni', frames, com) @ basis.T
    world_z = np.einsum('nji,j->ni', frames, z)  # R_i(0)^T z
    moments = np.einsum('ni,nij,nj->n', world_z, inertia, world_z)
    signs = np.where(axes @ z > 0.0, 1.0, -1.0)
    plane = np.column_stack([signs, offsets, centres, mass, moments])
    return np.ascontiguousarray(plane), np.ascontiguousarray(basis @ gravity)


@njit(cache=True, inline='always')
def _forward(n, plane, gravity, q, v, w):
    """
    Write each joint's origin, centre-of-mass offset, link vector and force ``m a_c``.

    The accelerations are those of ``qdd = 0``: ``a_o_i = a_o_{i-1} - w_{i-1}^2 r_i``
    and ``a_c_i = a_o_i - w_i^2 (c_i - o_i)``, the base at minus gravity.
    """
    theta = 0.0
    omega = 0.0
    cos_t = 1.0
    sin_t = 0.0
    ox = 0.0
    oy = 0.0
    ax = -gravity[0]
    ay = -gravity[1]
    for i in range(n):
        rx = cos_t * plane[i, OFFSET_X] - sin_t * plane[i, OFFSET_Y]
        ry = sin_t * plane[i, OFFSET_X] + cos_t * plane[i, OFFSET_Y]
        w2 = omega * omega
        ax -= w2 * rx
        ay -= w2 * ry
        ox += rx
        oy += ry
        theta += plane[i, SIGN] * q[i]
        omega += plane[i, SIGN] * v[i]
        cos_t = math.cos(theta)
        sin_t = math.sin(theta)
        ex = cos_t * plane[i, COM_X] - sin_t * plane[i, COM_Y]
        ey = sin_t * plane[i, COM_X] + cos_t * plane[i, COM_Y]
        w2 = omega * omega
        w[i, _OX] = ox
        w[i, _OY] = oy
        w[i, _EX] = ex
        w[i, _EY] = ey
        w[i, _RX] = rx
        w[i, _RY] = ry
        w[i, _FX] = plane[i, MASS] * (ax - w2 * ex)
        w[i, _FY] = plane[i, MASS] * (ay - w2 * ey)


@njit(cache=True, inline='always')
def _factor_row(n, i, s, qq, px, py, plane, qdd, w):
    """
    Write row i of ``M = L^T D L`` and of ``L^T y = b`` (b in ``qdd``), the rows > i done.

    ``M_ij = s_i s_j (Q_i + P_i . (o_i - o_j))`` (``j <= i``); ``M'_ij = M_ij -
    sum_{k>i} L_ki M'_kj`` (``M'_kj = D_k L_kj``, kept in the upper triangle, row j),
    ``D_i = M'_ii`` (``1 / D_i`` on the diagonal), ``L_ij = M'_ij / D_i``;
    ``y_i = b_i - sum_{k>i} L_ki y_k``.
    """
    d = qq
    for k in range(i + 1, n):
        d -= w[k, _M + i] * w[i, _M + k]
    for j in range(i):
        m = s * plane[j, SIGN] * (qq + px * (w[i, _OX] - w[j, _OX])
                                  + py * (w[i, _OY] - w[j, _OY]))
        for k in range(i + 1, n):
            m -= w[k, _M + i] * w[j, _M + k]
        w[j, _M + i] = m
    inverse = np.divide(1.0, d)  # (no ZeroDivisionError check: inf, then NaN)
    w[i, _M + i] = inverse
    y = qdd[i]
    for j in range(i):
        w[i, _M + j] = w[j, _M + i] * inverse
    for k in range(i + 1, n):
        y -= w[k, _M + i] * qdd[k]
    qdd[i] = y


@njit(cache=True, inline='always')
def _backward(n, plane, tau, qdd, w):
    """
    Factor ``M`` and solve ``L^T y = tau - h`` tip to base (y in ``qdd``, see _factor_row).

    The composite mass, first moment ``P`` and second moment ``Q`` of the bodies
    i..n-1 and their Newton-Euler force and moment ``n``, about ``o_i``; ``h_i = s_i n``.
    """
    mc = 0.0
    px = 0.0
    py = 0.0
    qq = 0.0
    fx = 0.0
    fy = 0.0
    nz = 0.0
    for i in range(n - 1, -1, -1):
        if i < n - 1:  # shift from o_{i+1} to o_i by r = o_{i+1} - o_i
            rx = w[i + 1, _RX]
            ry = w[i + 1, _RY]
            qq += 2.0 * (px * rx + py * ry) + mc * (rx * rx + ry * ry)
            px += mc * rx
            py += mc * ry
            nz += rx * fy - ry * fx
        m = plane[i, MASS]
        ex = w[i, _EX]
        ey = w[i, _EY]
        mc += m
        px += m * ex
        py += m * ey
        qq += m * (ex * ex + ey * ey) + plane[i, INERTIA]
        fx += w[i, _FX]
        fy += w[i, _FY]
        nz += ex * w[i, _FY] - ey * w[i, _FX]
        s = plane[i, SIGN]
        qdd[i] = tau[i] - s * nz
        _factor_row(n, i, s, qq, px, py, plane, qdd, w)


@njit(cache=True, inline='always')
def _solve(n, x, w):
    """Solve ``L x = D^-1 y`` base to tip (y in ``x``), the last step of ``M x = b``."""
    for i in range(n):
        e = x[i] * w[i, _M + i]
        for j in range(i):
            e -= w[i, _M + j] * x[j]
        x[i] = e


@njit(cache=True, inline='always')
def accelerations(n, plane, gravity, q, v, tau, qdd, work):
    """
    :func:`planar_accelerations` of the first ``n`` joints, ``n`` given.

    A compile-time constant ``n`` (a literal) gives loops of fixed length, which the
    compiler unrolls: :mod:`mjopd_ros.core.chain_rollout` compiles its planar rollout
    so for small chains.
    """
    _forward(n, plane, gravity, q, v, work)
    _backward(n, plane, tau, qdd, work)
    _solve(n, qdd, work)


@njit(cache=True, inline='always')
def planar_accelerations(plane, gravity, q, v, tau, qdd, work):
    """
    Write into ``qdd`` the joint accelerations of a rigid planar chain.

    Inlined into its compiled callers (a call passing seven arrays costs more than the
    dynamics of a 2-joint arm); callable from Python as well.

    Parameters
    ----------
    plane, gravity : numpy.ndarray
        (n, 7) parameters and (2,) in-plane gravity from :func:`planar_parameters`.
    q, v, tau : numpy.ndarray
        (n,) joint angles (rad), velocities (rad/s) and joint torques (N m).
    qdd : numpy.ndarray
        (n,) output (rad/s^2).
    work : numpy.ndarray
        Scratch of n rows and at least ``WORK_COLUMNS + n`` columns; nothing is allocated.

    """
    accelerations(q.shape[0], plane, gravity, q, v, tau, qdd, work)
