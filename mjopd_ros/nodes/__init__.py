"""
The rclpy nodes of the MJ-OPD graph, one per module (a Node subclass and its main).

:mod:`trajectory_publisher`, :mod:`pd_controller` and :mod:`plant` form one
worker graph (see docs/design.md section 2). Nothing imports these modules: what
they share lives in :mod:`mjopd_ros.interface`, :mod:`mjopd_ros.config` and
:mod:`mjopd_ros.ros`.
"""
