<?xml version="1.0"?>
<!--
  The paper's 2-DOF arm (docs/design.md section 3; ref. [18] of the MJ-OPD paper: the
  direct-drive prototype of Kelly, Santibanez and Loria, "Control of Robot Manipulators
  in Joint Space", Springer 2005): l1 = 0.45 m, lc1 = 0.091 m, lc2 = 0.048 m,
  m1 = 23.902 kg, m2 = 3.880 kg, I1 = 1.266 kg m^2, I2 = 0.093 kg m^2 (about the centres
  of mass, around the joint axis; the other two principal moments are set equal, they
  do not enter the planar dynamics), viscous friction 2.288 / 0.175 N m s/rad, Coulomb
  friction 7.17 / 1.734 N m (the prototype's; the paper's model has viscous friction only,
  so the robot paper_2dof turns the Coulomb term off unless a friction mode asks for it:
  mjopd_ros/core/paper.py), actuator limits 150 / 15 N m. Both joints turn about the horizontal y
  axis; at q = 0 the arm hangs straight down along -z under gravity (0, 0, -9.81).
  The tool point at l2 = 0.45 m (the book's link 2 length) does not enter the dynamics.
  Mesh-free; written by the mjopd_ros developers.
-->
<robot name="paper_2dof">
  <!-- Default task of the paper (docs/design.md section 3): (0, 0) to (pi/4, pi/8) in 2 s. -->
  <!-- substeps: 4, the paper task's (docs/design.md section 3), not the convergence check
       of the other robots (test/test_substeps.py: one substep would do here). -->
  <mjopd task_start="0 0" task_goal="0.78539816339744828 0.39269908169872414"
         task_duration="2.0" substeps="4" payload_kg="0.0"
         description="The paper's direct-drive 2-DOF arm (Kelly et al.); the paper's task"/>
  <link name="base_link"/>
  <joint name="joint1" type="continuous">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit effort="150" velocity="100"/>
    <dynamics damping="2.288" friction="7.17"/>
  </joint>
  <link name="link1">
    <inertial>
      <origin xyz="0 0 -0.091" rpy="0 0 0"/>
      <mass value="23.902"/>
      <inertia ixx="1.266" ixy="0" ixz="0" iyy="1.266" iyz="0" izz="1.266"/>
    </inertial>
  </link>
  <joint name="joint2" type="continuous">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0 0 -0.45" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit effort="15" velocity="100"/>
    <dynamics damping="0.175" friction="1.734"/>
  </joint>
  <link name="link2">
    <inertial>
      <origin xyz="0 0 -0.048" rpy="0 0 0"/>
      <mass value="3.880"/>
      <inertia ixx="0.093" ixy="0" ixz="0" iyy="0.093" iyz="0" izz="0.093"/>
    </inertial>
  </link>
  <joint name="tool_joint" type="fixed">
    <parent link="link2"/>
    <child link="tool"/>
    <origin xyz="0 0 -0.45" rpy="0 0 0"/>
  </joint>
  <link name="tool"/>
</robot>
