# Hardware profile of the paper's arm: its ideal plant (exact state, no delay, no rate
# limit, no gravity compensation), so the reproduction stays what it is
# (docs/design.md section 10).
source: the paper's ideal plant
control_period: 0.001
encoder_counts: 0
position_noise: 0.0
velocity_estimate: exact
velocity_filter_hz: 0.0
command_delay: 0
torque_rate_limit: 0.0
gravity_compensation: false
