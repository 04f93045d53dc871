<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>drivetrain_sim</name>
  <version>0.1.0</version>
  <description>
    Real-time simulation of a three-mass vehicle drivetrain (engine and gearbox,
    vehicle reduced to the propeller shaft, tuned torsional vibration absorber on the
    flywheel) as a ROS 2 node, with MCAP recording, rerun visualization and absorber
    tuning tools.
  </description>
  <maintainer email="maintainers@example.com">drivetrain_sim maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>action_msgs</exec_depend>
  <exec_depend>lifecycle_msgs</exec_depend>
  <!-- interfaces/: built before this package (their build and exec dependencies are in
       their own package.xml); an apt ROS install's simulation_interfaces serves too -->
  <depend>drivetrain_sim_interfaces</depend>
  <depend>simulation_interfaces</depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-threadpoolctl</exec_depend>
  <!-- the sweep (docs/sweep.md) and the Parquet tables of export and sweep -->
  <exec_depend>python3-dask</exec_depend>
  <exec_depend>python3-distributed</exec_depend>
  <!--
    mcap (Python), rerun-sdk, rosbags and pyarrow come from pip. The rosdep database
    (ros/rosdistro rosdep/python.yaml) had no key for mcap or rerun-sdk when checked
    (rosbags and pyarrow were not looked up); these follow its naming pattern for pip-only
    packages (python3-<pypi-name>-pip) and need a local rosdep source or an upstream key
    before `rosdep install` can resolve them. dask and distributed are Debian's names.
  -->
  <exec_depend>python3-mcap-pip</exec_depend>
  <exec_depend>python3-rerun-sdk-pip</exec_depend>
  <exec_depend>python3-rosbags-pip</exec_depend>
  <exec_depend>python3-pyarrow-pip</exec_depend>

  <test_depend>ament_flake8</test_depend>
  <test_depend>ament_pep257</test_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
