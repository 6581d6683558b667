"""speed: the wall time and real-time factor of a 50 s trial per example robot, three ways.

Per robot, the median of ``--repeats``: bare PyBullet stepping of the robot (joint targets a
sine, no controller), the fast trial in-process (TrialRunner), and the fast trial through a
sim_node's run_trials service called from this process (the node runs in another one). The
service overhead is the round trip minus the trial time the worker measured itself
(serialisation, DDS, executor). This is what ``./scripts/bench`` runs when given no name.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import time

from benchmarks.common import (
    ROS2,
    TRIAL_SECONDS,
    add_physics_options,
    add_robots_option,
    example_robot,
    median_time,
    option,
    physics_from,
)
from tol_controller.body import Body
from tol_controller.brain import Brain
from tol_controller.processes import stop_group
from tol_evolution.run.fitness import target_point
from tol_sim.machine_speed import bare_stepping
from tol_sim.trial import TrialRunner
from tol_sim.world import PhysicsSettings

NAME = "speed"
DURATION = "~1 min"
MEASURES = ("50 s trial per example robot: bare PyBullet stepping, in-process, through the "
            "run_trials service (wall s, real-time factor, service overhead)")


class TrialService:
    """A sim_node (namespace /bench) started in another process, and a client of its
    run_trials service in this one. ``call`` returns (round trip s, the worker's own trial
    time s); ``close`` stops both."""

    def __init__(self, physics: PhysicsSettings, env: dict[str, str]) -> None:
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from tol_msgs.srv import RunTrials

        self._proc = subprocess.Popen(
            [str(ROS2), "run", "tol_sim", "sim_node", "--ros-args", "-r", "__ns:=/bench",
             "-p", "live:=false", "-p", f"physics_rate:={physics.physics_rate}",
             "-p", f"solver_iterations:={physics.solver_iterations}"],
            env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
            start_new_session=True)
        self._ctx = Context()
        rclpy.init(context=self._ctx)
        self._node = rclpy.create_node("bench_client", context=self._ctx)
        self._ex = SingleThreadedExecutor(context=self._ctx)
        self._ex.add_node(self._node)
        self._cli = self._node.create_client(RunTrials, "/bench/run_trials")
        deadline = time.monotonic() + 60
        while not self._cli.service_is_ready():
            if time.monotonic() > deadline:
                raise RuntimeError("the benchmark sim_node did not come up")
            self._ex.spin_once(timeout_sec=0.1)

    def call(self, body: Body, brain: Brain, targets) -> tuple[float, float]:
        from geometry_msgs.msg import Point
        from tol_msgs.srv import RunTrials

        from tol_controller.messages import body_to_msg, brain_to_msg

        req = RunTrials.Request()
        req.request.body = body_to_msg(body)
        req.request.brains = [brain_to_msg(brain)]
        req.request.targets = [Point(x=x, y=y) for x, y in targets]
        req.request.duration = TRIAL_SECONDS
        t0 = time.perf_counter()
        fut = self._cli.call_async(req)
        while not fut.done():
            self._ex.spin_once(timeout_sec=0.01)
        rtt = time.perf_counter() - t0
        resp = fut.result()
        if not resp.ok:
            raise RuntimeError(f"run_trials failed: {resp.error}")
        return rtt, sum(r.wall_time for r in resp.results)

    def close(self) -> None:
        import rclpy

        self._ex.shutdown()
        self._node.destroy_node()
        rclpy.shutdown(context=self._ctx)
        stop_group(self._proc, 10.0)


def robot_row(name: str, physics: PhysicsSettings, repeats: int, service: TrialService) -> str:
    """One robot's line: bare stepping, in-process and service times, the service overhead."""
    body, brain = example_robot(name)
    bare = median_time(bare_stepping(body, physics), repeats)
    runner = TrialRunner(physics)
    target = target_point(0.0)
    inproc = median_time(lambda: runner.run(body, brain, target, TRIAL_SECONDS), repeats)
    runner.close()
    service.call(body, brain, [target])  # warm-up: first request builds the world
    rtts, servers = zip(*(service.call(body, brain, [target]) for _ in range(repeats)))
    rtt = statistics.median(rtts)
    overhead = statistics.median(r - s for r, s in zip(rtts, servers))
    cells = [f"{v:6.3f} ({TRIAL_SECONDS / v:4.0f}x)" for v in (bare, inproc, rtt)]
    return (f"{name:8} {len(body.modules):7d} {len(body.joints):6d} | "
            f"{' | '.join(cells)} | {overhead * 1000:6.1f} ms {overhead / rtt:5.1%}")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_robots_option(parser)
    option(parser, "--repeats", 5, "timed trials per robot and way, median printed")
    add_physics_options(parser)


def run(args: argparse.Namespace) -> None:
    physics = physics_from(args)
    print(f"50 s trials, physics {physics.physics_rate:g} Hz, {physics.solver_iterations} solver "
          f"iterations, control 8 Hz; median of {args.repeats} (wall s, real-time factor)")
    print(f"{'robot':8} {'modules':>7} {'hinges':>6} | {'bare step':>14} | {'in-process':>14} | "
          f"{'service':>14} | {'svc overhead':>12}")
    service = TrialService(physics, dict(os.environ))
    try:
        for name in args.robots:
            print(robot_row(name, physics, args.repeats, service), flush=True)
    finally:
        service.close()
    print("service overhead = round trip minus the trial time the worker measured itself "
          "(serialisation, DDS, executor)")
