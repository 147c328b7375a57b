<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>rw_ros</name>
  <version>0.1.0</version>
  <description>
    Simulated satellite reaction wheel for hardware-in-the-loop tests of attitude-control flight
    software. wheel_node runs the ideal, near-ideal or proposed wheel model of Fakhari Mehrjardi
    et al. (IconSpace 2015): it takes torque, current or speed commands and publishes joint
    states, momentum, reaction torque, imbalance, the wrench on the spacecraft and status. The
    rw-ros command line runs the same model without ROS, the offline closed loop with a
    spacecraft and an attitude controller, records rosbag2 (MCAP) bags and plots runs.
  </description>
  <maintainer email="maintainers@users.noreply.rwros.example">Rwros maintainers</maintainer>
  <license>Apache-2.0</license>

  <!-- Every package the code imports, each a rosdep key (test/project/test_packaging.py checks both). -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>rosidl_generator_py</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-serial</exec_depend>
  <!-- rosbags (bags without the ros2 command) has no rosdep key: a pip dependency, pinned in
       requirements.txt and installed with pip (README, "From a ROS 2 install"). -->

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>
  <test_depend>python3-catkin-pkg</test_depend>
  <test_depend>type_description_interfaces</test_depend>
  <test_depend>python3-psutil</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
