"""
Clients of a worker graph: :mod:`worker`, :mod:`futures`, :mod:`parameters`.

:mod:`worker` holds WorkerClient, :mod:`futures` its helpers, :mod:`parameters` the get
and set calls on one node.

Imports :mod:`mjopd_ros.interface` and :mod:`mjopd_ros.config`, never a node module.
"""
