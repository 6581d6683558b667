"""Assessing one robot: the batches of trials it needs and what their scores mean.

A robot's assessment is a small state machine (a generator, ``RobotTask``) that yields batches
of trials -- one body, several brains, every target -- and receives their scores: one batch in
Evolution Only (the inherited brain), 1 + iterations batches with RevDEknn learning
(``learning_batches``). It returns a RobotResult. The Scheduler (run/scheduler.py) drives many
such tasks at once; nothing here runs a simulation, imports pybullet or rclpy.

A brain's fitness combines its trials toward the targets in one place, ``brain_fitness``, by
the configured aggregate (FitnessParams.aggregate: the paper's mean by default; run/fitness.py):
RevDEknn is told it, and the robot's fitness -- what selection ranks -- is its best brain's.

What it produces -- trial keys, TrialScores, RobotResults -- is defined a layer below, in
results/scores.py, so the bag records them without importing the run.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Generator, Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np

from tol_controller.body import Body
from tol_controller.brain import Brain
from tol_evolution.results.scores import RobotResult, TrialKey, TrialScore, trial_key
from tol_evolution.run.fitness import (
    TARGET_TERMS,
    FitnessParams,
    aggregate_fitness,
    score_path,
    target_point,
)
from tol_sim.outcome import STATUS_INVALID, STATUS_OK, TrialOutcome


@dataclass
class Batch:
    """Trials of several brains on one body toward every target (one RunTrials request)."""

    robot_id: int
    generation: int
    iteration: int
    body: Body
    brains: list[Brain]
    targets: list[tuple[float, float]]
    directions: list[float]          # radians, one per target
    duration: float
    first_brain: int = 0             # a part of a batch: index of its first brain

    @property
    def label(self) -> str:
        part = (f"/brains-{self.first_brain}-{self.first_brain + len(self.brains) - 1}"
                if self.first_brain or len(self.brains) > 1 else "")
        return f"robot-{self.robot_id}/iter-{self.iteration}{part}"

    @property
    def size(self) -> int:
        return len(self.brains) * len(self.targets)

    def keys(self) -> list[TrialKey]:
        """The trial keys of this batch, brain-major (the order RunTrials answers in)."""
        return [trial_key(self.robot_id, self.iteration, self.first_brain + b, t)
                for b in range(len(self.brains)) for t in range(len(self.targets))]



def score_batch(batch: Batch, outcomes: list[TrialOutcome],
                params: FitnessParams) -> list[TrialScore]:
    """Equation 8 for every trial of a batch (brain-major, as RunTrials returns them)."""
    if len(outcomes) != batch.size:
        raise ValueError(f"{batch.label}: {len(outcomes)} outcomes for {batch.size} trials")
    scores = []
    for k, out in enumerate(outcomes):
        b, t = divmod(k, len(batch.targets))
        _, phase, _, _, _ = trial_key(batch.robot_id, batch.iteration, b, t)
        s = TrialScore(batch.robot_id, batch.generation, phase, batch.iteration, b, t,
                       batch.directions[t], batch.brains[b].weights, out)
        if out.status == STATUS_OK and len(out.path) >= 2:
            ts = score_path(out.path[:, 1:3], batch.directions[t], params)
            s.beta, s.alpha, s.theta, s.gamma, s.fitness = (ts.beta, ts.alpha, ts.theta,
                                                            ts.gamma, ts.fitness)
            s.path_length = ts.path_length
        else:
            s.path_length = out.path_length     # as recorded (result.path_length)
        scores.append(s)
    return scores


def brain_fitness(scores: list[TrialScore], n_brains: int, n_targets: int,
                  params: FitnessParams = FitnessParams()) -> np.ndarray:
    """The robot-level fitness of each brain (brain-major scores): its trials' per-target
    terms combined by ``params.aggregate`` (the paper's mean over the targets by default)."""
    terms = {name: np.array([getattr(s, name) for s in scores]).reshape(n_brains, n_targets)
             for name in TARGET_TERMS}
    return aggregate_fitness(terms, params)



RobotTask = Generator[Batch, list[TrialScore], RobotResult]

def learning_batches(robot_id: int, generation: int, body: Body, weights0: np.ndarray,
                     learn: bool, optimizer_factory: Callable[[np.ndarray], Any],
                     targets: list[tuple[float, float]], directions: list[float],
                     duration: float, fitness: FitnessParams = FitnessParams()) -> RobotTask:
    """The assessment of one robot: its inherited brain alone (Evolution Only) or RevDEknn
    starting from it (Evolution + Learning). Yields batches, receives their scores; each
    brain's fitness is ``brain_fitness`` under ``fitness.aggregate``."""
    n_t = len(targets)

    def batch(iteration: int, weights: Iterable[np.ndarray]) -> Batch:
        return Batch(robot_id, generation, iteration, body,
                     [Brain.from_weights(body, w) for w in weights], targets, directions,
                     duration)

    if not learn:
        scores = yield batch(0, [weights0])
        f = float(brain_fitness(scores, 1, n_t, fitness)[0])
        return RobotResult(f, f, weights0, weights0, 1, n_t, _failure(scores))
    opt = optimizer_factory(weights0)
    iteration = 0
    assessments = 0
    while not opt.done:
        xs = opt.ask()
        scores = yield batch(iteration, list(xs))
        assessments += len(xs)
        failure = _failure(scores)
        f = brain_fitness(scores, len(xs), n_t, fitness)
        if failure and iteration == 0:
            # A body that cannot be simulated learns nothing: the inherited brain's fitness
            # from trials that did not run (0 under the paper's mean), reason recorded.
            return RobotResult(float(f[0]), float(f[0]), weights0, weights0, assessments,
                               assessments * n_t, failure)
        opt.tell(f)
        iteration += 1
    return RobotResult(float(opt.inherited_f), float(opt.best_f), weights0,
                       np.asarray(opt.best_x, dtype=float), assessments, assessments * n_t)


def _failure(scores: list[TrialScore]) -> str:
    """The reason when no trial of a batch could run (an invalid body), else ''."""
    if scores and all(s.outcome.status == STATUS_INVALID for s in scores):
        return scores[0].outcome.error or "the body could not be simulated"
    return ""


def directions_and_targets(directions_deg: list[float],
                           distance: float) -> tuple[list[float], list[tuple[float, float]]]:
    rad = [math.radians(d) for d in directions_deg]
    return rad, [target_point(d, distance) for d in rad]


def rng_for(seed: int, *keys: int) -> np.random.Generator:
    """An independent generator for (seed, keys...): same keys, same stream, any order."""
    return np.random.default_rng([seed, *keys])
