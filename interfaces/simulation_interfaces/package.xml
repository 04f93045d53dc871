<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>simulation_interfaces</name>
  <version>1.6.1</version>
  <description>
    The part of the simulation_interfaces standard (ros-simulation, kilted 1.6.1) that
    drivetrain_sim serves: simulation state, features, reset, stepping and the
    SimulateSteps action. Same package, type and field names as the standard's, so the
    types hash (RIHS01) as the standard's do; build the full upstream package instead
    where one is at hand (an apt ROS install has ros-kilted-simulation-interfaces).
  </description>
  <maintainer email="maintainers@example.com">drivetrain_sim maintainers</maintainer>
  <license>Apache-2.0</license>

  <buildtool_depend>ament_cmake</buildtool_depend>
  <buildtool_depend>rosidl_default_generators</buildtool_depend>

  <depend>action_msgs</depend>

  <exec_depend>rosidl_default_runtime</exec_depend>

  <member_of_group>rosidl_interface_packages</member_of_group>

  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>
