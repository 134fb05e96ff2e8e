"""
The robot in a bag: ``/robot_description``, ``/tf_static`` and ``/tf`` (tf2_msgs/TFMessage).

Computed by forward kinematics (:class:`mjopd_ros.robots.kinematics.Kinematics`) from the
recorded joint positions: one ``/tf`` message per recorded sample, stamped with that
sample's stamp, holding the transform of every moving URDF joint (parent and child
frames = the URDF's links); the fixed joints' transforms once on ``/tf_static``. Written
with rosbags' Jazzy typestore, so Foxglove's 3D panel shows the arm moving.
"""

from mjopd_ros.bag.layout import NS_PER_S

TF_TOPIC = '/tf'
TF_STATIC_TOPIC = '/tf_static'
ROBOT_DESCRIPTION_TOPIC = '/robot_description'
TF_MESSAGE = 'tf2_msgs/msg/TFMessage'
STRING = 'std_msgs/msg/String'


def _stamped(parent, child, translation, quaternion, stamp_ns):
    x, y, z, w = quaternion
    return {'header': {'stamp': {'sec': int(stamp_ns // NS_PER_S),
                                 'nanosec': int(stamp_ns % NS_PER_S)}, 'frame_id': parent},
            'child_frame_id': child,
            'transform': {'translation': {'x': float(translation[0]),
                                          'y': float(translation[1]),
                                          'z': float(translation[2])},
                          'rotation': {'x': x, 'y': y, 'z': z, 'w': w}}}


def tf_message(transforms, stamp_ns):
    """Return the TFMessage dict of ``[(parent, child, translation, quaternion)]``."""
    return {'transforms': [_stamped(*t, stamp_ns) for t in transforms]}


def write_robot(recorder, kinematics, urdf, stamp_ns):
    """Write ``/robot_description`` and ``/tf_static`` (the fixed joints) once."""
    recorder.write(ROBOT_DESCRIPTION_TOPIC, STRING, {'data': urdf}, stamp_ns)
    static = kinematics.transforms([0.0] * len(kinematics.joints), moving=False)
    recorder.write(TF_STATIC_TOPIC, TF_MESSAGE, tf_message(static, stamp_ns), stamp_ns)


def write_tf(recorder, kinematics, q, start_ns, dt_ns):
    """Write one ``/tf`` per sample of the positions ``q`` (K, n), stamped start + k dt."""
    for k, row in enumerate(q):
        stamp = int(start_ns + k * dt_ns)
        recorder.write(TF_TOPIC, TF_MESSAGE,
                       tf_message(kinematics.transforms(row, moving=True), stamp), stamp)
