"""A fake backend of many workers, for measuring the orchestrator at scale (the scheduler and
campaign-gain benchmarks): FakeWorkers speaks the Scheduler's TrialBackend protocol with no
physics, only time, and answers with synthetic outcomes of the right shape.

Also here: the synthetic paths, the serialised RunTrials answers the fake can hand out (as a
sim_node sends them), an example batch, and the options of the fake workers (declared once for
both benchmarks).
"""

from __future__ import annotations

import argparse
import hashlib
import heapq
import itertools
import math
import time

import numpy as np

from benchmarks.common import TRIAL_SECONDS, example_robot, option
from tol_controller.brain import Brain
from tol_evolution.run.assessment import Batch, directions_and_targets
from tol_evolution.run.fitness import TARGET_DIRECTIONS_DEG, TARGET_DISTANCE
from tol_evolution.run.scheduler import Finished
from tol_sim.outcome import SAMPLE_PERIOD, TrialOutcome

# A 50 s trial at ~150x real time (an evolved 10-module body runs at ~106x, the example robots at
# 100-400x: see ./scripts/bench speed): the wall time a worker spends on one trial, before jitter.
FAKE_SPEEDUP = 150.0


def add_fake_worker_options(parser: argparse.ArgumentParser, workers: list[int]) -> None:
    """The worker counts to measure (default ``workers``) and how the fake workers behave."""
    parser.add_argument("--workers", type=int, nargs="+", default=workers, metavar="W",
                        help="fake worker counts, one row each")
    option(parser, "--jitter", 0.25, "sigma of the log-normal trial-time jitter")
    option(parser, "--depth", 2, "requests in flight per worker, as RosWorkers")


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
    """The Scheduler's TrialBackend protocol over ``workers`` simulated workers: no physics,
    only time. Like RosWorkers, each worker holds up to ``depth`` requests and runs them one after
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
        self._paths = {TRIAL_SECONDS: synthetic_paths(64, TRIAL_SECONDS)}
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
    body, brain = example_robot("spider")
    directions, targets = directions_and_targets(list(TARGET_DIRECTIONS_DEG), TARGET_DISTANCE)
    return Batch(0, 0, 0, body, [brain] * brains, targets, directions, duration)
