<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>vdi_bringup</name>
  <version>0.1.0</version>
  <description>Start scripts and tools of the VDI suite: bring-up from YAML, bag recording, topic echo, figures, the demo.</description>
  <maintainer email="maintainers@vdi-project.org">vdi maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>vdi_msgs</exec_depend>
  <exec_depend>vdi_analysis</exec_depend>
  <exec_depend>vdi_sim</exec_depend>
  <exec_depend>vdi_estimator</exec_depend>
  <exec_depend>vdi_controller</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <!-- rosbags (bags in MCAP) has no rosdep key: it is pinned in requirements/tools.txt. -->

  <test_depend>ament_flake8</test_depend>
  <test_depend>ament_pep257</test_depend>
  <test_depend>python3-pytest</test_depend>
  <test_depend>rcl_interfaces</test_depend>
  <exec_depend>vdi_common</exec_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
