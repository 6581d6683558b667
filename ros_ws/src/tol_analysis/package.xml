<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>tol_analysis</name>
  <version>0.1.0</version>
  <description>Triangle of Life analysis: reads run bags and redraws the paper's figures and statistics (no rclpy, no pybullet).</description>
  <maintainer email="tol@example.org">Triangle of Life maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>tol_evolution</exec_depend>
  <exec_depend>tol_controller</exec_depend>
  <exec_depend>tol_sim</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <!-- From PyPI: the keys are defined in packaging/rosdep.yaml (docs/install.md, "On a stock ROS 2 Jazzy install"). -->
  <exec_depend>python3-mcap-pip</exec_depend>
  <exec_depend>python3-mcap-ros2-support-pip</exec_depend>
  <!-- Only to render robot pictures (the analysis without robot pictures skips it). -->
  <exec_depend>python3-pybullet-pip</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
