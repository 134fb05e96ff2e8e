<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>mjopd_ros</name>
  <version>0.1.0</version>
  <description>
    MJ-OPD on ROS 2 Jazzy: minimum-jerk trajectories, PD control of a 2-DOF arm,
    PD gains tuned by a genetic algorithm through a live node graph, rosbag2 logging.
  </description>
  <maintainer email="dev@mjopd-ros.invalid">mjopd_ros developers</maintainer>
  <license>Apache-2.0</license>

  <!-- Pinocchio parses URDFs and is the rigid-body reference (pip: pin==4.1.0). -->
  <depend>pinocchio</depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-numba</exec_depend>
  <!-- No rosdep key for rosbags in some distros: `pip install rosbags` (see README). -->
  <exec_depend>python3-rosbags</exec_depend>

  <test_depend>ament_flake8</test_depend>
  <test_depend>ament_pep257</test_depend>
  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
