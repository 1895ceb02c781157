<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>tether_mpc</name>
  <version>0.1.0</version>
  <description>
    Dynamic Matrix Control of a buoy winch that lowers a tethered sensor payload, holds it at
    commanded depths and brings it back: depth from an MS5837-30BA pressure sensor, a stepper
    motor driven by pulse frequency, cubic setpoint trajectories, and a simulated plant.
  </description>
  <maintainer email="maintainers@tether-mpc.invalid">tether_mpc maintainers</maintainer>
  <license>Apache-2.0</license>

  <buildtool_depend>python3-setuptools</buildtool_depend>

  <exec_depend>ament_index_python</exec_depend>
  <!-- launch/buoy.launch.py, run by `ros2 launch tether_mpc buoy.launch.py`. -->
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>ros2launch</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-serial</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <!-- shore_link and the shore tool need paho-mqtt 2 (its callback API version 2): where the
       distribution's package is 1.x (Ubuntu 24.04), pip installs the pin of
       requirements/runtime.txt. -->
  <exec_depend>python3-paho-mqtt</exec_depend>
  <!-- The fleet page ashore (shore serve). -->
  <exec_depend>python3-aiohttp</exec_depend>
  <!-- daqp (the QP solver), clarabel (the yardstick tool's QP solver), rosbags (bag files),
       plotly (the fleet page's plots) and foxglove-sdk (the Foxglove bridge) have no rosdep
       keys: pip installs them from requirements/runtime.txt (see the README,
       "On a real ROS 2 Jazzy install"). test/test_dependencies.py checks this file against the
       imports of the package and its tests. -->

  <test_depend>ament_copyright</test_depend>
  <test_depend>ament_flake8</test_depend>
  <test_depend>ament_pep257</test_depend>
  <test_depend>ament_xmllint</test_depend>
  <!-- test_xmllint's check where ament_xmllint is missing; test_dependencies reads this file. -->
  <test_depend>python3-catkin-pkg</test_depend>
  <!-- test_colcon_build builds and tests the package in a colcon workspace. -->
  <test_depend>python3-colcon-common-extensions</test_depend>
  <test_depend>python3-pytest</test_depend>
  <!-- mcap (a second MCAP reader that checks our bags) has no rosdep key: pip installs it from
       requirements/test.txt; the tests that use it are skipped, saying why, without it. -->
  <!-- The real MQTT broker the shore tests start (docs/ashore.md). -->
  <test_depend>mosquitto</test_depend>
  <!-- The fleet page's browser tests drive Debian's chromium and chromium-driver through
       selenium (pinned in requirements/test.txt); scripts/test.sh installs them as root. -->

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
