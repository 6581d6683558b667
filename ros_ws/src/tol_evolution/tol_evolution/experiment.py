"""The Triangle of Life experiment: (mu + lambda) evolution of CPPN bodies and brains, with
RevDEknn infant learning in the ``evolution_learning`` mode. No rclpy here.

The loop is ask -> assess -> tell. Assessing a robot is a small state machine (a generator)
that yields batches of trials -- one body, several brains, the targets -- and receives their
outcomes: one batch in Evolution Only (the inherited brain), 1 + iterations batches with
learning. A Scheduler drives many robots at once over a Backend that runs batches: in-process
(tests, benchmarks) or on ROS sim_node workers (tol_evolution.workers). Every trial is recorded
as it completes; individuals and a generation summary at the end of each generation.

Determinism: every random choice comes from generators seeded by (seed, robot id, purpose) or
(seed, generation), and the EA is told fitness by robot id, so results do not depend on the
number of workers or the order batches finish. Resume: the trials already in the bag are a
cache; a resumed run replays the same computation, takes recorded outcomes instead of
simulating them again, and records only what is new.
"""

from __future__ import annotations

import math
import time
from collections import deque
from collections.abc import Callable, Generator, Iterable
from dataclasses import dataclass, field, replace
from typing import Any, Protocol

import numpy as np

from tol_controller.body import Body
from tol_controller.brain import Brain
from tol_evolution.fitness import FitnessParams, score_path, target_point
from tol_sim.trial import STATUS_INVALID, STATUS_OK, TrialOutcome, TrialRunner

PHASE_INHERITED, PHASE_LEARNING = "inherited", "learning"
_LEARN, _BODY = 1, 2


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


@dataclass
class TrialScore:
    """One recorded trial: the key, the brain, the outcome and its equation-8 terms."""

    robot_id: int
    generation: int
    phase: str
    iteration: int
    candidate: int
    target_index: int
    direction: float
    weights: np.ndarray
    outcome: TrialOutcome
    beta: float = 0.0
    alpha: float = 0.0
    theta: float = 0.0
    gamma: float = 0.0
    fitness: float = 0.0

    @property
    def key(self) -> tuple[int, str, int, int, int]:
        return (self.robot_id, self.phase, self.iteration, self.candidate, self.target_index)


def score_batch(batch: Batch, outcomes: list[TrialOutcome],
                params: FitnessParams) -> list[TrialScore]:
    """Equation 8 for every trial of a batch (brain-major, as RunTrials returns them)."""
    if len(outcomes) != batch.size:
        raise ValueError(f"{batch.label}: {len(outcomes)} outcomes for {batch.size} trials")
    scores = []
    for k, out in enumerate(outcomes):
        b, t = divmod(k, len(batch.targets))
        phase = PHASE_INHERITED if (batch.iteration == 0 and b == 0) else PHASE_LEARNING
        s = TrialScore(batch.robot_id, batch.generation, phase, batch.iteration, b, t,
                       batch.directions[t], batch.brains[b].weights, out)
        if out.status == STATUS_OK and len(out.path) >= 2:
            ts = score_path(out.path[:, 1:3], batch.directions[t], params)
            s.beta, s.alpha, s.theta, s.gamma, s.fitness = (ts.beta, ts.alpha, ts.theta,
                                                            ts.gamma, ts.fitness)
        scores.append(s)
    return scores


def brain_fitness(scores: list[TrialScore], n_brains: int, n_targets: int) -> np.ndarray:
    """The robot-level fitness of each brain: the mean over the targets (the paper)."""
    f = np.array([s.fitness for s in scores]).reshape(n_brains, n_targets)
    return f.mean(axis=1)


@dataclass
class RobotResult:
    inherited_fitness: float
    learned_fitness: float
    inherited_weights: np.ndarray
    best_weights: np.ndarray
    assessments: int
    trials: int
    failure: str = ""

    @property
    def learning_delta(self) -> float:
        return self.learned_fitness - self.inherited_fitness


RobotTask = Generator[Batch, list[TrialScore], RobotResult]


class Backend(Protocol):
    """Runs batches. ``submit`` may only be called while ``free() > 0``."""

    def free(self) -> int: ...
    def submit(self, ticket: int, batch: Batch) -> None: ...
    def poll(self, timeout: float) -> list[tuple[int, list[TrialOutcome] | Exception, str]]:
        """Finished tickets: (ticket, outcomes or the error, worker name)."""
        ...


class InProcessBackend:
    """Runs each batch synchronously in this process (tests, benchmarks, debugging)."""

    def __init__(self, runner: TrialRunner, name: str = "in-process") -> None:
        self.runner, self.name = runner, name
        self._done: list[tuple[int, list[TrialOutcome] | Exception, str]] = []

    def free(self) -> int:
        return 1

    def submit(self, ticket: int, batch: Batch) -> None:
        outs = []
        for brain in batch.brains:
            for target in batch.targets:
                out = self.runner.run(batch.body, brain, target, batch.duration)
                out.extras["worker"] = self.name
                outs.append(out)
        self._done.append((ticket, outs, self.name))

    def poll(self, timeout: float) -> list[tuple[int, list[TrialOutcome] | Exception, str]]:
        done, self._done = self._done, []
        return done


@dataclass
class Progress:
    """What the periodic progress line reports."""

    generation: int = 0
    trials_done: int = 0
    trials_total: int = 0
    best: float = float("nan")
    mean: float = float("nan")
    started: float = field(default_factory=time.monotonic)
    replayed: int = 0

    def line(self) -> str:
        elapsed = time.monotonic() - self.started
        ran = self.trials_done - self.replayed
        rate = ran / elapsed if elapsed > 0 else 0.0
        left = self.trials_total - self.trials_done
        eta = left / rate if rate > 0 else float("inf")
        eta_s = f"{eta / 60:.1f} min" if math.isfinite(eta) else "?"
        return (f"gen {self.generation}: trials {self.trials_done}/{self.trials_total} "
                f"({rate:.1f}/s), best {self.best:.4f}, mean {self.mean:.4f}, ETA {eta_s}")


class Scheduler:
    """Drives robot tasks over a backend, keeping it busy; retries failed batches elsewhere.

    ``cache`` maps trial keys to recorded TrialScores (resume): a batch whose trials are all
    recorded is answered from it without running. ``on_scores`` records new trials;
    ``on_event`` records failures; ``progress`` is called now and then with a Progress.
    """

    def __init__(self, backend: Backend, fitness: FitnessParams,
                 on_scores: Callable[[list[TrialScore]], None],
                 on_event: Callable[[str, str, int | None, str], None],
                 cache: dict[tuple, TrialScore] | None = None,
                 max_retries: int = 5, progress: Callable[[], None] | None = None,
                 brains_per_request: int | None = None) -> None:
        self.backend, self.fitness = backend, fitness
        # Splitting a batch into requests of a few brains lets several workers share one
        # robot's learning iteration (the robots of a generation finish unevenly).
        self.brains_per_request = brains_per_request
        self.on_scores, self.on_event = on_scores, on_event
        self.cache = cache or {}
        self.max_retries = max_retries
        self.progress = progress
        self.trials_done = 0
        self.trials_replayed = 0

    def _cached(self, batch: Batch) -> list[TrialScore] | None:
        keys = []
        for b in range(len(batch.brains)):
            for t in range(len(batch.targets)):
                phase = PHASE_INHERITED if (batch.iteration == 0 and b == 0) else PHASE_LEARNING
                keys.append((batch.robot_id, phase, batch.iteration, b, t))
        if all(k in self.cache for k in keys):
            return [self.cache[k] for k in keys]
        return None

    def _parts(self, batch: Batch) -> list[Batch]:
        step = self.brains_per_request or len(batch.brains)
        if step >= len(batch.brains):
            return [batch]
        return [replace(batch, brains=batch.brains[k:k + step], first_brain=k)
                for k in range(0, len(batch.brains), step)]

    def run(self, tasks: dict[int, RobotTask]) -> dict[int, RobotResult]:
        results: dict[int, RobotResult] = {}
        queue: deque[tuple[int, Batch]] = deque()      # (batch id, part)
        attempts: dict[tuple[int, int], int] = {}
        in_flight: dict[int, tuple[int, Batch]] = {}
        # batch id -> [robot, whole batch, outcomes (None until its part is back), parts left]
        open_batches: dict[int, list[Any]] = {}
        tickets = iter(range(1 << 62))
        batch_ids = iter(range(1 << 62))

        def advance(robot: int, scores: list[TrialScore] | None) -> None:
            task = tasks[robot]
            while True:
                try:
                    batch = next(task) if scores is None else task.send(scores)
                except StopIteration as stop:
                    results[robot] = stop.value
                    return
                cached = self._cached(batch)
                if cached is None:
                    bid = next(batch_ids)
                    parts = self._parts(batch)
                    open_batches[bid] = [robot, batch, [None] * batch.size, len(parts)]
                    queue.extend((bid, part) for part in parts)
                    return
                self.trials_done += len(cached)
                self.trials_replayed += len(cached)
                scores = cached

        for robot in tasks:
            advance(robot, None)
        last_progress = time.monotonic()
        while queue or in_flight:
            while queue and self.backend.free() > 0:
                bid, part = queue.popleft()
                ticket = next(tickets)
                in_flight[ticket] = (bid, part)
                self.backend.submit(ticket, part)
            for ticket, outcome, worker in self.backend.poll(0.05):
                bid, part = in_flight.pop(ticket)
                robot, batch, outs, left = open_batches[bid]
                if isinstance(outcome, Exception):
                    key = (bid, part.first_brain)
                    attempts[key] = n = attempts.get(key, 0) + 1
                    self.on_event("worker_failed", worker, robot,
                                  f"{part.label}: {outcome} (attempt {n})")
                    if n > self.max_retries:
                        raise RuntimeError(f"{part.label} failed {n} times; last: {outcome}")
                    queue.appendleft((bid, part))
                    continue
                if len(outcome) != part.size:
                    raise RuntimeError(f"{part.label}: {len(outcome)} outcomes for "
                                       f"{part.size} trials")
                start = part.first_brain * len(batch.targets)
                outs[start:start + part.size] = outcome
                open_batches[bid][3] = left = left - 1
                if left:
                    continue
                del open_batches[bid]
                scores = score_batch(batch, outs, self.fitness)
                # A batch cut in two by a kill is run again whole; record only its new trials.
                self.on_scores([s for s in scores if s.key not in self.cache])
                self.trials_done += len(scores)
                advance(robot, scores)
            if self.progress and time.monotonic() - last_progress > 10.0:
                last_progress = time.monotonic()
                self.progress()
        return results


def learning_batches(robot_id: int, generation: int, body: Body, weights0: np.ndarray,
                     learn: bool, optimizer_factory: Callable[[np.ndarray], Any],
                     targets: list[tuple[float, float]], directions: list[float],
                     duration: float) -> RobotTask:
    """The assessment of one robot: its inherited brain alone (Evolution Only) or RevDEknn
    starting from it (Evolution + Learning). Yields batches, receives their scores."""
    n_t = len(targets)

    def batch(iteration: int, weights: Iterable[np.ndarray]) -> Batch:
        return Batch(robot_id, generation, iteration, body,
                     [Brain.from_weights(body, w) for w in weights], targets, directions,
                     duration)

    if not learn:
        scores = yield batch(0, [weights0])
        f = float(brain_fitness(scores, 1, n_t)[0])
        return RobotResult(f, f, weights0, weights0, 1, n_t, _failure(scores))
    opt = optimizer_factory(weights0)
    iteration = 0
    assessments = 0
    while not opt.done:
        xs = opt.ask()
        scores = yield batch(iteration, list(xs))
        assessments += len(xs)
        failure = _failure(scores)
        if failure and iteration == 0:
            # A body that cannot be simulated learns nothing: fitness 0, reason recorded.
            return RobotResult(0.0, 0.0, weights0, weights0, assessments, assessments * n_t,
                               failure)
        opt.tell(brain_fitness(scores, len(xs), n_t))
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
