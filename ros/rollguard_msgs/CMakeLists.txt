# rollguard_msgs: the messages the rollguard node publishes (README: ROS 2
# node). Build in a colcon workspace:
#   colcon build --packages-select rollguard_msgs
cmake_minimum_required(VERSION 3.10)
project(rollguard_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)
find_package(geometry_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/MonitorState.msg"
  DEPENDENCIES std_msgs geometry_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
