<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>cr_evolution</name>
  <version>0.2.0</version>
  <description>Embodied evolution in Cyber Rodent colonies: the genome and its IR payload, selection and reproduction, the compiled colony engine.</description>
  <maintainer email="cyber-rodent@users.noreply.github.com">Cyber Rodent ROS 2 developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>cr_common</exec_depend>
  <exec_depend>cr_learner</exec_depend>
  <exec_depend>cr_ir_link</exec_depend>
  <exec_depend>cr_sim</exec_depend>
  <exec_depend>python3-numpy</exec_depend>

  <test_depend>cr_vision</test_depend>
  <test_depend>python3-pytest</test_depend>
  <test_depend>ament_flake8</test_depend>
  <test_depend>ament_pep257</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
