"""Unit tests for tol_evolution.run.assessment and run.scheduler: scoring batches, the robot
assessment state machine (learning_batches), and the Scheduler's retries and resume cache --
over fake backends that answer instantly, so no physics and no ROS (one InProcessBackend test
runs pybullet)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tol_controller.body import parse_body
from tol_controller.brain import Brain
from tol_evolution.optim.revde import RevDEkNN, RevDEParams
from tol_evolution.results.scores import PHASE_INHERITED, PHASE_LEARNING, RobotResult, TrialScore
from tol_evolution.run.assessment import Batch, brain_fitness, learning_batches, score_batch
from tol_evolution.run.fitness import FitnessParams, score_path, target_point
from tol_evolution.run.scheduler import (
    InProcessBackend,
    NotServed,
    Progress,
    Rerouted,
    Scheduler,
)
from tol_sim.outcome import STATUS_INVALID, STATUS_OK, STATUS_UNSTABLE, TrialOutcome
from tol_sim.trial import TrialRunner

BODY = parse_body({"type": "core", "children": {
    "left": {"type": "hinge", "children": {"front": {"type": "brick"}}},
    "right": {"type": "hinge", "children": {"front": {"type": "brick"}}}}}, name="two-legs")
D = Brain.size_for(BODY)
DIRECTIONS = [0.0, 2 * math.pi / 3, 4 * math.pi / 3]
TARGETS = [target_point(d, 10.0) for d in DIRECTIONS]
PARAMS = FitnessParams(min_progress=0.0)
REVDE = RevDEParams(population=4, iterations=2)


def weights0(robot: int) -> np.ndarray:
    return np.random.default_rng([5, robot]).uniform(-1.0, 1.0, D)


def walk(brain: Brain, target: tuple[float, float]) -> TrialOutcome:
    """A made-up but deterministic trial: a straight walk whose heading error and length
    depend on the weights, so every brain scores differently."""
    w = brain.weights
    heading = math.atan2(target[1], target[0]) + 0.4 * math.tanh(w.sum())
    length = 0.5 + float(np.abs(w).sum())
    s = np.linspace(0.0, 1.0, 11)[:, None]
    path = np.hstack([s * 2.0, s * length * math.cos(heading), s * length * math.sin(heading),
                      np.full_like(s, heading)])
    return TrialOutcome(path, target, sim_time=2.0)


def invalid(brain: Brain, target: tuple[float, float]) -> TrialOutcome:
    return TrialOutcome(np.zeros((0, 4)), target, STATUS_INVALID, "cannot build this body")


def outcomes_of(batch: Batch, trial=walk) -> list[TrialOutcome]:
    return [trial(b, t) for b in batch.brains for t in batch.targets]


def make_batch(n_brains: int = 3, iteration: int = 0, robot: int = 7) -> Batch:
    rng = np.random.default_rng(iteration)
    brains = [Brain.from_weights(BODY, rng.uniform(-1, 1, D)) for _ in range(n_brains)]
    return Batch(robot, 2, iteration, BODY, brains, TARGETS[:2], DIRECTIONS[:2], 2.0)


def tasks(robots=(1, 2, 3), learn: bool = True, generation: int = 0) -> dict:
    return {r: learning_batches(
        r, generation, BODY, weights0(r), learn,
        lambda x0, r=r: RevDEkNN(x0, np.random.default_rng([9, r]), REVDE),
        TARGETS, DIRECTIONS, 2.0) for r in robots}


def drive(task, answer=outcomes_of) -> tuple[list[Batch], RobotResult]:
    """Run one robot task by hand: every batch answered by ``answer``, scored."""
    batches = []
    batch = next(task)
    while True:
        batches.append(batch)
        try:
            batch = task.send(score_batch(batch, answer(batch), PARAMS))
        except StopIteration as stop:
            return batches, stop.value


class FakeBackend:
    """Answers batches with ``walk`` at the next poll; can fail submissions on purpose and
    answer in reverse order. Records every submission."""

    def __init__(self, capacity: int = 2, fail_first: bool = False, fail_always: bool = False,
                 reverse: bool = False, decline: int = 0,
                 decline_as: type[Rerouted] = NotServed) -> None:
        self.capacity, self.fail_first, self.fail_always = capacity, fail_first, fail_always
        self.reverse = reverse
        self.decline = decline                    # answer decline_as to the first N requests
        self.decline_as = decline_as
        self.submitted: list[str] = []            # labels (a part of a batch has its own)
        self.batches: list[tuple[int, int]] = []  # (robot, iteration) of each submission
        self.brains = 0
        self._pending: list = []

    def free(self) -> int:
        return self.capacity - len(self._pending)

    def submit(self, ticket: int, batch: Batch) -> None:
        assert self.free() > 0, "submit while the backend is busy"
        first = batch.label not in self.submitted
        self.submitted.append(batch.label)
        self.batches.append((batch.robot_id, batch.iteration))
        self.brains += len(batch.brains)
        if self.decline > 0:
            self.decline -= 1
            self._pending.append((ticket, self.decline_as("beyond max_duration (10 s)"),
                                  "sim_small"))
        elif self.fail_always or (self.fail_first and first):
            self._pending.append((ticket, RuntimeError("worker died"), "sim_flaky"))
        else:
            self._pending.append((ticket, outcomes_of(batch), "sim_ok"))

    def poll(self, timeout: float):
        done, self._pending = self._pending, []
        return done[::-1] if self.reverse else done


class Recorder:
    """on_scores / on_event callbacks that keep what they were given."""

    def __init__(self) -> None:
        self.calls: list[list[TrialScore]] = []
        self.events: list[tuple] = []

    def on_scores(self, scores: list[TrialScore]) -> None:
        self.calls.append(list(scores))

    def on_event(self, kind: str, worker: str, robot: int | None, detail: str) -> None:
        self.events.append((kind, worker, robot, detail))

    @property
    def scores(self) -> dict[tuple, TrialScore]:
        return {s.key: s for call in self.calls for s in call}

    def count(self) -> int:
        return sum(len(call) for call in self.calls)


def run_scheduler(backend, cache=None, robots=(1, 2, 3), learn=True, **kw):
    rec = Recorder()
    sched = Scheduler(backend, PARAMS, rec.on_scores, rec.on_event, cache=cache, **kw)
    results = sched.run(tasks(robots, learn))
    return results, rec, sched


def assert_same_results(a: dict[int, RobotResult], b: dict[int, RobotResult]) -> None:
    assert sorted(a) == sorted(b)
    for robot in a:
        x, y = a[robot], b[robot]
        assert (x.inherited_fitness, x.learned_fitness, x.assessments, x.trials, x.failure) == (
            y.inherited_fitness, y.learned_fitness, y.assessments, y.trials, y.failure), robot
        assert np.array_equal(x.inherited_weights, y.inherited_weights)
        assert np.array_equal(x.best_weights, y.best_weights)


def score_values(scores: dict[tuple, TrialScore]) -> dict[tuple, tuple]:
    return {k: (s.fitness, s.beta, s.alpha, s.theta, s.gamma, tuple(s.weights))
            for k, s in scores.items()}


# --- score_batch and brain_fitness ---------------------------------------------------------

def test_score_batch_is_brain_major_with_keys_weights_and_directions():
    batch = make_batch(3)
    outcomes = outcomes_of(batch)
    scores = score_batch(batch, outcomes, PARAMS)
    assert len(scores) == 6
    for k, s in enumerate(scores):
        b, t = divmod(k, 2)
        assert (s.robot_id, s.generation, s.iteration, s.candidate, s.target_index) == (
            7, 2, 0, b, t)
        assert s.outcome is outcomes[k]
        assert s.direction == DIRECTIONS[t]
        assert np.array_equal(s.weights, batch.brains[b].weights)
        expected = score_path(outcomes[k].path[:, 1:3], DIRECTIONS[t], PARAMS)
        assert (s.beta, s.alpha, s.theta, s.gamma, s.fitness) == (
            expected.beta, expected.alpha, expected.theta, expected.gamma, expected.fitness)
    assert len({s.key for s in scores}) == 6


def test_only_candidate_0_of_iteration_0_is_the_inherited_brain():
    first = score_batch(make_batch(3, iteration=0), outcomes_of(make_batch(3, 0)), PARAMS)
    assert [s.phase for s in first] == [PHASE_INHERITED] * 2 + [PHASE_LEARNING] * 4
    later = score_batch(make_batch(3, iteration=1), outcomes_of(make_batch(3, 1)), PARAMS)
    assert {s.phase for s in later} == {PHASE_LEARNING}


def test_unstable_invalid_and_too_short_trials_score_zero():
    batch = make_batch(2)
    good = outcomes_of(batch)
    assert all(score_batch(batch, good, PARAMS)[k].fitness > 0 for k in range(4))
    unstable = TrialOutcome(good[0].path, TARGETS[0], STATUS_UNSTABLE, "NaN state at t = 1 s")
    broken = TrialOutcome(np.zeros((0, 4)), TARGETS[1], STATUS_INVALID, "bad brain")
    one_sample = TrialOutcome(good[2].path[:1], TARGETS[0], STATUS_OK)
    scores = score_batch(batch, [unstable, broken, one_sample, good[3]], PARAMS)
    for s in scores[:3]:
        assert (s.beta, s.alpha, s.theta, s.gamma, s.fitness) == (0.0,) * 5
    assert scores[3].fitness > 0


@pytest.mark.parametrize("n", [0, 5, 7])
def test_score_batch_refuses_a_wrong_number_of_outcomes(n):
    batch = make_batch(3)
    outcomes = (outcomes_of(batch) * 2)[:n]
    with pytest.raises(ValueError, match=r"robot-7/iter-0\S*: .* for 6 trials"):
        score_batch(batch, outcomes, PARAMS)


def test_brain_fitness_is_the_mean_over_targets_of_each_brain():
    batch = make_batch(2)
    scores = score_batch(batch, outcomes_of(batch), PARAMS)
    for s, f in zip(scores, [1.0, 2.0, -3.0, 0.5]):
        s.fitness = f
    assert brain_fitness(scores, 2, 2).tolist() == [1.5, -1.25]
    with pytest.raises(ValueError):
        brain_fitness(scores, 3, 2)


# --- learning_batches ----------------------------------------------------------------------

def test_evolution_only_assesses_the_inherited_brain_once():
    w0 = weights0(4)
    batches, result = drive(learning_batches(4, 3, BODY, w0, False, None, TARGETS, DIRECTIONS,
                                             2.0))
    assert len(batches) == 1
    batch = batches[0]
    assert (batch.robot_id, batch.generation, batch.iteration, batch.duration) == (4, 3, 0, 2.0)
    assert len(batch.brains) == 1 and np.array_equal(batch.brains[0].weights, w0)
    assert batch.targets == TARGETS and batch.directions == DIRECTIONS
    expected = float(brain_fitness(score_batch(batch, outcomes_of(batch), PARAMS), 1, 3)[0])
    assert expected > 0
    assert result.inherited_fitness == result.learned_fitness == expected
    assert result.learning_delta == 0.0
    assert (result.assessments, result.trials, result.failure) == (1, 3, "")
    assert np.array_equal(result.best_weights, w0)


def test_learning_runs_1_plus_iterations_batches_and_counts_assessments():
    w0 = weights0(5)
    made = []

    def factory(x0):
        made.append(RevDEkNN(x0, np.random.default_rng(3), REVDE))
        return made[-1]

    batches, result = drive(learning_batches(5, 0, BODY, w0, True, factory, TARGETS,
                                             DIRECTIONS, 2.0))
    assert len(made) == 1 and np.array_equal(made[0].x0, w0)
    assert [b.iteration for b in batches] == list(range(1 + REVDE.iterations))
    assessed = sum(len(b.brains) for b in batches)
    assert assessed == REVDE.population * (1 + REVDE.iterations) == made[0].evaluations
    assert result.assessments == assessed
    assert result.trials == assessed * len(TARGETS)
    assert np.array_equal(batches[0].brains[0].weights, w0)
    # Inherited: candidate 0 of the first batch; learned: the best brain assessed.
    per_brain = {}
    for b in batches:
        f = brain_fitness(score_batch(b, outcomes_of(b), PARAMS), len(b.brains), 3)
        for brain, value in zip(b.brains, f):
            per_brain[tuple(brain.weights)] = float(value)
    assert result.inherited_fitness == per_brain[tuple(w0)]
    assert result.learned_fitness == max(per_brain.values())
    assert per_brain[tuple(result.best_weights)] == result.learned_fitness
    assert result.learning_delta == result.learned_fitness - result.inherited_fitness >= 0
    assert result.failure == ""


@pytest.mark.parametrize("learn", [False, True])
def test_body_that_cannot_be_simulated_scores_zero_with_a_reason(learn):
    factory = lambda x0: RevDEkNN(x0, np.random.default_rng(1), REVDE)  # noqa: E731
    batches, result = drive(learning_batches(6, 0, BODY, weights0(6), learn, factory, TARGETS,
                                             DIRECTIONS, 2.0),
                            answer=lambda b: outcomes_of(b, invalid))
    assert len(batches) == 1
    n = len(batches[0].brains)
    assert n == (REVDE.population if learn else 1)
    assert (result.inherited_fitness, result.learned_fitness) == (0.0, 0.0)
    assert result.failure == "cannot build this body"
    assert (result.assessments, result.trials) == (n, n * len(TARGETS))


def test_a_few_invalid_trials_are_not_a_failed_body():
    def some_invalid(batch):
        outs = outcomes_of(batch)
        outs[0] = invalid(batch.brains[0], batch.targets[0])
        return outs

    factory = lambda x0: RevDEkNN(x0, np.random.default_rng(1), REVDE)  # noqa: E731
    batches, result = drive(learning_batches(6, 0, BODY, weights0(6), True, factory, TARGETS,
                                             DIRECTIONS, 2.0), answer=some_invalid)
    assert len(batches) == 1 + REVDE.iterations
    assert result.failure == "" and result.learned_fitness > 0


# --- Scheduler: retries --------------------------------------------------------------------

def test_failed_batches_are_retried_and_give_the_same_results():
    reference, ref_rec, _ = run_scheduler(FakeBackend())
    flaky = FakeBackend(fail_first=True)
    results, rec, sched = run_scheduler(flaky)
    batches = set(flaky.submitted)
    assert len(batches) == len(set(flaky.batches)) == 3 * (1 + REVDE.iterations)
    assert all(flaky.submitted.count(label) == 2 for label in batches)
    assert len(rec.events) == len(batches)
    for kind, worker, robot, detail in rec.events:
        assert (kind, worker) == ("worker_failed", "sim_flaky")
        assert detail.startswith(f"robot-{robot}/iter-") and "worker died" in detail
    assert {detail.split(":")[0] for *_, detail in rec.events} == batches
    assert_same_results(results, reference)
    assert score_values(rec.scores) == score_values(ref_rec.scores)
    assert rec.count() == ref_rec.count() == len(rec.scores)  # each trial recorded once
    assert sched.trials_done == rec.count()


def test_results_do_not_depend_on_the_order_batches_finish():
    reference, ref_rec, _ = run_scheduler(FakeBackend(capacity=1))
    results, rec, _ = run_scheduler(FakeBackend(capacity=3, reverse=True))
    assert_same_results(results, reference)
    assert score_values(rec.scores) == score_values(ref_rec.scores)


def test_batches_split_into_one_brain_requests_give_the_same_results():
    reference, ref_rec, _ = run_scheduler(FakeBackend())
    flaky = FakeBackend(capacity=3, fail_first=True, reverse=True)
    results, rec, _ = run_scheduler(flaky, brains_per_request=1)
    brains = 3 * REVDE.population * (1 + REVDE.iterations)
    # Every request is one brain; each failed once and was sent again alone.
    assert len(flaky.submitted) == 2 * brains and flaky.brains == 2 * brains
    assert len(set(flaky.submitted)) == brains
    assert len(rec.events) == brains
    assert_same_results(results, reference)
    assert score_values(rec.scores) == score_values(ref_rec.scores)
    assert rec.count() == ref_rec.count()


def test_scheduler_gives_up_after_max_retries_naming_the_batch():
    backend = FakeBackend(fail_always=True)
    rec = Recorder()
    sched = Scheduler(backend, PARAMS, rec.on_scores, rec.on_event, max_retries=2)
    with pytest.raises(RuntimeError, match=r"robot-1/iter-0\S* failed 3 times"):
        sched.run(tasks((1,)))
    assert backend.batches == [(1, 0)] * 3
    assert [e[0] for e in rec.events] == ["worker_failed"] * 3
    assert rec.calls == []


@pytest.mark.parametrize("rerouted", [NotServed, Rerouted])
def test_a_request_rerouted_goes_elsewhere_without_counting_as_an_attempt(rerouted):
    """More answers of one batch that send it elsewhere (not served, or any Rerouted: a
    broken answer) than max_retries allows failures: none is a failed attempt, so the run
    ends, with the same results, and each is recorded."""
    reference, ref_rec, _ = run_scheduler(FakeBackend(), robots=(1,))
    backend = FakeBackend(capacity=1, decline=4, decline_as=rerouted)
    results, rec, _ = run_scheduler(backend, robots=(1,), max_retries=2)
    assert backend.batches[:5] == [(1, 0)] * 5       # the first batch, declined 4 times
    assert [e[:2] for e in rec.events] == [("worker_failed", "sim_small")] * 4
    assert all("not served" in e[3] and "max_duration" in e[3] for e in rec.events)
    assert_same_results(results, reference)
    assert score_values(rec.scores) == score_values(ref_rec.scores)


# --- Scheduler: the resume cache -----------------------------------------------------------

def test_fully_cached_run_submits_nothing_and_records_nothing():
    reference, ref_rec, _ = run_scheduler(FakeBackend())
    cache = ref_rec.scores
    backend = FakeBackend()
    results, rec, sched = run_scheduler(backend, cache=dict(cache))
    assert backend.submitted == []
    assert rec.calls == [] and rec.events == []
    assert_same_results(results, reference)
    assert sched.trials_done == sched.trials_replayed == len(cache)


def test_batch_half_in_the_cache_runs_whole_but_records_only_the_missing_trials():
    reference, ref_rec, _ = run_scheduler(FakeBackend())
    cache = ref_rec.scores
    in_batch = sorted(k for k in cache if k[0] == 2 and k[2] == 1)
    assert len(in_batch) == REVDE.population * len(TARGETS)
    missing = in_batch[: len(in_batch) // 2]
    for key in missing:
        del cache[key]
    backend = FakeBackend()
    results, rec, sched = run_scheduler(backend, cache=cache)
    assert backend.batches == [(2, 1)]
    assert backend.brains == REVDE.population  # the whole batch
    assert sorted(s.key for call in rec.calls for s in call) == missing
    assert score_values(rec.scores) == score_values({k: ref_rec.scores[k] for k in missing})
    assert_same_results(results, reference)
    assert sched.trials_done == len(ref_rec.scores)
    assert sched.trials_replayed == len(ref_rec.scores) - len(in_batch)


def test_evolution_only_robots_replay_from_the_cache_too():
    reference, ref_rec, _ = run_scheduler(FakeBackend(), learn=False)
    assert ref_rec.count() == 3 * len(TARGETS)
    backend = FakeBackend()
    results, rec, _ = run_scheduler(backend, cache=ref_rec.scores, learn=False)
    assert backend.submitted == [] and rec.calls == []
    assert_same_results(results, reference)


# --- InProcessBackend ----------------------------------------------------------------------

def test_in_process_backend_runs_a_batch_brain_major_and_tags_its_worker():
    brains = [Brain.from_weights(BODY, weights0(r)) for r in (1, 2)]
    batch = Batch(1, 0, 0, BODY, brains, TARGETS[:2], DIRECTIONS[:2], 0.6)
    runner = TrialRunner()
    backend = InProcessBackend(runner, name="worker-7")
    assert backend.free() > 0
    backend.submit(42, batch)
    done = backend.poll(0.0)
    assert backend.poll(0.0) == []
    assert [(ticket, worker) for ticket, _, worker in done] == [(42, "worker-7")]
    outs = done[0][1]
    assert len(outs) == batch.size == 4
    for k, out in enumerate(outs):
        b, t = divmod(k, 2)
        assert out.status == STATUS_OK
        assert out.extras["worker"] == "worker-7"
        assert out.target == TARGETS[t]
        direct = runner.run(BODY, brains[b], TARGETS[t], 0.6)
        assert np.array_equal(out.path, direct.path)
    assert not np.array_equal(outs[0].path, outs[2].path)  # two brains, two gaits
    scores = score_batch(batch, outs, PARAMS)
    assert [s.candidate for s in scores] == [0, 0, 1, 1]


def test_the_progress_line_says_when_no_robot_has_a_score_yet():
    early = Progress(generation=0, trials_done=30, trials_total=3240)
    assert "no robot scored yet" in early.line() and "nan" not in early.line()
    later = Progress(generation=2, trials_done=1638, trials_total=3240, best=0.0333, mean=0.0097)
    assert "gen 2: trials 1638/3240 (" in later.line()
    assert "best 0.0333, mean 0.0097, ETA" in later.line()
