"""The live loop over real ROS 2 topics: sim_node and controller_node as separate processes."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
from geometry_msgs.msg import PointStamped
from nav_msgs.msg import Odometry
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.time import Time
from rosgraph_msgs.msg import Clock
from rosproc import client, nodes
from sensor_msgs.msg import JointState

from tol_controller.body import DEFAULT_ROBOT, brain_file_for, load_body, resolve_robot_file
from tol_controller.brain import load_brain
from tol_controller.messages import stamp_seconds
from tol_controller.steering import yaw_from_quaternion
from tol_sim.trial import TrialRunner

pytestmark = pytest.mark.ros
RELIABLE = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)


@pytest.mark.slow
def test_default_nodes_walk_the_example_robot_and_topics_carry_the_documented_types(ros_domain):
    with nodes(ros_domain, ("tol_sim", "sim_node"),
               ("tol_controller", "controller_node")) as (sim, ctl), client(ros_domain) as c:
        odom: list[Odometry] = []
        commands: list[JointState] = []
        c.node.create_subscription(Odometry, "odom", odom.append, RELIABLE)
        c.node.create_subscription(JointState, "joint_commands", commands.append, RELIABLE)
        c.spin_until(lambda: len(odom) > 20 and len(commands) > 10, 60.0,
                     f"odom and commands (sim: {sim.output()[-300:]} ctl: {ctl.output()[-300:]})")
        c.spin_for(3.0)
        types = dict(c.node.get_topic_names_and_types())
        assert types["/joint_states"] == ["sensor_msgs/msg/JointState"]
        assert types["/joint_commands"] == ["sensor_msgs/msg/JointState"]
        assert types["/odom"] == ["nav_msgs/msg/Odometry"]
        assert types["/clock"] == ["rosgraph_msgs/msg/Clock"]
        assert types["/target"] == ["geometry_msgs/msg/PointStamped"]
        body = load_body(resolve_robot_file(DEFAULT_ROBOT))
        assert list(commands[-1].name) == body.joint_names
        assert any(abs(q) > 0.05 for m in commands for q in m.position), "no joint moves"
        assert all(abs(q) <= math.radians(45) + 1e-9 for m in commands for q in m.position)
        assert odom[-1].header.frame_id == "odom" and odom[-1].child_frame_id == "base_link"
        first, last = odom[0].pose.pose.position, odom[-1].pose.pose.position
        assert math.hypot(last.x - first.x, last.y - first.y) > 1e-4, "the robot did not move"
        assert sim.alive() and ctl.alive()


def test_lockstep_live_run_reproduces_the_fast_trial_exactly(ros_domain):
    """sim_node (lockstep) + controller_node (trigger on pose) in two processes give the same
    path, bit for bit, as the fast in-process trial for the same body, brain and target."""
    target = (-3.0, 6.0)
    duration = 6.0
    with nodes(ros_domain,
               ("tol_sim", "sim_node", "--ros-args", "-p", "robot:=spider",
                "-p", "lockstep:=true", "-p", "real_time_factor:=0.0")
               ) as (sim,), client(ros_domain) as c:
        odom: dict[float, tuple[float, float, float]] = {}

        def take(m: Odometry) -> None:
            q = m.pose.pose.orientation
            odom[round(stamp_seconds(m.header.stamp), 6)] = (
                m.pose.pose.position.x, m.pose.pose.position.y,
                yaw_from_quaternion(q.x, q.y, q.z, q.w))

        c.node.create_subscription(Odometry, "odom", take, RELIABLE)
        # The simulation waits at t = 0 (re-sending its state) for a controller: start the
        # controller once this client hears it, so no sample is missed.
        c.spin_until(lambda: 0.0 in odom, 60.0, f"odom at t = 0 ({sim.output()[-400:]})")
        with nodes(ros_domain,
                   ("tol_controller", "controller_node", "--ros-args", "-p", "robot:=spider",
                    "-p", "trigger:=pose", "-p", f"target:=[{target[0]}, {target[1]}]")
                   ) as (ctl,):
            c.spin_until(lambda: max(odom, default=0.0) >= duration, 120.0,
                         f"lockstep odom up to {duration} s (sim: {sim.output()[-400:]}; "
                         f"ctl: {ctl.output()[-400:]})")

    body_file = resolve_robot_file("spider")
    body, brain = load_body(body_file), load_brain(brain_file_for(body_file))
    runner = TrialRunner()
    fast = runner.run(body, brain, target, duration)
    runner.close()
    assert fast.ok
    # In lockstep, odom comes at every control tick and every path sample: compare every
    # sample of the fast trial's path, exactly.
    for t, x, y, heading in fast.path:
        key = round(float(t), 6)
        assert key in odom, f"no odom at t = {key}"
        assert odom[key] == (x, y, heading), f"live and fast trials differ at t = {key}"
    assert len(fast.path) == round(duration / 0.2) + 1
    assert np.hypot(*fast.path[-1, 1:3]) > 0.0


@pytest.mark.slow
def test_controller_node_holds_neutral_on_stale_pose_and_resumes(ros_domain):
    with nodes(ros_domain, ("tol_controller", "controller_node", "--ros-args",
                            "-p", "input_timeout:=0.5")) as (ctl,), client(ros_domain) as c:
        commands: list[JointState] = []
        c.node.create_subscription(JointState, "joint_commands", commands.append, RELIABLE)
        pub = c.node.create_publisher(Odometry, "odom", RELIABLE)
        target_pub = c.node.create_publisher(PointStamped, "target", RELIABLE)
        c.spin_until(lambda: len(commands) >= 4, 60.0, f"commands ({ctl.output()[-300:]})")
        assert all(q == 0.0 for q in commands[-1].position), "moves without a pose"

        target: list[PointStamped] = []

        def feed(seconds: float) -> None:
            """Stream poses (and the target, if any) at 20 Hz for about ``seconds``."""
            end = len(commands) + int(seconds * 8)
            while len(commands) < end:
                msg = Odometry()
                msg.header.stamp = c.node.get_clock().now().to_msg()
                msg.pose.pose.orientation.w = 1.0
                pub.publish(msg)
                for t in target:
                    target_pub.publish(t)
                c.spin_for(0.05)

        feed(1.5)
        assert any(abs(q) > 1e-3 for q in commands[-1].position), "does not resume on input"
        moving = len(commands)
        c.spin_for(1.5)  # no pose for 1.5 s > input_timeout
        assert all(q == 0.0 for q in commands[-1].position), "keeps moving on a stale pose"
        assert len(commands) > moving
        # A target from the topic replaces the parameter; a NaN target holds neutral.
        bad = PointStamped()
        bad.point.x = float("nan")
        target.append(bad)
        feed(1.0)
        assert all(q == 0.0 for q in commands[-1].position), "moves toward a NaN target"
        good = PointStamped()
        good.point.y = 10.0
        target[:] = [good]
        feed(1.0)
        assert any(abs(q) > 1e-3 for q in commands[-1].position)
        log = ctl.output()
        assert "pose input is stale" in log and "target input is not finite" in log
        assert ctl.alive()


def test_lockstep_controller_survives_stamps_that_jump_forward_and_back(ros_domain):
    """trigger:=pose answers every control tick; a stamp from the future (t = 1e6) or stamps
    going back to 0 (a simulator reset) used to freeze the pair for good. A quaternion that is
    not one holds the neutral pose instead of steering on a garbage heading."""
    with nodes(ros_domain, ("tol_controller", "controller_node", "--ros-args",
                            "-p", "trigger:=pose")) as (ctl,), client(ros_domain) as c:
        commands: list[JointState] = []
        c.node.create_subscription(JointState, "joint_commands", commands.append, RELIABLE)
        pub = c.node.create_publisher(Odometry, "odom", RELIABLE)

        def pose_at(t: float, w: float = 1.0, z: float = 0.0) -> list[float]:
            """Send one pose stamped t; return the positions of the command stamped t."""
            msg = Odometry()
            msg.header.stamp.sec, msg.header.stamp.nanosec = int(t), round((t % 1) * 1e9)
            msg.pose.pose.orientation.w, msg.pose.pose.orientation.z = w, z

            before = len(commands)

            def answers() -> list[JointState]:
                return [m for m in commands[before:]
                        if abs(stamp_seconds(m.header.stamp) - t) < 1e-6]

            deadline = time.monotonic() + 30.0
            while not answers():
                assert time.monotonic() < deadline, f"no command for t = {t} ({ctl.output()})"
                pub.publish(msg)          # re-sent while waiting, as the simulator does
                c.spin_for(0.05)
            return answers()[-1].position.tolist()

        for t in (0.0, 0.125, 0.25, 1e6, 0.375, 0.5, 0.0, 0.125):
            pose_at(t)
        assert "a new episode" in ctl.output()
        assert all(q == 0.0 for q in pose_at(0.25, w=0.0)), "steers on a zero quaternion"
        assert all(q == 0.0 for q in pose_at(0.375, w=float("inf"))), "steers on inf"
        assert ctl.alive()


@pytest.mark.slow
def test_timer_controller_judges_pose_stamps_by_the_clock_of_their_source(ros_domain):
    """A pose from 1970 or 2033 on a wall clock is not taken (neutral, a warning); poses in sim
    time are taken while a simulator publishes /clock, as sim_node does."""
    with nodes(ros_domain, ("tol_controller", "controller_node", "--ros-args",
                            "-p", "input_timeout:=0.5")) as (ctl,), client(ros_domain) as c:
        commands: list[JointState] = []
        c.node.create_subscription(JointState, "joint_commands", commands.append, RELIABLE)
        pub = c.node.create_publisher(Odometry, "odom", RELIABLE)
        clock_pub = c.node.create_publisher(Clock, "/clock", 10)
        c.spin_until(lambda: len(commands) >= 2, 60.0, f"commands ({ctl.output()[-300:]})")

        def feed(stamp_of, seconds: float = 1.5, clock_of=None) -> None:
            end = len(commands) + int(seconds * 8)
            while len(commands) < end:
                if clock_of is not None:
                    clock_pub.publish(Clock(clock=clock_of()))
                msg = Odometry()
                msg.header.stamp = stamp_of()
                msg.pose.pose.orientation.w = 1.0
                pub.publish(msg)
                c.spin_for(0.05)

        wall = c.node.get_clock().now
        for offset in (-1.7e9, 2.0e8):               # 1970 and 2033
            feed(lambda: wall().to_msg())
            assert any(abs(q) > 1e-3 for q in commands[-1].position), "refuses current poses"
            feed(lambda offset=offset: Time(seconds=wall().nanoseconds * 1e-9 + offset).to_msg())
            assert all(q == 0.0 for q in commands[-1].position), f"took a pose {offset:+g} s off"
        log = ctl.output()
        assert "stamped 1.7e+09 s before the clock" in log and "s after the clock" in log

        started = time.monotonic()

        def sim_time():
            return Time(seconds=5.0 + time.monotonic() - started).to_msg()

        feed(sim_time, clock_of=sim_time)
        assert any(abs(q) > 1e-3 for q in commands[-1].position), "refuses sim-time poses"
        assert ctl.alive()
