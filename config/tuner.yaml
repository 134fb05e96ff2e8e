# Parameters of the tuner node (ros2 run mjopd_ros tuner --ros-args --params-file FILE;
# installed as share/mjopd_ros/config/tuner.yaml, the default of tune.launch.py).
# These are the defaults: the paper's GA (Section IV) on two worker graphs /w0 and /w1,
# the workers `mjopd sim` and sim.launch.py start by default. Not listed because a ROS
# parameters file cannot hold an empty list: initial_kp/initial_kd (one gain per joint,
# instead of the initial_gains preset), zn_kp/zn_kd (the ZN-PD gains of the comparison,
# instead of our ZN), initial_ki and i_clamp (controller pid: one value per joint; default
# 0 and each joint's torque limit).

/**/tuner:
  ros__parameters:
    workers: [/w0, /w1]          # worker namespaces; '' or / = the root namespace; [auto]:
                                 # every worker graph in the domain (mjopd sim --prefix)
    min_workers: 1               # with [auto]: workers to wait for at start (ready_timeout)
    backend: graph               # graph | inprocess (core simulate, the oracle)
    mode: ga                     # ga | zn | zn+ga (ZN first, then the GA)
    # the robot: '' and '' = the paper's 2-DOF arm, or the robot the first worker's plant
    # describes (robot_description); a shipped robot (mjopd robots) or a URDF file
    robot: ''                    # paper_2dof | ur5e | panda
    urdf: ''                     # path of a URDF file (instead of robot)
    controller: pd               # pd | pid (searches Kp, Ki, Kd per joint; ZN-PID intervals)
    # GA (one per joint, in joint_order)
    joint_order: [joint2, joint1]
    population: 20
    generations: 15
    crossover_probability: 0.8
    mutation_probability: 0.1
    sigma: 0.1                   # Gaussian mutation, gene space [0, 1]
    elitism: true
    seed: 0
    # search intervals: fixed = the box kp_bounds x kd_bounds for both joints (Eq. 15);
    # zn = kp_factors x each joint's ZN Kp, kd_factors x its ZN Kd (Section IV)
    bounds: fixed                # fixed | zn
    kp_bounds: [0.0, 10000.0]    # N m/rad (bounds: fixed)
    kd_bounds: [0.0, 1000.0]     # N m s/rad (bounds: fixed)
    kp_factors: [0.1, 10.0]      # [low, high] x ZN Kp (bounds: zn)
    kd_factors: [0.1, 30.0]      # [low, high] x ZN Kd (bounds: zn)
    zn_source: paper             # ZN gains of zn: paper (zn-pd-paper) | ours (mode zn+ga)
    # objective (Eq. 14)
    weights:
      alpha: 10.0
      beta: 0.01
      gamma: 0.1
      delta: 1.0
    normalization: reference     # reference | none
    initial_gains: zn-pd-paper   # preset of the reference rollout and the joint not tuned
    seed_initial: false          # put the initial gains into the first population
    # robust tuning (DESIGN.md section 8): each candidate scored on the same sampled plants
    robust_samples: 0            # S sampled plants (payload, friction, noise seed); 0 = nominal
    robust_aggregate: cvar       # mean | cvar (mean of the worst quarter) | worst
    robust_seed: 0               # seed of the sampled plants
    # stability margins (docs/design.md section 10): negative = the robot's default
    # (45 deg / 6 dB for a URDF robot, none for the paper's arm), .nan = no limit
    min_phase_margin: -1.0       # deg
    min_gain_margin: -1.0        # dB
    # task, set on every worker at start
    task:
      start_positions: [0.0, 0.0]                                  # rad
      goal_positions: [0.7853981633974483, 0.39269908169872414]    # pi/4, pi/8 rad
      duration: 2.0                                                # s
      control_period: 0.001                                        # s
      substeps: 4                                                  # RK4 steps per period
      friction: ''               # '' = the plant's own; viscous | none | coulomb | both
    # sensing and actuation of the plant (DESIGN.md section 7), set on every worker;
    # all off = the paper's ideal plant
    sensing:
      encoder_counts: 0          # counts per revolution; 0 = exact position
      position_noise: 0.0        # rad, standard deviation (seeded per rollout)
      velocity_estimate: exact   # exact | difference (then low-pass filtered)
      velocity_filter_hz: 0.0    # Hz, cutoff of the velocity estimate; 0 = no filter
      command_delay: 0           # control periods between command and torque
      torque_rate_limit: 0.0     # N m/s; 0 = none
      gravity_compensation: false  # the robot adds g(q) to the command (docs/design.md section 10)
      seed: 0                    # position noise seed of the nominal plant
    # Ziegler-Nichols experiment (mode zn, zn+ga)
    zn_step: 0.001               # rad, set-point step of the tested joint
    zn_duration: 1.0             # s per rollout
    zn_hold_gains: zn-pd-paper   # preset holding the other joint
    # recording and outputs
    bag: ''                      # bag directory to create; '' = no bag
    record: best                 # best | all | none
    resume: false                # continue the run recorded in bag (into bag-resumed-N)
    output: ''                   # gains file for pd_controller (--params-file ready)
    ros2_control_out: ''         # joint_trajectory_controller parameter file to write
    ros2_control_name: joint_trajectory_controller   # its controller name
    apply: false                 # set the tuned gains on every live pd_controller
    compare: true                # comparison rollouts zn-pd, mj-opd, zn-pd-paper, mj-opd-paper
    rollout_timeout: 30.0        # wall s per rollout before the retry on another worker
    ready_timeout: 60.0          # wall s for workers to answer (at start; again if all are gone)
