"""Simulator node: a PyBullet robot on ROS topics, and fast trials as a service.

    ros2 run tol_sim sim_node                                  # the lizard, wall-clock pace
    ros2 run tol_sim sim_node --ros-args -p robot:=snake -p real_time_factor:=0.0
    ros2 run tol_sim sim_node --ros-args -r __ns:=/worker1 -p live:=false   # a trial worker

Publishes ``joint_states`` (sensor_msgs/JointState), ``odom`` (nav_msgs/Odometry, core pose in
frame ``odom``, child ``base_link``), ``/clock``, and for viewers ``robot_markers``
(visualization_msgs/MarkerArray: a box per module), ``path`` (nav_msgs/Path: the core so far)
and ``robot_description`` (the URDF, transient local); subscribes ``joint_commands``
(sensor_msgs/JointState, names + positions in radians). Service ``run_trials``
(tol_msgs/srv/RunTrials) runs a batch of fast in-process trials with the tol_controller
controller and returns each path sampled every 0.2 s. ``worker_status`` (tol_msgs/WorkerStatus,
every ``status_period`` s, also while a request is served) reports the physics steps simulated
so far: an experiment tells a busy worker from a hung one by it.

With ``lockstep`` the simulation publishes its state at every control tick and every 0.2 s
path sample, and at control tick k steps on only after the joint command stamped with tick k's
time has arrived: a live run then replays the fast trial exactly. The physics lives in
tol_sim.world / tol_sim.trial; this file is wiring.
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass, field

import numpy as np
import rclpy
from nav_msgs.msg import Odometry
from nav_msgs.msg import Path as NavPath
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from tol_msgs.msg import PathSample, TrialResult, WorkerStatus
from tol_msgs.srv import RunTrials
from visualization_msgs.msg import MarkerArray

from tol_controller.body import DEFAULT_ROBOT, RobotFileError, load_body, resolve_robot_file
from tol_controller.checks import require_int, require_number
from tol_controller.controller import ControllerSettings
from tol_controller.markers import PathTrace, robot_markers
from tol_controller.messages import stamp, stamp_seconds
from tol_controller.node_main import declare_settings, run_node
from tol_controller.parameters import group
from tol_controller.urdf import to_urdf
from tol_sim.outcome import SAMPLE_PERIOD, path_samples, result_fields
from tol_sim.requests import LimitError, RequestLimits, checked_request
from tol_sim.state import clock_msg, joint_state_msg, odom_msg
from tol_sim.trial import TrialRunner
from tol_sim.world import PhysicsSettings, World


@dataclass(frozen=True)
class SimNodeSettings:
    """sim_node's parameters: the robot, every physics setting (a float one also takes an
    integer: ``-p start_heading:=90``), the controller's rate, integrator and steering, the
    live simulation's pace and viewers' topics, the request limits and the status period."""

    robot: str = DEFAULT_ROBOT
    physics: PhysicsSettings = field(default_factory=PhysicsSettings,
                                     metadata=group(numbers=True))
    control: ControllerSettings = field(default_factory=ControllerSettings, metadata=group(
        only=("control_rate", "integrator", "steering_exponent")))
    real_time_factor: float = 1.0
    lockstep: bool = False
    live: bool = True
    # Viewers' topics: at most publish_rate (markers) and 5 Hz (path) of wall-clock time,
    # however fast the simulation runs; the path keeps a pose every 0.2 s of sim time.
    publish_rate: float = 40.0
    markers: bool = True
    path_length: int = 2000
    # What one run_trials request may ask for (refused up front, with the limit named).
    limits: RequestLimits = field(default_factory=RequestLimits, metadata=group())
    # Sign of life, from its own thread: the executor is busy while a request is served.
    status_period: float = 1.0

    def __post_init__(self) -> None:
        require_number("real_time_factor (0 = as fast as possible)", self.real_time_factor, 0)
        require_number("publish_rate", self.publish_rate, 0, strict=True)
        require_int("path_length", self.path_length, 1)
        require_number("status_period", self.status_period, 0, strict=True)


class SimNode(Node):
    def __init__(self) -> None:
        super().__init__("sim_node")
        self.settings = s = declare_settings(self, SimNodeSettings)
        physics, control = self.physics, self.control = s.physics, s.control
        self.limits, self.lockstep, self.markers = s.limits, s.lockstep, s.markers
        self._marker_period = 1.0 / s.publish_rate
        self.steps_per_control = physics.steps_per(control.dt, "the control period")
        if self.lockstep:
            # State goes out at every control tick and every 0.2 s path sample, so a live run
            # yields the fast trial's path samples too; commands are awaited at control ticks.
            self.steps_per_publish = math.gcd(
                self.steps_per_control, physics.steps_per(SAMPLE_PERIOD, "the sample period"))
        else:
            self.steps_per_publish = physics.steps_per(1.0 / s.publish_rate,
                                                       "the publish period")
        self.runner = TrialRunner(physics, control, self.limits.max_duration)
        self._trial_lock = threading.Lock()

        # In lockstep the simulation runs as fast as its controller answers, and every state it
        # publishes is a path sample: keep enough history that a subscriber slower than the
        # controller (a recorder, a busy machine) still gets every one of them reliably.
        reliable = QoSProfile(depth=1000 if self.lockstep else 10,
                              reliability=ReliabilityPolicy.RELIABLE)
        self.srv = self.create_service(RunTrials, "run_trials", self.on_run_trials)
        self._stop = threading.Event()
        self.thread: threading.Thread | None = None
        self.pub_status = self.create_publisher(WorkerStatus, "worker_status",
                                                qos_profile_sensor_data)
        self._serving = ("", 0, 0)       # request id, trials done, trials total
        self.status_thread = threading.Thread(target=self._status_loop, name="status",
                                              daemon=True)
        self.status_thread.start()
        if not s.live:
            self.get_logger().info("trial worker ready (live simulation off): service "
                                   f"{self.srv.srv_name}")
            return
        self._start_live(reliable)

    def _start_live(self, qos: QoSProfile) -> None:
        """Load the robot, create the live topics and start the simulation thread."""
        path = resolve_robot_file(self.settings.robot)
        self.body = load_body(path)
        self.world = World(self.body, self.physics)
        self.names = self.body.joint_names
        self.index = {n: i for i, n in enumerate(self.names)}
        self.targets = np.zeros(len(self.names))
        self._cmd_lock = threading.Lock()
        self._cmd_event = threading.Event()
        self._cmd_stamp: float | None = None
        self._warned: set[str] = set()
        self.pub_joints = self.create_publisher(JointState, "joint_states", qos)
        self.pub_odom = self.create_publisher(Odometry, "odom", qos)
        self.pub_clock = self.create_publisher(Clock, "/clock", qos)
        self.create_subscription(JointState, "joint_commands", self.on_command, qos)
        if self.markers:
            latest = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE)
            self.pub_markers = self.create_publisher(MarkerArray, "robot_markers", latest)
            self.pub_path = self.create_publisher(NavPath, "path", latest)
            self.trace = PathTrace(limit=self.settings.path_length)
            self._shown = {"markers": -math.inf, "path": -math.inf}
            self._last_sample = -1
            self._steps_per_sample = self.physics.steps_per(SAMPLE_PERIOD, "the sample period")
        latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.pub_description = self.create_publisher(String, "robot_description", latched)
        self.pub_description.publish(String(data=to_urdf(self.body)))
        self.get_logger().info(
            f"robot {self.body.name!r} ({path}): {len(self.body.modules)} modules, joints "
            f"{', '.join(self.names) or 'none'}; physics {self.physics.physics_rate:g} Hz, "
            f"real_time_factor {self.settings.real_time_factor:g}, lockstep {self.lockstep}")
        self.thread = threading.Thread(target=self._loop, name="sim", daemon=True)
        self.thread.start()

    # -- live simulation ----------------------------------------------------------------
    def _warn_once(self, key: str, text: str) -> None:
        if key not in self._warned:
            self._warned.add(key)
            self.get_logger().warning(text)

    def on_command(self, msg: JointState) -> None:
        """Take the joint targets that are named and finite; ignore (and report) the rest."""
        if len(msg.position) != len(msg.name):
            self._warn_once("len", f"joint_commands with {len(msg.name)} names but "
                                   f"{len(msg.position)} positions ignored")
            return
        with self._cmd_lock:
            for name, q in zip(msg.name, msg.position):
                i = self.index.get(name)
                if i is None:
                    self._warn_once("name:" + name,
                                    f"joint_commands names unknown joint {name!r} (robot has "
                                    f"{', '.join(self.names)})")
                elif not math.isfinite(q):
                    self._warn_once("nan:" + name, f"joint_commands: non-finite position for "
                                                   f"{name} ignored")
                else:
                    self.targets[i] = q
            self._cmd_stamp = stamp_seconds(msg.header.stamp)
        self._cmd_event.set()

    def _publish_state(self) -> None:
        w = self.world
        t = stamp(w.time)
        self.pub_clock.publish(clock_msg(t))
        self.pub_joints.publish(joint_state_msg(w, t))
        od = odom_msg(w, t)
        self.pub_odom.publish(od)
        if self.markers:
            p = od.pose.pose.position
            self._publish_view(t, p.x, p.y, p.z)

    def _publish_view(self, t, x: float, y: float, z: float) -> None:
        """robot_markers and path, throttled in wall-clock time (see __init__)."""
        w, now = self.world, time.monotonic()
        if w.steps % self._steps_per_sample == 0 and self._last_sample != w.steps:
            self._last_sample = w.steps
            self.trace.add(t, x, y, w.pose2d()[2], z)
        if now - self._shown["markers"] >= self._marker_period:
            self._shown["markers"] = now
            self.pub_markers.publish(robot_markers(w.boxes(), t))
        if now - self._shown["path"] >= 0.2 and len(self.trace):
            self._shown["path"] = now
            self.pub_path.publish(self.trace.msg)

    def _wait_for_command(self, tick_time: float) -> bool:
        """Lockstep: block until the command stamped with this tick arrives; republish the
        state now and then so a controller that joins late gets it."""
        waited = 0.0
        while not self._stop.is_set():
            with self._cmd_lock:
                if self._cmd_stamp is not None and abs(self._cmd_stamp - tick_time) < 1e-6:
                    return True
            self._cmd_event.wait(0.25)
            self._cmd_event.clear()
            waited += 0.25
            if waited >= 1.0:
                waited = 0.0
                self.get_logger().info(f"lockstep: waiting for joint_commands stamped "
                                       f"t = {tick_time:.3f} s", throttle_duration_sec=10.0)
                self._publish_state()
        return False

    def _loop(self) -> None:
        w, pace = self.world, self.settings.real_time_factor
        wall0, sim0 = time.monotonic(), w.time
        try:
            while not self._stop.is_set() and rclpy.ok():
                self._publish_state()
                if (self.lockstep and w.steps % self.steps_per_control == 0
                        and not self._wait_for_command(w.time)):
                    return
                with self._cmd_lock:
                    w.set_joint_targets(self.targets)
                w.step(self.steps_per_publish)
                problem = w.health()
                if problem:
                    self.get_logger().error(f"{problem} at t = {w.time:.2f} s: resetting the "
                                            f"robot to its start pose")
                    w.reset()
                    wall0, sim0 = time.monotonic(), w.time
                    if self.markers:
                        self.trace.clear()
                        self._last_sample = -1
                if pace > 0:
                    ahead = (w.time - sim0) / pace - (time.monotonic() - wall0)
                    if ahead > 0:
                        self._stop.wait(ahead)
        except Exception as exc:  # noqa: BLE001 - report, do not die silently in a thread
            if rclpy.ok():
                self.get_logger().error(f"simulation loop stopped: {exc!r}")

    # -- worker status ------------------------------------------------------------------
    def _status_loop(self) -> None:
        """Publish worker_status every status_period until shutdown: the steps simulated so far
        grow while a request is served, so a watcher sees progress, not only liveness."""
        name = self.get_fully_qualified_name()
        while True:
            rid, done, total = self._serving
            msg = WorkerStatus(node=name, busy=total > 0, request_id=rid,
                               trials_done=done, trials_total=total,
                               steps=self.runner.steps_done,
                               physics_rate=float(self.physics.physics_rate))
            msg.stamp = stamp(time.time())
            try:
                self.pub_status.publish(msg)
            except Exception:  # noqa: BLE001 - the node is shutting down
                return
            if self._stop.wait(self.settings.status_period):
                return

    # -- fast trials --------------------------------------------------------------------
    def on_run_trials(self, request: RunTrials.Request,
                      response: RunTrials.Response) -> RunTrials.Response:
        """Run every brain toward every target. A malformed request is refused with the
        reason (ok = false); anything else that goes wrong is refused too, naming the error,
        so no request can stop this node serving the next."""
        req = request.request
        try:
            body, brains = checked_request(req.body.modules, req.body.name, req.brains,
                                           [(t.x, t.y) for t in req.targets], req.duration,
                                           self.limits)
        except LimitError as exc:
            return self._refuse(response, req.id, str(exc), RunTrials.Response.REFUSED_LIMIT)
        except (RobotFileError, ValueError) as exc:
            return self._refuse(response, req.id, str(exc), RunTrials.Response.REFUSED_INVALID)
        worker = self.get_fully_qualified_name()
        results = []
        total = len(brains) * len(req.targets)
        try:
            with self._trial_lock:
                self._serving = (req.id[:200], 0, total)
                for k, brain in enumerate(brains):
                    for target in req.targets:
                        out = self.runner.run(body, brain, (target.x, target.y), req.duration)
                        r = TrialResult(target=target, **result_fields(out, req.id, k, worker))
                        r.path = [PathSample(**s) for s in path_samples(out.path)]
                        results.append(r)
                        self._serving = (req.id[:200], len(results), total)
        except Exception as exc:  # noqa: BLE001 - a request must never take the worker down
            self.runner.close()   # a fresh world for the next request
            return self._refuse(response, req.id, f"internal error: {type(exc).__name__}: "
                                                  f"{exc}", RunTrials.Response.REFUSED_FAILED)
        finally:
            self._serving = ("", 0, 0)
        response.ok, response.results = True, results
        return response

    def _refuse(self, response: RunTrials.Response, request_id: str, reason: str,
                refusal: int) -> RunTrials.Response:
        response.ok, response.refusal = False, refusal
        response.error = f"request {request_id[:80]!r} refused: {reason}"[:2000]
        self.get_logger().warning(response.error)
        return response

    def shutdown(self) -> None:
        self._stop.set()
        if self.thread is not None:
            self.thread.join(timeout=2.0)
        self.status_thread.join(timeout=2.0)
        self.runner.close()


def _spin(node: Node) -> None:
    # One executor thread for the service and the command subscription; the live simulation
    # runs in its own thread. (This rclpy's MultiThreadedExecutor adds 50-200 ms latency
    # spikes to lockstep ticks; single-threaded, a tick takes ~5 ms.) A trial batch therefore
    # pauses the intake of joint_commands of a live simulation until it is done.
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    executor.spin()


def main(args: list[str] | None = None) -> None:
    run_node("sim_node", SimNode, args, refused=(RobotFileError, FileNotFoundError),
             spin=_spin)


if __name__ == "__main__":
    main()
