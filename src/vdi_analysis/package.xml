<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>vdi_analysis</name>
  <version>0.1.0</version>
  <description>ROS-free work on the pure modules and on recordings: the closed-loop harness and its batch twin, sweep, identify, tune, reprocess, calibrate_mounting; rosbag2 bags, run summaries.</description>
  <maintainer email="maintainers@vdi-project.org">vdi maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>vdi_common</exec_depend>
  <exec_depend>vdi_msgs</exec_depend>
  <exec_depend>vdi_sim</exec_depend>
  <exec_depend>vdi_estimator</exec_depend>
  <exec_depend>vdi_controller</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <!-- rosbags (bags in MCAP) has no rosdep key: it is pinned in requirements/tools.txt. -->

  <test_depend>ament_flake8</test_depend>
  <test_depend>ament_pep257</test_depend>
  <test_depend>python3-pytest</test_depend>
  <test_depend>rclpy</test_depend>
  <test_depend>sensor_msgs</test_depend>
  <test_depend>vdi_msgs</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
