<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>cr_colony</name>
  <version>0.2.0</version>
  <description>A Cyber Rodent colony as a ROS 2 graph: the colony's simulator (the world of cr_evolution, each robot's camera image) and each robot's learner and IR link (beside its vision and wheels), in lockstep or realtime.</description>
  <maintainer email="cyber-rodent@users.noreply.github.com">Cyber Rodent ROS 2 developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>cr_common</exec_depend>
  <exec_depend>cr_evolution</exec_depend>
  <exec_depend>cr_interfaces</exec_depend>
  <exec_depend>cr_ir_link</exec_depend>
  <exec_depend>cr_sim</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>ament_flake8</test_depend>
  <test_depend>ament_pep257</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
