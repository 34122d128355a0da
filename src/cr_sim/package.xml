<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>cr_sim</name>
  <version>0.2.0</version>
  <description>The simulator standing in for the hardware: arena and differential drive, camera rendering and its analytic twin, the trial procedure, the simulator node and a PettingZoo environment.</description>
  <maintainer email="cyber-rodent@users.noreply.github.com">Cyber Rodent ROS 2 developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>cr_common</exec_depend>
  <exec_depend>cr_interfaces</exec_depend>
  <exec_depend>cr_learner</exec_depend>
  <exec_depend>cr_vision</exec_depend>
  <exec_depend>cr_ir_link</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>tf2_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-gymnasium-pip</exec_depend>
  <exec_depend>python3-pettingzoo-pip</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <!-- pettingzoo and gymnasium come from PyPI (requirements/python.txt); rosdep has no key -->
  <test_depend>python3-pytest</test_depend>
  <test_depend>ament_flake8</test_depend>
  <test_depend>ament_pep257</test_depend>
  <test_depend>python3-hypothesis</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
