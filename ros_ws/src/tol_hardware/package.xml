<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>tol_hardware</name>
  <version>0.1.0</version>
  <description>What a physical robot runs to move its servos: per-robot calibration files, a servo driver node (PCA9685 over I2C, pigpio, or a dry run) with joint limits, rate limits and a watchdog, and a calibration CLI; numpy, no simulator.</description>
  <maintainer email="tol@example.org">Triangle of Life maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>tol_controller</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-smbus2</exec_depend>
  <exec_depend>python3-pigpio</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
