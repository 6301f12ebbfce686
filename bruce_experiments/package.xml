<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>bruce_experiments</name>
  <version>0.1.0</version>
  <description>The bruce command line: scenarios, the in-process runner, benchmarks, calibration, sweeps, fault injection, gait diagnostics.</description>
  <maintainer email="dev@bruce-walking.invalid">BRUCE walking stack developers</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>bruce_msgs</exec_depend>
  <exec_depend>bruce_common</exec_depend>
  <exec_depend>bruce_description</exec_depend>
  <exec_depend>bruce_sim</exec_depend>
  <exec_depend>bruce_estimator</exec_depend>
  <exec_depend>bruce_planner</exec_depend>
  <exec_depend>bruce_wbc</exec_depend>
  <exec_depend>bruce_bear_driver</exec_depend>
  <exec_depend>bruce_sysid</exec_depend>
  <exec_depend>bruce_tools</exec_depend>
  <exec_depend>bruce_bringup</exec_depend>
  <test_depend>python3-pytest</test_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
