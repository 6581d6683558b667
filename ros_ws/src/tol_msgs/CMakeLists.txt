cmake_minimum_required(VERSION 3.8)
project(tol_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(geometry_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/Module.msg"
  "msg/Body.msg"
  "msg/Brain.msg"
  "msg/PathSample.msg"
  "msg/TrialRequest.msg"
  "msg/TrialResult.msg"
  "msg/Individual.msg"
  "msg/GenerationSummary.msg"
  "msg/TrialRecord.msg"
  "msg/RunEvent.msg"
  "msg/WorkerStatus.msg"
  "srv/RunTrials.srv"
  DEPENDENCIES builtin_interfaces geometry_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
