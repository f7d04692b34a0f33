<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>swarm_monitor</name>
  <version>0.1.0</version>
  <description>Monitor node of swarmdelay: centre of mass, Poincare sections, classification, rosbag2-compatible MCAP</description>
  <maintainer email="maintainers@swarmdelay.invalid">swarmdelay maintainers</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>swarmdelay</exec_depend>
  <exec_depend>swarm_ros</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <test_depend>python3-pytest</test_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
