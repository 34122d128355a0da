# A stand-in for ROS 2's own tf2_msgs (ros2/geometry2), for machines whose ROS 2 comes from
# PyPI wheels without it: only /tf's TFMessage, its definition exactly upstream's, so its
# RIHS01 type hash is upstream's and a full ROS 2 install's tools read our /tf and our bags.
# scripts/setup.sh builds it only when `import tf2_msgs.msg` fails (docs/tf2_msgs.md).
cmake_minimum_required(VERSION 3.8)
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
