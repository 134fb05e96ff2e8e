"""
Read and write gains files: ROS 2 parameter files for ``pd_controller``.

Written files look like::

    /**/pd_controller:
      ros__parameters:
        gains:
          joint1: {p: 5611.43, d: 969.85}
          joint2: {p: 1495.46, d: 424.93}

and are ``--params-file`` ready. Reading also accepts a node name without the
wildcard and the JSON printed by ``mjopd tune --json`` (``{"gains": ...}``).
YAML is loaded with ``yaml.safe_load`` (no object construction).
"""

import json
import math

from mjopd_ros.core.robot import JOINT_NAMES
import yaml


class GainsFileError(ValueError):
    """A gains file that cannot be used; the message says why."""


def _gains_from_mapping(gains, path):
    kp, kd = [], []
    for joint in JOINT_NAMES:
        entry = gains.get(joint) if isinstance(gains, dict) else None
        if not isinstance(entry, dict) or 'p' not in entry or 'd' not in entry:
            raise GainsFileError(f'{path}: gains.{joint} needs keys p and d')
        for key, out in (('p', kp), ('d', kd)):
            v = entry[key]
            bad = isinstance(v, bool) or not isinstance(v, (int, float))
            if bad or not math.isfinite(v) or v < 0:
                raise GainsFileError(f'{path}: gains.{joint}.{key} must be a finite number '
                                     f'>= 0, got {v!r}')
            out.append(float(v))
    return tuple(kp), tuple(kd)


def read_gains(path):
    """
    Return ``(kp, kd)`` of (joint1, joint2) from a gains file.

    Raises
    ------
    GainsFileError
        If the file is missing, not YAML/JSON, or has no usable gains.

    """
    try:
        with open(path, encoding='utf-8') as f:
            text = f.read()
    except OSError as exc:
        raise GainsFileError(f'{path}: cannot read ({exc.strerror})') from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError:
        try:
            data = json.loads(text)
        except ValueError:
            raise GainsFileError(f'{path}: neither YAML nor JSON') from None
    if not isinstance(data, dict):
        raise GainsFileError(f'{path}: expected a mapping at the top level')
    if 'gains' in data:
        return _gains_from_mapping(data['gains'], path)
    for node, section in data.items():
        if isinstance(node, str) and node.rstrip('/').endswith('pd_controller') \
                and isinstance(section, dict):
            params = section.get('ros__parameters', {})
            if isinstance(params, dict) and 'gains' in params:
                return _gains_from_mapping(params['gains'], path)
    raise GainsFileError(f'{path}: no pd_controller gains found')


def params_yaml(kp, kd, node='/**/pd_controller'):
    """Return the parameter-file text for ``pd_controller`` with these gains."""
    gains = {joint: {'p': float(kp[j]), 'd': float(kd[j])}
             for j, joint in enumerate(JOINT_NAMES)}
    params = {'joints': list(JOINT_NAMES), 'gains': gains}
    return yaml.safe_dump({node: {'ros__parameters': params}}, sort_keys=False)


def write_gains(path, kp, kd):
    """Write a ``--params-file`` ready parameter file for ``pd_controller``."""
    with open(path, 'w', encoding='utf-8') as f:
        f.write(params_yaml(kp, kd))
