"""split: where a 50 s trial's time goes, per body: stepping (of which contacts), the servo
model, the controller, the checks and the sampling.

Per robot (the example robots with their shipped brains, and with ``--runs`` the evolved bodies
of recorded runs' final populations with their counting brains, benchmarks/bodies.py): one 50 s
trial toward each of the three targets, run by ``timed_trial``, a benchmark-side copy of
tol_sim.trial.TrialRunner.run with a perf_counter accumulator around each part of the loop (the
production loop is not touched; the copy's path is checked to be the production one's, bit for
bit). Parts: ``step`` (pybullet.stepSimulation), ``servo`` (World._servo_update), ``controller``
(the controller's command and set_joint_targets), ``checks`` (World.health), ``sampling``
(World.pose2d of the samples) and ``rest`` (the loop's own bookkeeping: the trial's wall time
minus the parts). Contacts: the same world is stepped again with the same commands at the same
ticks, its ground collisions filtered off and gravity 0 (the robot in the air): ``contacts`` =
step time on the ground minus step time in the air. Printed: per robot and per group (example,
evolved), each part's share of the trial's wall time, medians over the group's robots.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
import pybullet as pb

from benchmarks.bodies import Robot, add_bodies_options, robots_from
from benchmarks.common import TRIAL_SECONDS
from tol_controller.body import Body
from tol_controller.brain import Brain
from tol_controller.controller import TargetedLocomotionController
from tol_evolution.run.fitness import TARGET_DIRECTIONS_RAD, target_point
from tol_sim.trial import TrialRunner
from tol_sim.world import World

NAME = "split"
DURATION = "~2 min"
MEASURES = ("the 50 s trial's time split per body (stepping, of which contacts; servo model, "
            "controller, checks, sampling), examples and evolved bodies (--runs)")

PARTS = ("step", "servo", "controller", "checks", "sampling", "rest")


def _step(world: World, n: int, acc: dict[str, float]) -> None:
    """World.step with the servo update and stepSimulation timed apart."""
    clock, c, per_servo = time.perf_counter, world._client, world._steps_per_servo
    for _ in range(n):
        if world.steps % per_servo == 0:
            t = clock()
            world._servo_update()
            acc["servo"] += clock() - t
        t = clock()
        pb.stepSimulation(physicsClientId=c)
        acc["step"] += clock() - t
        world.steps += 1


def timed_trial(runner: TrialRunner, body: Body, brain: Brain, target: tuple[float, float],
                duration: float = TRIAL_SECONDS) -> tuple[dict[str, float], np.ndarray, list]:
    """TrialRunner.run's loop (no observer) with each part timed: (seconds per part and
    ``wall``, the path, the command of every control tick)."""
    clock = time.perf_counter
    acc = dict.fromkeys(PARTS, 0.0)
    start = clock()
    controller = TargetedLocomotionController(body, brain, runner.control)
    world = runner.world_for(body)
    world.reset()
    per_control = runner.schedule.steps_per_control
    per_sample = runner.schedule.steps_per_sample
    total = int(round(duration * runner.physics.physics_rate))
    samples, commands, step = [(0.0, *world.pose2d())], [], 0
    while step < total:
        if step % per_control == 0:
            t = clock()
            command = controller.command(world.pose2d(), target).positions
            world.set_joint_targets(command)
            acc["controller"] += clock() - t
            commands.append(command)
        nxt = min(total, (step // per_control + 1) * per_control,
                  (step // per_sample + 1) * per_sample)
        _step(world, nxt - step, acc)
        step = nxt
        t = clock()
        problem = world.health()
        acc["checks"] += clock() - t
        if problem:
            break
        if step % per_sample == 0:
            t = clock()
            samples.append((world.time, *world.pose2d()))
            acc["sampling"] += clock() - t
    acc["wall"] = clock() - start
    acc["rest"] = acc["wall"] - sum(acc[p] for p in PARTS if p != "rest")
    return acc, np.array(samples, dtype=float), commands


def air_step_time(runner: TrialRunner, body: Body, commands: list, total: int) -> float:
    """stepSimulation time of the same world and commands with no ground contact, gravity 0."""
    world = runner.world_for(body)
    world.reset()
    c = world._client
    for link in range(-1, len(world._links) - 1):
        pb.setCollisionFilterPair(world.ground, world.robot, -1, link, 0, physicsClientId=c)
    pb.setGravity(0, 0, 0, physicsClientId=c)
    acc = dict.fromkeys(PARTS, 0.0)
    per_control = runner.schedule.steps_per_control
    for k, command in enumerate(commands):
        world.set_joint_targets(command)
        _step(world, min(per_control, total - k * per_control), acc)
    return acc["step"]


def profile(runner: TrialRunner, robot: Robot) -> dict[str, float]:
    """Seconds per part, summed over the three targets' trials, and ``contacts``; checks that
    the timed copy's path is the production loop's."""
    total = dict.fromkeys((*PARTS, "wall", "contacts"), 0.0)
    steps = int(round(TRIAL_SECONDS * runner.physics.physics_rate))
    runner.world_for(robot.body)   # built before the clock starts, as a batch on one body is
    for d in TARGET_DIRECTIONS_RAD:
        target = target_point(d)
        acc, path, commands = timed_trial(runner, robot.body, robot.brain, target)
        reference = runner.run(robot.body, robot.brain, target, TRIAL_SECONDS).path
        if not np.array_equal(path, reference):
            raise SystemExit(f"{robot.label}: the timed copy's path differs from TrialRunner's: "
                             f"benchmarks/split.py no longer copies tol_sim/trial.py")
        air = air_step_time(runner, robot.body, commands, steps)
        for k in (*PARTS, "wall"):
            total[k] += acc[k]
        total["contacts"] += acc["step"] - air
    return total


def share_line(label: str, shares: dict[str, float], wall: float) -> str:
    cells = "  ".join(f"{k} {shares[k]:5.1%}" for k in ("step", "contacts", *PARTS[1:]))
    return f"  {label:24} {wall:6.3f} s/trial  {cells}"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_bodies_options(parser)


def run(args: argparse.Namespace) -> None:
    robots = robots_from(args)
    runner = TrialRunner()
    print(f"time split of a {TRIAL_SECONDS:g} s trial ({runner.physics.physics_rate:g} Hz, "
          f"{runner.physics.solver_iterations} solver iterations), 3 targets per robot; share "
          f"of the trial's wall time (contacts: part of step, on the ground minus in the air)")
    rows: dict[str, list[dict[str, float]]] = {}
    for robot in robots:
        t = profile(runner, robot)
        shares = {k: t[k] / t["wall"] for k in (*PARTS, "contacts")}
        shares["wall"] = t["wall"] / 3
        rows.setdefault(robot.group, []).append(shares)
        print(share_line(f"{robot.label} ({len(robot.body.joints)} h)", shares, shares["wall"]),
              flush=True)
    for group, shares in rows.items():
        med = {k: statistics.median(s[k] for s in shares) for k in shares[0]}
        print(share_line(f"median, {len(shares)} {group}", med, med["wall"]))
    runner.close()
