"""loop: CPU per trial of the worker's trial loop on first-generation bodies (what an
experiment runs), the share spent inside PyBullet's step, and a digest of the paths.

``--bodies`` bodies decoded from initial genomes (seed ``--seed``; those with at least 2
hinges), each with a random brain in today's gait scale, ``--duration`` s toward each of the
three targets. After a warm-up pass, the CPU time of ``--repeats`` passes (median and min per
trial); then one pass with pybullet.stepSimulation timed. A change meant only to speed the loop
must leave the digest of the paths as it was.
"""

from __future__ import annotations

import argparse
import hashlib
import statistics
import time

import numpy as np
import pybullet as pb

from benchmarks.common import (
    DEFAULT_SCALE,
    add_physics_options,
    option,
    physics_from,
    random_brain,
)
from tol_controller.body import Body
from tol_controller.brain import Brain
from tol_evolution.genome.decode import decode_body, initial_body_genome
from tol_evolution.run.fitness import TARGET_DIRECTIONS_RAD, target_point
from tol_sim.trial import TrialRunner

NAME = "loop"
DURATION = "~1 min"
MEASURES = ("CPU per trial of the trial loop on first-generation bodies, the share inside "
            "PyBullet's step, a digest of the paths (unchanged by a speed-only change)")


def first_generation(count: int, seed: int) -> list[tuple[Body, Brain]]:
    """``count`` bodies of initial genomes with at least 2 hinges, and a random brain each."""
    rng = np.random.default_rng(seed)
    bodies = []
    while len(bodies) < count:
        body = decode_body(initial_body_genome(rng))
        if len(body.joints) >= 2:
            bodies.append(body)
    return [(b, random_brain(b, DEFAULT_SCALE, rng)) for b in bodies]


class StepTimer:
    """pybullet.stepSimulation replaced, while entered, by itself timed (CPU s in ``cpu``)."""

    def __init__(self) -> None:
        self.cpu = 0.0
        self._bare = pb.stepSimulation

    def _timed(self, **kw) -> None:
        t = time.process_time()
        self._bare(**kw)
        self.cpu += time.process_time() - t

    def __enter__(self) -> StepTimer:
        pb.stepSimulation = self._timed
        return self

    def __exit__(self, *exc) -> None:
        pb.stepSimulation = self._bare


def add_arguments(parser: argparse.ArgumentParser) -> None:
    option(parser, "--bodies", 12, "first-generation bodies")
    option(parser, "--seed", 5, "seed of the bodies and brains")
    option(parser, "--duration", 30.0, "simulated seconds per trial")
    option(parser, "--repeats", 5, "timed passes over every trial, median printed")
    add_physics_options(parser)


def run(args: argparse.Namespace) -> None:
    robots = first_generation(args.bodies, args.seed)
    physics = physics_from(args)
    runner = TrialRunner(physics)
    targets = [target_point(d) for d in TARGET_DIRECTIONS_RAD]

    def once() -> tuple[float, str]:
        digest = hashlib.sha256()
        t0 = time.process_time()
        for body, brain in robots:
            for target in targets:
                digest.update(runner.run(body, brain, target, args.duration).path.tobytes())
        return time.process_time() - t0, digest.hexdigest()[:16]

    once()  # warm-up: worlds built, caches filled
    cpu = [once()[0] for _ in range(args.repeats)]
    with StepTimer() as step:
        timed, digest = once()
    trials = len(robots) * len(targets)
    joints = statistics.mean(len(b.joints) for b, _ in robots)
    print(f"{len(robots)} first-generation bodies (seed {args.seed}, mean {joints:.1f} "
          f"hinges), {args.duration:g} s trials toward 3 targets, "
          f"{physics.physics_rate:g} Hz")
    print(f"CPU per trial: median {statistics.median(cpu) / trials * 1000:.1f} ms over "
          f"{args.repeats} repeats (min {min(cpu) / trials * 1000:.1f} ms)")
    print(f"inside stepSimulation: {step.cpu / timed:.1%} (timed pass)")
    print(f"digest of the paths: {digest}")
