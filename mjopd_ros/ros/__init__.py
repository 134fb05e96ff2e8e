"""
rclpy glue shared by the nodes.

:mod:`parameters` declares parameters and refuses unknown overrides,
:mod:`runner` is the one ``main`` of every node process, :mod:`shutdown`
stops a node on SIGINT/SIGTERM, :mod:`lifetime` ties a node to the process
that started it, and :mod:`inline` serves a node's per-step subscriptions.
"""
