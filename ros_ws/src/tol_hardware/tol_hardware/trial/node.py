"""``ros2 run tol_hardware trial --robot DIR --target X Y --duration 50 --out DIR``: one physical
trial, recorded, scored and compared with the simulation.

    ros2 run tol_hardware trial --robot lizard/ --direction 0 --out trial0/ --twin     # twin
    ros2 run tol_hardware trial --robot lizard/ --target 2 0 --out t1/ \\
        --camera-info cam.yaml --device 0                                    # on a desk

Starts (each in its own process, output in OUT/logs/) the servo driver, the tracker -- and
with ``--twin`` the digital twin first (tol_hardware.twin) -- waits for the first pose
(``--pose-timeout``), starts the controller toward the target (``--target X Y`` in the pose's
frame, or ``--direction DEG`` [``--distance 10``] from the start), runs for ``--duration`` s
from its first command, then stops the controller and relaxes the servos (the driver's
``~/stop``); Ctrl-C or SIGTERM at any moment does the same. ``pose``, ``joint_commands`` and
``joint_states`` (and the twin's ``twin/pose``, ``twin/joint_states``) go to OUT/trial.mcap;
the path is scored with the paper's fitness (the simulator's code) and drawn beside the
simulated trial of the same body, brain and target (OUT/sim_vs_real.png); OUT/result.json
holds both scores, both paths and the latencies. Exit 0 after a trial, 1 when a process
died or no pose came, 2 for bad options; one line each.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import rclpy
from geometry_msgs.msg import PoseStamped
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from tol_controller.messages import stamp_seconds
from tol_controller.processes import stop_group
from tol_controller.steering import yaw_from_quaternion
from tol_evolution.bag.recorder import McapFile
from tol_hardware.robot_folder import robot_folder
from tol_hardware.trial import plan as p
from tol_hardware.trial.figure import degrees, draw
from tol_hardware.trial.sim import simulated_trial

TOPICS = {"/pose": "geometry_msgs/msg/PoseStamped",
          "/joint_commands": "sensor_msgs/msg/JointState",
          "/joint_states": "sensor_msgs/msg/JointState",
          "/twin/pose": "geometry_msgs/msg/PoseStamped",
          "/twin/joint_states": "sensor_msgs/msg/JointState"}


class TrialError(RuntimeError):
    """The trial cannot go on (a process died, no pose came); the message says which."""


# s: how long a trial waits after its duration for the pose stamped at its end
POSE_GRACE_S = 5.0


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="trial", description=__doc__.split("\n")[0])
    robot = ap.add_mutually_exclusive_group(required=True)
    robot.add_argument("--robot", help="an exported robot's folder")
    robot.add_argument("--example", help="a shipped robot (lizard, ...), exported into "
                       "OUT/robot first (tol_evolution export --example)")
    ap.add_argument("--target", type=float, nargs=2, metavar=("X", "Y"),
                    help="m, in the pose's frame (the floor marker's)")
    ap.add_argument("--direction", type=float, metavar="DEG",
                    help="instead of --target: --distance m from the start in this direction")
    ap.add_argument("--distance", type=float, default=10.0)
    ap.add_argument("--duration", type=float, default=50.0, help="s from the first command")
    ap.add_argument("--out", required=True, help="a new (or empty) folder for the record")
    ap.add_argument("--twin", action="store_true", help="the digital twin as desk and world")
    ap.add_argument("--twin-arg", action="append", default=[], metavar="ARG",
                    help="an option for the twin (--twin-arg=--noise --twin-arg=3)")
    ap.add_argument("--camera-info", default="", help="the camera's calibration (a desk)")
    ap.add_argument("--device", default="", help="the tracker's camera (a desk; default: "
                    "the image topic)")
    ap.add_argument("--tracker-param", action="append", default=[], metavar="NAME:=VALUE",
                    help="a parameter for aruco_pose_node (core_size:=0.065, ...)")
    ap.add_argument("--pose-timeout", type=float, default=60.0,
                    help="s to wait for the first pose (60)")
    return ap


def options_from(args: argparse.Namespace, ros2: str) -> p.TrialOptions:
    out = Path(args.out)
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise ValueError(f"--out: {out} is a file or not empty (a trial's record is never "
                         f"overwritten)")
    folder = args.robot
    if args.example:
        folder = out / "robot"
        done = subprocess.run([ros2, "run", "tol_evolution", "export", "--example",
                               args.example, "--out", str(folder)], capture_output=True,
                              text=True)
        if done.returncode:
            lines = [ln for ln in (done.stderr + done.stdout).splitlines()
                     if ln.strip() and "ros2cli" not in ln and "pybullet build" not in ln]
            raise ValueError(f"--example: {lines[-1] if lines else 'export failed'}")
    return p.TrialOptions(robot_folder(folder), out, args.duration,
                          tuple(args.target) if args.target else None, args.direction,
                          args.distance, args.twin, args.camera_info, args.device,
                          args.pose_timeout, tuple(args.twin_arg), tuple(args.tracker_param))


class Child:
    """One process of the trial, in its own session, output to OUT/logs/NAME.log."""

    def __init__(self, spec: p.ProcessSpec, logs: Path, ros2: str) -> None:
        self.spec = spec
        self.log_path = logs / f"{spec.name}.log"
        env = dict(os.environ, PYTHONUNBUFFERED="1")
        with open(self.log_path, "w") as log:
            self.proc = subprocess.Popen([ros2, "run", *spec.argv], stdout=log,
                                         stderr=subprocess.STDOUT, env=env,
                                         start_new_session=True)

    def alive(self) -> bool:
        return self.proc.poll() is None

    def last_line(self) -> str:
        lines = [ln for ln in self.log_path.read_text(errors="replace").splitlines()
                 if ln.strip() and "ros2cli is not installed" not in ln]
        return lines[-1] if lines else "(no output)"

    def stop(self, timeout: float = 10.0) -> None:
        stop_group(self.proc, timeout)


class Recorder:
    """An rclpy node of its own context recording the trial's topics to MCAP."""

    def __init__(self, bag: McapFile) -> None:
        self.bag = bag
        self.context = Context()
        # args: the trial's command line is argparse's (a --ros-args there is refused in one
        # line), not rclpy's: rclpy reading sys.argv could only fail with a traceback
        rclpy.init(args=["trial"], context=self.context,
                   signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node("trial_recorder", context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.poses: list[tuple[float, float, float, float, float]] = []
        self.truth: list[tuple[float, float, float, float]] = []
        self.commands: list[float] = []
        self.pose_frames: set[str] = set()      # the tracker's frame_ids (world)
        reliable = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE)
        for topic, kind in TOPICS.items():
            msg_type = PoseStamped if kind.endswith("PoseStamped") else JointState
            self.node.create_subscription(msg_type, topic.lstrip("/"),
                                          lambda m, t=topic: self.on_message(t, m), reliable)
        self.stop_client = self.node.create_client(Trigger, "servo_driver_node/stop")

    def on_message(self, topic: str, msg: Any) -> None:
        arrival = time.time()
        self.bag.write(topic, msg, int(arrival * 1e9))
        t = stamp_seconds(msg.header.stamp)
        if topic in ("/pose", "/twin/pose"):
            q = msg.pose.orientation
            row = (t, msg.pose.position.x, msg.pose.position.y,
                   yaw_from_quaternion(q.x, q.y, q.z, q.w))
            if topic == "/pose":
                self.poses.append((*row, arrival))
                self.pose_frames.add(msg.header.frame_id)
            else:
                self.truth.append(row)
        elif topic == "/joint_commands":
            self.commands.append(t)

    def spin(self, seconds: float) -> None:
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=min(0.05, max(0.0, deadline - time.monotonic())))

    def relax(self, timeout: float = 5.0) -> str:
        """Call the driver's ~/stop; what it answered."""
        if not self.stop_client.wait_for_service(timeout_sec=timeout):
            return "the driver's ~/stop did not answer"
        future = self.stop_client.call_async(Trigger.Request())
        deadline = time.monotonic() + timeout
        while not future.done() and time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.05)
        result = future.result() if future.done() else None
        return result.message if result is not None else "the driver's ~/stop did not answer"

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)


def check_alive(children: list[Child]) -> None:
    for c in children:
        if not c.alive():
            raise TrialError(f"{c.spec.name} ended (exit code {c.proc.returncode}): "
                             f"{c.last_line()} (log: {c.log_path})")


def wait_for(rec: Recorder, children: list[Child], done, timeout: float, what: str) -> None:
    deadline = time.monotonic() + timeout
    while not done():
        check_alive(children)
        if time.monotonic() > deadline:
            raise TrialError(f"no {what} within {timeout:g} s")
        rec.spin(0.1)


def run_trial(options: p.TrialOptions, rec: Recorder, children: list[Child], logs: Path,
              ros2: str, state: dict[str, Any]) -> None:
    """Start the processes, wait for a pose, run the controller for the duration; ``state``
    gets the start (``t0``, its first command's stamp) and the ``target``."""
    for spec in p.plan(options):
        children.append(Child(spec, logs, ros2))
        if spec.name == "twin":
            wait_for(rec, children, lambda: Path(options.camera_file).exists(), 60.0,
                     "camera file from the twin")
    print(f"trial: {', '.join(c.spec.name for c in children)} started; waiting for a pose",
          flush=True)
    wait_for(rec, children, lambda: bool(rec.poses), options.pose_timeout,
             "pose from the tracker (are both markers in view?)")
    first = rec.poses[-1]
    target = p.target_of(options, (first[1], first[2]))
    before = len(rec.commands)
    children.append(Child(p.controller_spec(options, target), logs, ros2))
    wait_for(rec, children, lambda: len(rec.commands) > before, 60.0,
             "command from the controller")
    t0 = rec.commands[before]
    state.update(t0=t0, target=target)
    print(f"trial: running {options.duration:g} s toward ({target[0]:.2f}, {target[1]:.2f}) "
          f"from ({first[1]:.2f}, {first[2]:.2f})", flush=True)
    end = time.monotonic() + options.duration
    while time.monotonic() < end:
        check_alive(children)
        rec.spin(min(0.2, max(0.0, end - time.monotonic())))
    # The trial's time is the poses' (stamped at exposure): they arrive a latency after it,
    # more on a loaded machine, so wait (boundedly) for the pose that closes the duration.
    grace = time.monotonic() + POSE_GRACE_S
    while rec.poses[-1][0] < t0 + options.duration and time.monotonic() < grace:
        check_alive(children)
        rec.spin(0.05)


def stop_all(rec: Recorder | None, children: list[Child]) -> str:
    """Controller first, then relax the servos (~/stop), then everything else."""
    for c in children:
        if c.spec.name == "controller":
            c.stop()
    answer = ""
    if rec is not None and any(c.spec.name == "driver" and c.alive() for c in children):
        answer = rec.relax()
    for c in reversed(children):
        c.stop()
    return answer


def report(options: p.TrialOptions, rec: Recorder, run: dict[str, Any]) -> dict[str, Any]:
    """Score the desk's path and the simulated one; draw them; the result's contents. A
    trial cut short (Ctrl-C, a process that died) is scored over the time it ran."""
    t0, target = run["t0"], run["target"]
    poses = np.array([r[:4] for r in rec.poses])
    duration = min(options.duration, float(poses[:, 0].max()) - t0)
    desk = p.sample_path(poses, t0, duration)
    duration = float(desk[-1, 0])
    start = tuple(float(v) for v in desk[0, 1:4])
    direction = p.direction_to(start[:2], target)
    desk_score = p.score(desk, direction)
    sim, outcome = simulated_trial(options.folder, start, target, duration)
    sim_score = p.score(sim, direction)
    lat = p.latencies(np.array([(r[0], r[4]) for r in rec.poses if r[0] >= t0]),
                      np.array([c for c in rec.commands if c >= t0]))
    label = "twin" if options.twin else "desk"
    figure = draw(options.out / "sim_vs_real.png", desk, desk_score, sim, sim_score, target,
                  f"{options.folder.name}: {duration:.1f} s toward "
                  f"{degrees(math.degrees(direction))} deg", label)
    result = {"robot": options.folder.name, "twin": options.twin,
              "duration": duration, "complete": duration >= options.duration - 0.2,
              "target": list(target),
              "direction_deg": math.degrees(direction), "start": list(start),
              "desk": {**desk_score.as_dict(), "path": desk.tolist()},
              "simulation": {**sim_score.as_dict(), "status": outcome.status,
                             "path": sim.tolist()},
              "largest_pose_gap_s": p.largest_gap(poses, t0, t0 + duration),
              "latency_ms": lat, "figure": figure.name,
              "pose_frames": sorted(rec.pose_frames)}
    if rec.truth:
        truth = p.sample_path(np.array(rec.truth), t0, duration)
        result["twin_truth"] = {**p.score(truth, direction).as_dict(), "path": truth.tolist()}
    return result


def summary(result: dict[str, Any]) -> str:
    d, s = result["desk"], result["simulation"]
    lat = result["latency_ms"].get("camera_to_command", {})
    name = "twin" if result["twin"] else "desk"
    return (f"trial: {name} F = {d['fitness']:.3f}, beta = {d['beta']:+.2f} m; simulation "
            f"F = {s['fitness']:.3f}, beta = {s['beta']:+.2f} m; camera-to-command "
            f"{lat.get('median', float('nan')):.0f} ms median, "
            f"{lat.get('p95', float('nan')):.0f} ms p95")


def main(argv: list[str] | None = None) -> None:
    args = parser().parse_args(argv)
    ros2 = shutil.which("ros2")
    try:
        if ros2 is None:
            raise ValueError("no ros2 on PATH (source scripts/env.sh, or a ROS 2 install)")
        options = options_from(args, ros2)
    except (ValueError, FileNotFoundError) as exc:
        print(f"trial: {exc}", file=sys.stderr, flush=True)
        raise SystemExit(2) from None
    logs = options.out / "logs"
    logs.mkdir(parents=True, exist_ok=True)
    if options.twin:
        options.bus.parent.mkdir(parents=True, exist_ok=True)
    signal.signal(signal.SIGTERM, _interrupt)
    children: list[Child] = []
    rec: Recorder | None = None
    bag = McapFile(options.out / "trial.mcap", TOPICS, library="tol_hardware trial (mcap)")
    code, run = 0, {}
    try:
        rec = Recorder(bag)
        run_trial(options, rec, children, logs, ros2, run)
    except TrialError as exc:
        print(f"trial: {exc}", file=sys.stderr, flush=True)
        code = 1
    except KeyboardInterrupt:
        print("trial: interrupted", file=sys.stderr, flush=True)
        code = 130
    finally:
        answer = stop_all(rec, children)
        if answer:
            print(f"trial: servos relaxed ({answer})", flush=True)
        bag.close()
    if run and len(rec.poses) >= 2 and max(r[0] for r in rec.poses) - run["t0"] >= 1.0:
        result = report(options, rec, run)
        (options.out / "result.json").write_text(json.dumps(result, indent=1) + "\n")
        print(summary(result), flush=True)
        print(f"trial: {options.out / 'result.json'}, {options.out / result['figure']}, "
              f"{options.out / 'trial.mcap'}", flush=True)
    if rec is not None:
        rec.close()
    raise SystemExit(code)


def _interrupt(signum: int, frame: Any) -> None:
    raise KeyboardInterrupt


if __name__ == "__main__":
    main()
