"""
Read and write gains files: ROS 2 parameter files with ``gains.<joint>.p/d``.

Written files look like::

    /**/pd_controller:
      ros__parameters:
        joints: [joint1, joint2]
        gains:
          joint1: {p: 5611.43, d: 969.85}
          joint2: {p: 1495.46, d: 424.93}

and are ``--params-file`` ready. Reading goes through the package's one
parameters-file loader (:func:`mjopd_ros.params.rcl_yaml.parse_params_text`),
so it takes every form rcl takes: dotted keys (``gains.joint1.p: 5000.0``),
``/**``, namespaced and fully qualified node names (the output of ``ros2
param dump``), several entries (merged as rclpy merges them for a
``pd_controller`` node), and a ros2_control joint_trajectory_controller file
(``<controller>: ros__parameters: {joints: [...], gains: {<joint>: {p, i, d,
i_clamp_max, i_clamp_min, i_clamp, u_clamp_max, u_clamp_min, ...}}}``) under any node
name when it is the only entry with gains (``i_clamp`` gives a clamp not given, the
output clamps are checked against the torque limits when given). It also reads the
JSON printed by ``mjopd tune --json`` (``{"gains": {"joint1": {"p": ..., "d": ...},
...}}``). Nothing is constructed from the file.
"""

import json
import math

from mjopd_ros.config.controller import check_integral_clamp, check_output_clamp
from mjopd_ros.config.controller import PARAMETER_DOUBLE
from mjopd_ros.core.paper import JOINT_NAMES
from mjopd_ros.params.rcl_yaml import node_names
from mjopd_ros.params.rcl_yaml import ParamsFileError
from mjopd_ros.params.rcl_yaml import parse_params_text
import yaml

CONTROLLER = 'pd_controller'
REQUIRED = ('p', 'd')
OPTIONAL = ('i', 'i_clamp_max', 'i_clamp_min')
"""Per-joint gains returned when present; other keys (ff_velocity_scale, ...) are ignored."""


class GainsFileError(ValueError):
    """A gains file that cannot be used; the message says why."""


LEGACY = 'i_clamp'
OUTPUT = ('u_clamp_max', 'u_clamp_min')
"""Keys of a joint_trajectory_controller file read, checked and applied, not returned."""


def _check(value, name, path, non_negative=True, infinite=False):
    bad = isinstance(value, bool) or not isinstance(value, (int, float))
    finite = not math.isnan(value) if infinite and not bad else not bad and math.isfinite(value)
    if bad or not finite or (non_negative and value < 0):
        wanted = 'a finite number >= 0' if non_negative else 'a finite number'
        wanted = 'a number (inf allowed)' if infinite else wanted
        raise GainsFileError(f'{path}: {name} must be {wanted}, got {value!r}')
    return float(value)


def _check_entry(joint, entry, path, limit):
    """Apply ``i_clamp`` to the sides not given; check the clamps (GainsFileError)."""
    if LEGACY in entry:
        try:
            check_integral_clamp(LEGACY, entry[LEGACY], f'gains.{joint}.{LEGACY}')
        except ValueError as error:
            raise GainsFileError(f'{path}: {error}') from None
        # joint_trajectory_controller >= 4.33.1: i_clamp_max/min first, else +-i_clamp.
        entry.setdefault('i_clamp_max', entry[LEGACY])
        entry.setdefault('i_clamp_min', -entry[LEGACY])
    if 'i_clamp_min' in entry and 'i_clamp_max' in entry \
            and entry['i_clamp_min'] > entry['i_clamp_max']:
        raise GainsFileError(f'{path}: gains.{joint}: i_clamp_min '
                             f'{entry["i_clamp_min"]!r} is above i_clamp_max '
                             f'{entry["i_clamp_max"]!r}')
    for kind in ('i_clamp_min', 'i_clamp_max'):
        try:
            check_integral_clamp(kind, entry.get(kind, 0.0), f'gains.{joint}.{kind}')
        except ValueError as error:
            raise GainsFileError(f'{path}: {error}') from None
    for kind in OUTPUT:
        if kind in entry:
            try:
                check_output_clamp(PARAMETER_DOUBLE, entry[kind], f'gains.{joint}.{kind}',
                                   limit)
            except ValueError as error:
                raise GainsFileError(f'{path}: {error}') from None


def _joint_gains(values, path, torque_limits=None):
    """
    Return ``{joint: {key: float}}`` from dotted ``gains.<joint>.<key>`` values, file order.

    ``torque_limits`` (``{joint: N m}``, optional) bound the output clamps.
    """
    by_joint = {}
    for name, value in values.items():
        parts = name.split('.')
        if parts[0] != 'gains' or len(parts) != 3:
            continue
        joint, key = parts[1], parts[2]
        entry = by_joint.setdefault(joint, {})
        if key in REQUIRED + OPTIONAL + (LEGACY,) + OUTPUT:
            entry[key] = _check(value, name, path, non_negative=key in ('p', 'i', 'd'),
                                infinite=key in OUTPUT)
    for joint, entry in by_joint.items():
        if not all(key in entry for key in REQUIRED):
            raise GainsFileError(f'{path}: gains.{joint} needs keys p and d')
        _check_entry(joint, entry, path, (torque_limits or {}).get(joint))
    return {joint: {key: entry[key] for key in REQUIRED + OPTIONAL if key in entry}
            for joint, entry in by_joint.items()}


def _gains_of_entries(entries, path, torque_limits=None):
    """Return the gains the entries give a ``pd_controller``, else those of the only entry."""
    found = {}
    for fqn in node_names(entries, CONTROLLER):
        values = {}
        for _, regex, entry_values, _ in entries:  # Later entries win, as in rclpy.
            if regex.fullmatch(fqn):
                values.update(entry_values)
        gains = _joint_gains(values, path, torque_limits)
        if gains:
            found[fqn] = gains
    distinct = []
    for gains in found.values():
        if gains not in distinct:
            distinct.append(gains)
    if len(distinct) > 1:
        raise GainsFileError(f'{path}: different gains for {" and ".join(found)}; give the '
                             f'gains of one {CONTROLLER}')
    if distinct:
        return distinct[0]
    with_gains = [(key, _joint_gains(values, path, torque_limits))
                  for key, _, values, _ in entries]
    with_gains = [(key, gains) for key, gains in with_gains if gains]
    if len(with_gains) == 1:
        return with_gains[0][1]
    if with_gains:
        raise GainsFileError(f'{path}: gains for several nodes '
                             f'({", ".join(key for key, _ in with_gains)}) and none for '
                             f'{CONTROLLER}; give one')
    raise GainsFileError(f'{path}: no pd_controller gains found (expected gains.<joint>.p and '
                         f'.d under ros__parameters)')


def _json_gains(text, path, torque_limits=None):
    """Return the gains of ``mjopd tune --json`` output, or None if ``text`` is not that."""
    try:
        data = json.loads(text)
    except ValueError:
        return None
    if not isinstance(data, dict) or 'gains' not in data:
        return None
    gains = data['gains']
    if not isinstance(gains, dict) or not gains:
        raise GainsFileError(f'{path}: "gains" must map joint names to {{"p": .., "d": ..}}')
    values = {}
    for joint, entry in gains.items():
        if not isinstance(entry, dict):
            raise GainsFileError(f'{path}: gains.{joint} needs keys p and d')
        values.update({f'gains.{joint}.{key}': value for key, value in entry.items()})
    return _joint_gains(values, path, torque_limits)


def read_gains_by_joint(path, torque_limits=None):
    """
    Return the gains of a gains file as ``{joint: {'p', 'd'[, 'i', 'i_clamp_max', ...]}}``.

    Parameters
    ----------
    path : str or os.PathLike
        A ROS 2 parameters file (any form rcl reads) or ``mjopd tune --json``
        output.
    torque_limits : dict, optional
        ``{joint: N m}``: a joint_trajectory_controller file's ``u_clamp_max`` must not
        be below its joint's limit nor ``u_clamp_min`` above minus it (the rollout
        saturates at the limit only).

    Returns
    -------
    dict
        Keyed by joint name in file order; per joint the floats ``p`` and
        ``d``, and ``i``, ``i_clamp_max``, ``i_clamp_min`` when given (a side not given
        is plus or minus ``i_clamp`` when that is, as in joint_trajectory_controller
        4.33.1 and later).

    Raises
    ------
    GainsFileError
        If the file is missing, not a parameters file rcl reads, has no
        usable gains, or a clamp that control_toolbox (or the torque limit) refuses.

    """
    try:
        with open(path, encoding='utf-8') as f:
            text = f.read()
    except OSError as exc:
        raise GainsFileError(f'{path}: cannot read ({exc.strerror})') from None
    except UnicodeDecodeError:
        raise GainsFileError(f'{path}: not a UTF-8 text file') from None
    gains = _json_gains(text, path, torque_limits)
    if gains is not None:
        return gains
    try:
        entries = parse_params_text(text, str(path))
    except ParamsFileError as error:
        raise GainsFileError(str(error)) from None
    return _gains_of_entries(entries, path, torque_limits)


def read_gains(path):
    """
    Return ``(kp, kd)`` of (joint1, joint2) from a gains file.

    Raises
    ------
    GainsFileError
        If the file is missing, not a parameters file rcl reads, or has no
        usable gains for joint1 and joint2.

    """
    gains = read_gains_by_joint(path)
    for joint in JOINT_NAMES:
        if joint not in gains:
            raise GainsFileError(f'{path}: gains.{joint} needs keys p and d (the file has '
                                 f'gains for {", ".join(gains)})')
    return (tuple(gains[joint]['p'] for joint in JOINT_NAMES),
            tuple(gains[joint]['d'] for joint in JOINT_NAMES))


def params_yaml(kp, kd, node='/**/pd_controller', joints=JOINT_NAMES):
    """Return the parameter-file text for ``pd_controller`` with these gains."""
    return gains_yaml({joint: {'p': float(kp[j]), 'd': float(kd[j])}
                       for j, joint in enumerate(joints)}, node)


def gains_yaml(gains, node='/**/pd_controller'):
    """
    Return the parameter-file text for ``pd_controller`` of ``{joint: {p, d, ...}}``.

    The joints are the mapping's, in its order; ``i``, ``i_clamp_max`` and
    ``i_clamp_min`` are written when a joint has them (PID).
    """
    entries = {joint: {key: float(value) for key, value in values.items()}
               for joint, values in gains.items()}
    params = {'joints': list(entries), 'gains': entries}
    return yaml.safe_dump({node: {'ros__parameters': params}}, sort_keys=False)


def write_gains(path, kp=None, kd=None, joints=JOINT_NAMES, gains=None):
    """Write a ``--params-file`` ready parameter file (``gains``: ``{joint: {p, d, ...}}``)."""
    text = gains_yaml(gains) if gains is not None else params_yaml(kp, kd, joints=joints)
    with open(path, 'w', encoding='utf-8') as f:
        f.write(text)
