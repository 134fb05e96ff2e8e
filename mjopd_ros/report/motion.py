"""
The motion figure: the tuned rollout drawn as the arm itself (``motion.png``).

Any URDF arm (the paper arm through its shipped URDF, ``robots/paper_2dof.urdf``):
forward kinematics (:class:`mjopd_ros.robots.kinematics.Kinematics`, Pinocchio) of
the recorded (true) joint positions and of the desired ones gives every link's origin
in the root link's frame. The top row is a strip of poses at evenly spaced instants:
the links as lines from the root link to the tool link, actual solid, desired grey
dashed, with the tool path desired against actual; all projected on the plane where
the motion is largest (the two main axes of a principal component analysis of the
joint origins' displacements over the rollout; the arm's own extent if it did not
move). The bottom row is the tool point's tracking error ``|p(q) - p(q_des)|`` over
time in mm. A bag whose settings hold no URDF (an old bag) gets no figure, and the
report says why (:func:`motion_source`).
"""

import textwrap

import numpy as np

MOTION_FIGURE = 'motion.png'
CAPTION = ('The tuned rollout as the arm: a strip of poses (links from forward kinematics, '
           'actual solid, desired dashed) with the tool path desired against actual, and the '
           'tool-point tracking error in mm')
POSES = 5
"""Poses in the strip."""
DPI = 100
UPRIGHT = 0.5
"""Up (+z) is drawn as v when its projection on the plane is at least this long."""
FLAT = 1e-12
"""A principal axis whose variance is below this (m^2) carries no motion."""


def chain_links(kinematics, tool):
    """Return the links from the root link to ``tool`` (the kinematic chain), in order."""
    parent = {j.child: j.parent for j in kinematics.urdf_joints}
    chain = [tool]
    while chain[-1] in parent:
        chain.append(parent[chain[-1]])
    return chain[::-1]


def deepest_link(kinematics):
    """Return the leaf link farthest (in joints) from the root: the tool of a plain chain."""
    parent = {j.child: j.parent for j in kinematics.urdf_joints}

    def depth(link):
        count = 0
        while link in parent:
            link = parent[link]
            count += 1
        return count

    leaves = [j.child for j in kinematics.urdf_joints
              if j.child not in {k.parent for k in kinematics.urdf_joints}]
    return max(leaves, key=depth) if leaves else kinematics.root


def chain_points(kinematics, links, q):
    """Return the origins of ``links`` for each row of ``q``: shape (K, len(links), 3)."""
    q = np.asarray(q, dtype=float)
    out = np.empty((q.shape[0], len(links), 3))
    for k, row in enumerate(q):
        poses = kinematics.link_poses(row)
        for i, link in enumerate(links):
            out[k, i] = poses[link][1]
    return out


def tool_error_mm(actual, desired):
    """Return the tool point's distance from its desired position per sample (mm)."""
    return 1000.0 * np.linalg.norm(np.asarray(actual) - np.asarray(desired), axis=-1)


def motion_plane(points):
    """
    Return the (2, 3) unit axes of the plane where ``points`` (K, L, 3) move the most.

    The two main principal axes of the origins' displacements from their mean over time;
    if the arm did not move, those of the origins themselves (its extent). In that plane
    the second axis is the projection of +z of the root link (up) when it is at least
    :data:`UPRIGHT` long (else the second principal axis), the
    first is its normal in the plane with a positive largest component.
    """
    points = np.asarray(points, dtype=float)
    moves = (points - points.mean(axis=0)).reshape(-1, 3)
    _, values, vectors = np.linalg.svd(moves, full_matrices=False)
    if values.size < 2 or values[1] ** 2 / max(len(moves), 1) < FLAT:
        extent = points.reshape(-1, 3)
        _, values, vectors = np.linalg.svd(extent - extent.mean(axis=0), full_matrices=False)
        if values.size < 2 or values[1] ** 2 / max(len(extent), 1) < FLAT:
            return np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    first, second = vectors[0], vectors[1]
    normal = np.cross(first, second)
    up = np.array([0.0, 0.0, 1.0]) - normal[2] * normal  # +z of the root, on the plane.
    if np.linalg.norm(up) > UPRIGHT:  # A plane not far from upright: v is up in it.
        second = up / np.linalg.norm(up)
        first = np.cross(second, normal)
    if first[np.argmax(np.abs(first))] < 0:
        first = -first
    return np.vstack([first, second])


def axis_words(axis, up=False):
    """
    Return an axis of the drawing plane in words, e.g. 'up (the base's z), m'.

    ``axis`` is a unit vector in the root link's frame: named by the base axis it is
    (within 8 degrees), else as a mix, 'along 0.71 x + 0.71 y of the base'.
    """
    axis = np.asarray(axis, dtype=float)
    big = int(np.argmax(np.abs(axis)))
    sign = '' if axis[big] > 0 else '-'
    if abs(axis[big]) >= 0.99:
        name = f"{sign}{'xyz'[big]}"
        return (f"up (the base's {name}), m" if up and name == 'z'
                else f"along the base's {name}, m")
    parts = ' + '.join(f'{v:.2f} {c}' for v, c in zip(axis, 'xyz') if abs(v) >= 0.005)
    return f"{'up, ' if up else ''}along {parts.replace('+ -', '- ')} of the base, m"


def motion_figure(path, kinematics, record, tool=None, title=''):
    """
    Write the motion figure of ``record`` to ``path`` and return it.

    Parameters
    ----------
    path : str or Path
        The PNG file to write.
    kinematics : mjopd_ros.robots.kinematics.Kinematics
        The robot's kinematics, its joints in the record's column order.
    record : RolloutRecord
        The rollout (true positions ``q``, desired ``q_des``).
    tool : str or None
        The tool link (None: the deepest leaf link).
    title : str
        A title (e.g. the controller and its gains).

    Returns
    -------
    matplotlib.figure.Figure
        The figure written.

    """
    from matplotlib.figure import Figure

    links = chain_links(kinematics, tool or deepest_link(kinematics))
    actual = chain_points(kinematics, links, record.q)
    desired = chain_points(kinematics, links, record.q_des)
    plane = motion_plane(np.concatenate([actual, desired]))
    a2 = actual @ plane.T  # (K, L, 2)
    d2 = desired @ plane.T
    count = a2.shape[0]
    picks = np.unique(np.linspace(0, count - 1, min(POSES, count)).round().astype(int))
    figure = Figure(figsize=(2.6 * len(picks) + 0.6, 6.0), layout='constrained')
    grid = figure.add_gridspec(2, len(picks), height_ratios=(1.6, 1.0))
    everything = np.concatenate([a2.reshape(-1, 2), d2.reshape(-1, 2)])
    low, high = everything.min(axis=0), everything.max(axis=0)
    span = max(float(np.max(high - low)), 1e-3)
    centre = (low + high) / 2
    strip = []
    for i, k in enumerate(picks):
        ax = figure.add_subplot(grid[0, i])
        strip.append(ax)
        ax.plot(d2[:, -1, 0], d2[:, -1, 1], color='0.3', linewidth=2.4, alpha=0.45,
                label='tool path, desired')
        ax.plot(a2[:, -1, 0], a2[:, -1, 1], color='tab:blue', linewidth=0.9,
                label='tool path, actual')
        ax.plot(d2[k, :, 0], d2[k, :, 1], color='0.55', linewidth=1.6, linestyle='--',
                marker='o', markersize=2.5, label='arm, desired')
        ax.plot(a2[k, :, 0], a2[k, :, 1], color='tab:blue', linewidth=2.2, marker='o',
                markersize=3.5, label='arm, actual')
        ax.plot(a2[k, -1, 0], a2[k, -1, 1], marker='*', color='tab:red', markersize=8,
                linestyle='none', label='tool point, actual')
        ax.set_title(f't = {record.t[k]:.3g} s', fontsize=9)
        ax.set_xlim(centre[0] - 0.6 * span, centre[0] + 0.6 * span)
        ax.set_ylim(centre[1] - 0.6 * span, centre[1] + 0.6 * span)
        ax.set_aspect('equal', adjustable='box')
        ax.tick_params(labelsize=8)
        if i == len(picks) // 2:  # Once, under the middle of the strip.
            ax.set_xlabel(axis_words(plane[0]), fontsize=8)
        if i == 0:
            ax.set_ylabel(textwrap.fill(axis_words(plane[1], up=plane[1][2] >= UPRIGHT), 30),
                          fontsize=8)
    handles, names = strip[0].get_legend_handles_labels()
    figure.legend(handles, names, loc='outside lower center', ncol=len(names), fontsize=9,
                  frameon=False)
    error = tool_error_mm(actual[:, -1], desired[:, -1])
    ax = figure.add_subplot(grid[1, :])
    ax.plot(record.t[:count], error, color='tab:blue', linewidth=1.2)
    ax.set_xlabel('t (s)')
    ax.set_ylabel(f'distance of {links[-1]} from\nits desired position (mm)', fontsize=9)
    ax.set_title(f'tool-point tracking error: max {float(np.max(error)):.3g} mm, '
                 f'RMS {float(np.sqrt(np.mean(error ** 2))):.3g} mm', fontsize=9)
    ax.grid(True, alpha=0.3)
    figure.suptitle(textwrap.fill(title or 'The tuned rollout', 170), fontsize=9)
    figure.savefig(path, dpi=DPI)
    return figure


def motion_source(robot, joints):
    """
    Return ``(Kinematics, tool link, None)`` for a robot model, or ``(None, None, why)``.

    The URDF text its settings hold, ``joints`` in chain order (the URDF's own joints when
    a robot with renamable joints was given names of its own).
    """
    from mjopd_ros.robots.kinematics import Kinematics

    urdf = getattr(robot, 'urdf', None)
    if sorted(joints) != sorted(getattr(robot, 'joints', ())):
        joints = tuple(getattr(robot, 'joints', joints))  # Renamed: the URDF's, chain order.
    if not urdf:
        return None, None, ("no motion figure: the bag's settings hold no URDF of the robot "
                            '(a bag from before URDFs were recorded)')
    try:
        kinematics = Kinematics(urdf, joints)
    except (RuntimeError, ValueError, KeyError, IndexError) as error:
        return None, None, f'no motion figure: the URDF gives no kinematics ({error})'
    tool = getattr(robot, 'tool_link', None)
    return kinematics, tool, None
