<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>swarm_cli</name>
  <version>0.1.0</version>
  <description>The swarm command of swarmdelay: simulate, run, monitor, replay, analyze, info, video, meanfield</description>
  <maintainer email="maintainers@swarmdelay.invalid">swarmdelay maintainers</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>swarmdelay</exec_depend>
  <exec_depend>swarm_ros</exec_depend>
  <exec_depend>swarm_agents</exec_depend>
  <exec_depend>swarm_network</exec_depend>
  <exec_depend>swarm_monitor</exec_depend>
  <test_depend>python3-pytest</test_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
