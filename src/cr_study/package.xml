<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>cr_study</name>
  <version>0.2.0</version>
  <description>The paper's study: the batch engine, the results schema, the claims table, the figures and the reproduce command.</description>
  <maintainer email="cyber-rodent@users.noreply.github.com">Cyber Rodent ROS 2 developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>cr_common</exec_depend>
  <exec_depend>cr_learner</exec_depend>
  <exec_depend>cr_evolution</exec_depend>
  <exec_depend>cr_sim</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <exec_depend>cr_ir_link</exec_depend>
  <exec_depend>cr_vision</exec_depend>
  <exec_depend>python3-ray-pip</exec_depend>
  <exec_depend>python3-optuna-pip</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>ament_flake8</test_depend>
  <test_depend>ament_pep257</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
