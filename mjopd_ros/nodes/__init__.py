"""
The rclpy nodes of the MJ-OPD graph, one per module.

:mod:`trajectory_publisher`, :mod:`pd_controller` and :mod:`plant` form one
worker graph (see DESIGN.md, section 2); :mod:`params` holds the parameter
declaration and validation helpers they share.
"""
