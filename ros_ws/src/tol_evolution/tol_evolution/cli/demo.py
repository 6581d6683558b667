"""`demo`: a robot walks toward a target over ROS 2, then its trial is scored.

    ros2 run tol_evolution demo              # lizard, target 10 m at 0 deg (its right), 50 s
    ros2 run tol_evolution demo --robot gecko --target-direction 120 --real-time
    ros2 run tol_evolution demo --real-time --view   # watch it walk in Foxglove

Starts ``sim_node`` (lockstep) and ``controller_node`` (one command per control tick) as two
processes talking over DDS in the current ROS domain, prints the robot's progress as it walks
(position, heading and the target's bearing theta), then scores the recorded path with the
paper's fitness, checks it against the fast in-process trial of the same body, brain and
target (they must be identical) and draws the path (``--figure``). The robot starts facing
world +y (the authors' spawn heading), so the default target at 0 deg lies 90 deg to its right:
the path bends toward it when the robot steers. ``--view`` starts foxglove_bridge beside the
two nodes for the walk and prints the one line to paste into Foxglove (``--view-port``, 0: a
free one; tol_evolution.ros.view); the bridge stops when the walk ends.
"""

from __future__ import annotations

import argparse
import math
import os
import subprocess
import sys
import time
from contextlib import nullcontext

import numpy as np
import rclpy
from nav_msgs.msg import Odometry
from rclpy.executors import ExternalShutdownException
from rclpy.qos import QoSProfile, ReliabilityPolicy

from tol_controller.body import (
    DEFAULT_ROBOT,
    Body,
    RobotFileError,
    brain_file_for,
    load_body,
    resolve_robot_file,
)
from tol_controller.brain import Brain, load_brain
from tol_controller.checks import require_number
from tol_controller.messages import stamp_seconds
from tol_controller.processes import stop_group
from tol_controller.steering import heading_error, yaw_from_quaternion
from tol_evolution.cli.executables import executable
from tol_evolution.cli.experiment import add_view_options, view_port
from tol_evolution.cli.terminal import command
from tol_evolution.ros.view import ViewError, foxglove_view
from tol_evolution.run.fitness import score_path, target_point
from tol_sim.outcome import MAX_DURATION, SAMPLE_PERIOD
from tol_sim.trial import TrialRunner
from tol_sim.worker_pool import die_with_parent


def start(pkg: str, exe: str, *params: str) -> subprocess.Popen:
    args = [executable(pkg, exe), "--ros-args"]
    for p in params:
        args += ["-p", p]
    return subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            start_new_session=True, preexec_fn=die_with_parent)


def stop(proc: subprocess.Popen) -> None:
    stop_group(proc, 10.0)


def draw(path: list[tuple[float, float, float, float]], target: tuple[float, float],
         direction_deg: float, out: str, title: str) -> None:
    """The core's path from above, the start heading and the direction of the target."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    xs, ys = [p[1] for p in path], [p[2] for p in path]
    span = max(0.3, max(map(abs, xs + ys)) * 1.3)
    fig, ax = plt.subplots(figsize=(5, 5))
    ax.plot(xs, ys, color="tab:blue", lw=1.5, label="core path")
    ax.plot(xs[:1], ys[:1], "ko", ms=4, label="start")
    h = path[0][3]
    ax.annotate("", (0.4 * span * math.cos(h), 0.4 * span * math.sin(h)), (0, 0),
                arrowprops={"arrowstyle": "->", "color": "gray"})
    d = math.radians(direction_deg)
    ax.annotate("", (0.9 * span * math.cos(d), 0.9 * span * math.sin(d)), (0, 0),
                arrowprops={"arrowstyle": "->", "color": "tab:red"})
    ax.plot([], [], color="gray", label="start heading")
    ax.plot([], [], color="tab:red", label=f"toward the target ({target[0]:.0f}, "
                                          f"{target[1]:.0f}) m")
    ax.set_xlim(-span, span)
    ax.set_ylim(-span, span)
    ax.set_aspect("equal")
    ax.grid(alpha=0.3)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=7, loc="best")
    os.makedirs(os.path.dirname(os.path.abspath(out)), exist_ok=True)
    fig.savefig(out, dpi=120, bbox_inches="tight")
    plt.close(fig)


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="demo", description=__doc__.split("\n")[0])
    ap.add_argument("--robot", default=DEFAULT_ROBOT, help="example name or robot file")
    ap.add_argument("--brain", default=None, help="brain file (default: the paired one)")
    ap.add_argument("--target-direction", type=float, default=0.0, metavar="DEG")
    ap.add_argument("--distance", type=float, default=10.0, help="target distance, m")
    ap.add_argument("--duration", type=float, default=50.0, help="simulated seconds")
    ap.add_argument("--real-time", action="store_true",
                    help="walk at wall-clock pace (default: as fast as possible)")
    ap.add_argument("--every", type=float, default=5.0, help="print progress every S seconds")
    ap.add_argument("--figure", default=os.path.join("runs", "demo", "path.png"),
                    help="where to draw the path (default runs/demo/path.png; '' = none)")
    add_view_options(ap)
    return ap


def _wait(node, procs: dict[str, subprocess.Popen], done, deadline: float, what: str) -> None:
    """Spin ``node`` until ``done()``; exit naming a node process that died or the timeout."""
    while not done():
        rclpy.spin_once(node, timeout_sec=0.1)
        for name, proc in procs.items():
            if proc.poll() is not None:
                sys.exit(f"demo: {name} exited: {proc.stderr.read()[-2000:]}")
        if time.monotonic() > deadline:
            sys.exit(f"demo: {what}")


def walk_live(body_file: str, brain_file: str, target: tuple[float, float],
              args: argparse.Namespace) -> list[tuple[float, float, float, float]]:
    """Run sim_node and controller_node over DDS, print progress every ``args.every`` s, and
    return the core's path (t, x, y, heading) sampled every SAMPLE_PERIOD."""
    tx, ty = target
    sim = start("tol_sim", "sim_node", f"robot:={body_file}", "lockstep:=true",
                f"real_time_factor:={1.0 if args.real_time else 0.0}")
    ctl = None
    rclpy.init()
    node = rclpy.create_node("demo_watcher")
    samples: dict[int, tuple[float, float, float]] = {}
    shown = [-math.inf]

    def on_odom(msg: Odometry) -> None:
        t = stamp_seconds(msg.header.stamp)
        p, q = msg.pose.pose.position, msg.pose.pose.orientation
        heading = yaw_from_quaternion(q.x, q.y, q.z, q.w)
        k = round(t / SAMPLE_PERIOD)
        if abs(k * SAMPLE_PERIOD - t) < 1e-6 and t <= args.duration + 1e-9:
            samples[k] = (p.x, p.y, heading)
        if t >= shown[0] + args.every - 1e-9 and t <= args.duration + 1e-9:
            shown[0] = t
            theta = heading_error(p.x, p.y, heading, tx, ty)
            print(f"  t = {t:5.1f} s   x = {p.x:+.3f} m   y = {p.y:+.3f} m   heading "
                  f"{math.degrees(heading):+6.1f} deg   target at {-math.degrees(theta):+6.1f} "
                  f"deg (left +)   distance {math.hypot(tx - p.x, ty - p.y):.3f} m", flush=True)

    node.create_subscription(Odometry, "odom", on_odom,
                             QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE))
    last = round(args.duration / SAMPLE_PERIOD)
    started = time.monotonic()
    try:
        # In lockstep the simulation waits at t = 0 (re-sending its state) until a controller
        # answers: start the controller once this watcher hears the simulation, so no sample
        # is missed.
        _wait(node, {"sim_node": sim}, lambda: 0 in samples, started + 60,
              "no odom from sim_node within 60 s")
        ctl = start("tol_controller", "controller_node", f"robot:={body_file}",
                    f"brain:={brain_file}", "trigger:=pose", f"target:=[{tx}, {ty}]")
        _wait(node, {"sim_node": sim, "controller_node": ctl}, lambda: last in samples,
              started + 120 + (args.duration if args.real_time else 0),
              "the live loop did not finish in time")
    finally:
        if ctl is not None:
            stop(ctl)
        stop(sim)
        node.destroy_node()
        if rclpy.ok():      # Ctrl-C: rclpy's own handler has shut it down already
            rclpy.shutdown()
    return [(k * SAMPLE_PERIOD, *samples[k]) for k in range(last + 1) if k in samples]


def report(body, path, target: tuple[float, float], args: argparse.Namespace) -> None:
    """Print the trial's score and how the robot turned; draw the path (``args.figure``)."""
    tx, ty = target
    score = score_path([(x, y) for _, x, y, _ in path], math.radians(args.target_direction))
    print(f"\ntrial ({len(path)} samples every {SAMPLE_PERIOD:g} s): end ({path[-1][1]:+.3f}, "
          f"{path[-1][2]:+.3f}) m")
    print(f"  beta (progress toward the target) {score.beta:+.3f} m, alpha (off the line) "
          f"{score.alpha:.3f} m, theta {math.degrees(score.theta):.1f} deg, path length "
          f"{score.path_length:.3f} m")
    print(f"  fitness (equation 8) {score.fitness:.4f}")
    start_bearing = math.degrees(-heading_error(0.0, 0.0, path[0][3], tx, ty))
    unwrapped = np.unwrap([h for _, _, _, h in path])
    turned = float(unwrapped[-1] - unwrapped[0])
    travelled = math.degrees(math.atan2(path[-1][2], path[-1][1])) if score.gamma else 0.0
    print(f"  the target lay {start_bearing:+.0f} deg from the robot's start heading "
          f"({math.degrees(path[0][3]):.0f} deg); it travelled toward {travelled:+.0f} deg "
          f"(the target: {args.target_direction:+.0f} deg) and its heading turned "
          f"{math.degrees(turned):+.0f} deg")
    if args.figure:
        draw(path, (tx, ty), args.target_direction, args.figure,
             f"{body.name}: beta {score.beta:+.2f} m toward {args.target_direction:g} deg in "
             f"{args.duration:g} s")
        print(f"  path drawn in {args.figure}")


def checked(args: argparse.Namespace) -> tuple[str, str, Body, Brain]:
    """The robot file, brain file, body and brain of the options, every number checked;
    RobotFileError (a BodyError or BrainError), FileNotFoundError or ValueError naming what
    is wrong."""
    require_number("--duration", args.duration, 0, strict=True, maximum=MAX_DURATION)
    require_number("--distance", args.distance, 0, strict=True)
    require_number("--target-direction", args.target_direction)
    require_number("--every", args.every, 0, strict=True)
    body_file = str(resolve_robot_file(args.robot))
    brain_file = args.brain or str(brain_file_for(body_file))
    body, brain = load_body(body_file), load_brain(brain_file)
    brain.check_fits(body)
    return body_file, brain_file, body, brain


@command
def main(argv: list[str] | None = None) -> None:
    args = parser().parse_args(argv)
    try:
        body_file, brain_file, body, brain = checked(args)
    except (RobotFileError, FileNotFoundError, ValueError) as exc:
        print(f"demo: {exc}", file=sys.stderr)
        raise SystemExit(2) from None
    target = target_point(math.radians(args.target_direction), args.distance)
    print(f"robot {body.name} ({len(body.modules)} modules, {len(body.joints)} joints), brain "
          f"{brain_file}\ntarget ({target[0]:.2f}, {target[1]:.2f}) m at "
          f"{args.target_direction:g} deg; {args.duration:g} s over ROS 2 (domain "
          f"{os.environ.get('ROS_DOMAIN_ID', '0')})", flush=True)
    port = view_port(args, "demo")
    try:
        with nullcontext() if port is None else foxglove_view(port):
            path = walk_live(body_file, brain_file, target, args)
    except ViewError as exc:
        print(f"demo: {exc}", file=sys.stderr)
        raise SystemExit(2) from None
    except (KeyboardInterrupt, ExternalShutdownException):
        print("demo: stopped (Ctrl-C)", file=sys.stderr)
        raise SystemExit(130) from None
    report(body, path, target, args)
    runner = TrialRunner()
    fast = runner.run(body, brain, target, args.duration)
    runner.close()
    # Poses must agree bit for bit (times agree to rounding: k * 0.2 vs steps / rate).
    same = len(fast.path) == len(path) and all(
        tuple(map(float, a[1:])) == b[1:] for a, b in zip(fast.path, path))
    print(f"  fast in-process trial of the same robot: {fast.wall_time:.3f} s wall, path "
          f"{'identical' if same else 'DIFFERENT'} to the live run over ROS")
    if not same:
        sys.exit(1)


if __name__ == "__main__":
    main()
