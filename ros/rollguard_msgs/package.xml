<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>rollguard_msgs</name>
  <version>0.1.0</version>
  <description>
    Messages of the rollguard rollover monitor: rollguard_msgs/msg/MonitorState,
    the decision the rollguard node publishes every tick on rollguard/state and
    records in its bags. Build it in a colcon workspace to decode them with
    ros2 topic echo, rqt or your own nodes.
  </description>
  <maintainer email="maintainers@users.noreply.rollguard.example">rollguard maintainers</maintainer>
  <license>MIT</license>
  <license>Apache-2.0</license>

  <buildtool_depend>ament_cmake</buildtool_depend>
  <buildtool_depend>rosidl_default_generators</buildtool_depend>

  <depend>std_msgs</depend>
  <depend>geometry_msgs</depend>

  <exec_depend>rosidl_default_runtime</exec_depend>

  <member_of_group>rosidl_interface_packages</member_of_group>

  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>
