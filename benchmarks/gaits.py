"""gaits: how far and how fast robots walk, and how fast they turn, under two servo models.

Compared (issue 7): the stiff servo model from before it -- CPG weights in [-1, 1], the robot
starting facing world +x, and PyBullet's position motor at gain 0.3 per step (72 1/s at
240 Hz, velocity-capped), emulated by a servo that reaches its command at once (servo_gain
1000 1/s) tracked at 72 1/s -- against the first-order servo model of today (the authors'
gait scale, their first-order servo, the robot starting facing +y).

Per robot and model: ``--brains`` random brains (uniform in the model's gait scale), 50 s
toward each of the paper's three targets: displacement, path length, speed and fitness
(medians [max]), and the heading rate of 5 of them with the left joints held at 0. Under the
first-order servo model also the shipped brain (evolved for it): the same figures, beta per
target and the turn rates with either side held.
"""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass, field

import numpy as np

from benchmarks.common import (
    DEFAULT_SCALE,
    TRIAL_SECONDS,
    add_physics_options,
    add_robots_option,
    assess,
    example_robot,
    option,
    random_brains,
)
from tol_controller.body import Body
from tol_controller.brain import Brain
from tol_controller.controller import ControllerSettings
from tol_controller.cpg import CpgNetwork
from tol_controller.steering import LEFT, RIGHT
from tol_evolution.genome.decode import GaitScale
from tol_sim.trial import TrialRunner
from tol_sim.world import PhysicsSettings, World

NAME = "gaits"
DURATION = "~5 min"
MEASURES = ("stiff servo vs first-order servo model: displacement, path length, speed, "
            "fitness and turn rates of random and shipped brains")

CM_PER_S = 100 / TRIAL_SECONDS      # a 50 s displacement in m -> its speed in cm/s


@dataclass(frozen=True)
class ServoModel:
    label: str
    scale: GaitScale                                      # the random brains' weight box
    physics: dict = field(default_factory=dict)           # PhysicsSettings overrides
    shipped: bool = False                                 # the shipped brains are evolved for it


STIFF_SERVO = ServoModel("stiff servo", GaitScale.of("unit"),
                         {"servo_gain": 1000.0, "servo_tracking": 72.0, "start_heading": 0.0})
FIRST_ORDER_SERVO = ServoModel("first-order servo", DEFAULT_SCALE, shipped=True)
MODELS = (STIFF_SERVO, FIRST_ORDER_SERVO)


def turn_rate(body: Body, brain: Brain, physics: PhysicsSettings, side: int) -> float:
    """Mean heading rate (deg/s, + = counter-clockwise = left) over 50 s with the joints of one
    side held at 0 (the steering policy's full slow-down, g = 0) and the rest on the CPG."""
    control = ControllerSettings()
    cpg = CpgNetwork(brain.internal, brain.pairs, brain.coupling, control.dt, control.integrator)
    mask = np.where(np.asarray(body.sides) == side, 0.0, 1.0)
    world = World(body, physics)
    per_tick = physics.steps_per(control.dt, "the control period")
    headings = [world.pose2d()[2]]
    for _ in range(int(TRIAL_SECONDS * control.control_rate)):
        world.set_joint_targets(cpg.output() * mask)
        cpg.step()
        world.step(per_tick)
        headings.append(world.pose2d()[2])
    world.close()
    return math.degrees(float(np.unwrap(headings)[-1] - headings[0])) / TRIAL_SECONDS


def random_line(runner: TrialRunner, body: Body, model: ServoModel, physics: PhysicsSettings,
                brains: int) -> str:
    """The random brains' figures under one model."""
    rows = [assess(runner, body, b) for b in random_brains(body, model.scale, brains)]
    disp = np.array([r["disp"] for r in rows])
    length = np.array([r["length"] for r in rows])
    fit = np.array([r["fitness"] for r in rows])
    left = [turn_rate(body, b, physics, LEFT) for b in
            random_brains(body, model.scale, brains)[:5]]
    return (f"  {model.label:17} random : disp {np.nanmedian(disp):.3f} [{np.nanmax(disp):.3f}]  "
            f"L {np.nanmedian(length):.3f} [{np.nanmax(length):.3f}]  speed "
            f"{CM_PER_S * np.nanmedian(disp):.2f} [{CM_PER_S * np.nanmax(disp):.2f}] cm/s  "
            f"fitness {np.median(fit):.4f} [{fit.max():.4f}]  |turn, left held| "
            f"median of 5 {np.median(np.abs(left)):.2f} deg/s")


def shipped_line(runner: TrialRunner, body: Body, shipped: Brain, model: ServoModel,
                 physics: PhysicsSettings) -> str:
    """The shipped brain's figures under one model."""
    r = assess(runner, body, shipped)
    turns = [turn_rate(body, shipped, physics, side) for side in (LEFT, RIGHT)]
    betas = " ".join(f"{b:+.3f}" for b in r["beta"])
    return (f"  {model.label:17} shipped: disp {r['disp']:.3f}  L {r['length']:.3f}  speed "
            f"{CM_PER_S * r['disp']:.2f} cm/s  beta per target [{betas}] m "
            f"(mean {np.mean(r['beta']):+.3f})  fitness {r['fitness']:.4f}  turn "
            f"{turns[0]:+.2f} / {turns[1]:+.2f} deg/s")


def robot_lines(name: str, args: argparse.Namespace):
    """A robot's heading line, then its lines under each model (as they are measured)."""
    body, shipped = example_robot(name)
    sides = np.asarray(body.sides)
    yield (f"{name} ({len(body.modules)} modules, {len(body.joints)} hinges: "
           f"{int(np.sum(sides == LEFT))} left, {int(np.sum(sides == RIGHT))} right)")
    for model in MODELS:
        physics = PhysicsSettings(physics_rate=args.physics_rate, **model.physics)
        runner = TrialRunner(physics)
        yield random_line(runner, body, model, physics, args.brains)
        if model.shipped:
            yield shipped_line(runner, body, shipped, model, physics)
        runner.close()


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_robots_option(parser)
    option(parser, "--brains", 20, "random brains per robot and model")
    add_physics_options(parser, solver=False)


def run(args: argparse.Namespace) -> None:
    print(f"gaits: {args.brains} random brains (uniform in the gait scale's box) and the shipped "
          f"brain per robot; 50 s toward each of the paper's three targets; disp = |end - start| "
          f"(m), L = path length (m), speed = disp / 50 s (cm/s); medians [max]; turn = heading "
          f"rate (deg/s) with the left / right joints held at 0")
    print("stiff servo = the model before issue 7 (weights in [-1, 1], start facing +x, servo "
          "at its command at once, tracked at 72 1/s); first-order servo = today's (weights in "
          f"[{FIRST_ORDER_SERVO.scale.low:g}, {FIRST_ORDER_SERVO.scale.high:g}], start facing +y)")
    for name in args.robots:
        for line in robot_lines(name, args):
            print(line, flush=True)
