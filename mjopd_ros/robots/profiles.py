"""
The hardware profiles of the robots (docs/design.md section 10), read from YAML.

A shipped robot's profile is ``robots/<name>.profile.yaml`` beside its URDF (its
sources in the file's comments); a user's URDF gets the ``typical`` profile; ``--profile
FILE`` reads a YAML of the same keys (:data:`mjopd_ros.core.hardware_profile.KEYS`, plus an
optional one-line ``source``).
"""

from mjopd_ros.core import hardware_profile as profile_mod
from mjopd_ros.robots.catalog import robot_path, SHIPPED
import yaml


class ProfileError(ValueError):
    """A profile file that cannot be used; the message says why."""


def _parse(text, where):
    try:
        values = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, 'problem_mark', None)
        line = f' at line {mark.line + 1}' if mark is not None else ''
        raise ProfileError(f'{where}: not YAML{line}') from None
    if not isinstance(values, dict):
        raise ProfileError(f'{where}: expected a mapping of {", ".join(profile_mod.KEYS)}')
    source = values.pop('source', '')
    if not isinstance(source, str):
        raise ProfileError(f'{where}: source must be one line of text')
    return values, source


def profile_from_text(text, name, base=None):
    """Return the :class:`~mjopd_ros.core.hardware_profile.Profile` of YAML ``text``."""
    values, source = _parse(text, name)
    try:
        return profile_mod.from_mapping(values, name=name, source=source, base=base)
    except ValueError as exc:
        raise ProfileError(f'{name}: {exc}') from None


def load_profile_file(path, base=None):
    """Return the profile of the YAML file ``path`` (ProfileError naming what is wrong)."""
    try:
        with open(path, encoding='utf-8') as f:
            text = f.read(1 << 20)
    except (OSError, UnicodeDecodeError) as exc:
        raise ProfileError(f'cannot read {path} ({getattr(exc, "strerror", None) or exc})') \
            from None
    return profile_from_text(text, str(path), base=base)


def robot_profile(name):
    """
    Return the profile of the robot called ``name``.

    A shipped robot's file (the paper arm's: its ideal plant); any other name (a user's
    URDF), or a shipped robot without its file, the ``typical`` profile at 1 kHz.
    """
    if name not in SHIPPED:
        return profile_mod.typical()
    path = robot_path(name).with_name(f'{name}.profile.yaml')
    if not path.is_file():
        return profile_mod.typical()
    profile = load_profile_file(path)
    return profile_mod.Profile(control_period=profile.control_period, sensing=profile.sensing,
                               name=name, source=profile.source)
