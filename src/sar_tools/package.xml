<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>sar_tools</name>
  <version>0.1.0</version>
  <description>The sar-uav command (world, link, train, mission, bench), scenario files and launch files.</description>
  <maintainer email="maintainers@sar-uav.org">SAR UAV planner maintainers</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>sar_core</exec_depend>
  <exec_depend>sar_ros</exec_depend>
  <exec_depend>sar_planner</exec_depend>
  <exec_depend>sar_coverage</exec_depend>
  <exec_depend>sar_arbiter</exec_depend>
  <exec_depend>sar_sim</exec_depend>
  <exec_depend>sar_network</exec_depend>
  <exec_depend>sar_search</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <!-- rosbags (flight bags) and foxglove-sdk (live view) have no rosdep key that could be
       checked here: they come from PyPI (requirements.txt, pinned). -->
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <test_depend>python3-pytest</test_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
