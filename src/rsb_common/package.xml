<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>rsb_common</name>
  <version>0.1.0</version>
  <description>Shared building blocks of the barrel system: scenario files, geometry, exact ray casting, path curves, time laws, topic table and QoS, message integrity, the ROS adapter. numba (python3-numba) speeds the ray caster when installed.</description>
  <maintainer email="rsb@example.invalid">RSB team</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>rsb_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-numpy</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
