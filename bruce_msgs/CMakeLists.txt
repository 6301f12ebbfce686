cmake_minimum_required(VERSION 3.16)
project(bruce_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(std_msgs REQUIRED)
find_package(geometry_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/JointCommand.msg"
  "msg/FootContacts.msg"
  "msg/RobotState.msg"
  "msg/FootstepPlan.msg"
  "msg/ControllerStatus.msg"
  "srv/SetMode.srv"
  "srv/ApplyPush.srv"
  "srv/StepSim.srv"
  DEPENDENCIES builtin_interfaces std_msgs geometry_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
