"""
Forward kinematics of a URDF arm with Pinocchio: link poses and the transforms of its tree.

:class:`Kinematics` parses the URDF once (Pinocchio keeps fixed joints as frames) and
gives, for joint positions in the robot's chain order, every link's pose in the root
link's frame (:meth:`Kinematics.link_poses`) and the parent -> child transform of
every URDF joint (:meth:`Kinematics.transforms`), as ``/tf`` and ``/tf_static`` carry
them: parent and child frames are the URDF's links, the root link at the top.
"""

from dataclasses import dataclass
from xml.etree import ElementTree

import numpy as np


@dataclass(frozen=True)
class UrdfJoint:
    """One URDF joint: its name, type, parent and child links."""

    name: str
    kind: str
    parent: str
    child: str

    @property
    def moving(self):
        """Return True for a joint that moves (not ``fixed``)."""
        return self.kind != 'fixed'


def _rotation_quaternion(rotation):
    """Return (x, y, z, w) of a rotation matrix (Pinocchio's Quaternion)."""
    import pinocchio

    quat = pinocchio.Quaternion(np.asarray(rotation, dtype=float))
    return (float(quat.x), float(quat.y), float(quat.z), float(quat.w))


class Kinematics:
    """
    Forward kinematics of the URDF text ``urdf`` whose actuated joints are ``joints``.

    Parameters
    ----------
    urdf : str
        The URDF text.
    joints : sequence of str
        The actuated joints in the order of the positions given to the methods.

    """

    def __init__(self, urdf, joints):
        import pinocchio

        self._pin = pinocchio
        self.model = pinocchio.buildModelFromXML(urdf)
        self.data = self.model.createData()
        root = ElementTree.fromstring(urdf)
        self.urdf_joints = tuple(
            UrdfJoint(j.get('name'), j.get('type'), j.find('parent').get('link'),
                      j.find('child').get('link')) for j in root.findall('joint'))
        children = {j.child for j in self.urdf_joints}
        links = [link.get('name') for link in root.findall('link')]
        roots = [link for link in links if link not in children]
        self.root = roots[0] if roots else links[0]
        self.joints = tuple(joints)
        self._index = []  # (idx_q, nq) of each actuated joint, in self.joints order
        for name in self.joints:
            joint = self.model.joints[self.model.getJointId(name)]
            self._index.append((joint.idx_q, joint.nq))
        self._frames = {}
        body = pinocchio.FrameType.BODY  # A link's frame: a joint may have the same name.
        for link in links:
            if self.model.existFrame(link, body):
                self._frames[link] = self.model.getFrameId(link, body)
        self._q = pinocchio.neutral(self.model)

    def configuration(self, positions):
        """Return Pinocchio's configuration vector of joint angles (chain order)."""
        q = self._q.copy()
        for (start, nq), angle in zip(self._index, positions):
            if nq == 2:  # A continuous joint: (cos, sin).
                q[start] = np.cos(angle)
                q[start + 1] = np.sin(angle)
            else:
                q[start] = angle
        return q

    def link_poses(self, positions):
        """Return ``{link: (rotation (3, 3), translation (3,))}`` in the root link's frame."""
        pin = self._pin
        pin.framesForwardKinematics(self.model, self.data, self.configuration(positions))
        root = self.data.oMf[self._frames[self.root]]
        poses = {}
        for link, frame in self._frames.items():
            pose = root.actInv(self.data.oMf[frame])
            poses[link] = (np.array(pose.rotation), np.array(pose.translation))
        return poses

    def transforms(self, positions, moving=None):
        """
        Return ``[(parent, child, translation (3,), quaternion (x, y, z, w))]`` per URDF joint.

        ``moving`` True: only the moving joints' (``/tf``); False: only the fixed
        ones' (``/tf_static``); None: every one.
        """
        poses = self.link_poses(positions)
        out = []
        for joint in self.urdf_joints:
            if moving is not None and joint.moving != moving:
                continue
            r_parent, t_parent = poses[joint.parent]
            r_child, t_child = poses[joint.child]
            rotation = r_parent.T @ r_child
            translation = r_parent.T @ (t_child - t_parent)
            out.append((joint.parent, joint.child, translation, _rotation_quaternion(rotation)))
        return out

    def position(self, link, positions):
        """Return where ``link``'s origin is in the root link's frame, shape (3,)."""
        return self.link_poses(positions)[link][1]


def compose(transforms, root, link):
    """
    Return the position of ``link`` in ``root`` from parent -> child transforms.

    ``transforms`` maps child -> (parent, translation, quaternion (x, y, z, w)), as a
    viewer composes ``/tf`` and ``/tf_static``.
    """
    chain = []
    frame = link
    while frame != root:
        parent, translation, quaternion = transforms[frame]
        chain.append((translation, quaternion))
        frame = parent
    point = np.zeros(3)
    for translation, (x, y, z, w) in chain:  # Child to root: p_parent = R p_child + t.
        rotation = np.array([
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
        point = rotation @ point + np.asarray(translation, dtype=float)
    return point
