# Hardware profile of the UR5e (docs/design.md section 10): what mjopd tunes it on.
# control_period: the e-Series controller and the UR ROS 2 driver run at 500 Hz
#   (Universal Robots e-Series user manual; ur_robot_driver's update_rate 500).
# Universal Robots publishes no joint encoder resolution, velocity estimate or torque
#   rate limit: the typical values of docs/design.md section 7 are used.
# gravity_compensation: off. Effort control of a UR (direct torque control, PolyScope
#   5.23.0 / 10.10.0 or later) is taken as applying the commanded torque without the
#   controller's own gravity model; if your driver adds it, pass --gravity-compensation on.
source: Universal Robots e-Series 500 Hz controller; typical sensing values
control_period: 0.002
encoder_counts: 131072
position_noise: 0.0
velocity_estimate: difference
velocity_filter_hz: 100.0
command_delay: 1
torque_rate_limit: 1000.0
gravity_compensation: false
