<?xml version="1.0"?>
<!--
  Universal Robots UR5e, mesh-free, written by the mjopd_ros developers from the numbers
  UR publishes in UniversalRobots/Universal_Robots_ROS2_Description (BSD-3-Clause):
  config/ur5e/default_kinematics.yaml (DH d1 0.1625, a2 -0.425, a3 -0.3922, d4 0.1333,
  d5 0.0997, d6 0.0996 m), config/ur5e/joint_limits.yaml (effort 150, 150, 150, 28, 28,
  28 N m; velocity 180 deg/s), config/ur5e/physical_parameters.yaml (masses, centres of
  mass, inertia tensors and their rotations) and urdf/ur_macro.xacro (frame layout,
  damping 0 and friction 0). UR's inertias are an approximation, not identified values:
  older releases of that package model every link as a cylinder (cylinder_inertial), and
  the tensors used here come from UR's simplified CAD model. The base mass (4.0 kg) does
  not move and does not enter the dynamics. Rated payload 5 kg.
  Default task: a pick-and-place reach, from UR's upright home-like pose (elbow up, tool
  pointing down) over to a place position about 57 degrees around the base, every joint
  moving, in 2 s.
-->
<robot name="ur5e">
  <!-- substeps: the fewest RK4 substeps (1, 2, 4, 8) whose default-task rollout with the
       holding gains stays within 1e-7 rad of a 16-substep one (test/test_substeps.py). -->
  <mjopd task_start="0 -1.5707963267948966 1.5707963267948966 -1.5707963267948966 -1.5707963267948966 0"
         task_goal="1 -1.2 1.3 -1.7 -1.4 0.5"
         task_duration="2.0" substeps="1" payload_kg="5.0"
         description="Universal Robots UR5e (published kinematics, limits, inertias); a pick-and-place reach"/>
  <link name="base_link"/>
  <joint name="base_link-base_link_inertia" type="fixed">
    <parent link="base_link"/>
    <child link="base_link_inertia"/>
    <origin xyz="0 0 0" rpy="0 0 3.1415926535897931"/>
  </joint>
  <link name="base_link_inertia">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="4.0"/>
      <inertia ixx="0.00443333156" ixy="0" ixz="0" iyy="0.00443333156" iyz="0" izz="0.0072"/>
    </inertial>
  </link>
  <joint name="shoulder_pan_joint" type="revolute">
    <parent link="base_link_inertia"/>
    <child link="shoulder_link"/>
    <origin xyz="0 0 0.16250000000000001" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.2831853071795862" upper="6.2831853071795862" effort="150" velocity="3.1415926535897931"/>
    <dynamics damping="0" friction="0"/>
  </joint>
  <link name="shoulder_link">
    <inertial>
      <origin xyz="0 -0.0019300000000000001 -0.025610000000000001" rpy="1.5707963267948966 0 0"/>
      <mass value="3.761"/>
      <inertia ixx="0.0070021" ixy="7.3e-07" ixz="-1.053e-05" iyy="0.00648091" iyz="0.00049994" izz="0.00657286"/>
    </inertial>
  </link>
  <joint name="shoulder_lift_joint" type="revolute">
    <parent link="shoulder_link"/>
    <child link="upper_arm_link"/>
    <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.2831853071795862" upper="6.2831853071795862" effort="150" velocity="3.1415926535897931"/>
    <dynamics damping="0" friction="0"/>
  </joint>
  <link name="upper_arm_link">
    <inertial>
      <origin xyz="-0.21249999999999999 0 0.11336" rpy="0 0 0"/>
      <mass value="8.058"/>
      <inertia ixx="0.01505885" ixy="-5.4e-05" ixz="5.63e-06" iyy="0.33388086" iyz="-1.81e-06" izz="0.33247207"/>
    </inertial>
  </link>
  <joint name="elbow_joint" type="revolute">
    <parent link="upper_arm_link"/>
    <child link="forearm_link"/>
    <origin xyz="-0.42499999999999999 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.1415926535897931" upper="3.1415926535897931" effort="150" velocity="3.1415926535897931"/>
    <dynamics damping="0" friction="0"/>
  </joint>
  <link name="forearm_link">
    <inertial>
      <origin xyz="-0.2422 0 0.026499999999999999" rpy="0 0 0"/>
      <mass value="2.846"/>
      <inertia ixx="0.00399632" ixy="-1.365e-05" ixz="0.00137272" iyy="0.07879254" iyz="-6.6e-06" izz="0.0784851"/>
    </inertial>
  </link>
  <joint name="wrist_1_joint" type="revolute">
    <parent link="forearm_link"/>
    <child link="wrist_1_link"/>
    <origin xyz="-0.39219999999999999 0 0.1333" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.2831853071795862" upper="6.2831853071795862" effort="28" velocity="3.1415926535897931"/>
    <dynamics damping="0" friction="0"/>
  </joint>
  <link name="wrist_1_link">
    <inertial>
      <origin xyz="0 -0.01634 -0.0018" rpy="1.5707963267948966 0 0"/>
      <mass value="1.37"/>
      <inertia ixx="0.00165491" ixy="-2.82e-06" ixz="-4.38e-06" iyy="0.00135962" iyz="0.00010157" izz="0.00126279"/>
    </inertial>
  </link>
  <joint name="wrist_2_joint" type="revolute">
    <parent link="wrist_1_link"/>
    <child link="wrist_2_link"/>
    <origin xyz="0 -0.099699999999999997 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.2831853071795862" upper="6.2831853071795862" effort="28" velocity="3.1415926535897931"/>
    <dynamics damping="0" friction="0"/>
  </joint>
  <link name="wrist_2_link">
    <inertial>
      <origin xyz="0 0.01634 -0.0018" rpy="-1.5707963267948966 0 0"/>
      <mass value="1.3"/>
      <inertia ixx="0.00135617" ixy="-2.74e-06" ixz="4.44e-06" iyy="0.00127827" iyz="-5.048e-05" izz="0.00096614"/>
    </inertial>
  </link>
  <joint name="wrist_3_joint" type="revolute">
    <parent link="wrist_2_link"/>
    <child link="wrist_3_link"/>
    <origin xyz="0 0.099599999999999994 0" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.2831853071795862" upper="6.2831853071795862" effort="28" velocity="3.1415926535897931"/>
    <dynamics damping="0" friction="0"/>
  </joint>
  <link name="wrist_3_link">
    <inertial>
      <origin xyz="0 0 -0.0011590000000000001" rpy="0 0 0"/>
      <mass value="0.365"/>
      <inertia ixx="0.00018694" ixy="6e-08" ixz="-1.7e-07" iyy="0.00018908" iyz="-9.2e-07" izz="0.00025756"/>
    </inertial>
  </link>
  <joint name="wrist_3-flange" type="fixed">
    <parent link="wrist_3_link"/>
    <child link="flange"/>
    <origin xyz="0 0 0" rpy="0 -1.5707963267948966 -1.5707963267948966"/>
  </joint>
  <link name="flange"/>
  <joint name="flange-tool0" type="fixed">
    <parent link="flange"/>
    <child link="tool0"/>
    <origin xyz="0 0 0" rpy="1.5707963267948966 0 1.5707963267948966"/>
  </joint>
  <link name="tool0"/>
</robot>
