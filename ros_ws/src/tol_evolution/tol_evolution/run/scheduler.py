"""Running robot assessments over a backend: the Scheduler, the TrialBackend protocol and the
in-process backend. No rclpy and no pybullet here (the ROS backend is tol_evolution.ros.workers;
the in-process backend is handed a tol_sim TrialRunner).

The Scheduler keeps every worker of the backend busy: it advances each robot's task
(run/assessment.py) to its next batch, cuts a batch into requests of a few brains when asked
(so several workers share one robot's learning iteration), sends the requests, puts the parts
of a batch back together, scores it and hands the scores back to the task. A request that
fails goes back to the front of the queue and to another worker, up to ``max_retries`` times;
one the backend hands back Rerouted goes back too, and does not count as an attempt: the
worker did not serve it (NotServed: beyond that worker's limits, or the backend stopped using
the worker) or served it with an answer that cannot be used (the ROS backend's BrokenAnswer).

Determinism: the tasks do not depend on the order batches finish in (each robot's task sees only
its own batches, in order), so results do not depend on the number of workers.
"""

from __future__ import annotations

import math
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any, Protocol

from tol_evolution.bag.records import EVENT_WORKER_FAILED
from tol_evolution.results.scores import RobotResult, TrialScore
from tol_evolution.run.assessment import Batch, RobotTask, score_batch
from tol_evolution.run.fitness import FitnessParams
from tol_sim.outcome import TrialOutcome

Finished = tuple[int, "list[TrialOutcome] | Exception", str]


class TrialsFailed(RuntimeError):
    """A request failed on more than ``max_retries`` workers in a row (or a backend answered
    with the wrong number of outcomes): the run cannot go on; the message names the batch."""


class Rerouted(Exception):
    """A backend's answer that says a request must go to another worker, without counting as a
    failed attempt: what happened says nothing of the trials, only of that worker. A backend
    left with no worker that can serve raises instead of answering Rerouted for ever."""


class NotServed(Rerouted):
    """A request a worker did not serve: it declined it without trying (beyond that worker's
    limits), or the backend withdrew it from a worker it no longer uses."""


class TrialBackend(Protocol):
    """Runs batches of trials (a RunTrials request each) for the Scheduler: the in-process
    backend below, the ROS workers (ros/workers.py), a campaign's share of one
    (run/campaign.py). ``submit`` may only be called while ``free() > 0``."""

    def free(self) -> int: ...
    def submit(self, ticket: int, batch: Batch) -> None: ...
    def poll(self, timeout: float) -> list[Finished]:
        """Finished tickets: (ticket, outcomes or the error, worker name)."""
        ...


class InProcessBackend:
    """Runs each batch synchronously in this process (tests, benchmarks, debugging)."""

    def __init__(self, runner: Any, name: str = "in-process") -> None:
        """``runner``: a tol_sim.trial.TrialRunner (anything with its ``run``)."""
        self.runner, self.name = runner, name
        self._done: list[Finished] = []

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

    def poll(self, timeout: float) -> list[Finished]:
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
        scores = (f"best {self.best:.4f}, mean {self.mean:.4f}" if math.isfinite(self.best)
                  else "no robot scored yet")  # no generation has finished yet
        return (f"gen {self.generation}: trials {self.trials_done}/{self.trials_total} "
                f"({rate:.1f}/s), {scores}, ETA {eta_s}")


@dataclass
class _OpenBatch:
    """A batch sent out in parts: whose it is, its outcomes so far, the parts still out."""

    robot: int
    batch: Batch
    outcomes: list[TrialOutcome | None]
    parts_left: int


class Scheduler:
    """Drives robot tasks over a backend, keeping it busy; retries failed batches elsewhere.

    ``cache`` maps trial keys to recorded TrialScores (resume): a batch whose trials are all
    recorded is answered from it without running. ``on_scores`` records new trials;
    ``on_event`` records failures; ``progress`` is called about every 10 s.
    """

    def __init__(self, backend: TrialBackend, fitness: FitnessParams,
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
        keys = batch.keys()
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
        """Run every task to its end and return each robot's result (by robot id).

        The loop: advance every task to its first batch; then, until nothing is queued or out,
        fill the backend's free slots from the queue, collect finished requests, and when the
        last part of a batch is back, score it, record the new trials and advance its task.
        A task whose batch is wholly in the cache advances at once without running anything.
        Raises TrialsFailed when a request failed more than ``max_retries`` times or a backend
        answered with the wrong number of outcomes."""
        self._results: dict[int, RobotResult] = {}
        self._tasks = tasks
        self._queue: deque[tuple[int, Batch]] = deque()          # (batch id, part)
        self._open: dict[int, _OpenBatch] = {}
        self._attempts: dict[tuple[int, int], int] = {}
        self._batch_ids = iter(range(1 << 62))
        in_flight: dict[int, tuple[int, Batch]] = {}              # ticket -> (batch id, part)
        tickets = iter(range(1 << 62))
        for robot in tasks:
            self._advance(robot, None)
        last_progress = time.monotonic()
        while self._queue or in_flight:
            while self._queue and self.backend.free() > 0:
                ticket = next(tickets)
                in_flight[ticket] = self._queue.popleft()
                self.backend.submit(ticket, in_flight[ticket][1])
            for ticket, outcome, worker in self.backend.poll(0.05):
                bid, part = in_flight.pop(ticket)
                self._collect(bid, part, outcome, worker)
            if self.progress and time.monotonic() - last_progress > 10.0:
                last_progress = time.monotonic()
                self.progress()
        return self._results

    def _advance(self, robot: int, scores: list[TrialScore] | None) -> None:
        """Send a task its scores and queue its next batch (answered from the cache when every
        trial of it is recorded); store its result when it ends."""
        task = self._tasks[robot]
        while True:
            try:
                batch = next(task) if scores is None else task.send(scores)
            except StopIteration as stop:
                self._results[robot] = stop.value
                return
            cached = self._cached(batch)
            if cached is None:
                bid = next(self._batch_ids)
                parts = self._parts(batch)
                self._open[bid] = _OpenBatch(robot, batch, [None] * batch.size, len(parts))
                self._queue.extend((bid, part) for part in parts)
                return
            self.trials_done += len(cached)
            self.trials_replayed += len(cached)
            scores = cached

    def _collect(self, bid: int, part: Batch, outcome: list[TrialOutcome] | Exception,
                 worker: str) -> None:
        """Take one finished request: retry it if it failed, else store its outcomes and, with
        the batch complete, score it, record its new trials and advance its task."""
        ob = self._open[bid]
        if isinstance(outcome, Rerouted):
            self.on_event(EVENT_WORKER_FAILED, worker, ob.robot,
                          f"{part.label}: {outcome} (not served: sent to another worker)")
            self._queue.appendleft((bid, part))
            return
        if isinstance(outcome, Exception):
            key = (bid, part.first_brain)
            self._attempts[key] = n = self._attempts.get(key, 0) + 1
            self.on_event(EVENT_WORKER_FAILED, worker, ob.robot,
                          f"{part.label}: {outcome} (attempt {n})")
            if n > self.max_retries:
                raise TrialsFailed(f"{part.label} failed {n} times; last: {outcome}")
            self._queue.appendleft((bid, part))
            return
        if len(outcome) != part.size:
            raise TrialsFailed(f"{part.label}: {len(outcome)} outcomes for {part.size} "
                               f"trials")
        start = part.first_brain * len(ob.batch.targets)
        ob.outcomes[start:start + part.size] = outcome
        ob.parts_left -= 1
        if ob.parts_left:
            return
        del self._open[bid]
        scores = score_batch(ob.batch, ob.outcomes, self.fitness)
        # A batch cut in two by a kill is run again whole; record only its new trials.
        self.on_scores([s for s in scores if s.key not in self.cache])
        self.trials_done += len(scores)
        self._advance(ob.robot, scores)
