cmake_minimum_required(VERSION 3.8)
project(cr_interfaces)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/Blob.msg"
  "msg/Blobs.msg"
  "msg/VisualState.msg"
  "msg/WheelVelocities.msg"
  "msg/Decision.msg"
  "msg/IrFrame.msg"
  "msg/MatingResult.msg"
  "msg/TrialEvent.msg"
  "msg/TrialBooks.msg"
  "msg/IrStatus.msg"
  "msg/ColonyView.msg"
  "msg/ColonySight.msg"
  "msg/ColonyDecision.msg"
  "msg/ColonyEvent.msg"
  "msg/ColonyGenome.msg"
  "msg/Population.msg"
  "srv/ResetTrial.srv"
  DEPENDENCIES std_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
