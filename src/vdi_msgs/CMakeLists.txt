cmake_minimum_required(VERSION 3.8)
project(vdi_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(geometry_msgs REQUIRED)
find_package(std_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/ControllerState.msg"
  "msg/EffortCommand.msg"
  "msg/Inclination.msg"
  "msg/PendulumState.msg"
  "msg/TwoAxisEffort.msg"
  "msg/TwoAxisInclination.msg"
  "srv/ResetSim.srv"
  DEPENDENCIES geometry_msgs std_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
