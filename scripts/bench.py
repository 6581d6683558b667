"""Benchmark body of scripts/bench (run that, it sets up the environment)."""

from __future__ import annotations

import argparse
import math
import os
import signal
import statistics
import subprocess
import time
from pathlib import Path

import numpy as np
from scipy.stats import spearmanr

from tol_controller.body import brain_file_for, load_body, resolve_robot_file
from tol_controller.brain import Brain, load_brain
from tol_evolution.fitness import score_path, target_point
from tol_sim.trial import TrialRunner
from tol_sim.world import PhysicsSettings, World

ROBOTS = ("spider", "snake", "gecko")
DURATION = 50.0


def median_time(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def bare_stepping(body, physics: PhysicsSettings) -> float:
    world = World(body, physics)
    steps = int(DURATION * physics.physics_rate)
    per_tick = physics.steps_per(0.125, "control period")

    def run() -> None:
        world.reset()
        for k in range(0, steps, per_tick):
            world.set_joint_targets(np.full(len(body.joints), 0.5 * math.sin(k / 40)))
            world.step(per_tick)

    return run


def service_client(domain_env: dict, physics: PhysicsSettings):
    """Start a trial worker in another process and return (call, stop)."""
    import rclpy
    from geometry_msgs.msg import Point
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from tol_msgs.srv import RunTrials

    from tol_controller.messages import body_to_msg, brain_to_msg

    ros2 = Path(__file__).resolve().parent / "bin" / "ros2"
    proc = subprocess.Popen([str(ros2), "run", "tol_sim", "sim_node", "--ros-args", "-r",
                             "__ns:=/bench", "-p", "live:=false",
                             "-p", f"physics_rate:={physics.physics_rate}",
                             "-p", f"solver_iterations:={physics.solver_iterations}"],
                            env=domain_env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    ctx = Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node("bench_client", context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    cli = node.create_client(RunTrials, "/bench/run_trials")
    deadline = time.monotonic() + 60
    while not cli.service_is_ready():
        if time.monotonic() > deadline:
            raise RuntimeError("the benchmark sim_node did not come up")
        ex.spin_once(timeout_sec=0.1)

    def call(body, brain, targets) -> tuple[float, float]:
        req = RunTrials.Request()
        req.request.body = body_to_msg(body)
        req.request.brains = [brain_to_msg(brain)]
        req.request.targets = [Point(x=x, y=y) for x, y in targets]
        req.request.duration = DURATION
        t0 = time.perf_counter()
        fut = cli.call_async(req)
        while not fut.done():
            ex.spin_once(timeout_sec=0.01)
        rtt = time.perf_counter() - t0
        resp = fut.result()
        assert resp.ok, resp.error
        return rtt, sum(r.wall_time for r in resp.results)

    def stop() -> None:
        ex.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=ctx)
        os.killpg(proc.pid, signal.SIGINT)
        proc.wait(timeout=10)

    return call, stop


def speed(args) -> None:
    physics = PhysicsSettings(physics_rate=args.physics_rate,
                              solver_iterations=args.solver_iterations)
    print(f"50 s trials, physics {physics.physics_rate:g} Hz, {physics.solver_iterations} solver "
          f"iterations, control 8 Hz; median of {args.repeats} (wall s, real-time factor)")
    print(f"{'robot':8} {'modules':>7} {'hinges':>6} | {'bare step':>14} | {'in-process':>14} | "
          f"{'service':>14} | {'svc overhead':>12}")
    call, stop = service_client(dict(os.environ), physics)
    try:
        for name in args.robots:
            path = resolve_robot_file(name)
            body, brain = load_body(path), load_brain(brain_file_for(path))
            bare = median_time(bare_stepping(body, physics), args.repeats)
            runner = TrialRunner(physics)
            target = target_point(0.0)
            inproc = median_time(
                lambda r=runner, b=body, w=brain, t=target: r.run(b, w, t, DURATION),
                args.repeats)
            runner.close()
            call(body, brain, [target])  # warm-up: first request builds the world
            rtts, servers = zip(*(call(body, brain, [target]) for _ in range(args.repeats)))
            rtt = statistics.median(rtts)
            overhead = statistics.median(r - s for r, s in zip(rtts, servers))
            cells = [f"{v:6.3f} ({DURATION / v:4.0f}x)" for v in (bare, inproc, rtt)]
            print(f"{name:8} {len(body.modules):7d} {len(body.joints):6d} | "
                  f"{' | '.join(cells)} | {overhead * 1000:6.1f} ms {overhead / rtt:5.1%}")
    finally:
        stop()
    print("service overhead = round trip minus the trial time the worker measured itself "
          "(serialisation, DDS, executor)")


def rates(args) -> None:
    """Does the gait survive a finer physics step? Same random brains at several rates."""
    print(f"physics-rate check: {args.brains} random brains per robot, 50 s toward 0 deg; "
          f"beta = progress (m), |disp| = displacement (m), L = path length (m)")
    for name in args.robots:
        body = load_body(resolve_robot_file(name))
        rng = np.random.default_rng(7)
        brains = [Brain.from_weights(body, rng.uniform(-1, 1, Brain.size_for(body)))
                  for _ in range(args.brains)]
        table = {}
        for rate in args.rates:
            runner = TrialRunner(PhysicsSettings(physics_rate=rate))
            t0 = time.perf_counter()
            scores = [score_path(runner.run(body, b, target_point(0.0), DURATION).path[:, 1:3],
                                 0.0) for b in brains]
            wall = (time.perf_counter() - t0) / len(brains)
            table[rate] = (np.array([s.beta for s in scores]),
                           np.array([s.path_length for s in scores]), wall,
                           np.array([s.gamma for s in scores]))
        ref = max(args.rates)
        for rate in args.rates:
            beta, length, wall, gamma = table[rate]
            rho_b = spearmanr(beta, table[ref][0])[0] if rate != ref else 1.0
            rho_l = spearmanr(length, table[ref][1])[0] if rate != ref else 1.0
            print(f"  {name:7} {rate:5g} Hz: {wall:6.3f} s/trial  mean beta {beta.mean():+.3f}  "
                  f"mean |disp| {gamma.mean():.3f}  mean L {length.mean():.3f}  rank corr. vs "
                  f"{ref:g} Hz: beta {rho_b:.2f}, L {rho_l:.2f}")


def orchestration(args) -> None:
    """Trials per second of a whole (short) experiment: in-process vs 1 and 2 ROS workers."""
    import json
    import tempfile

    overrides = {"evolution": {"generations": args.generations}}
    from tol_evolution.config import load_config

    cfg = load_config(args.preset, overrides)
    cfg_file = Path(tempfile.mkdtemp()) / "bench.yaml"
    import yaml

    from tol_evolution.config import config_to_dict

    cfg_file.write_text(yaml.safe_dump(config_to_dict(cfg)))
    print(f"orchestration: preset {args.preset} with {args.generations} offspring generations, "
          f"mode {args.mode}, seed 1 ({cfg.trials_per_run(args.mode)} trials at most)")
    ros2 = Path(__file__).resolve().parent / "bin" / "ros2"
    rows = {}
    for label, extra in (("in-process", ["--in-process"]), ("1 worker", ["--workers", "1"]),
                         ("2 workers", ["--workers", "2"])):
        out = Path(tempfile.mkdtemp()) / "run"
        t0 = time.perf_counter()
        proc = subprocess.run([str(ros2), "run", "tol_evolution", "experiment", "--preset",
                               str(cfg_file), "--mode", args.mode, "--seed", "1", "--out",
                               str(out), *extra], capture_output=True, text=True)
        wall = time.perf_counter() - t0
        if proc.returncode:
            raise SystemExit(proc.stderr[-2000:])
        summary = json.loads(proc.stdout.strip().splitlines()[-1])
        rows[label] = (wall, summary["trials"], summary["wall_time"])
    base_rate = rows["in-process"][1] / rows["in-process"][2]
    for label, (wall, trials, run_wall) in rows.items():
        rate = trials / run_wall
        print(f"  {label:10}: {trials} trials in {run_wall:6.1f} s ({rate:5.1f} trials/s, "
              f"{rate / base_rate:4.2f}x in-process; {wall:5.1f} s with start-up)")
    one = rows["1 worker"][2]
    inproc = rows["in-process"][2]
    print(f"  orchestration overhead, 1 worker vs in-process: {(one - inproc) / inproc:+.1%}; "
          f"speed-up 2 workers vs 1: {one / rows['2 workers'][2]:.2f}x")


def main() -> None:
    ap = argparse.ArgumentParser(description="Trial speed and physics-rate benchmarks")
    ap.add_argument("--robots", nargs="+", default=list(ROBOTS))
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--physics-rate", type=float, default=PhysicsSettings.physics_rate)
    ap.add_argument("--solver-iterations", type=int, default=PhysicsSettings.solver_iterations)
    ap.add_argument("--rates", type=float, nargs="+", help="run the physics-rate check instead")
    ap.add_argument("--brains", type=int, default=12)
    ap.add_argument("--orchestration", action="store_true",
                    help="trials/s of a short experiment: in-process, 1 and 2 ROS workers")
    ap.add_argument("--preset", default="quick")
    ap.add_argument("--mode", default="evolution_learning")
    ap.add_argument("--generations", type=int, default=1)
    args = ap.parse_args()
    if args.orchestration:
        orchestration(args)
    elif args.rates:
        rates(args)
    else:
        speed(args)


if __name__ == "__main__":
    main()
