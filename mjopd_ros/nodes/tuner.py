"""
The tuner node's executable (``ros2 run mjopd_ros tuner``); the tuner is :mod:`mjopd_ros.tuner`.

``python -m mjopd_ros.nodes.tuner --ros-args -p ...`` runs it too.
"""

import sys

from mjopd_ros.tuner.run import run_tuner
from mjopd_ros.tuner.stop import RunStop


def main(args=None):
    """Run the tuner node (``ros2 run mjopd_ros tuner``); return the exit status."""
    stop = RunStop()
    previous = stop.install()
    try:
        status, _ = run_tuner(args=sys.argv if args is None else args, stop=stop)
    except KeyboardInterrupt:
        status = 0
    finally:
        RunStop.restore(previous)
    return status


if __name__ == '__main__':
    sys.exit(main())
