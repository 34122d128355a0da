<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>cr_bag</name>
  <version>0.2.0</version>
  <description>rosbag2-compatible MCAP bags without rosbag2, with rosbag2_py's Python API: schema, writer, reader, reindex, info, analysis, render; the recorder and replay nodes and the cr_bag command.</description>
  <maintainer email="cyber-rodent@users.noreply.github.com">Cyber Rodent ROS 2 developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>cr_common</exec_depend>
  <exec_depend>cr_ir_link</exec_depend>
  <exec_depend>cr_learner</exec_depend>
  <exec_depend>cr_sim</exec_depend>
  <exec_depend>cr_study</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-opencv</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-mcap-pip</exec_depend>
  <exec_depend>python3-mcap-ros2-pip</exec_depend>
  <exec_depend>python3-zstandard</exec_depend>
  <exec_depend>python3-lz4</exec_depend>

  <!-- mcap and mcap-ros2-support come from PyPI (requirements/python.txt); rosdep has no key -->
  <test_depend>python3-pytest</test_depend>
  <test_depend>ament_flake8</test_depend>
  <test_depend>ament_pep257</test_depend>
  <test_depend>cr_interfaces</test_depend>
  <test_depend>rcl_interfaces</test_depend>
  <test_depend>std_msgs</test_depend>
  <test_depend>geometry_msgs</test_depend>
  <test_depend>sensor_msgs</test_depend>
  <test_depend>ament_index_python</test_depend>
  <test_depend>rosidl_adapter</test_depend>
  <test_depend>rosidl_generator_type_description</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
