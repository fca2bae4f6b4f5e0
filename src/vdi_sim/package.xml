<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>vdi_sim</name>
  <version>0.1.0</version>
  <description>Inverted pendulum on an accelerating base carrying the VDI sensors (two accelerometers and a gyro), with ground truth.</description>
  <maintainer email="maintainers@vdi-project.org">vdi maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>vdi_common</exec_depend>
  <exec_depend>vdi_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <!-- backend: mujoco only (PyPI mujoco, requirements/runtime.txt); found by ament_index. -->
  <exec_depend>ament_index_python</exec_depend>

  <test_depend>ament_flake8</test_depend>
  <test_depend>ament_pep257</test_depend>
  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-yaml</test_depend>
  <test_depend>ament_index_python</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
