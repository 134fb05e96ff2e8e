"""
The shipped robots: ``robots/<name>.urdf`` (installed to ``share/mjopd_ros/robots/``).

:func:`describe` gives the entry ``mjopd robots --json`` prints for one robot.
"""

import functools
import pathlib
import sys

from mjopd_ros.robots.urdf import load_urdf

SHIPPED = ('paper_2dof', 'ur5e', 'panda')
"""Names of the shipped robots; ``paper_2dof`` is the paper's arm and the default."""

SOURCE_ROOT = pathlib.Path(__file__).resolve().parents[2]


def _check(name):
    if name not in SHIPPED:
        raise ValueError(f"unknown robot {name!r}; shipped robots: {', '.join(SHIPPED)}")


def robot_path(name):
    """
    Return the path of a shipped robot's URDF.

    The installed ``share/mjopd_ros/robots/<name>.urdf`` of the install prefix (or of
    the ament index) when it exists, else the source tree's ``robots/`` folder.
    """
    _check(name)
    share = pathlib.Path('share') / 'mjopd_ros' / 'robots' / f'{name}.urdf'
    # <prefix>/lib/pythonX.Y/site-packages/mjopd_ros/robots/catalog.py
    here = pathlib.Path(__file__).resolve()
    candidates = [here.parents[5] / share] if len(here.parents) > 5 else []
    try:
        from ament_index_python.packages import get_package_share_directory
        candidates.append(pathlib.Path(get_package_share_directory('mjopd_ros'))
                          / 'robots' / f'{name}.urdf')
    except Exception:  # noqa: B902 - no ament index (plain venv) or package not installed
        pass
    candidates += [SOURCE_ROOT / 'robots' / f'{name}.urdf', pathlib.Path(sys.prefix) / share]
    for candidate in candidates:
        if candidate.is_file():
            return candidate
    raise FileNotFoundError(f'robot {name!r}: none of {[str(c) for c in candidates]} exists')


def maker_gains_path(name):
    """
    Return the path of a shipped robot's maker example gains, or None if it has none.

    ``robots/<name>.maker.gains.yaml`` beside its URDF: a gains file of the gains its
    maker publishes in an example (the source named in the file), the "maker" comparison
    of a tuning run on that robot.
    """
    if name not in SHIPPED:
        return None
    path = robot_path(name).with_name(f'{name}.maker.gains.yaml')
    return path if path.is_file() else None


@functools.lru_cache(maxsize=None)
def shipped_text(name):
    """Return the URDF text of a shipped robot (read once)."""
    return robot_path(name).read_text()


@functools.lru_cache(maxsize=None)
def load_robot(name):
    """Return the :class:`~mjopd_ros.core.chain.ChainRobot` of a shipped robot (parsed once)."""
    return load_urdf(shipped_text(name), name=name)


def describe(name):
    """Return the ``mjopd robots --json`` entry of a shipped robot (a JSON-ready dict)."""
    robot = load_robot(name)
    return {
        'name': robot.name,
        'urdf': str(robot_path(name).resolve()),
        'joints': list(robot.joints),
        'torque_limits': list(robot.torque_limits),
        'payload_kg': robot.payload_kg,
        'default_task': {'start': list(robot.default_start), 'goal': list(robot.default_goal),
                         'duration': robot.default_duration},
    }
