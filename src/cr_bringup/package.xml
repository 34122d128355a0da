<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>cr_bringup</name>
  <version>0.2.0</version>
  <description>Bringup of the mating-task graph: launch files, the parameter file, the description of the graph, the experiment launcher and the link check.</description>
  <maintainer email="cyber-rodent@users.noreply.github.com">Cyber Rodent ROS 2 developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>cr_common</exec_depend>
  <exec_depend>cr_evolution</exec_depend>
  <exec_depend>cr_interfaces</exec_depend>
  <exec_depend>cr_learner</exec_depend>
  <exec_depend>cr_vision</exec_depend>
  <exec_depend>cr_ir_link</exec_depend>
  <exec_depend>cr_sim</exec_depend>
  <exec_depend>cr_bag</exec_depend>
  <exec_depend>cr_colony</exec_depend>
  <exec_depend>cr_study</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <exec_depend>python3-websockets</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>python3-foxglove-sdk-pip</exec_depend>
  <exec_depend>python3-mcap-pip</exec_depend>
  <exec_depend>python3-mcap-ros2-pip</exec_depend>
  <!-- foxglove-sdk comes from PyPI (requirements/python.txt); rosdep has no key -->

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>  <!-- test/graph_fuzz.py: the fuzz test and campaign -->
  <test_depend>ament_flake8</test_depend>
  <test_depend>ament_pep257</test_depend>
  <test_depend>python3-opencv</test_depend>
  <test_depend>builtin_interfaces</test_depend>
  <test_depend>geometry_msgs</test_depend>
  <test_depend>nav_msgs</test_depend>
  <test_depend>sensor_msgs</test_depend>
  <test_depend>tf2_msgs</test_depend>
  <test_depend>rosgraph_msgs</test_depend>
  <test_depend>std_msgs</test_depend>
  <test_depend>launch_testing</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
