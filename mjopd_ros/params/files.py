"""
Check a ROS 2 parameters file before the nodes that will read it are started.

:func:`check_params_file` loads the file safely and requires the layout ROS 2
reads (:mod:`mjopd_ros.params.rcl_yaml`)::

    /**/plant:                # a node name or pattern (*, **), with or without a leading /
      ros__parameters:
        substeps: 4
        link: {m1: 23.9}      # nested mappings are dotted names: link.m1

and checks what ROS itself would refuse late or not name (a value that is
missing, a list of mixed types). For every entry that applies to one of the
given nodes it then checks the parameters the way the node does at start:
an undeclared name is refused (as the node refuses it) and the values go
through the node's own validators (:func:`mjopd_ros.config.plant.validate`,
:func:`mjopd_ros.config.trajectory.validate`,
:func:`mjopd_ros.config.controller.validate`,
:func:`mjopd_ros.config.tuner.tuner_config`). Entries that match none of the
nodes are ignored, as ROS ignores them. Scalars are typed as rcl types them
(``1e3`` is a double, ``~`` and ``1_000`` are strings, ``yes`` is true), so
the values checked are the values the node would get. Every error is one
line ``FILE: KEY: what is wrong`` naming the key, e.g.
``sim.yaml: /**/plant.ros__parameters.link.m3: unknown parameter of plant``.

The file is read by the package's one loader,
:func:`mjopd_ros.params.rcl_yaml.parse_params_text`, which accepts what rcl
accepts (launch_ros's ``yaml.dump`` files with ``!!python/tuple`` included)
and refuses what rcl refuses or misreads (docs/design.md, "Parameter files as
rcl reads them").
"""

import argparse
import difflib
import os
import re

from mjopd_ros.config import controller
from mjopd_ros.config import plant
from mjopd_ros.config import trajectory
from mjopd_ros.config.values import ParameterError
from mjopd_ros.config.values import QOS_OVERRIDES_PREFIX
from mjopd_ros.config.values import ROS_BUILTIN_PARAMETERS
from mjopd_ros.interface import names
from mjopd_ros.params.rcl_yaml import load_params_yaml
from mjopd_ros.params.rcl_yaml import NO_VALUE  # noqa: F401 - part of this module's API
from mjopd_ros.params.rcl_yaml import node_names
from mjopd_ros.params.rcl_yaml import ParamsFileError
from mjopd_ros.params.rcl_yaml import parse_params_file
from mjopd_ros.params.rcl_yaml import rcl_scalar  # noqa: F401 - part of this module's API
from mjopd_ros.params.rcl_yaml import ROS_PARAMETERS

WORKER_NODES = names.WORKER_NODES
"""The nodes of one worker graph (what ``mjopd sim``, ``tune`` and ``demo`` start)."""


# -- the nodes' own checks ----------------------------------------------------------------
class _NodeSpec:
    """The parameters of one of our nodes: defaults, declared names, the node's validation."""

    def __init__(self, defaults, validate, known=None):
        self.defaults = defaults
        self.validate = validate
        self.known = known or (lambda values: set(self.defaults))


def _tuner_spec():
    from mjopd_ros.config import tuner

    return _NodeSpec(dict(tuner.PARAMETERS), tuner.tuner_config)


NODE_SPECS = {
    names.PLANT: lambda: _NodeSpec(plant.defaults(), plant.validate),
    names.PD_CONTROLLER: lambda: _NodeSpec(controller.defaults(), controller.validate,
                                           controller.known_parameters),
    names.TRAJECTORY_PUBLISHER: lambda: _NodeSpec(trajectory.defaults(), trajectory.validate),
    'tuner': _tuner_spec,
}
"""The nodes :func:`check_params_file` knows, by node name."""


def _locate(message, key_of):
    """
    Return (key, reason) for a validator's message, which starts with the parameter name.

    ``key`` is the file key of that parameter (of the first one given in the
    file, for ``a/b ...`` naming several), or None if the message names none
    of the file's parameters; ``reason`` drops the name when the key shows it.
    """
    match = re.match(r'([\w.]+(?:/[\w.]+)*)(: | )', message)
    if match is None:
        return None, message
    names = match.group(1).split('/')
    given = [name for name in names if name in key_of]
    if not given:
        return None, message
    if len(names) > 1:
        return key_of[given[0]], message
    return key_of[given[0]], message[match.end():]


def _check_node(node, overrides, key_of, entry):
    """Check the merged ``overrides`` of one node as the node does at start."""
    spec = NODE_SPECS[node]()
    values = dict(spec.defaults)
    values.update(overrides)
    try:
        known = spec.known(values)
    except ParameterError as error:
        where, reason = _locate(str(error), key_of)
        raise ParamsFileError(f'{where or entry}: {reason}') from None
    for name in overrides:  # In file order.
        value = overrides[name]
        if name.startswith(QOS_OVERRIDES_PREFIX):
            continue
        if name in ROS_BUILTIN_PARAMETERS:  # rclpy's own, all booleans
            if not isinstance(value, bool):
                raise ParamsFileError(f'{key_of[name]}: must be true or false, got {value!r}')
            continue
        if name not in known:
            close = difflib.get_close_matches(name, sorted(known), n=1)
            hint = f' (did you mean {close[0]}?)' if close else ''
            raise ParamsFileError(f'{key_of[name]}: unknown parameter of {node}{hint}')
    try:
        spec.validate(values)
    except ValueError as error:  # ParameterError, or the core's reason for a bad plan.
        where, reason = _locate(' '.join(str(error).splitlines()), key_of)
        raise ParamsFileError(f'{where or entry}: {reason}') from None


def _candidate_names(entries, node, namespaces):
    """Return the fully qualified names of ``node`` that the entries may apply to."""
    if namespaces is not None:
        return [f'{ns.rstrip("/")}/{node}' for ns in namespaces]
    return node_names(entries, node)


def check_params_data(data, path, nodes=WORKER_NODES, namespaces=None):
    """
    Check loaded parameters-file data; see :func:`check_params_file`.

    Returns
    -------
    list of tuple
        The entries, as :func:`parse_params_file` returns them.

    """
    entries = parse_params_file(data, path)
    for node in nodes:
        for fqn in _candidate_names(entries, node, namespaces):
            overrides, key_of, entry = {}, {}, None
            for key, regex, values, keys in entries:  # Later entries win, as in rclpy.
                if regex.fullmatch(fqn):
                    overrides.update(values)
                    key_of.update(keys)
                    entry = f'{path}: {key}.{ROS_PARAMETERS}'
                    if key.split('/')[-1] != node:
                        entry = f'{entry} (for {node})'
            if entry is not None:
                _check_node(node, overrides, key_of, entry)
    return entries


def check_params_file(path, nodes=WORKER_NODES, namespaces=None):
    """
    Check a ROS 2 parameters file for ``nodes``; raise ParamsFileError naming the bad key.

    Parameters
    ----------
    path : str or os.PathLike
        The file.
    nodes : iterable of str
        Names of our nodes that will read it (keys of :data:`NODE_SPECS`);
        empty: check only the YAML and the layout.
    namespaces : iterable of str, optional
        The namespaces the nodes run in ('' = root). Default: any namespace
        (the node name each entry names is checked, with every entry that
        matches it).

    Returns
    -------
    list of tuple
        The entries, as :func:`parse_params_file` returns them.

    Raises
    ------
    ParamsFileError
        One line ``FILE: KEY: what is wrong``.

    """
    path = os.fspath(path)
    try:
        with open(path, encoding='utf-8') as handle:
            text = handle.read()
    except OSError as error:
        raise ParamsFileError(f'{path}: cannot read ({error.strerror})') from None
    except UnicodeDecodeError:
        raise ParamsFileError(f'{path}: not a UTF-8 text file') from None
    data = load_params_yaml(text, path)
    return check_params_data(data, path, nodes, namespaces)


def worker_params_file(text):
    """Argparse type of ``--params-file`` for worker nodes: the path, checked before any start."""
    if not os.path.isfile(text):
        raise argparse.ArgumentTypeError(f'no such file: {text}')
    try:
        check_params_file(text, WORKER_NODES)
    except ParamsFileError as error:
        raise argparse.ArgumentTypeError(str(error)) from None
    return text


def ros_args_params_files(args):
    """Return the files given with ``--params-file`` inside ``--ros-args`` in ``args``."""
    files = []
    inside = False
    tokens = list(args)
    for index, token in enumerate(tokens):
        if token == '--ros-args':
            inside = True
        elif token == '--':
            inside = False
        elif inside and token == '--params-file' and index + 1 < len(tokens):
            files.append(tokens[index + 1])
    return files
