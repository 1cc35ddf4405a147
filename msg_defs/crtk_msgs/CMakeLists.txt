cmake_minimum_required(VERSION 3.8)
project(crtk_msgs)

# The CRTK interfaces with the names, fields and types of crtk_msgs 1.3.0
# (collaborative-robotics/crtk_msgs), so that their type hashes equal the release's. Skipped by
# tools/setup_env.sh when a crtk_msgs is already installed.
find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)
find_package(geometry_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/OperatingState.msg"
  "msg/StringStamped.msg"
  "srv/QueryForwardKinematics.srv"
  "srv/QueryInverseKinematics.srv"
  "srv/TriggerOperatingState.srv"
  DEPENDENCIES std_msgs geometry_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
