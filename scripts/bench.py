"""Benchmark body of scripts/bench (run that, it sets up the environment)."""

from __future__ import annotations

import argparse
import cProfile
import gc
import hashlib
import heapq
import itertools
import math
import os
import pstats
import signal
import statistics
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pybullet as pb
from scipy.stats import spearmanr

from tol_controller.body import brain_file_for, load_body, resolve_robot_file
from tol_controller.brain import Brain, load_brain
from tol_controller.controller import ControllerSettings
from tol_controller.cpg import CpgNetwork
from tol_controller.steering import LEFT, RIGHT
from tol_evolution.genome.decode import (
    DEFAULT_GAIT_SCALE,
    GaitScale,
    decode_body,
    initial_body_genome,
)
from tol_evolution.run.assessment import Batch, directions_and_targets, score_batch
from tol_evolution.run.fitness import (
    TARGET_DIRECTIONS_DEG,
    TARGET_DIRECTIONS_RAD,
    TARGET_DISTANCE,
    FitnessParams,
    mean_fitness,
    score_path,
    target_point,
)
from tol_evolution.run.scheduler import Backend, Finished
from tol_sim.outcome import SAMPLE_PERIOD, TrialOutcome
from tol_sim.trial import TrialRunner
from tol_sim.video import VideoRecorder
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


def hosts_bench(args) -> None:
    """Trials per second with 2 workers on this host against 1 worker on each of 2 network
    hosts (Linux network namespaces, as tests/integration/test_hosts.py builds them), the
    campaign's host apart; same run, same results."""
    import json
    import tempfile

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "integration"))
    from netns import Hosts, unavailable

    why = unavailable()
    if why:
        raise SystemExit(f"hosts: {why}")
    ros2 = Path(__file__).resolve().parent / "bin" / "ros2"
    preset = Path(__file__).resolve().parents[1] / "tests" / "data" / "hosts.yaml"
    cmd = [str(ros2), "run", "tol_evolution", "experiment", "--preset", args.hosts_preset or
           str(preset), "--mode", "evolution_learning", "--seed", "1"]
    domain = os.environ.get("ROS_DOMAIN_ID", "0")
    rows = {}
    for _ in range(args.repeats_hosts):
        out = Path(tempfile.mkdtemp()) / "run"
        proc = subprocess.run([*cmd, "--workers", "2", "--out", str(out)], capture_output=True,
                              text=True, env={**os.environ,
                                              "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"})
        if proc.returncode:
            raise SystemExit(proc.stderr[-2000:])
        s = json.loads(proc.stdout.strip().splitlines()[-1])
        rows.setdefault("one host, 2 workers", []).append(s["trials"] / s["wall_time"])
        with Hosts(3) as hosts:
            env = hosts.env(int(domain))
            for k in (0, 1):
                hosts.popen(k, [str(ros2), "run", "tol_sim", "worker_pool", "--workers", "1",
                                "--prefix", f"/bench_host_{k}"], env,
                            Path(tempfile.mkdtemp()) / "pool.log")
            time.sleep(3.0)
            out = Path(tempfile.mkdtemp()) / "run"
            log = Path(tempfile.mkdtemp()) / "run.log"
            run = hosts.popen(2, [*cmd, "--workers", "0", "--discover", "--out", str(out)], env,
                              log)
            if run.wait(timeout=900) != 0:
                raise SystemExit(log.read_text()[-2000:])
            s = json.loads(log.read_text().strip().splitlines()[-1])
            rows.setdefault("2 hosts x 1 worker", []).append(s["trials"] / s["wall_time"])
    print(f"hosts: {preset.name} (evolution_learning, seed 1), {args.repeats_hosts} repeats; "
          f"trials/s of the run (its own wall time, discovery and start-up apart)")
    for label, rates in rows.items():
        print(f"  {label:20}: {statistics.median(rates):5.2f} trials/s (median; "
              f"{', '.join(f'{r:.2f}' for r in rates)})")
    one, two = (statistics.median(r) for r in rows.values())
    print(f"  across hosts / one host: {two / one:.2f}")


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


# -- the Scheduler at scale: a fake backend of many workers -------------------------------------
# A 50 s trial at ~150x real time (an evolved 10-module body runs at ~106x, the example robots at
# 100-400x: see ./scripts/bench): the wall time a worker spends on one trial, before jitter.
FAKE_SPEEDUP = 150.0


def synthetic_paths(count: int, duration: float, seed: int = 3) -> list[np.ndarray]:
    """Paths of the right shape (rows t, x, y, heading every 0.2 s: 251 for 50 s): a robot
    starting at the origin facing +y, walking at 0-5 cm/s with a wandering heading. Read-only
    (they are shared by many outcomes)."""
    rng = np.random.default_rng(seed)
    n = int(round(duration / SAMPLE_PERIOD)) + 1
    t = np.arange(n) * SAMPLE_PERIOD
    paths = []
    for _ in range(count):
        heading = (math.pi / 2 + rng.uniform(-0.03, 0.03) * t
                   + np.cumsum(rng.normal(0.0, 0.05, n)))
        step = rng.uniform(0.0, 0.05) * SAMPLE_PERIOD
        x = np.concatenate([[0.0], np.cumsum(step * np.cos(heading[:-1]))])
        y = np.concatenate([[0.0], np.cumsum(step * np.sin(heading[:-1]))])
        path = np.column_stack([t, x, y, heading])
        path.setflags(write=False)
        paths.append(path)
    return paths


class FakeWorkers:
    """The Scheduler's Backend protocol over ``workers`` simulated workers: no physics, only
    time. Like RosWorkers, each worker holds up to ``depth`` requests and runs them one after
    the other; a trial takes ``trial_time`` x a log-normal jitter (mean 1) of wall time, and a
    request answers when its last trial is done, with synthetic outcomes (shared paths of the
    right shape). A timer heap, no threads: ``submit`` computes when the request will be done,
    ``poll`` sleeps until the next answer is due (or the timeout, as rclpy's spin_once does)
    and returns the due ones. A worker goes on with its next queued request whether or not the
    orchestrator has polled, so a worker idles only when the orchestrator left its queue empty.

    ``by_brain``: a trial's path is chosen by its brain's weights and target, not at random, so
    a run's results do not depend on timing (as with real workers) and the same run over two
    backends does the same trials.

    ``ros_answers``: each answer is also a serialised RunTrials response, deserialised and
    turned into outcomes with RosWorkers' outcomes_from in ``poll`` -- the part of RosWorkers'
    work that runs in the orchestrator's process and grows with the trials (counted as the
    orchestrator's, not the fake's). Counts: ``spans`` (start, end, trials) of every request
    answered, ``lag`` (s from an answer being due to ``poll`` handing it out), ``cpu`` (its own
    CPU time, to subtract from the orchestrator's)."""

    def __init__(self, workers: int, trial_time: float, jitter: float = 0.25, depth: int = 2,
                 seed: int = 0, ros_answers: bool = False, by_brain: bool = False) -> None:
        self.workers, self.depth = workers, depth
        self.trial_time, self.jitter = trial_time, jitter
        self.names = [f"/fake_{k}" for k in range(workers)]
        self._rng = np.random.default_rng(seed)
        self._load = [0] * workers
        # Workers by the requests they hold (0 .. depth - 1): submit takes the least loaded.
        self._by_load: list[dict[int, None]] = [dict.fromkeys(range(workers))]
        self._by_load += [{} for _ in range(depth - 1)]
        self._free = workers * depth
        self._busy_until = [0.0] * workers
        self._heap: list[tuple[float, int, int, int, Batch, np.ndarray, float]] = []
        self._seq = itertools.count()
        self._paths = {DURATION: synthetic_paths(64, DURATION)}
        self._answers: dict[tuple, list[bytes]] = {}
        self.ros_answers = ros_answers
        self.by_brain = by_brain
        self.spans: list[tuple[float, float, int]] = []
        self.lag = 0.0
        self.cpu = 0.0

    @property
    def trials(self) -> int:
        return sum(n for _, _, n in self.spans)

    def free(self) -> int:
        return self._free

    def submit(self, ticket: int, batch: Batch) -> None:
        c0 = time.thread_time()
        if self._free <= 0:
            raise RuntimeError("submit without a free slot")
        load = next(k for k in range(self.depth) if self._by_load[k])
        w = self._by_load[load].popitem()[0]
        self._load[w] = load + 1
        if load + 1 < self.depth:
            self._by_load[load + 1][w] = None
        self._free -= 1
        s = self.jitter
        times = self.trial_time * self._rng.lognormal(-s * s / 2, s, batch.size)
        start = max(time.monotonic(), self._busy_until[w])
        self._busy_until[w] = end = start + float(times.sum())
        heapq.heappush(self._heap, (end, next(self._seq), ticket, w, batch, times, start))
        self.cpu += time.thread_time() - c0

    def outcomes(self, batch: Batch, times: np.ndarray, worker: str) -> list[TrialOutcome]:
        paths = self._paths.get(batch.duration)
        if paths is None:
            paths = self._paths[batch.duration] = synthetic_paths(64, batch.duration)
        if self.by_brain:
            picks = [brain_pick(brain, t, len(paths)) for brain in batch.brains
                     for t in range(len(batch.targets))]
        else:
            picks = self._rng.integers(len(paths), size=batch.size)
        n_t = len(batch.targets)
        return [TrialOutcome(paths[picks[k]], batch.targets[k % n_t], sim_time=batch.duration,
                             wall_time=float(times[k]), extras={"worker": worker})
                for k in range(batch.size)]

    def poll(self, timeout: float) -> list[Finished]:
        if self._heap:
            wait = self._heap[0][0] - time.monotonic()
            if wait > 0 and timeout > 0:
                time.sleep(min(wait, timeout))
        elif timeout > 0:
            time.sleep(timeout)
        c0 = time.thread_time()
        done = self._due()
        self.cpu += time.thread_time() - c0
        if self.ros_answers:
            done = [(ticket, self._decode(batch), worker) for ticket, batch, worker in done]
        return done

    def _due(self) -> list:
        """Pop the requests that are done: (ticket, outcomes or, with ros_answers, the batch,
        worker)."""
        now = time.monotonic()
        done = []
        while self._heap and self._heap[0][0] <= now:
            end, _, ticket, w, batch, times, start = heapq.heappop(self._heap)
            load = self._load[w]
            if load < self.depth:
                del self._by_load[load][w]
            self._load[w] = load - 1
            self._by_load[load - 1][w] = None
            self._free += 1
            self.spans.append((start, end, batch.size))
            self.lag += now - end
            name = self.names[w]
            done.append((ticket, batch if self.ros_answers else
                         self.outcomes(batch, times, name), name))
        return done

    def _decode(self, batch: Batch) -> list[TrialOutcome]:
        """RosWorkers' part: a serialised answer deserialised and turned into outcomes."""
        from rclpy.serialization import deserialize_message
        from tol_msgs.srv import RunTrials

        from tol_evolution.ros.workers import outcomes_from

        key = (batch.duration, batch.size, tuple(batch.targets))
        answers = self._answers.get(key)
        if answers is None:
            answers = self._answers[key] = [
                ros_answer(self.outcomes(batch, np.zeros(batch.size), "/fake_0"))
                for _ in range(16)]
        data = answers[int(self._rng.integers(len(answers)))]
        return outcomes_from(batch, deserialize_message(data, RunTrials.Response))

    def busy_between(self, t0: float, t1: float) -> float:
        """Worker-seconds of trials between t0 and t1 (answered requests and those still out)."""
        spans = self.spans + [(start, end, 0) for end, *_, start in self._heap]
        return sum(max(0.0, min(end, t1) - max(start, t0)) for start, end, _ in spans)

    def done_by(self, fraction: float) -> float:
        """When ``fraction`` of the trials answered were done (monotonic time)."""
        total, count = self.trials, 0
        for _, end, n in sorted(self.spans, key=lambda s: s[1]):
            count += n
            if count >= fraction * total:
                return end
        return math.inf


def brain_pick(brain: Brain, target: int, count: int) -> int:
    """A path index in [0, count) that depends only on the brain's weights and the target."""
    digest = hashlib.blake2b(brain.internal.tobytes() + brain.coupling.tobytes()
                             + bytes([target]), digest_size=8).digest()
    return int.from_bytes(digest, "little") % count


def ros_answer(outcomes: list[TrialOutcome]) -> bytes:
    """A serialised RunTrials response (ok) carrying these outcomes, as a sim_node sends it."""
    from geometry_msgs.msg import Point
    from rclpy.serialization import serialize_message
    from tol_msgs.msg import PathSample, TrialResult
    from tol_msgs.srv import RunTrials

    return serialize_message(RunTrials.Response(ok=True, results=[
        TrialResult(id="robot-0/iter-0", brain_index=0, target=Point(x=o.target[0], y=o.target[1]),
                    path=[PathSample(t=r[0], x=r[1], y=r[2], heading=r[3]) for r in o.path],
                    sample_period=SAMPLE_PERIOD, path_length=o.path_length,
                    sim_time=o.sim_time, wall_time=o.wall_time, worker="/fake_0")
        for o in outcomes]))


def example_batch(duration: float, brains: int = 1) -> Batch:
    """A batch of the spider (its shipped brain ``brains`` times) toward the paper's targets."""
    path = resolve_robot_file("spider")
    body, brain = load_body(path), load_brain(brain_file_for(path))
    directions, targets = directions_and_targets(list(TARGET_DIRECTIONS_DEG), TARGET_DISTANCE)
    return Batch(0, 0, 0, body, [brain] * brains, targets, directions, duration)


def fake_alone(workers: int, trial_time: float, seconds: float, depth: int) -> str:
    """The fake backend driven by the thinnest loop (no scheduling, scoring or recording): what
    it sustains at ``workers`` and its own CPU per trial (must be far below the orchestrator's)."""
    backend = FakeWorkers(workers, trial_time, depth=depth)
    batch = example_batch(DURATION)
    tickets = itertools.count()
    cpu0, t0 = time.process_time(), time.monotonic()
    while time.monotonic() - t0 < seconds:
        while backend.free() > 0:
            backend.submit(next(tickets), batch)
        backend.poll(0.05)
    t1, cpu = time.monotonic(), time.process_time() - cpu0
    n = backend.trials
    return (f"fake backend alone, {workers} workers x {depth} requests of 3 trials, "
            f"{seconds:g} s: {n / (t1 - t0):.0f} trials/s, utilisation "
            f"{backend.busy_between(t0, t1) / (workers * (t1 - t0)):.1%}, its CPU "
            f"{1e6 * backend.cpu / n:.0f} us/trial (with the driving loop "
            f"{1e6 * cpu / n:.0f} us/trial)")


@dataclass
class SchedRow:
    label: str
    workers: int
    runs: int
    trials: int
    wall: float
    busy: float                     # worker-seconds of trials
    util90: float                   # utilisation until 90 % of the trials were done
    lag: float                      # mean s from an answer being due to the orchestrator
    cpu: float                      # orchestrator CPU s (the fake backend's own excluded)
    trial_time: float

    @property
    def ideal(self) -> float:
        return self.busy / self.workers

    def line(self) -> str:
        demand = self.workers / self.trial_time
        return (f"{self.label:12} {self.workers:7d} {self.runs:4d} {self.trials:7d} "
                f"{self.wall:7.1f} {self.ideal:7.1f} {self.ideal / self.wall:6.1%} "
                f"{self.util90:6.1%} {1000 * self.lag:6.1f} {1000 * self.cpu / self.trials:8.2f} "
                f"{self.cpu / self.wall:5.2f} {self.trials / self.wall:8.0f} {demand:8.0f}")


SCHED_HEADER = (f"{'config':12} {'workers':>7} {'runs':>4} {'trials':>7} {'wall s':>7} "
                f"{'ideal s':>7} {'util':>6} {'util90':>6} {'lag ms':>6} {'CPU ms/t':>8} "
                f"{'cores':>5} {'trials/s':>8} {'demand/s':>8}")


def sched_configs(args, workers: int) -> tuple[Any, Any]:
    """(one run's config, a campaign run's config) for ``workers``: both with 50 s trials and
    RevDEknn X = args.learn_population, g = args.learn_iterations. One run: a population of
    workers / 2 robots (X requests each: more than the workers' slots), workers / 4 offspring,
    one offspring generation. Campaign: quick-sized runs (12 + 6 robots)."""
    from tol_evolution.run.config import load_config

    common = {"trial": {"duration": DURATION}, "fitness": {"min_progress": 0.10},
              "learning": {"population": args.learn_population,
                           "iterations": args.learn_iterations}}
    one = load_config("quick", {**common, "evolution": {
        "population": max(4, workers // 2), "offspring": max(2, workers // 4),
        "generations": 1}})
    each = load_config("quick", {**common, "evolution": {
        "population": 12, "offspring": 6, "generations": 1}})
    return one, each


def campaign_reps(workers: int) -> int:
    """Seeds of both methods: a learning run asks for 120 requests at its start and 60 in its
    offspring generation (X = 10); a worker has 2 slots; so ~2-5x the slots."""
    return max(2, round(workers / 24))


def sched_measure(label: str, workers: int, runs: int, backend: FakeWorkers, go) -> SchedRow:
    gc.collect()
    cpu0, bcpu0, t0 = time.process_time(), backend.cpu, time.monotonic()
    go()
    t1 = time.monotonic()
    cpu = time.process_time() - cpu0 - (backend.cpu - bcpu0)
    t90 = backend.done_by(0.9)
    util90 = backend.busy_between(t0, t90) / (workers * (t90 - t0))
    return SchedRow(label, workers, runs, backend.trials, t1 - t0,
                    backend.busy_between(t0, t1), util90, backend.lag / len(backend.spans),
                    cpu, backend.trial_time)


def one_run(cfg, backend: Backend, out: Path) -> None:
    from tol_evolution.run.evolution import EvolutionRun

    EvolutionRun(cfg, "evolution_learning", 1, out, backend, log=lambda _: None).run()


def campaign_run(cfg, reps: int, backend: Backend, out: Path, campaign_cls=None) -> None:
    from tol_evolution.run.campaign import Campaign

    cls = campaign_cls or Campaign
    cls(cfg, ["evolution_learning", "evolution_only"], reps, out, backend,
        log=lambda _: None).run()


def recorder_bench(records: int, duration: float) -> tuple[list[str], dict[str, float]]:
    """The bag writer's and reader's raw throughput on /trials records with full paths; the
    scoring and record building of the same trials apart. (Lines, s per trial of each.)"""
    import tempfile

    from tol_evolution.bag.reader import read_run
    from tol_evolution.bag.recorder import BagWriter, encode_with_path
    from tol_evolution.bag.records import trial_record

    batch = example_batch(duration, brains=1)
    fake = FakeWorkers(1, 0.0)
    fitness = FitnessParams()
    answers = [fake.outcomes(batch, np.zeros(batch.size), "/fake_0")
               for _ in range(-(-records // batch.size))]
    records = len(answers) * batch.size
    t0 = time.perf_counter()
    scores = [s for outs in answers for s in score_batch(batch, outs, fitness)]
    t_score = time.perf_counter() - t0
    t0 = time.perf_counter()
    dicts = [trial_record(s) for s in scores]
    t_dict = time.perf_counter() - t0
    with tempfile.TemporaryDirectory() as tmp:
        bag = Path(tmp) / "bag"
        writer = BagWriter(bag)
        writer.write("/trials", dicts[0])      # schema, channel and encoder built once
        cdr = len(encode_with_path(writer._topic("/trials").encode, dicts[0]))
        t0 = time.perf_counter()
        for d in dicts[1:]:
            writer.write("/trials", d)
        writer.close()
        t_write = time.perf_counter() - t0
        size = (bag / "bag_0.mcap").stat().st_size
        t0 = time.perf_counter()
        run = read_run(bag)
        t_read = time.perf_counter() - t0
        if len(run.trials) != records:
            raise RuntimeError(f"{len(run.trials)} records read back of {records}")
    n = records
    parts = {"BagWriter.write": t_write / (n - 1), "trial_record": t_dict / n,
             "score_batch": t_score / n}
    return [
        f"recorder: {n} /trials records, {len(answers[0][0].path)}-sample paths "
        f"({cdr / 1000:.1f} KB CDR each, {size / n / 1000:.2f} KB in the bag with zstd chunks)",
        f"  score_batch  {1e3 * t_score / n:6.3f} ms/trial",
        f"  trial_record {1e3 * t_dict / n:6.3f} ms/trial (TrialScore -> dict)",
        f"  BagWriter    {1e3 * t_write / (n - 1):6.3f} ms/record: {(n - 1) / t_write:5.0f} "
        f"records/s, {size / t_write / 1e6:5.2f} MB/s to disk, "
        f"{cdr * (n - 1) / t_write / 1e6:5.2f} MB/s of CDR (encode, zstd, flush)",
        f"  read_run     {1e3 * t_read / n:6.3f} ms/record: {n / t_read:5.0f} records/s "
        f"(every CRC checked, decoded)"], parts


def ros_conversion(duration: float, reps: int = 200) -> tuple[str, float]:
    """What RosWorkers adds per trial in the orchestrator's process and the fake does not: the
    request built and serialised, the answer deserialised and turned into outcomes. (The
    line, s per trial of both.)"""
    from rclpy.serialization import deserialize_message, serialize_message
    from tol_msgs.srv import RunTrials

    from tol_evolution.ros.workers import batch_request, outcomes_from

    batch = example_batch(duration)
    fake = FakeWorkers(1, 0.0)
    data = ros_answer(fake.outcomes(batch, np.zeros(batch.size), "/fake_0"))
    t0 = time.perf_counter()
    for _ in range(reps):
        serialize_message(batch_request(batch))
    t_req = time.perf_counter() - t0
    t0 = time.perf_counter()
    for _ in range(reps):
        outcomes_from(batch, deserialize_message(data, RunTrials.Response))
    t_resp = time.perf_counter() - t0
    n = reps * batch.size
    return (f"ROS conversion in the orchestrator (RosWorkers): request built + serialised "
            f"{1e3 * t_req / n:.3f} ms/trial; answer ({len(data) / 1000:.1f} KB for "
            f"{batch.size} trials) deserialised + outcomes_from {1e3 * t_resp / n:.3f} "
            f"ms/trial"), (t_req + t_resp) / n


# Where the orchestrator's CPU goes: cumulative time of these (file, function) entry points,
# which do not call one another; the rest is the Scheduler, the SharedBackend, the task
# generators (Brain objects) and threads.
COMPONENTS: tuple[tuple[str, tuple[tuple[str, str], ...]], ...] = (
    ("BagWriter.write (CDR encode, MCAP, zstd, flush)", (("bag/recorder.py", "write"),)),
    ("trial_record (TrialScore -> dict, path rows)", (("bag/records.py", "trial_record"),)),
    ("answers deserialised + outcomes_from (ROS)", (("scripts/bench.py", "_decode"),)),
    ("EA + genome decoding + NEAT", (("optim/ea.py", "ask"), ("optim/ea.py", "tell"),
                                     ("run/evolution.py", "_phenotype"))),
    ("RevDEknn ask/tell (kNN)", (("optim/revde.py", "ask"), ("optim/revde.py", "tell"))),
    ("individual records + descriptors", (("bag/records.py", "individual_record"),
                                          ("run/descriptors.py", "describe"))),
    ("score_batch (equation 8)", (("run/assessment.py", "score_batch"),)),
    ("fake backend (submit, due answers)", (("scripts/bench.py", "submit"),
                                            ("scripts/bench.py", "_due"))),
)


def profile_report(stats: pstats.Stats, trials: int, top: int) -> list[str]:
    """The orchestrator's CPU by component (COMPONENTS), then the top functions by own time."""
    total = stats.total_tt
    cum: dict[str, float] = {}
    for (file, _, name), (_, _, _, ct, _) in stats.stats.items():
        for label, points in COMPONENTS:
            if any(file.endswith(f) and name == n for f, n in points):
                cum[label] = cum.get(label, 0.0) + ct
    lines = [f"  CPU under cProfile (thread CPU clocks, every thread): {total:.1f} s for "
             f"{trials} trials; by component:"]
    rest = total - sum(cum.values())
    for label, t in [*sorted(cum.items(), key=lambda kv: -kv[1]),
                     ("the rest: Scheduler, SharedBackend, tasks, threads", rest)]:
        lines.append(f"    {t / total:5.1%} {1e3 * t / trials:6.3f} ms/trial  {label}")
    lines.append(f"  top {top} functions by own CPU time:")
    rows = sorted(((tt, ct, calls, file, line, name) for (file, line, name),
                   (_, calls, tt, ct, _) in stats.stats.items()), reverse=True)
    for tt, ct, calls, file, line, name in rows[:top]:
        where = "/".join(Path(file).parts[-2:]) + f":{line}" if file != "~" else ""
        lines.append(f"    {tt / total:5.1%} own, {ct / total:5.1%} cum, {calls:8d} calls  "
                     f"{where}({name})")
    return lines


def profiled_campaign(cfg, reps: int, backend: FakeWorkers, out: Path) -> pstats.Stats:
    """The campaign with every run thread and the SharedBackend's pump under cProfile, timed
    by each thread's CPU clock (waits and the GIL cost nothing)."""
    from tol_evolution.run import campaign as campaign_mod

    profiles: list[cProfile.Profile] = []

    def profiled(fn):
        def run(*a, **kw):
            p = cProfile.Profile(time.thread_time)
            profiles.append(p)
            p.enable()
            try:
                return fn(*a, **kw)
            finally:
                p.disable()
        return run

    class Shared(campaign_mod.SharedBackend):
        _run_pump = profiled(campaign_mod.SharedBackend._run_pump)

    class Profiled(campaign_mod.Campaign):
        _thread = profiled(campaign_mod.Campaign._thread)

    original = campaign_mod.SharedBackend
    campaign_mod.SharedBackend = Shared
    try:
        campaign_run(cfg, reps, backend, out, Profiled)
    finally:
        campaign_mod.SharedBackend = original
    stats = pstats.Stats(profiles[0])
    for p in profiles[1:]:
        stats.add(p)
    return stats


def scheduler_bench(args) -> None:
    """Scheduler, scoring and recording at 64-256 workers over a fake backend (see FakeWorkers):
    one EvolutionRun, a Campaign over the SharedBackend (also with the answers decoded as
    RosWorkers does), the recorder alone; a profile of the largest campaign."""
    import shutil
    import tempfile

    trial_time = DURATION / args.speedup
    print(f"scheduler at scale: fake workers ({args.depth} requests each, 1 brain x 3 targets "
          f"per request), 50 s trials at {args.speedup:g}x = {trial_time:.3f} s (log-normal "
          f"jitter sigma {args.jitter:g}), 251-sample paths; RevDEknn X = "
          f"{args.learn_population}, g = {args.learn_iterations}; bags written to a temp dir")
    print("  " + fake_alone(max(args.workers), trial_time, 3.0, args.depth))
    line, ros_cost = ros_conversion(DURATION)
    print("  " + line)
    lines, parts = recorder_bench(args.records, DURATION)
    for line in lines:
        print("  " + line)
    reps = " / ".join(str(campaign_reps(w)) for w in args.workers)
    print(f"run = one EvolutionRun (evolution_learning, workers / 2 robots + workers / 4 "
          f"offspring); campaign = both methods x {reps} seeds (quick-sized runs: 12 + 6 "
          f"robots), every run at once over one SharedBackend; +ros = the same with every "
          f"answer deserialised and converted as RosWorkers does")
    print("ideal = worker-seconds of trials / workers; util = ideal / wall; util90 = the same "
          "until 90 % of the trials were done (no end tail); lag = answer due -> taken; CPU "
          "ms/t = orchestrator CPU per trial (fake backend excluded); cores = orchestrator "
          "CPU / wall; demand/s = workers / trial time")
    print(SCHED_HEADER, flush=True)
    tmp = Path(tempfile.mkdtemp(prefix="tol-bench-"))
    try:
        for w in args.workers:
            one, each = sched_configs(args, w)
            reps = campaign_reps(w)
            configs = [("run", 1, False), ("campaign", 2 * reps, False)]
            if not args.no_ros:
                configs.append(("campaign+ros", 2 * reps, True))
            for label, runs, ros in configs:
                backend = FakeWorkers(w, trial_time, args.jitter, args.depth, seed=w,
                                      ros_answers=ros)
                out = tmp / f"{label}-{w}"
                if label == "run":
                    go = lambda c=one, b=backend, o=out: one_run(c, b, o)  # noqa: E731
                else:
                    go = lambda c=each, r=reps, b=backend, o=out: campaign_run(c, r, b, o)  # noqa: E731
                row = sched_measure(label, w, runs, backend, go)
                print(row.line(), flush=True)
                shutil.rmtree(out, ignore_errors=True)
        if not args.no_ros:
            parts["ROS conversion"] = ros_cost
            alone, per_trial = sum(parts.values()), row.cpu / row.trials
            print(f"CPU per trial of campaign+ros at {w} workers, {1e3 * per_trial:.2f} ms: "
                  f"measured alone above " + " + ".join(
                      f"{k} {1e3 * v:.2f}" for k, v in parts.items())
                  + f" = {1e3 * alone:.2f} ms; the rest (EA, genomes, RevDEknn, Scheduler, "
                  f"SharedBackend, threads) {1e3 * (per_trial - alone):.2f} ms")
        if args.top > 0:
            w = max(args.workers)
            reps = 1
            _, each = sched_configs(args, w)
            backend = FakeWorkers(w, trial_time, args.jitter, args.depth, seed=w,
                                  ros_answers=not args.no_ros)
            print(f"profile: campaign{'' if args.no_ros else '+ros'} at {w} workers, both "
                  f"methods x {reps} seed, under cProfile (every run thread and the pump; "
                  f"cProfile's cost per call inflates code of many small calls, as the CDR "
                  f"encoder, ~10x: the shares are rough, the figures measured alone above are "
                  f"not)")
            stats = profiled_campaign(each, reps, backend, tmp / "profiled")
            for line in profile_report(stats, backend.trials, args.top):
                print(line)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def gain_trial_time(workers: int, floor: float, demand: float) -> float:
    """The fake trial time at ``workers``: ``floor`` s, or longer where the workers would ask
    the orchestrator for more than ``demand`` trials/s (its ~830 trials/s must not be the
    bottleneck measured)."""
    return max(floor, workers / demand)


def campaign_gain(args) -> None:
    """Issue 9's campaign target where a campaign matters: the main job (both methods x
    ``--repetitions`` seeds of ``--preset``) run one run after another (as the main job did
    before the campaign, each run over its own workers) and as one campaign, over W fake
    workers (see FakeWorkers; trials chosen by brain, so both do the same trials)."""
    import shutil
    import tempfile

    from tol_evolution.run.campaign import Campaign
    from tol_evolution.run.config import load_config
    from tol_evolution.run.evolution import EvolutionRun

    cfg = load_config(args.preset)
    modes = ["evolution_only", "evolution_learning"]
    seeds = list(range(1, args.repetitions + 1))
    print(f"campaign gain: {args.preset} preset, {' + '.join(modes)} x seeds "
          f"{seeds[0]}-{seeds[-1]}, {cfg.trial.duration:g} s trials; fake workers "
          f"({args.depth} requests each, log-normal jitter sigma {args.jitter:g}); a trial takes "
          f"max({args.gain_trial_time:g} s, W / {args.gain_demand:g}/s); no start-up cost per "
          f"run (the real sequential main job started each run's workers anew)")
    print("sequential = each run alone over its own W workers, one after another; campaign = "
          "all runs at once over one pool of W; util = worker-seconds of trials / (W x wall)")
    print(f"{'workers':>7} {'trial s':>7} {'trials':>7} {'seq s':>7} {'seq util':>8} "
          f"{'camp s':>7} {'camp util':>9} {'time saved':>10} {'same runs':>9}", flush=True)
    tmp = Path(tempfile.mkdtemp(prefix="tol-bench-gain-"))
    try:
        for w in args.workers:
            tt = gain_trial_time(w, args.gain_trial_time, args.gain_demand)
            seq_busy, seq_wall, seq_best = 0.0, 0.0, {}
            for mode in modes:
                for seed in seeds:
                    backend = FakeWorkers(w, tt, args.jitter, args.depth, seed=seed,
                                          by_brain=True)
                    out = tmp / f"seq-{w}-{mode}-{seed}"
                    t0 = time.monotonic()
                    summary = EvolutionRun(cfg, mode, seed, out, backend,
                                           log=lambda _: None).run()
                    t1 = time.monotonic()
                    seq_wall += t1 - t0
                    seq_busy += backend.busy_between(t0, t1)
                    seq_best[f"{mode}-seed{seed}"] = (summary["trials"], summary["best_fitness"])
                    shutil.rmtree(out, ignore_errors=True)
            backend = FakeWorkers(w, tt, args.jitter, args.depth, seed=0, by_brain=True)
            out = tmp / f"campaign-{w}"
            t0 = time.monotonic()
            summary = Campaign(cfg, modes, len(seeds), out, backend, log=lambda _: None).run()
            t1 = time.monotonic()
            camp_best = {r["name"]: (r["trials"], r["best_fitness"]) for r in summary["runs"]}
            shutil.rmtree(out, ignore_errors=True)
            trials = sum(n for n, _ in seq_best.values())
            camp_wall = t1 - t0
            same = "yes" if camp_best == seq_best else "NO"
            print(f"{w:7d} {tt:7.3f} {trials:7d} {seq_wall:7.1f} "
                  f"{seq_busy / (w * seq_wall):8.1%} {camp_wall:7.1f} "
                  f"{backend.busy_between(t0, t1) / (w * camp_wall):9.1%} "
                  f"{1 - camp_wall / seq_wall:10.1%} {same:>9}", flush=True)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def video_bench(args) -> None:
    """Wall time per video frame (render, overlays, encoding) and stored bytes per frame; the
    filmed trial's path must equal the unfilmed one (with and without visual shapes)."""
    fps, duration = 10.0, args.video_duration
    print(f"{duration:g} s trials at {fps:g} fps, TinyRenderer; per frame (ms): capture = "
          f"render + compress (trial with minus trial without the recorder) / frames")
    print(f"{'robot':8} {'size':>8} {'frames':>6} | {'capture':>8} {'overlays':>8} "
          f"{'gif':>8} {'mp4':>8} | {'kB/frame':>8} | same path")
    out_dir = Path(args.video_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    for name in args.robots:
        path = resolve_robot_file(name)
        body, brain = load_body(path), load_brain(brain_file_for(path))
        target = target_point(TARGET_DIRECTIONS_RAD[1])
        for size in ((480, 360), (320, 240)):
            runner = TrialRunner(visuals=True)
            start = time.perf_counter()
            bare = runner.run(body, brain, target, duration)
            plain = time.perf_counter() - start
            rec = VideoRecorder(target, fps, size, title=f"{name}, target 120°")
            start = time.perf_counter()
            filmed = runner.run(body, brain, target, duration, observer=rec,
                                observe_period=1 / fps)
            with_rec = time.perf_counter() - start
            runner.close()
            n = len(rec)
            start = time.perf_counter()
            for i in range(n):
                rec.compose(i)
            overlays = time.perf_counter() - start
            times = []
            for suffix in (".gif", ".mp4"):
                start = time.perf_counter()
                rec.save(out_dir / f"{name}-{size[0]}x{size[1]}{suffix}")
                times.append(time.perf_counter() - start - overlays)
            # The filmed path equals the unfilmed one, with or without visual shapes.
            headless = TrialRunner()
            same = (np.array_equal(bare.path, filmed.path)
                    and np.array_equal(headless.run(body, brain, target, duration).path,
                                       filmed.path))
            headless.close()
            ms = [1000 * v / n for v in (with_rec - plain, overlays, *times)]
            print(f"{name:8} {size[0]:4d}x{size[1]:<3d} {n:6d} | "
                  f"{' '.join(f'{v:8.1f}' for v in ms)} | {rec.nbytes / n / 1000:8.1f} | "
                  f"{same}")
    print(f"gif, mp4: encoding alone (save minus the overlays); videos in {out_dir}")


def loop_bench(args) -> None:
    """CPU per trial of the worker's loop on first-generation bodies (what an experiment runs),
    the share spent inside PyBullet's step, and a digest of the paths: a change meant only to
    speed the loop must leave the digest as it was."""
    rng = np.random.default_rng(args.loop_seed)
    scale = GaitScale.of(DEFAULT_GAIT_SCALE)
    bodies = []
    while len(bodies) < args.loop_bodies:
        body = decode_body(initial_body_genome(rng))
        if len(body.joints) >= 2:
            bodies.append(body)
    brains = [Brain.from_weights(b, rng.uniform(scale.low, scale.high, Brain.size_for(b)))
              for b in bodies]
    physics = PhysicsSettings(physics_rate=args.physics_rate,
                              solver_iterations=args.solver_iterations)
    runner = TrialRunner(physics)
    targets = [target_point(d) for d in TARGET_DIRECTIONS_RAD]
    step_cpu = [0.0]
    bare_step = pb.stepSimulation

    def timed_step(**kw) -> None:
        t = time.process_time()
        bare_step(**kw)
        step_cpu[0] += time.process_time() - t

    def once() -> tuple[float, str]:
        digest = hashlib.sha256()
        t0 = time.process_time()
        for body, brain in zip(bodies, brains):
            for target in targets:
                digest.update(runner.run(body, brain, target, args.loop_duration).path.tobytes())
        return time.process_time() - t0, digest.hexdigest()[:16]

    once()  # warm-up: worlds built, caches filled
    cpu = [once()[0] for _ in range(args.repeats)]
    pb.stepSimulation = timed_step
    try:
        step_cpu[0] = 0.0
        timed, digest = once()
    finally:
        pb.stepSimulation = bare_step
    trials = len(bodies) * len(targets)
    joints = statistics.mean(len(b.joints) for b in bodies)
    print(f"{len(bodies)} first-generation bodies (seed {args.loop_seed}, mean {joints:.1f} "
          f"hinges), {args.loop_duration:g} s trials toward 3 targets, "
          f"{physics.physics_rate:g} Hz")
    print(f"CPU per trial: median {statistics.median(cpu) / trials * 1000:.1f} ms over "
          f"{args.repeats} repeats (min {min(cpu) / trials * 1000:.1f} ms)")
    print(f"inside stepSimulation: {step_cpu[0] / timed:.1%} (timed pass)")
    print(f"digest of the paths: {digest}")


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
    ap.add_argument("--hosts", action="store_true",
                    help="2 workers on this host vs 1 on each of 2 network-namespace hosts")
    ap.add_argument("--hosts-preset", default=None)
    ap.add_argument("--repeats-hosts", type=int, default=3)
    ap.add_argument("--scheduler", action="store_true",
                    help="Scheduler, scoring and recording at 64-256 fake workers; the recorder")
    ap.add_argument("--workers", type=int, nargs="+", default=None,
                    help="worker counts: --scheduler (default 64 128 256), --campaign-gain "
                         "(default 2 4 8 16 64)")
    ap.add_argument("--speedup", type=float, default=FAKE_SPEEDUP,
                    help="--scheduler: real-time factor of a fake 50 s trial")
    ap.add_argument("--jitter", type=float, default=0.25,
                    help="--scheduler: sigma of the log-normal trial-time jitter")
    ap.add_argument("--depth", type=int, default=2,
                    help="--scheduler: requests in flight per worker (RosWorkers: 2)")
    ap.add_argument("--campaign-gain", action="store_true",
                    help="the main job one run after another vs as one campaign, over fake "
                         "workers (--workers, default here 2 4 8 16 64; --preset, default quick)")
    ap.add_argument("--repetitions", type=int, default=5,
                    help="--campaign-gain: seeds 1..N of each method")
    ap.add_argument("--gain-trial-time", type=float, default=0.02,
                    help="--campaign-gain: a fake trial's seconds (at least W / --gain-demand)")
    ap.add_argument("--gain-demand", type=float, default=400.0,
                    help="--campaign-gain: trials/s the fake workers may ask of the orchestrator")
    ap.add_argument("--learn-population", type=int, default=10)
    ap.add_argument("--learn-iterations", type=int, default=2)
    ap.add_argument("--records", type=int, default=3000,
                    help="--scheduler: /trials records for the recorder's throughput")
    ap.add_argument("--no-ros", action="store_true",
                    help="--scheduler: leave out the campaigns with answers decoded as RosWorkers")
    ap.add_argument("--top", type=int, default=15,
                    help="--scheduler: functions listed from the profile (0: no profile)")
    ap.add_argument("--video", action="store_true",
                    help="time per frame of trial videos (tol_sim.video) at two sizes")
    ap.add_argument("--video-duration", type=float, default=10.0)
    ap.add_argument("--video-dir", default="/tmp/tol-bench-videos")
    ap.add_argument("--loop", action="store_true",
                    help="CPU per trial of the trial loop on first-generation bodies, the share "
                         "inside PyBullet's step, and a digest of the paths")
    ap.add_argument("--loop-bodies", type=int, default=12)
    ap.add_argument("--loop-seed", type=int, default=5)
    ap.add_argument("--loop-duration", type=float, default=30.0)
    args = ap.parse_args()
    if args.workers is None:
        args.workers = [2, 4, 8, 16, 64] if args.campaign_gain else [64, 128, 256]
    if args.loop:
        loop_bench(args)
    elif args.video:
        video_bench(args)
    elif args.hosts:
        hosts_bench(args)
    elif args.scheduler:
        scheduler_bench(args)
    elif args.campaign_gain:
        campaign_gain(args)
    elif args.orchestration:
        orchestration(args)
    elif args.gaits:
        gaits(args)
    elif args.rates:
        rates(args)
    else:
        speed(args)


if __name__ == "__main__":
    main()
