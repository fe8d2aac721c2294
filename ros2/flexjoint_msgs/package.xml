<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>flexjoint_msgs</name>
  <version>0.1.0</version>
  <description>The messages of the flexjoint loop that no standard ROS 2 message carries: a cycle's stamps, latency legs and miss cause, the loop's incidents, and the observer-controller's estimate and adaptive gains. The bags of `bench export --rosbag2` and `logger-proc --rosbag2` use them beside sensor_msgs/JointState and std_msgs/Float64.</description>
  <maintainer email="flexjoint@example.invalid">flexjoint-rt</maintainer>
  <license>Apache-2.0</license>

  <buildtool_depend>ament_cmake</buildtool_depend>
  <buildtool_depend>rosidl_default_generators</buildtool_depend>
  <depend>std_msgs</depend>
  <exec_depend>rosidl_default_runtime</exec_depend>
  <member_of_group>rosidl_interface_packages</member_of_group>

  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>
