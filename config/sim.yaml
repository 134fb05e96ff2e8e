# Defaults of one worker graph (plant, pd_controller, trajectory_publisher) as a
# ROS 2 parameters file. The /**/ wildcards match the nodes in the root namespace
# (one worker) and under /w0, /w1, ... (several workers), so one file serves all.
# `mjopd sim --params-file FILE` and `ros2 launch mjopd_ros sim.launch.py
# params_file:=FILE` take a copy with your changes.

/**/trajectory_publisher:
  ros__parameters:
    joints: [joint1, joint2]
    start_positions: [0.0, 0.0]                      # rad
    goal_positions: [0.7853981633974483, 0.39269908169872414]  # pi/4, pi/8 rad
    start_velocities: [0.0, 0.0]                     # rad/s
    goal_velocities: [0.0, 0.0]
    start_accelerations: [0.0, 0.0]                  # rad/s^2
    goal_accelerations: [0.0, 0.0]
    t0: 0.0                                          # s, polynomial time of sample 0
    duration: 2.0                                    # s
    control_period: 0.001                            # s
    lockstep: true

/**/pd_controller:
  ros__parameters:
    joints: [joint1, joint2]
    gains:                                           # the paper's ZN-PD (Table I)
      joint1: {p: 8550.0, d: 415.0}                  # N m/rad, N m s/rad
      joint2: {p: 160.0, d: 15.0}

/**/plant:
  ros__parameters:
    joints: [joint1, joint2]
    initial_positions: [0.0, 0.0]                    # rad, at rest
    control_period: 0.001                            # s (zero-order hold)
    substeps: 4                                      # RK4 steps per control period
    lockstep: true
    clock_period: 0.01                               # sim s between clock messages
    friction:
      viscous: [2.288, 0.175]                        # N m s/rad
      coulomb: [0.0, 0.0]                            # N m (off)
      coulomb_velocity: 0.01                         # rad/s, tanh smoothing
    torque_limits: [150.0, 15.0]                     # N m
    sensing:                                         # docs/design.md section 7; all off = ideal
      encoder_counts: 0                              # counts/rev; 0 = exact position
      position_noise: 0.0                            # rad, standard deviation
      velocity_estimate: exact                       # exact | difference
      velocity_filter_hz: 0.0                        # Hz; 0 = no filter
      command_delay: 0                               # control periods
      torque_rate_limit: 0.0                         # N m/s; 0 = none
      seed: 0                                        # position noise seed
