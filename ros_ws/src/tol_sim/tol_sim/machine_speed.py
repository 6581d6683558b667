"""How fast this machine steps PyBullet today: the figure to read a run's time against.

The speed of these virtual machines varies about 2x from day to day, and every run's time
follows it. ``bare_stepping(body, physics)`` is a 50 s trial's worth of PyBullet steps of a
robot with sine joint targets every control period (no controller, no servo model, no checks):
what ``./scripts/bench speed`` reports as "bare step". ``machine_speed()`` is its median over a
few repeats for the spider under REFERENCE_PHYSICS, in seconds: ``./scripts/run`` prints it
beside its own time, so a slow machine can be told from a slow program (docs/physics.md gives
the figures of earlier days: 0.224 s on a fast day, 0.50 s on 2026-12-21). The workload is
fixed -- 240 Hz, 10 solver iterations, the defaults when those figures were taken -- so that it
measures the machine, whatever the defaults become (since issue 24: 120 Hz, at most 30 iterations).
"""

from __future__ import annotations

import math
import statistics
import time
from collections.abc import Callable

import numpy as np

from tol_controller.body import Body, load_body, resolve_robot_file
from tol_sim.world import PhysicsSettings, World

TRIAL_SECONDS = 50.0
CONTROL_PERIOD = 0.125
REFERENCE_PHYSICS = PhysicsSettings(physics_rate=240.0, solver_iterations=10,
                                    solver_residual=1e-7)


def bare_stepping(body: Body, physics: PhysicsSettings) -> Callable[[], None]:
    """A 50 s trial's worth of PyBullet steps with sine joint targets, every control period
    (the world, ``run.world``, is built once; each call resets it; ``run.close()`` ends it)."""
    world = World(body, physics)
    steps = int(TRIAL_SECONDS * physics.physics_rate)
    per_tick = physics.steps_per(CONTROL_PERIOD, "control period")

    def run() -> None:
        world.reset()
        for k in range(0, steps, per_tick):
            world.set_joint_targets(np.full(len(body.joints), 0.5 * math.sin(k / 40)))
            world.step(per_tick)

    run.world, run.close = world, world.close
    return run


def machine_speed(robot: str = "spider", repeats: int = 3) -> float:
    """Median wall seconds of bare stepping ``robot`` for a 50 s trial under
    REFERENCE_PHYSICS (the machine's speed, not the defaults')."""
    run = bare_stepping(load_body(resolve_robot_file(robot)), REFERENCE_PHYSICS)
    times = []
    try:
        for _ in range(repeats):
            t0 = time.perf_counter()
            run()
            times.append(time.perf_counter() - t0)
    finally:
        run.close()
    return statistics.median(times)
