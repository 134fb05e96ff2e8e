"""
Clients of a worker graph: :mod:`worker` (WorkerClient) and its :mod:`futures` helpers.

Imports :mod:`mjopd_ros.interface` and :mod:`mjopd_ros.config`, never a node module.
"""
