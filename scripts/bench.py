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
from tol_controller.controller import ControllerSettings
from tol_controller.cpg import CpgNetwork
from tol_controller.steering import LEFT, RIGHT
from tol_evolution.genome.decode import DEFAULT_GAIT_SCALE, GaitScale
from tol_evolution.run.fitness import TARGET_DIRECTIONS_RAD, mean_fitness, score_path, target_point
from tol_sim.trial import TrialRunner
from tol_sim.world import PhysicsSettings, World

ROBOTS = ("spider", "snake", "gecko", "lizard")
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


# The model before issue 7, for comparison: CPG weights in [-1, 1], the robot facing world +x,
# and PyBullet's position motor at gain 0.3 per step (72 1/s at 240 Hz, velocity-capped),
# emulated here by a servo model that reaches its command at once (servo_gain 1000 1/s)
# tracked at 72 1/s.
OLD = {"scale": GaitScale.of("unit"), "physics": {"servo_gain": 1000.0, "servo_tracking": 72.0,
                                                  "start_heading": 0.0}}
NEW = {"scale": GaitScale.of(DEFAULT_GAIT_SCALE), "physics": {}}


def random_brains(body, scale: GaitScale, count: int, seed: int = 7) -> list[Brain]:
    rng = np.random.default_rng([seed, sum(map(ord, body.name))])
    return [Brain.from_weights(body, rng.uniform(scale.low, scale.high, Brain.size_for(body)))
            for _ in range(count)]


def task(runner: TrialRunner, body, brain) -> dict:
    """The paper's assessment: one 50 s trial toward each of the three targets."""
    scores, disp, length = [], [], []
    for d in TARGET_DIRECTIONS_RAD:
        out = runner.run(body, brain, target_point(d), DURATION)
        s = score_path(out.path[:, 1:3], d) if out.ok else None
        scores.append(s)
        if s is not None:
            disp.append(s.gamma)
            length.append(s.path_length)
    ok = [s for s in scores if s is not None]
    return {"beta": [s.beta if s else float("nan") for s in scores],
            "fitness": mean_fitness(scores) if len(ok) == len(scores) else 0.0,
            "disp": float(np.mean(disp)) if disp else float("nan"),
            "length": float(np.mean(length)) if length else float("nan")}


def turn_rate(body, brain, physics: PhysicsSettings, side: int) -> float:
    """Mean heading rate (deg/s, + = counter-clockwise = left) over 50 s with the joints of one
    side held at 0 (the steering policy's full slow-down, g = 0) and the rest on the CPG."""
    control = ControllerSettings()
    cpg = CpgNetwork(brain.internal, brain.pairs, brain.coupling, control.dt, control.integrator)
    mask = np.where(np.asarray(body.sides) == side, 0.0, 1.0)
    world = World(body, physics)
    per_tick = physics.steps_per(control.dt, "the control period")
    headings = [world.pose2d()[2]]
    for _ in range(int(DURATION * control.control_rate)):
        world.set_joint_targets(cpg.output() * mask)
        cpg.step()
        world.step(per_tick)
        headings.append(world.pose2d()[2])
    world.close()
    return math.degrees(float(np.unwrap(headings)[-1] - headings[0])) / DURATION


def gaits(args) -> None:
    """Old model vs new: how far and how fast robots walk, and how fast they can turn."""
    print(f"gaits: {args.brains} random brains (uniform in the gait scale's box) and the shipped "
          f"brain per robot; 50 s toward each of the paper's three targets; disp = |end - start| "
          f"(m), L = path length (m), speed = disp / 50 s (cm/s); medians [max]; turn = heading "
          f"rate (deg/s) with the left / right joints held at 0")
    for name in args.robots:
        path = resolve_robot_file(name)
        body, shipped = load_body(path), load_brain(brain_file_for(path))
        sides = np.asarray(body.sides)
        print(f"{name} ({len(body.modules)} modules, {len(body.joints)} hinges: "
              f"{int(np.sum(sides == LEFT))} left, {int(np.sum(sides == RIGHT))} right)")
        for label, model in (("old", OLD), ("new", NEW)):
            physics = PhysicsSettings(physics_rate=args.physics_rate, **model["physics"])
            runner = TrialRunner(physics)
            rows = [task(runner, body, b) for b in random_brains(body, model["scale"],
                                                                  args.brains)]
            disp = np.array([r["disp"] for r in rows])
            length = np.array([r["length"] for r in rows])
            fit = np.array([r["fitness"] for r in rows])
            left = [turn_rate(body, b, physics, LEFT) for b in
                    random_brains(body, model["scale"], args.brains)[:5]]
            cm_s = 100 / DURATION
            print(f"  {label} random : disp {np.nanmedian(disp):.3f} [{np.nanmax(disp):.3f}]  "
                  f"L {np.nanmedian(length):.3f} [{np.nanmax(length):.3f}]  speed "
                  f"{cm_s * np.nanmedian(disp):.2f} [{cm_s * np.nanmax(disp):.2f}] cm/s  "
                  f"fitness {np.median(fit):.4f} [{fit.max():.4f}]  |turn, left held| "
                  f"median of 5 {np.median(np.abs(left)):.2f} deg/s")
            if label == "new":
                r = task(runner, body, shipped)
                turns = [turn_rate(body, shipped, physics, side) for side in (LEFT, RIGHT)]
                betas = " ".join(f"{b:+.3f}" for b in r["beta"])
                print(f"  {label} shipped: disp {r['disp']:.3f}  L {r['length']:.3f}  speed "
                      f"{100 * r['disp'] / DURATION:.2f} cm/s  beta per target [{betas}] m "
                      f"(mean {np.mean(r['beta']):+.3f})  fitness {r['fitness']:.4f}  turn "
                      f"{turns[0]:+.2f} / {turns[1]:+.2f} deg/s")
            runner.close()


def rates(args) -> None:
    """Does the gait survive a finer physics step? The same brains at several rates."""
    ref = max(args.rates)
    print(f"physics-rate check: {args.brains} random brains (gait scale {DEFAULT_GAIT_SCALE}) + "
          f"the shipped brain per robot, 50 s toward each of the three targets; medians over "
          f"brains (IQR = brain-to-brain spread at {ref:g} Hz); rank correlation of the fitness "
          f"vs {ref:g} Hz")
    for name in args.robots:
        path = resolve_robot_file(name)
        body = load_body(path)
        brains = random_brains(body, NEW["scale"], args.brains)
        brains.append(load_brain(brain_file_for(path)))
        table = {}
        for rate in args.rates:
            runner = TrialRunner(PhysicsSettings(physics_rate=rate))
            t0 = time.perf_counter()
            rows = [task(runner, body, b) for b in brains]
            wall = (time.perf_counter() - t0) / (3 * len(brains))
            runner.close()
            table[rate] = {k: np.array([r[k] for r in rows]) for k in ("disp", "length",
                                                                      "fitness")}
            table[rate]["wall"] = wall
        fine = table[ref]
        iqr = {k: np.subtract(*np.nanpercentile(fine[k], [75, 25])) for k in ("disp", "length")}
        print(f"  {name}: brain-to-brain IQR at {ref:g} Hz: disp {iqr['disp']:.3f} m, L "
              f"{iqr['length']:.3f} m")
        for rate in args.rates:
            t = table[rate]
            rho = spearmanr(t["fitness"], fine["fitness"])[0] if rate != ref else 1.0
            d_disp = np.nanmedian(np.abs(t["disp"] - fine["disp"]))
            d_len = np.nanmedian(np.abs(t["length"] - fine["length"]))
            print(f"    {rate:5g} Hz: {t['wall']:6.3f} s/trial  disp {np.nanmedian(t['disp']):.3f}"
                  f"  L {np.nanmedian(t['length']):.3f}  median |diff| vs {ref:g} Hz: disp "
                  f"{d_disp:.3f}, L {d_len:.3f}  fitness rank corr. {rho:.2f}  shipped fitness "
                  f"{t['fitness'][-1]:.4f}")


def orchestration(args) -> None:
    """Trials per second of a whole (short) experiment: in-process vs 1 and 2 ROS workers."""
    import json
    import tempfile

    overrides = {"evolution": {"generations": args.generations}}
    from tol_evolution.run.config import load_config

    cfg = load_config(args.preset, overrides)
    cfg_file = Path(tempfile.mkdtemp()) / "bench.yaml"
    import yaml

    from tol_evolution.run.config import config_to_dict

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
    ap.add_argument("--brains", type=int, default=20)
    ap.add_argument("--gaits", action="store_true",
                    help="old model vs new: displacement, path length, speed, turn rates")
    ap.add_argument("--orchestration", action="store_true",
                    help="trials/s of a short experiment: in-process, 1 and 2 ROS workers")
    ap.add_argument("--preset", default="quick")
    ap.add_argument("--mode", default="evolution_learning")
    ap.add_argument("--generations", type=int, default=1)
    args = ap.parse_args()
    if args.orchestration:
        orchestration(args)
    elif args.gaits:
        gaits(args)
    elif args.rates:
        rates(args)
    else:
        speed(args)


if __name__ == "__main__":
    main()
