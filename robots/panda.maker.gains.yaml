# The Panda's joint impedance gains of Franka's own example, for comparison with ours:
# libfranka examples/joint_impedance_control.cpp (k_gains stiffness N m/rad, d_gains
# damping N m s/rad), the same values in franka_ros's joint impedance example controller.
# Use: mjopd margins --robot panda --gains-file robots/panda.maker.gains.yaml
#      mjopd robustness --robot panda --gains-file robots/panda.maker.gains.yaml
#        --gains-file <your tuned gains>
/**/pd_controller:
  ros__parameters:
    joints: [panda_joint1, panda_joint2, panda_joint3, panda_joint4, panda_joint5,
             panda_joint6, panda_joint7]
    gains:
      panda_joint1: {p: 600.0, d: 50.0}
      panda_joint2: {p: 600.0, d: 50.0}
      panda_joint3: {p: 600.0, d: 50.0}
      panda_joint4: {p: 600.0, d: 50.0}
      panda_joint5: {p: 250.0, d: 30.0}
      panda_joint6: {p: 150.0, d: 25.0}
      panda_joint7: {p: 50.0, d: 15.0}
