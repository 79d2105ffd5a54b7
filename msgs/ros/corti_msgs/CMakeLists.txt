cmake_minimum_required(VERSION 3.8)
project(corti_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(std_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/StapesMotion.msg"
  "msg/StimulusSpec.msg"
  "msg/CochleaGeometry.msg"
  "msg/CochleaProfile.msg"
  "msg/CochleaStatus.msg"
  "msg/CharacteristicPlace.msg"
  "msg/NeuralDrive.msg"
  "msg/NeuralSpikes.msg"
  "msg/OtoacousticEmission.msg"
  "msg/DpoaeResult.msg"
  "msg/StimulusStream.msg"
  "srv/PlayStimulus.srv"
  DEPENDENCIES builtin_interfaces std_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
