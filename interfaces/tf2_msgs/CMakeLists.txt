# tf2_msgs/TFMessage only: PyPI has no tf2_msgs wheel, and RViz / Foxglove expect /tf and /tf_static of this type.
# Built into the project venv by scripts/setup_venv.sh (scripts/build_interfaces.sh) with the rosidl generator
# wheels; the message text is upstream Jazzy's, so the type hash (RIHS01) is the one other ROS 2 machines use.
cmake_minimum_required(VERSION 3.16)
project(tf2_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(geometry_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME} "msg/TFMessage.msg" DEPENDENCIES geometry_msgs)

ament_package()
