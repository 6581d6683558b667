"""The simulator's state as ROS messages: ``/clock``, ``joint_states``, ``odom``.

Shared by the live simulator (sim_node) and trial replays (tol_evolution replay), so a replay
bag holds exactly what a live simulation publishes. Message classes only, no rclpy node.
"""

from __future__ import annotations

from builtin_interfaces.msg import Time as TimeMsg
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from tol_sim.world import World


def clock_msg(stamp: TimeMsg) -> Clock:
    return Clock(clock=stamp)


def joint_state_msg(world: World, stamp: TimeMsg) -> JointState:
    """Measured joint positions (rad), velocities (rad/s) and efforts (N m), named as the
    body's joints."""
    q, v, e = world.joint_states()
    js = JointState(name=list(world.body.joint_names), position=q.tolist(),
                    velocity=v.tolist(), effort=e.tolist())
    js.header.stamp = stamp
    return js


def command_msg(world: World, positions, stamp: TimeMsg) -> JointState:
    """A joint_commands message: the targets (rad) named as the body's joints."""
    js = JointState(name=list(world.body.joint_names),
                    position=[float(p) for p in positions])
    js.header.stamp = stamp
    return js


def odom_msg(world: World, stamp: TimeMsg) -> Odometry:
    """The core's pose in frame ``odom`` (x, y of its centre, z, orientation) and its twist in
    its own frame ``base_link``."""
    x, y, _ = world.pose2d()
    pos, orn = world.core_pose()
    lin_b, ang_b = world.core_twist()
    od = Odometry()
    od.header.stamp = stamp
    od.header.frame_id = "odom"
    od.child_frame_id = "base_link"
    od.pose.pose.position.x, od.pose.pose.position.y = float(x), float(y)
    od.pose.pose.position.z = float(pos[2])
    (od.pose.pose.orientation.x, od.pose.pose.orientation.y, od.pose.pose.orientation.z,
     od.pose.pose.orientation.w) = (float(c) for c in orn)
    (od.twist.twist.linear.x, od.twist.twist.linear.y,
     od.twist.twist.linear.z) = (float(c) for c in lin_b)
    (od.twist.twist.angular.x, od.twist.twist.angular.y,
     od.twist.twist.angular.z) = (float(c) for c in ang_b)
    return od
