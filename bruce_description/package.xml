<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>bruce_description</name>
  <version>0.1.0</version>
  <description>BRUCE robot model (MJCF for MuJoCo and Pinocchio), joint order, frames, limits, the state and joint-command contracts.</description>
  <maintainer email="dev@bruce-walking.invalid">BRUCE walking stack developers</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>bruce_common</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-numba</exec_depend>
  <test_depend>python3-pytest</test_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
