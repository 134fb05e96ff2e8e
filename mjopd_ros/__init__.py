"""MJ-OPD: minimum-jerk optimal PD tuning of a 2-DOF arm, as a ROS 2 Jazzy package."""

__version__ = '0.1.0'
