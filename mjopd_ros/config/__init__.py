"""
Parameter validation of the nodes, without rclpy.

:mod:`schema` declares each parameter once (its node name, type, default, bounds or
choices, unit, description and CLI flag; :mod:`param` is what comes from one: its check,
descriptor fields, argparse flag and docs row); :mod:`values` holds the value validators
(each raises :class:`~mjopd_ros.config.values.ParameterError` naming the parameter);
:mod:`plant`, :mod:`controller` and :mod:`trajectory` the checks of the worker nodes that
span several parameters, :mod:`tuner` those of the tuner, shared by the nodes and
:mod:`mjopd_ros.params.files`.
"""
