<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>tol_evolution</name>
  <version>0.1.0</version>
  <description>Triangle of Life: CPPN genotypes, evolution with RevDEknn learning, the targeted-locomotion fitness, runs over ROS workers and their MCAP bags.</description>
  <maintainer email="tol@example.org">Triangle of Life maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>tol_msgs</exec_depend>
  <exec_depend>tol_controller</exec_depend>
  <exec_depend>tol_sim</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-sklearn</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <!-- The bag writer and reader need mcap and mcap-ros2-support, CMA-ES example brains cma:
       pinned in requirements.txt and installed from PyPI by scripts/setup (no rosdep key for
       them is verified, and an unresolvable key would break `rosdep install`). -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
