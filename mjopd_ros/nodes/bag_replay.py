"""
The bag_replay node's executable; the node is :mod:`mjopd_ros.replay`.

``ros2 run mjopd_ros bag_replay --ros-args -p bag:=DIR [-p rate:=R]`` publishes a
recorded run's rollout streams with its sim clock, then exits.
"""

import sys

from mjopd_ros.replay import run


def main(args=None):
    """Run the bag_replay node; return the exit status."""
    return run(node_args=args)


if __name__ == '__main__':
    sys.exit(main())
