# tf2_msgs/TFMessage only: the one message of /tf and /tf_static, built here because the ROS 2 Jazzy PyPI
# wheels have no tf2_msgs. Same name, package and definition as the upstream message, so RViz, Foxglove and
# rosbag2 recognise the topics (and the type hash is the same). On a full ROS install use the real package.
cmake_minimum_required(VERSION 3.16)
project(tf2_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(geometry_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/TFMessage.msg"
  DEPENDENCIES geometry_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
