<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>adaptive_pendulum</name>
  <version>0.1.0</version>
  <description>Nordgren and Meckl (1993): a neural-network inverse-dynamics controller (GAS law, delta rule) against
    Craig's adaptive computed-torque controller on a coupled compound double pendulum, as distributed ROS 2 nodes
    with MCAP logging and offline reproduction of the paper's figures.</description>
  <maintainer email="dev@adaptive-pendulum.org">adaptive_pendulum developers</maintainer>
  <license>Apache-2.0</license>

  <!-- ROS 2 Jazzy packages (jazzy/distribution.yaml) -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>lifecycle_msgs</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>ros2launch</exec_depend>

  <!-- rosdep keys (rosdep/python.yaml); mcap-ros2-support is a pip key and brings the mcap writer with it
       (there is no rosdep key for mcap alone) -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-numba</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <exec_depend>mcap-ros2-support</exec_depend>
  <!-- The live view's Foxglove SDK (PyPI foxglove-sdk) has no rosdep key in ros/rosdistro (rosdep/python.yaml,
       2026-08): `pip install foxglove-sdk` (README, "Live view"); the node says so in one line when it is absent. -->
  <!-- the sweep's Dask engines (cluster.py); ros/rosdistro has no key for them yet: rosdep/adaptive_pendulum.yaml
       defines these two (add it as a rosdep source, README) -->
  <exec_depend>python3-dask</exec_depend>
  <exec_depend>python3-distributed</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-pytest-timeout</test_depend>
  <test_depend>python3-psutil</test_depend>
  <test_depend>python3-pil</test_depend>
  <test_depend>python3-rosbags-pip</test_depend>
  <test_depend>python3-colcon-common-extensions</test_depend>
  <test_depend>python3-ruff-pip</test_depend>
  <test_depend>python3-websocket</test_depend>
  <test_depend>python3-selenium</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
