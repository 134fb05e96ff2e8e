"""
Parameter validation of the nodes, without rclpy.

:mod:`values` holds the value validators (each raises
:class:`~mjopd_ros.config.values.ParameterError` naming the parameter);
:mod:`plant`, :mod:`controller` and :mod:`trajectory` the parameter schemas
and checks of the worker nodes, :mod:`tuner` those of the tuner, shared by the
nodes and :mod:`mjopd_ros.params.files`.
"""
