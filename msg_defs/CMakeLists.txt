cmake_minimum_required(VERSION 3.8)
project(suture_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(std_msgs REQUIRED)
find_package(geometry_msgs REQUIRED)
find_package(trajectory_msgs REQUIRED)
find_package(sensor_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/Needle.msg"
  "msg/NeedleTrajectory.msg"
  "msg/PlanningConstraints.msg"
  "msg/SutureParameters.msg"
  "msg/SutureWeights.msg"
  "msg/TissueGeometry.msg"
  "msg/TrialMarker.msg"
  "msg/Wound.msg"
  "msg/StitchPlan.msg"
  "msg/TrialTruth.msg"
  "srv/PlanSuture.srv"
  "srv/SolveTrajectoryIK.srv"
  "srv/PlanWound.srv"
  "action/ExecuteTrajectory.action"
  DEPENDENCIES builtin_interfaces std_msgs geometry_msgs trajectory_msgs sensor_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
