<?xml version="1.0"?>
<!--
  Franka Emika Panda (FER), arm only (no hand), mesh-free, written by the mjopd_ros
  developers from the numbers in frankarobotics/franka_description (Apache-2.0):
  robots/fer/fer.urdf.xacro and the FER kinematics (joint origins, position limits),
  dynamics.yaml (damping 0.003 N m s/rad, friction 0.2 N m per joint), effort 87 N m
  (joints 1-4) and 12 N m (5-7), velocity 2.175 rad/s (1-4) and 2.61 rad/s (5-7).
  The link masses, centres of mass and inertia tensors are those of franka_ros (Apache-2.0),
  branch noetic-devel, franka_description/robots/common/inertial.yaml, which says they are
  the identified, physically feasible parameters of Gaz, Cognetti, Oliva, Robuffo Giordano
  and De Luca, "Dynamic Identification of the Franka Emika Panda Robot With Retrieval of
  Feasible Parameters Using Penalty-Based Optimization", IEEE RA-L 2019 (link 1 4.970684 kg,
  link 2 0.646926 kg). They are not those of the released franka_description's
  robots/fer/inertials.yaml (0.2.0 and later), whose values differ (link 1 2.79 kg, link 2
  2.54 kg). The tool link is panda_link8, the flange, 0.107 m past joint 7. Rated
  payload 3 kg.
  Default task: a table-top pick-and-place reach, from Franka's "ready" pose
  (0, -pi/4, 0, -3 pi/4, 0, pi/2, pi/4) to a grasp pose lower and to the side, every
  joint moving, in 2 s.
-->
<robot name="panda">
  <!-- substeps: the fewest RK4 substeps (1, 2, 4, 8) whose default-task rollout with the
       holding gains stays within 1e-7 rad of a 16-substep one (test/test_substeps.py). -->
  <mjopd task_start="0 -0.78539816339744828 0 -2.3561944901923448 0 1.5707963267948966 0.78539816339744828"
         task_goal="0.6 -0.3 0.3 -2.2 0.2 2.0 1.2"
         task_duration="2.0" substeps="2" payload_kg="3.0"
         description="Franka Emika Panda (identified inertias, Gaz et al. 2019); a table-top pick-and-place reach"/>
  <link name="panda_link0">
    <inertial>
      <origin xyz="-0.041017999999999999 -0.00013999999999999999 0.049973999999999998" rpy="0 0 0"/>
      <mass value="0.629769"/>
      <inertia ixx="0.00315" ixy="8.2904e-07" ixz="0.00015" iyy="0.00388" iyz="8.2299e-06" izz="0.004285"/>
    </inertial>
  </link>
  <joint name="panda_joint1" type="revolute">
    <parent link="panda_link0"/>
    <child link="panda_link1"/>
    <origin xyz="0 0 0.33300000000000002" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" effort="87" velocity="2.1749999999999998"/>
    <dynamics damping="0.003" friction="0.2"/>
  </joint>
  <link name="panda_link1">
    <inertial>
      <origin xyz="0.003875 0.002081 -0.047620000000000003" rpy="0 0 0"/>
      <mass value="4.970684"/>
      <inertia ixx="0.70337" ixy="-0.000139" ixz="0.006772" iyy="0.70661" iyz="0.019169" izz="0.009117"/>
    </inertial>
  </link>
  <joint name="panda_joint2" type="revolute">
    <parent link="panda_link1"/>
    <child link="panda_link2"/>
    <origin xyz="0 0 0" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.7627999999999999" upper="1.7627999999999999" effort="87" velocity="2.1749999999999998"/>
    <dynamics damping="0.003" friction="0.2"/>
  </joint>
  <link name="panda_link2">
    <inertial>
      <origin xyz="-0.0031410000000000001 -0.028719999999999999 0.0034949999999999998" rpy="0 0 0"/>
      <mass value="0.646926"/>
      <inertia ixx="0.007962" ixy="-0.003925" ixz="0.010254" iyy="0.02811" iyz="0.000704" izz="0.025995"/>
    </inertial>
  </link>
  <joint name="panda_joint3" type="revolute">
    <parent link="panda_link2"/>
    <child link="panda_link3"/>
    <origin xyz="0 -0.316 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" effort="87" velocity="2.1749999999999998"/>
    <dynamics damping="0.003" friction="0.2"/>
  </joint>
  <link name="panda_link3">
    <inertial>
      <origin xyz="0.027518000000000001 0.039252000000000002 -0.066502000000000006" rpy="0 0 0"/>
      <mass value="3.228604"/>
      <inertia ixx="0.037242" ixy="-0.004761" ixz="-0.011396" iyy="0.036155" iyz="-0.012805" izz="0.01083"/>
    </inertial>
  </link>
  <joint name="panda_joint4" type="revolute">
    <parent link="panda_link3"/>
    <child link="panda_link4"/>
    <origin xyz="0.082500000000000004 0 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.0718000000000001" upper="-0.069800000000000001" effort="87" velocity="2.1749999999999998"/>
    <dynamics damping="0.003" friction="0.2"/>
  </joint>
  <link name="panda_link4">
    <inertial>
      <origin xyz="-0.053170000000000002 0.104419 0.027453999999999999" rpy="0 0 0"/>
      <mass value="3.587895"/>
      <inertia ixx="0.025853" ixy="0.007796" ixz="-0.001332" iyy="0.019552" iyz="0.008641" izz="0.028323"/>
    </inertial>
  </link>
  <joint name="panda_joint5" type="revolute">
    <parent link="panda_link4"/>
    <child link="panda_link5"/>
    <origin xyz="-0.082500000000000004 0.38400000000000001 0" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" effort="12" velocity="2.6099999999999999"/>
    <dynamics damping="0.003" friction="0.2"/>
  </joint>
  <link name="panda_link5">
    <inertial>
      <origin xyz="-0.011953 0.041064999999999997 -0.038436999999999999" rpy="0 0 0"/>
      <mass value="1.225946"/>
      <inertia ixx="0.035549" ixy="-0.002117" ixz="-0.004037" iyy="0.029474" iyz="0.000229" izz="0.008627"/>
    </inertial>
  </link>
  <joint name="panda_joint6" type="revolute">
    <parent link="panda_link5"/>
    <child link="panda_link6"/>
    <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.017500000000000002" upper="3.7524999999999999" effort="12" velocity="2.6099999999999999"/>
    <dynamics damping="0.003" friction="0.2"/>
  </joint>
  <link name="panda_link6">
    <inertial>
      <origin xyz="0.060149000000000001 -0.014116999999999999 -0.010517" rpy="0 0 0"/>
      <mass value="1.666555"/>
      <inertia ixx="0.001964" ixy="0.000109" ixz="-0.001158" iyy="0.004354" iyz="0.000341" izz="0.005433"/>
    </inertial>
  </link>
  <joint name="panda_joint7" type="revolute">
    <parent link="panda_link6"/>
    <child link="panda_link7"/>
    <origin xyz="0.087999999999999995 0 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" effort="12" velocity="2.6099999999999999"/>
    <dynamics damping="0.003" friction="0.2"/>
  </joint>
  <link name="panda_link7">
    <inertial>
      <origin xyz="0.010517 -0.0042519999999999997 0.061596999999999999" rpy="0 0 0"/>
      <mass value="0.735522"/>
      <inertia ixx="0.012516" ixy="-0.000428" ixz="-0.001196" iyy="0.010027" iyz="-0.000741" izz="0.004815"/>
    </inertial>
  </link>
  <joint name="panda_joint8" type="fixed">
    <parent link="panda_link7"/>
    <child link="panda_link8"/>
    <origin xyz="0 0 0.107" rpy="0 0 0"/>
  </joint>
  <link name="panda_link8"/>
</robot>
