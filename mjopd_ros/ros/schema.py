"""
Typed node declarations from the parameter schema (:mod:`mjopd_ros.config.schema`).

:func:`descriptor` makes a parameter's ``ParameterDescriptor`` (its type, description with
unit and choices, and ``FloatingPointRange``/``IntegerRange`` where both bounds are closed),
:func:`declare` declares it, checked by the schema first so that a bad override is one line
naming it (:class:`~mjopd_ros.config.values.ParameterError`). :class:`Guard` keeps the
schema's messages for ``ros2 param set``: rclpy checks a descriptor's type and range before
the node's set-parameters callback and would answer in its own words, so a pre-set callback
turns an integer into a double (``ros2 param set ... 5``, docs/design.md section 2) and
holds back a value the schema refuses (the node's callback then returns its reason).
"""

from dataclasses import replace

from mjopd_ros.config import schema
from mjopd_ros.config.values import ParameterError
from rcl_interfaces.msg import FloatingPointRange
from rcl_interfaces.msg import IntegerRange
from rcl_interfaces.msg import ParameterDescriptor
from rcl_interfaces.msg import ParameterType
from rcl_interfaces.msg import SetParametersResult

TYPES = {'double': ParameterType.PARAMETER_DOUBLE, 'integer': ParameterType.PARAMETER_INTEGER,
         'bool': ParameterType.PARAMETER_BOOL, 'string': ParameterType.PARAMETER_STRING,
         'double_array': ParameterType.PARAMETER_DOUBLE_ARRAY,
         'string_array': ParameterType.PARAMETER_STRING_ARRAY}
"""The ParameterType of each schema type."""


def descriptor(param, read_only=False):
    """Return the typed ParameterDescriptor of a schema parameter."""
    fields = schema.descriptor_fields(param, read_only)
    result = ParameterDescriptor(type=TYPES[fields['type']], description=fields['description'],
                                 read_only=read_only)
    if 'floating_point_range' in fields:
        low, high = fields['floating_point_range']
        result.floating_point_range = [FloatingPointRange(from_value=low, to_value=high)]
    if 'integer_range' in fields:
        low, high = fields['integer_range']
        result.integer_range = [IntegerRange(from_value=low, to_value=high, step=1)]
    return result


def override(node, name, default):
    """Return the override of ``name`` (params file, ``-p``) the node was started with."""
    overrides = getattr(node, '_parameter_overrides', {}) or {}  # rclpy keeps them there
    return overrides[name].value if name in overrides else default


def declare(node, param, default=None, *, read_only=False, check=None):
    """
    Declare ``param`` typed, with its descriptor; return its value.

    The value (the override, else ``default``, else the schema's default) is checked by
    ``check(param, value)`` (default :func:`mjopd_ros.config.schema.check`) before rclpy
    sees it: a bad one raises ParameterError naming the parameter.
    """
    from rclpy.exceptions import InvalidParameterTypeException
    from rclpy.exceptions import InvalidParameterValueException

    default = param.default if default is None else default
    value = override(node, param.name, default)
    (check or schema.check)(param, value)
    value = schema.coerce(param, value)
    try:
        return node.declare_parameter(param.name, value, descriptor(param, read_only),
                                      ignore_override=True).value
    except (InvalidParameterTypeException, InvalidParameterValueException) as error:
        raise ParameterError(f'{param.name}: {" ".join(str(error).split())}') from None


def declare_all(node, defaults, params):
    """
    Declare every one of ``defaults`` (``{name: default}``); return ``{name: value}``.

    Those on the schema (``params``) typed, the others dynamically typed
    (:func:`mjopd_ros.ros.parameters.declare`: their checks are the node's own); a
    :class:`Guard` answers ``ros2 param set`` of the typed ones.
    """
    from mjopd_ros.ros.parameters import declare as declare_dynamic

    known = {p.name: p for p in params}
    values = {name: declare(node, known[name], default) if name in known
              else declare_dynamic(node, name, default) for name, default in defaults.items()}
    guard = Guard(node, [known[name] for name in defaults if name in known])
    node.add_on_set_parameters_callback(guard.callback)
    return values


def type_only(param, value):
    """Check only the type of ``value`` (bounds and plans are checked later by the node)."""
    return schema.check(replace(param, low=None, high=None), value)


class Guard:
    """
    The schema's checks of ``ros2 param set``, ahead of rclpy's descriptor checks.

    Parameters
    ----------
    node : rclpy.node.Node
        The node whose parameters are guarded (a pre-set callback is added to it).
    params : iterable of Param
        Its schema parameters.
    check : callable, optional
        ``check(param, value)`` raising ParameterError (default the full schema check;
        :func:`type_only` for parameters whose bounds the node checks later).

    """

    def __init__(self, node, params, check=None):
        self._node = node
        self._params = {p.name: p for p in params}
        self._check = check or schema.check
        self._refused = []
        node.add_pre_set_parameters_callback(self.pre_set)

    def pre_set(self, parameters):
        """Coerce integers to doubles; hold back what the schema refuses (its reason kept)."""
        from rclpy.parameter import Parameter

        self._refused = []
        out = []
        for parameter in parameters:
            param = self._params.get(parameter.name)
            if param is None or parameter.type_ == Parameter.Type.NOT_SET \
                    or not self._node.has_parameter(parameter.name) \
                    or self._node.describe_parameter(parameter.name).read_only:
                out.append(parameter)  # rclpy's answer: undeclared, read-only, NOT_SET
                continue
            try:
                self._check(param, parameter.value)
            except ParameterError as error:
                self._refused.append(str(error))
                out.append(self._node.get_parameter(parameter.name))
                continue
            out.append(Parameter(parameter.name, value=schema.coerce(param, parameter.value)))
        return out

    def callback(self, parameters):
        """Answer a set-parameters request with :meth:`verdict` (for a node with no callback)."""
        del parameters
        return self.verdict() or SetParametersResult(successful=True)

    def verdict(self):
        """Return the SetParametersResult of a refused value (None: nothing was refused)."""
        refused, self._refused = self._refused, []
        if refused:
            return SetParametersResult(successful=False, reason=refused[0])
        return None
