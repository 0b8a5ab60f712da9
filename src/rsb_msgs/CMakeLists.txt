cmake_minimum_required(VERSION 3.16)
project(rsb_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(std_msgs REQUIRED)
find_package(nav_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/PlanarPose.msg"
  "msg/BarrelCommand.msg"
  "msg/BarrelStatus.msg"
  "msg/Heartbeat.msg"
  "msg/WheelCommand.msg"
  "msg/WheelState.msg"
  "msg/SimEvent.msg"
  "msg/BarrelProgress.msg"
  "msg/LeadState.msg"
  "msg/Plan.msg"
  "srv/InjectFault.srv"
  "action/Deploy.action"
  "action/Load.action"
  DEPENDENCIES builtin_interfaces std_msgs nav_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
