# Hardware profile of the UR5e (docs/design.md section 10): what mjopd tunes it on.
# control_period: the e-Series controller and the UR ROS 2 driver run at 500 Hz
#   (Universal Robots e-Series user manual; ur_robot_driver's update_rate 500).
# Universal Robots publishes no joint encoder resolution, velocity estimate or torque
#   rate limit: the typical values of docs/design.md section 7 are used.
# gravity_compensation: on. Effort control of a UR is URScript's direct_torque (PolyScope
#   5.23.0 / 10.10.0 or later; ur_robot_driver's effort interfaces): "The function always
#   compensates for gravity, meaning that the provided target torque should not include
#   gravity compensation" (Universal Robots script manual, SW 5.25.1, direct_torque).
source: Universal Robots e-Series 500 Hz controller, direct_torque with its gravity compensation; typical sensing values
control_period: 0.002
encoder_counts: 131072
position_noise: 0.0
velocity_estimate: difference
velocity_filter_hz: 100.0
command_delay: 1
torque_rate_limit: 1000.0
gravity_compensation: true
