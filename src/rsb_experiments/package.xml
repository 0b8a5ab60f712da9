<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>rsb_experiments</name>
  <version>0.1.0</version>
  <description>In-process experiments combining the simulator, the barrel controller and the lead (thesis chapter 6): the harness, the repeated move, the dynamic response, the field test; and the launch file of the whole simulated team.</description>
  <maintainer email="rsb@example.invalid">RSB team</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rsb_msgs</exec_depend>
  <exec_depend>rsb_common</exec_depend>
  <exec_depend>rsb_barrel</exec_depend>
  <exec_depend>rsb_lead</exec_depend>
  <exec_depend>rsb_sim</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>ament_index_python</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
