"""tol_sim.machine_speed: the figure ./scripts/run prints so a slow machine can be told from a
slow program."""

from __future__ import annotations

import math

from tol_controller.body import load_body, resolve_robot_file
from tol_sim import machine_speed
from tol_sim.world import PhysicsSettings


def test_bare_stepping_steps_a_whole_50_s_trial_each_call():
    body = load_body(resolve_robot_file("spider"))
    run = machine_speed.bare_stepping(body, PhysicsSettings())
    try:
        for _ in range(2):                       # each call starts again from the reset world
            run()
            assert math.isclose(run.world.time, machine_speed.TRIAL_SECONDS)
    finally:
        run.close()


def test_machine_speed_is_a_median_of_positive_wall_times():
    speed = machine_speed.machine_speed(repeats=1)
    assert math.isfinite(speed) and speed > 0


def test_the_machine_speed_workload_is_fixed_not_the_defaults():
    # Its figures of earlier days (0.50 s on 2026-12-21) were taken at 240 Hz, 10 iterations.
    ref = machine_speed.REFERENCE_PHYSICS
    assert (ref.physics_rate, ref.solver_iterations, ref.solver_residual) == (240.0, 10, 1e-7)
    assert ref == PhysicsSettings(physics_rate=240.0, solver_iterations=10, solver_residual=1e-7)
