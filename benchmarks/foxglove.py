"""foxglove: what the Foxglove bridge (tol_sim foxglove_bridge) adds, on localhost.

Latency: sim_node (live, real time) and controller_node walk ``--robot``; the bridge serves
them; this process holds an rclpy subscriber to ``odom`` and a Foxglove WebSocket client (the
`websockets` library) subscribed to odom, robot_markers, path, joint_states and
robot_description, as a viewer would. For every odom message both receive, the added latency
is the client's receive time minus the rclpy subscriber's (same process, same clock): what the
bridge adds to a native ROS subscriber. The WebSocket leg alone (client receive minus the
bridge's receive time, the frame's timestamp) is printed too. Median and p95.

Pace: the demo as `./scripts/run demo --real-time` runs it (sim_node lockstep at real time,
controller_node answering every tick), ``--seconds`` s each without the bridge, with a viewer
subscribed to every topic and reading, and with one that never reads. Pace is the simulated
time the odom stamps advance per second of wall time (1.00 = real time).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import socket
import statistics
import struct
import subprocess
import tempfile
import threading
import time
from pathlib import Path

import rclpy
from nav_msgs.msg import Odometry
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy
from websockets.sync.client import connect

from benchmarks.common import ROS2, option
from tol_controller.body import brain_file_for, resolve_robot_file
from tol_controller.processes import stop_group

NAME = "foxglove"
DURATION = "~3 min"
MEASURES = ("latency the Foxglove bridge adds to odom (median, p95) on localhost, and the "
            "demo's real-time pace with and without a subscribed viewer")
VIEWER_TOPICS = ("/odom", "/robot_markers", "/path", "/joint_states", "/robot_description")
STAMPED_TOPIC = "/bench_stamped"
REAL_TIME = 0.98     # a pace at least this is "keeps real time" (start-up jitter aside)


class Processes:
    """ROS nodes started with ``ros2 run`` in their own process groups, output to files."""

    def __init__(self) -> None:
        self.procs: list[tuple[subprocess.Popen, Path]] = []
        self.env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
                        PYTHONUNBUFFERED="1")

    def start(self, pkg: str, exe: str, *params: str) -> Path:
        args = [str(ROS2), "run", pkg, exe, "--ros-args"]
        for p in params:
            args += ["-p", p]
        return self.start_command(exe, args)

    def start_command(self, name: str, args: list[str]) -> Path:
        log = Path(tempfile.mkstemp(prefix=f"bench-{name}-", suffix=".log")[1])
        with log.open("w") as out:
            proc = subprocess.Popen(args, env=self.env, stdout=out, stderr=subprocess.STDOUT,
                                    start_new_session=True)
        self.procs.append((proc, log))
        return log

    def stop(self) -> None:
        for proc, log in reversed(self.procs):
            stop_group(proc, 10.0)
            log.unlink(missing_ok=True)
        self.procs.clear()


# A ROS publisher of its own process: an Odometry on /bench_stamped at 40 Hz, stamped with the
# wall clock at publish, so a client's receive time minus the stamp is the whole way.
STAMPED = """
import time, rclpy
from nav_msgs.msg import Odometry
rclpy.init()
node = rclpy.create_node("bench_stamped")
pub = node.create_publisher(Odometry, "bench_stamped", 10)
msg = Odometry()
msg.header.frame_id = "odom"
while rclpy.ok():
    now = time.time_ns()
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(now, 1_000_000_000)
    pub.publish(msg)
    time.sleep(0.025)
"""


def bridge_port(log: Path, timeout: float = 30.0) -> int:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        found = re.search(r"serving the ROS graph on ws://[^:]+:(\d+)", log.read_text())
        if found:
            return int(found.group(1))
        time.sleep(0.1)
    raise SystemExit(f"foxglove: the bridge did not start: {log.read_text()[-1000:]}")


def odom_stamp(cdr: bytes) -> tuple[int, int]:
    """header.stamp of an Odometry's CDR (after the 4-byte encapsulation header)."""
    return struct.unpack_from("<iI", cdr, 4)


class Viewer:
    """A Foxglove WebSocket client that subscribes to ``topics`` once they are advertised and
    records (receive time ns, frame timestamp ns) per odom stamp; ``reading`` False: it never
    reads after subscribing (a 4 KiB receive window)."""

    def __init__(self, port: int, topics: tuple[str, ...], reading: bool = True) -> None:
        sock = socket.socket()
        if not reading:
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
        sock.connect(("127.0.0.1", port))
        self.ws = connect(f"ws://127.0.0.1:{port}", sock=sock, subprotocols=["foxglove.sdk.v1"],
                          ping_interval=None, max_queue=4, legacy=True)
        self.odom: dict[tuple[int, int], tuple[int, int]] = {}
        self.stamped: list[float] = []      # ms from the stamp to receipt, /bench_stamped
        self.reading, self._stop = reading, threading.Event()
        channels: dict[str, int] = {}
        deadline = time.monotonic() + 30
        while not set(topics) <= set(channels) and time.monotonic() < deadline:
            try:
                msg = self.ws.recv(timeout=0.5)
            except TimeoutError:
                continue
            if isinstance(msg, str) and json.loads(msg)["op"] == "advertise":
                channels.update({c["topic"]: c["id"] for c in json.loads(msg)["channels"]})
        subs = [{"id": k, "channelId": channels[t]} for k, t in enumerate(topics)
                if t in channels]
        self.ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
        self.odom_sub = topics.index("/odom") if "/odom" in topics else -1
        self.stamped_sub = topics.index(STAMPED_TOPIC) if STAMPED_TOPIC in topics else -1
        self.thread = threading.Thread(target=self._loop, daemon=True)
        self.thread.start()

    def _loop(self) -> None:
        while self.reading and not self._stop.is_set():
            try:
                msg = self.ws.recv(timeout=0.2)
            except TimeoutError:
                continue
            except Exception:  # noqa: BLE001 - closed
                return
            now = time.time_ns()
            if not isinstance(msg, bytes):
                continue
            sub = struct.unpack_from("<I", msg, 1)[0]
            if sub == self.odom_sub:
                self.odom[odom_stamp(msg[13:])] = (now, struct.unpack_from("<Q", msg, 5)[0])
            elif sub == self.stamped_sub:
                sec, nsec = odom_stamp(msg[13:])
                self.stamped.append((now - sec * 1_000_000_000 - nsec) / 1e6)

    def close(self) -> None:
        self._stop.set()
        self.thread.join(timeout=2)
        self.ws.socket.close()


class OdomWatch:
    """An rclpy subscriber to odom in its own context, spun in a thread: receive time (ns)
    per stamp."""

    def __init__(self) -> None:
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node("bench_foxglove", context=self.context)
        self.seen: dict[tuple[int, int], int] = {}
        self.arrivals: list[tuple[float, float]] = []     # (monotonic s, stamp s)
        self.node.create_subscription(Odometry, "odom", self._on, QoSProfile(
            depth=1000, reliability=ReliabilityPolicy.RELIABLE))
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.thread = threading.Thread(target=self.executor.spin, daemon=True)
        self.thread.start()

    def _on(self, msg: Odometry) -> None:
        self.seen[(msg.header.stamp.sec, msg.header.stamp.nanosec)] = time.time_ns()
        self.arrivals.append((time.monotonic(),
                              msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9))

    def wait(self, count: int, timeout: float = 60.0) -> None:
        deadline = time.monotonic() + timeout
        while len(self.seen) < count:
            if time.monotonic() > deadline:
                raise SystemExit("foxglove: no odom from sim_node within 60 s")
            time.sleep(0.05)

    def close(self) -> None:
        self.executor.shutdown()
        self.thread.join(timeout=5)
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)


def quantiles(values_ms: list[float]) -> str:
    if len(values_ms) < 20:
        return f"too few samples ({len(values_ms)})"
    q = statistics.quantiles(values_ms, n=20)
    return (f"median {statistics.median(values_ms):.2f} ms, p95 {q[18]:.2f} ms, max "
            f"{max(values_ms):.2f} ms ({len(values_ms)} messages)")


def latency(args: argparse.Namespace) -> None:
    procs, watch = Processes(), OdomWatch()
    body = resolve_robot_file(args.robot)
    try:
        procs.start("tol_sim", "sim_node", f"robot:={body}")
        procs.start("tol_controller", "controller_node", f"robot:={body}",
                    f"brain:={brain_file_for(body)}", "target:=[2.0, -1.0]")
        procs.start_command("stamped", ["python", "-c", STAMPED])
        port = bridge_port(procs.start("tol_sim", "foxglove_bridge", "port:=0"))
        watch.wait(10)
        viewer = Viewer(port, (*VIEWER_TOPICS, STAMPED_TOPIC))
        time.sleep(args.seconds)
        viewer.close()
    finally:
        procs.stop()
        watch.close()
    both = [s for s in viewer.odom if s in watch.seen]
    added = [(viewer.odom[s][0] - watch.seen[s]) / 1e6 for s in both]
    leg = [(viewer.odom[s][0] - viewer.odom[s][1]) / 1e6 for s in both]
    print(f"latency ({args.robot}, sim_node at real time, viewer on {', '.join(VIEWER_TOPICS)}):"
          f"\n  publish to client receive (an odometry publisher stamping the wall clock): "
          f"{quantiles(viewer.stamped)}"
          f"\n  sim_node's odom, client receive - an rclpy subscriber's receive (this "
          f"process): {quantiles(added)}"
          f"\n  sim_node's odom, WebSocket leg (client receive - bridge receive): "
          f"{quantiles(leg)}", flush=True)


def pace(args: argparse.Namespace, viewer: str, factor: float) -> float:
    """The demo's pace (sim s per wall s, from the odom stamps' arrival) over args.seconds after
    a warm-up, with ``viewer`` none, reading or stalled; sim_node at ``factor`` x real time (0:
    as fast as the loop goes)."""
    procs, watch = Processes(), OdomWatch()
    body = resolve_robot_file(args.robot)
    client = None
    try:
        procs.start("tol_sim", "sim_node", f"robot:={body}", "lockstep:=true",
                    f"real_time_factor:={factor}")
        if viewer != "none":
            port = bridge_port(procs.start("tol_sim", "foxglove_bridge", "port:=0"))
        watch.wait(1)
        procs.start("tol_controller", "controller_node", f"robot:={body}",
                    f"brain:={brain_file_for(body)}", "trigger:=pose", "target:=[2.0, -1.0]")
        if viewer != "none":
            client = Viewer(port, VIEWER_TOPICS, reading=viewer == "reading")
        watch.wait(len(watch.seen) + 40)         # the loop is running
        time.sleep(args.warmup)
        begin = len(watch.arrivals)
        time.sleep(args.seconds)
        window = watch.arrivals[begin:]
    finally:
        if client is not None:
            client.close()
        procs.stop()
        watch.close()
    (w0, s0), (w1, s1) = min(window, key=lambda a: a[1]), max(window, key=lambda a: a[1])
    return (s1 - s0) / (w1 - w0)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    option(parser, "--robot", "lizard", "the example robot that walks")
    option(parser, "--seconds", 10.0, "wall seconds measured per phase")
    option(parser, "--warmup", 4.0, "wall seconds before a pace is measured")


VIEWERS = {"none": "no bridge", "reading": "bridge + a viewer on every topic it shows",
           "stalled": "bridge + a viewer that never reads"}


def run(args: argparse.Namespace) -> None:
    print(f"foxglove bridge on localhost, ROS domain {os.environ.get('ROS_DOMAIN_ID', '0')}",
          flush=True)
    latency(args)
    for factor, what in ((1.0, "at real time (./scripts/run demo --real-time); above 1 while "
                               "it catches up its start"),
                         (0.0, "as fast as it goes (./scripts/run demo): the headroom")):
        print(f"pace of the demo ({args.robot}, lockstep) {what}; {args.seconds:g} s each:",
              flush=True)
        for viewer, label in VIEWERS.items():
            p = pace(args, viewer, factor)
            verdict = f" ({'keeps' if p >= REAL_TIME else 'falls behind'} real time)"
            print(f"  {label:42} pace {p:.3f}{verdict if factor else ''}", flush=True)
