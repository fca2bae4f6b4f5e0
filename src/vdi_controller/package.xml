<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>vdi_controller</name>
  <version>0.1.0</version>
  <description>Lyapunov-based adaptive balance controllers (torque and postural-throttle acceleration mode) and their node; no simulator (the closed-loop harness is in vdi_analysis).</description>
  <maintainer email="maintainers@vdi-project.org">vdi maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>vdi_common</exec_depend>
  <exec_depend>vdi_msgs</exec_depend>
  <exec_depend>vdi_estimator</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>ament_flake8</test_depend>
  <test_depend>ament_pep257</test_depend>
  <test_depend>python3-pytest</test_depend>
  <!-- test_adaptive and test_mounting_closed_loop drive the laws with the simulated plant. -->
  <test_depend>vdi_sim</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
