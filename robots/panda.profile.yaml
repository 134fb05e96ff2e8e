# Hardware profile of the Franka Panda / FER (docs/design.md section 10).
# control_period: the Franka Control Interface's 1 kHz torque interface (libfranka).
# velocity: libfranka's low-pass filter default cutoff 100 Hz (lowpass_filter.h,
#   kDefaultCutoffFrequency) on a differenced position.
# torque_rate_limit: libfranka rate_limiting.h kMaxTorqueRate, 1000 N m/s.
# command_delay: ros2_control's read -> update -> write cycle applies a command one
#   period later.
# gravity_compensation: on. The robot adds its own gravity (and friction) compensation
#   to the commanded torque (libfranka's torque interface).
# encoder_counts: Franka publishes none; the typical 2^17 counts per revolution.
source: libfranka 1 kHz torque interface (rate_limiting.h, lowpass_filter.h)
control_period: 0.001
encoder_counts: 131072
position_noise: 0.0
velocity_estimate: difference
velocity_filter_hz: 100.0
command_delay: 1
torque_rate_limit: 1000.0
gravity_compensation: true
