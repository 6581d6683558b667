"""Fast in-process trials: the tol_controller controller driving a robot in a World.

One trial: reset the world, then for every control tick read the core's pose, ask the
controller for joint targets, apply them and step the physics to the next tick; the core's
pose is sampled every ``sample_period`` (0.2 s), the first sample at t = 0. The live simulator
node runs the very same schedule in lockstep, so both give the same path.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from tol_controller.body import Body
from tol_controller.brain import Brain, BrainError
from tol_controller.checks import require_number
from tol_controller.controller import ControllerSettings, TargetedLocomotionController
from tol_sim.outcome import (
    MAX_DURATION,
    SAMPLE_PERIOD,
    STATUS_INVALID,
    STATUS_OK,
    STATUS_UNSTABLE,
    TrialOutcome,
)
from tol_sim.world import PhysicsSettings, World


@dataclass(frozen=True)
class Schedule:
    """Physics steps per control tick and per path sample (both must be whole numbers)."""

    steps_per_control: int
    steps_per_sample: int

    @classmethod
    def of(cls, physics: PhysicsSettings, control: ControllerSettings,
           sample_period: float = SAMPLE_PERIOD) -> Schedule:
        return cls(physics.steps_per(control.dt, "the control period"),
                   physics.steps_per(sample_period, "the sample period"))


# Called while a trial runs (replays, videos): observer(world, command), see TrialRunner.run.
Observer = Callable[[World, "np.ndarray | None"], None]


class TrialRunner:
    """Runs trials, keeping one World per body so a batch on one body rebuilds cheaply.

    ``visuals`` builds the worlds with visual shapes, for World.render (no effect on physics).
    """

    def __init__(self, physics: PhysicsSettings | None = None,
                 control: ControllerSettings | None = None,
                 max_duration: float = MAX_DURATION, visuals: bool = False) -> None:
        self.physics = physics or PhysicsSettings()
        self.visuals = visuals
        self.max_duration = require_number("max_duration", max_duration, 0, strict=True)
        self.control = control or ControllerSettings()
        self.schedule = Schedule.of(self.physics, self.control)
        self._world: World | None = None
        # Physics steps simulated so far, over all trials: a worker's sign of life (sim_node
        # reports it on worker_status while it serves a request).
        self.steps_done = 0

    def world_for(self, body: Body) -> World:
        if self._world is None:
            self._world = World(body, self.physics, visuals=self.visuals)
        elif self._world.body is not body and self._world.body != body:
            self._world.load(body)
        return self._world

    def run(self, body: Body, brain: Brain, target: tuple[float, float],
            duration: float = 50.0, observer: Observer | None = None,
            observe_period: float | None = None) -> TrialOutcome:
        """One trial toward ``target`` (x, y in metres). Bad input (a brain that does not fit,
        a bad duration) gives status 'invalid'; a physics blow-up 'unstable' with the path up
        to that point. Never raises for a bad trial.

        ``observer(world, command)`` watches the trial without changing it: it is called at
        every control tick once the tick's command is applied (``command``: the joint targets),
        every ``observe_period`` seconds (a whole number of physics steps; ``command`` None)
        and once at the end (None)."""
        start = time.perf_counter()
        target = (float(target[0]), float(target[1]))
        empty = np.zeros((0, 4))
        if not (math.isfinite(duration) and 0 < duration <= self.max_duration):
            return TrialOutcome(empty, target, STATUS_INVALID,
                                f"duration: must be a number of seconds > 0 and <= "
                                f"{self.max_duration:g} (max_duration), got {duration!r}")
        if not all(math.isfinite(v) for v in target):
            return TrialOutcome(empty, target, STATUS_INVALID, f"target {target} is not finite")
        try:
            controller = TargetedLocomotionController(body, brain, self.control)
        except (BrainError, ValueError) as exc:
            return TrialOutcome(empty, target, STATUS_INVALID, str(exc))
        world = self.world_for(body)
        world.reset()
        sched = self.schedule
        per_control, per_sample = sched.steps_per_control, sched.steps_per_sample
        per_observe = total = int(round(duration * self.physics.physics_rate))
        if observer is not None and observe_period is not None:
            per_observe = self.physics.steps_per(observe_period, "the observe period")
        samples = [(0.0, *world.pose2d())]
        status, error = STATUS_OK, ""
        step = 0
        while step < total:
            if step % per_control == 0:
                pose = world.pose2d()
                command = controller.command(pose, target).positions
                world.set_joint_targets(command)
                if observer is not None:
                    observer(world, command)
            elif observer is not None and step % per_observe == 0:
                observer(world, None)
            nxt = min(total, (step // per_control + 1) * per_control,
                      (step // per_sample + 1) * per_sample,
                      (step // per_observe + 1) * per_observe)
            world.step(nxt - step)
            self.steps_done += nxt - step
            step = nxt
            if step % per_control and step % per_sample and step != total:
                continue   # an observation point only
            # Checked at every control tick and sample: a blow-up the solver recovers from
            # within a few steps must not go unnoticed.
            problem = world.health()
            if problem:
                status, error = STATUS_UNSTABLE, f"{problem} at t = {world.time:.3f} s"
                break
            if step % per_sample == 0:
                samples.append((world.time, *world.pose2d()))
        if observer is not None:
            observer(world, None)
        return TrialOutcome(np.array(samples, dtype=float), target, status, error,
                            sim_time=world.time, wall_time=time.perf_counter() - start)

    def close(self) -> None:
        if self._world is not None:
            self._world.close()
            self._world = None


def run_trial(body: Body, brain: Brain, target: tuple[float, float], duration: float = 50.0,
              physics: PhysicsSettings | None = None,
              control: ControllerSettings | None = None) -> TrialOutcome:
    """Convenience: one trial in a fresh runner."""
    runner = TrialRunner(physics, control)
    try:
        return runner.run(body, brain, target, duration)
    finally:
        runner.close()
