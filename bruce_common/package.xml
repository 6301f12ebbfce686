<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>bruce_common</name>
  <version>0.1.0</version>
  <description>What every BRUCE package shares and that is not the robot model: typed parameter schemas, the ROS runtime helpers (QoS, clocks, executors, real-time settings), environment defaults (DDS on this machine), CDR decoding of hot topics, QP backends (DAQP, OSQP), Numba rotation kernels.</description>
  <maintainer email="dev@bruce-walking.invalid">BRUCE walking stack developers</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-numba</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <test_depend>python3-pytest</test_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
