"""``ros2 run tol_hardware twin --robot DIR --bus FILE``: the digital twin of a desk, in real time.

    ros2 run tol_hardware twin --robot lizard/ --bus /tmp/bus.jsonl --camera-info /tmp/cam.yaml
    ros2 run tol_hardware servo_driver_node --ros-args -p robot:=$PWD/lizard/lizard.json \\
        -p calibration:=$PWD/lizard/lizard.calibration.yaml -p fake_bus:=/tmp/bus.jsonl
    ros2 run tol_tracking aruco_pose_node --ros-args -p camera_info:=/tmp/cam.yaml
    ros2 run tol_controller controller_node --ros-args -p robot:=... -p pose_source:=pose ...

PyBullet stands in for the desk and the world (tol_hardware.twin.desk; the physics the brain
was learned under, from the folder's BUILD.md, with the hobby servo): the robot's joints
follow the pulses servo_driver_node wrote into the PCA9685's registers on its fake I2C bus
(``--bus``, the driver's ``fake_bus`` file), decoded by the datasheet formula and the
robot's calibration, through a hobby servo. An overhead camera (tol_hardware.twin.camera)
renders the markers at ``--rate`` (30 Hz) with ``--noise`` and publishes each frame on
``image`` (sensor_msgs/Image mono8, stamped at its exposure) ``--latency`` (50 ms) after it,
with ``camera_info``; its calibration goes to ``--camera-info`` for aruco_pose_node. The
truth, for checks: ``twin/pose`` (geometry_msgs/PoseStamped, the core in the reference
marker's frame, ``--frame-id``) and ``twin/joint_states`` (the joints' angles), both at each
exposure. Runs until Ctrl-C / SIGTERM, or ``--duration`` s. Bad options: one line, exit 2.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import rclpy
import yaml
from geometry_msgs.msg import PoseStamped
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import CameraInfo, Image, JointState

from tol_controller.body import RobotFileError, load_body
from tol_controller.messages import stamp
from tol_controller.node_main import init
from tol_hardware.calibration import load_calibration
from tol_hardware.robot_folder import learned_settings, robot_folder
from tol_hardware.twin.camera import DeskRenderer, OverheadCamera, PlacedMarker
from tol_hardware.twin.desk import Desk
from tol_hardware.twin.loop import Frame, TwinLoop
from tol_hardware.twin.registers import RegisterLog
from tol_sim.world import PhysicsSettings
from tol_tracking.aruco import DICTIONARIES

MAX_CATCH_UP = 0.25          # s of physics per loop turn at most; beyond it the twin slips
STATUS_PERIOD = 10.0         # s between status lines


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="twin", description=__doc__.split("\n")[0])
    ap.add_argument("--robot", required=True, help="an exported robot's folder")
    ap.add_argument("--bus", required=True, help="the fake I2C bus's log (the driver's fake_bus)")
    ap.add_argument("--camera-info", default="", help="write the camera's calibration YAML "
                    "here (default: beside --bus, BUS.camera.yaml)")
    ap.add_argument("--rate", type=float, default=30.0, help="camera frames per second (30)")
    ap.add_argument("--latency", type=float, default=0.05, help="s from exposure to publishing")
    ap.add_argument("--noise", type=float, default=2.0, help="sensor noise, grey levels (2)")
    ap.add_argument("--blur", type=float, default=0.6, help="blur, px (0.6)")
    ap.add_argument("--pixels", type=int, default=1600, help="image side, px (1600: the core "
                    "marker's cells 3.9 px; fewer than 3 are missed at some headings)")
    ap.add_argument("--view", type=float, default=4.4, help="floor seen, m a side (4.4)")
    ap.add_argument("--camera-height", type=float, default=3.0, help="m above the floor (3)")
    ap.add_argument("--camera-centre", type=float, nargs=2, default=(0.0, 0.0),
                    metavar=("X", "Y"), help="below the camera, desk frame (0 0: the spawn)")
    ap.add_argument("--reference", type=float, nargs=3, default=(-0.8, 0.0, 0.0),
                    metavar=("X", "Y", "YAW"), help="the floor marker, desk frame, m and deg "
                    "(-0.8 0 0)")
    ap.add_argument("--dictionary", default="DICT_4X4_50")
    ap.add_argument("--core-id", type=int, default=1)
    ap.add_argument("--core-size", type=float, default=0.065)
    ap.add_argument("--reference-id", type=int, default=0)
    ap.add_argument("--reference-size", type=float, default=0.15)
    ap.add_argument("--frame-id", default="world", help="frame of twin/pose (world)")
    ap.add_argument("--duration", type=float, default=0.0, help="s; 0: until stopped")
    ap.add_argument("--seed", type=int, default=0)
    return ap


def build(args: argparse.Namespace) -> tuple[TwinLoop, OverheadCamera, Path]:
    """The twin's parts from the options (ValueError / FileNotFoundError naming the problem)."""
    folder = robot_folder(args.robot)
    body = load_body(folder.body)
    calibration = load_calibration(folder.calibration, body)
    if calibration.backend != "pca9685":
        raise ValueError(f"{folder.calibration.name}: the twin reads a PCA9685's registers, "
                         f"the calibration's backend is {calibration.backend!r}")
    if args.dictionary not in DICTIONARIES:
        raise ValueError(f"--dictionary: not one of cv2.aruco's DICT_*: {args.dictionary!r}")
    for name in ("core_size", "reference_size", "duration"):
        value = getattr(args, name)
        if not (math.isfinite(value) and value >= 0) or (name != "duration" and value == 0):
            raise ValueError(f"--{name.replace('_', '-')}: must be a number > 0, got {value}")
    x, y, yaw_deg = args.reference
    learned = learned_settings(folder.build_sheet)["physics"]
    physics = PhysicsSettings(**{k: v for k, v in learned.items()
                                 if k in PhysicsSettings.__dataclass_fields__})
    desk = Desk(body, (x, y, math.radians(yaw_deg)), physics)
    camera = OverheadCamera(args.pixels, args.view, args.camera_height,
                            tuple(args.camera_centre))
    position, rotation = desk.reference_pose()
    renderer = DeskRenderer(camera, PlacedMarker(args.reference_id, args.reference_size,
                                                 position, rotation),
                            args.core_id, args.core_size, args.dictionary, args.noise,
                            args.blur, args.seed)
    loop = TwinLoop(desk, RegisterLog(args.bus, calibration.address), calibration, renderer,
                    args.rate, args.latency)
    info = Path(args.camera_info or f"{args.bus}.camera.yaml")
    return loop, camera, info


def write_camera_info(camera: OverheadCamera, path: Path) -> None:
    tmp = path.with_name(path.name + ".tmp")
    try:
        tmp.write_text(yaml.safe_dump(camera.camera_info(), sort_keys=False))
        tmp.replace(path)
    except OSError as exc:
        raise ValueError(f"--camera-info: cannot write {path}: {exc.strerror}") from None


class TwinNode(Node):
    def __init__(self, loop: TwinLoop, camera: OverheadCamera, frame_id: str) -> None:
        super().__init__("twin")
        self.loop, self.frame_id = loop, frame_id
        reliable = QoSProfile(depth=2, reliability=ReliabilityPolicy.RELIABLE)
        self.pub_image = self.create_publisher(Image, "image", reliable)
        self.pub_info = self.create_publisher(CameraInfo, "camera_info", reliable)
        self.pub_pose = self.create_publisher(PoseStamped, "twin/pose", 10)
        self.pub_joints = self.create_publisher(JointState, "twin/joint_states", 10)
        info = camera.camera_info()
        self.info = CameraInfo(width=camera.pixels, height=camera.pixels,
                               distortion_model="plumb_bob", d=[0.0] * 5,
                               k=info["camera_matrix"]["data"],
                               r=info["rectification_matrix"]["data"],
                               p=info["projection_matrix"]["data"])
        self.published = 0

    def publish(self, frame: Frame, exposure_stamp: float) -> None:
        t = stamp(exposure_stamp)
        img = Image(height=frame.image.shape[0], width=frame.image.shape[1], encoding="mono8",
                    is_bigendian=0, step=frame.image.shape[1], data=frame.image.tobytes())
        img.header.stamp, img.header.frame_id = t, "twin_camera"
        self.info.header = img.header
        self.pub_image.publish(img)
        self.pub_info.publish(self.info)
        x, y, z, _, q = frame.truth
        pose = PoseStamped()
        pose.header.stamp, pose.header.frame_id = t, self.frame_id
        pose.pose.position.x, pose.pose.position.y, pose.pose.position.z = x, y, z
        o = pose.pose.orientation
        o.x, o.y, o.z, o.w = q
        self.pub_pose.publish(pose)
        joints = JointState(name=self.loop.desk.names, position=list(frame.joints))
        joints.header.stamp = t
        self.pub_joints.publish(joints)
        self.published += 1


def run(node: TwinNode, duration: float) -> None:
    """The real-time loop: physics kept at wall-clock pace, frames published when due."""
    loop = node.loop
    start, slip = time.monotonic(), 0.0
    next_status = STATUS_PERIOD
    while rclpy.ok():
        elapsed = time.monotonic() - start - slip
        if duration and elapsed >= duration:
            break
        loop.advance(elapsed, max_steps=int(MAX_CATCH_UP / loop.dt))
        if elapsed - loop.desk.time > MAX_CATCH_UP:          # starved of CPU: slip
            slip += elapsed - loop.desk.time
            elapsed = loop.desk.time
        for frame in loop.due(elapsed):
            node.publish(frame, time.time() - (elapsed - frame.exposure))
        if elapsed >= next_status:
            next_status += STATUS_PERIOD
            node.get_logger().info(status_line(loop, node.published, slip))
        time.sleep(0.002)
    node.get_logger().info("stopping: " + status_line(loop, node.published, slip))


def status_line(loop: TwinLoop, published: int, slip: float) -> str:
    log = loop.log
    line = (f"t = {loop.desk.time:.1f} s, {published} frames published, {log.writes} register "
            f"writes replayed, {slip:.2f} s behind wall-clock time in all")
    if log.bad_lines:
        line += f"; {log.bad_lines} bad lines in the bus log (last: {log.problem})"
    return line


def main(argv: list[str] | None = None) -> None:
    argv = sys.argv[1:] if argv is None else argv
    ours, ros = (argv[:argv.index("--ros-args")], argv[argv.index("--ros-args"):]) \
        if "--ros-args" in argv else (argv, [])
    args = parser().parse_args(ours)
    try:
        loop, camera, info = build(args)
        write_camera_info(camera, info)
    except (ValueError, FileNotFoundError, RobotFileError, OSError) as exc:
        print(f"twin: {exc}", file=sys.stderr, flush=True)
        raise SystemExit(2) from None
    try:
        init("twin", ["twin", *ros])   # an unreadable --ros-args: one line, exit 2
    except SystemExit:
        loop.desk.close()
        raise
    node = TwinNode(loop, camera, args.frame_id)
    node.get_logger().info(
        f"robot {loop.desk.world.body.name!r}, bus {args.bus}; camera {camera.pixels}x"
        f"{camera.pixels} px over {camera.view:g} m from {camera.height:g} m, {args.rate:g} Hz,"
        f" latency {args.latency * 1e3:g} ms, noise {args.noise:g}; camera_info {info}")
    try:
        run(node, args.duration)
    except KeyboardInterrupt:
        pass
    finally:
        loop.desk.close()
        node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()


if __name__ == "__main__":
    main()
