<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>panda_rl</name>
  <version>0.1.0</version>
  <description>Learning state and action spaces for a Franka Emika Panda: MuJoCo sim bridge, 1 kHz action-space controller, THOR tracker, beta-VAE encoder and learned policies as one ROS 2 Jazzy node graph.</description>
  <maintainer email="dev@panda-rl.org">panda_rl developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>msg_defs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
