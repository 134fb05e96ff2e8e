"""
Tie a node process's life to the process that started it (Linux).

:class:`mjopd_ros.graph.bringup.GraphBringup` starts every node with
``MJOPD_PARENT_PID`` set to its own pid. :func:`die_with_parent` then asks the
kernel (``prctl(PR_SET_PDEATHSIG, SIGTERM)``) to send the node SIGTERM when
that parent dies, even by SIGKILL, so that a killed ``mjopd sim``, tuner or
``make demo`` never leaves orphaned nodes behind. A node started any other way
(``ros2 run``, ``ros2 launch``) has no such variable and is left alone.
"""

import ctypes
import os
import signal
import sys

PARENT_PID_VARIABLE = 'MJOPD_PARENT_PID'
"""The environment variable holding the pid of the process that started the node."""

_PR_SET_PDEATHSIG = 1


def die_with_parent(environ=None):
    """
    Have the kernel send SIGTERM to this process when its starter dies.

    Does nothing unless ``MJOPD_PARENT_PID`` is set (and on systems other than
    Linux). If the starter is already gone, SIGTERM is sent at once.

    Returns
    -------
    bool
        True if the death signal was armed.

    """
    environ = os.environ if environ is None else environ
    parent = environ.get(PARENT_PID_VARIABLE, '')
    if not parent.isdigit() or not sys.platform.startswith('linux'):
        return False
    libc = ctypes.CDLL(None, use_errno=True)
    if libc.prctl(_PR_SET_PDEATHSIG, int(signal.SIGTERM), 0, 0, 0) != 0:
        return False
    if os.getppid() != int(parent):  # The starter died before the prctl call.
        os.kill(os.getpid(), signal.SIGTERM)
    return True
