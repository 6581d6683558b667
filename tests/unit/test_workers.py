"""RosWorkers, the ROS backend, against fake service clients: answers, refusals, broken
answers, a worker that hangs and one that dies. The worker processes are real (``sleep``), so
death and the kill of a hung worker are real; the service calls are not, so every path runs in
milliseconds and without DDS. The real thing over DDS: tests/integration/test_experiment.py."""

from __future__ import annotations

import subprocess
import time

import numpy as np
import pytest
from tol_msgs.msg import PathSample, TrialResult, WorkerStatus
from tol_msgs.srv import RunTrials

from tol_controller.body import parse_body
from tol_controller.brain import Brain
from tol_evolution.ros.workers import (
    BrokenAnswer,
    RosWorkers,
    WorkerError,
    _Worker,
    settings_problem,
)
from tol_evolution.run.assessment import Batch
from tol_evolution.run.scheduler import NotServed, Rerouted
from tol_sim.outcome import STATUS_INVALID, STATUS_OK

BODY = parse_body({"type": "core", "children": {"left": {"type": "hinge"}}}, name="one-hinge")


class FakeFuture:
    def __init__(self, request):
        self.request, self._result, self.cancelled = request, None, False

    def done(self) -> bool:
        return self._result is not None

    def result(self):
        return self._result

    def cancel(self) -> None:
        self.cancelled = True


class FakeClient:
    def __init__(self, name: str):
        self.name, self.futures = name, []

    def service_is_ready(self) -> bool:
        return True

    def call_async(self, request) -> FakeFuture:
        self.futures.append(FakeFuture(request))
        return self.futures[-1]


class FakeNode:
    def __init__(self):
        self.clients, self.destroyed, self.warnings, self.infos = [], [], [], []
        self.subscriptions = {}
        self.services: dict[str, float] = {}  # worker name -> when its service shows up

    def get_service_names_and_types(self):
        now = time.monotonic()
        return [(f"{name}/run_trials", ["tol_msgs/srv/RunTrials"])
                for name, since in self.services.items() if now >= since]

    def create_client(self, _type, name):
        self.clients.append(FakeClient(name))
        return self.clients[-1]

    def destroy_client(self, client) -> None:
        self.destroyed.append(client.name)

    def create_subscription(self, _type, topic, callback, _qos):
        self.subscriptions[topic] = callback
        return topic

    def destroy_subscription(self, topic) -> None:
        self.destroyed.append(topic)
        del self.subscriptions[topic]

    def report(self, worker: str, steps: int) -> None:
        """What a sim_node's worker_status would deliver."""
        self.subscriptions[f"{worker}/worker_status"](WorkerStatus(node=worker, steps=steps))

    def get_logger(self):
        node = self

        class Log:
            def warning(self, text):
                node.warnings.append(text)

            def info(self, text):
                node.infos.append(text)

        return Log()


class SleepWorkers(RosWorkers):
    """Workers whose process is `sleep` instead of sim_node."""

    def _start(self, w: _Worker) -> None:
        w.process = subprocess.Popen(["sleep", "60"], start_new_session=True)
        w.ready = False


def batch(n_brains: int = 1) -> Batch:
    brains = [Brain.from_weights(BODY, np.full(Brain.size_for(BODY), 0.1 * k))
              for k in range(n_brains)]
    return Batch(3, 0, 0, BODY, brains, [(10.0, 0.0), (-5.0, 8.66)], [0.0, 2.09], 1.0)


def answer(request: RunTrials.Request, n: int | None = None) -> RunTrials.Response:
    req = request.request
    samples = round(req.duration / 0.2) + 1
    results = [TrialResult(id=req.id, brain_index=b, target=t, status=TrialResult.STATUS_OK,
                           sample_period=0.2, worker="/w", path=[
                               PathSample(t=0.2 * j, x=0.1 * j, y=0.0, heading=0.0)
                               for j in range(samples)])
               for b in range(len(req.brains)) for t in req.targets]
    return RunTrials.Response(ok=True, results=results[:n] if n is not None else results)


def poll_until(pool: RosWorkers, count: int, timeout: float = 5.0) -> list:
    done, end = [], time.monotonic() + timeout
    while len(done) < count and time.monotonic() < end:
        done += pool.poll(0.01)
    return done


@pytest.fixture
def pool():
    workers = SleepWorkers(FakeNode(), min_timeout=0.3, spin=lambda node, t: time.sleep(t))
    workers.spawn(2, [], prefix="/w")
    workers.wait_ready(timeout=1.0)
    yield workers
    workers.close()


def test_discovery_waits_for_min_workers_whose_services_show_up_late():
    node = FakeNode()
    now = time.monotonic()
    node.services = {"/host_a_0": now, "/host_b_0": now + 0.6}  # b's data comes in late
    quick = RosWorkers(node, spin=lambda node, t: time.sleep(t))
    assert quick.discover(wait=0.1) == ["/host_a_0"]  # no minimum: the first scan is all
    patient = RosWorkers(node, spin=lambda node, t: time.sleep(t))
    assert patient.discover(wait=0.1, min_workers=2, timeout=5.0) == ["/host_a_0",
                                                                       "/host_b_0"]
    assert time.monotonic() - now < 3.0  # it stops waiting once both are found


class SlowSettingsNode(FakeNode):
    """Its workers' get_parameters services show up ``late`` s after it is made (discovery
    through a server, a loaded host), then answer ``answer``."""

    def __init__(self, late: float, answer):
        super().__init__()
        self.late, self.answer, self.made = late, answer, time.monotonic()

    def create_client(self, _type, name):
        client = super().create_client(_type, name)
        if name.endswith("/get_parameters"):
            client.service_is_ready = lambda: time.monotonic() - self.made > self.late

            def call_async(request):
                fut = FakeFuture(request)
                fut._result = self.answer
                return fut

            client.call_async = call_async
        return client


def test_a_worker_whose_settings_come_in_late_is_asked_again_not_left_out():
    node = SlowSettingsNode(late=0.8, answer=values(240.0))
    node.services = {"/host_b_0": 0.0}
    pool = RosWorkers(node, spin=lambda node, t: time.sleep(t))
    pool.settings_timeout = 0.3
    assert pool.discover(wait=0.1, expected={"physics_rate": 240.0}, min_workers=1,
                         timeout=5.0) == ["/host_b_0"]
    assert [w for w in node.warnings if "/host_b_0 not used yet" in w and "asking again" in w]
    assert pool.left_out == [] and "worker /host_b_0: its settings read at last" in node.infos


def test_a_worker_whose_settings_never_come_is_named_when_discovery_gives_up():
    node = SlowSettingsNode(late=1e9, answer=values(240.0))
    node.services = {"/host_b_0": 0.0}
    pool = RosWorkers(node, spin=lambda node, t: time.sleep(t))
    pool.settings_timeout = 0.2
    with pytest.raises(WorkerError, match=r"found 0 of the 1 workers asked for in 1 s of "
                                          r"discovery: none; left out: /host_b_0"):
        pool.discover(wait=0.1, expected={"physics_rate": 240.0}, min_workers=1, timeout=1.0)
    assert len([w for w in node.warnings if "not used yet" in w]) == 1   # said once


def test_discovery_short_of_min_workers_says_what_it_found():
    node = FakeNode()
    node.services = {"/host_a_0": 0.0}
    pool = RosWorkers(node, spin=lambda node, t: time.sleep(t))
    with pytest.raises(WorkerError, match=r"found 1 of the 3 workers asked for in 0.5 s of "
                                          r"discovery: /host_a_0"):
        pool.discover(wait=0.1, min_workers=3, timeout=0.5)


def test_an_answer_becomes_the_outcomes_in_request_order(pool):
    b = batch(2)
    pool.submit(7, b)
    fut = pool.workers[0].client.futures[0]
    assert [p.x for p in fut.request.request.targets] == [10.0, -5.0]
    fut._result = answer(fut.request)
    [(ticket, outs, worker)] = poll_until(pool, 1)
    assert (ticket, worker) == (7, "/w_0")
    assert len(outs) == 4 and all(o.status == STATUS_OK for o in outs)
    assert outs[1].target == (-5.0, 8.66) and outs[0].path.shape == (6, 4)


def test_a_refused_request_gives_invalid_trials_carrying_the_reason(pool):
    pool.submit(1, batch())
    fut = pool.workers[0].client.futures[0]
    fut._result = RunTrials.Response(ok=False, error="body: modules[1] is not a module",
                                     refusal=RunTrials.Response.REFUSED_INVALID)
    [(_, outs, _)] = poll_until(pool, 1)
    assert [o.status for o in outs] == [STATUS_INVALID] * 2
    assert all("modules[1]" in o.error for o in outs)


def limit_refusal() -> RunTrials.Response:
    return RunTrials.Response(ok=False, refusal=RunTrials.Response.REFUSED_LIMIT,
                              error="request 'robot-3' refused: duration: 30 s, more than "
                                    "max_duration (10 s)")


def test_a_request_beyond_a_workers_limits_goes_elsewhere_and_the_worker_is_left_out(pool):
    """Not trials that cannot run (a worker with higher limits runs them): NotServed for the
    refused request and the worker's other one, and the worker gets no more work."""
    for ticket in range(3):
        pool.submit(ticket, batch())             # /w_0 gets 0 and 2, /w_1 gets 1
    small = pool.workers[0]
    small.client.futures[0]._result = limit_refusal()
    done = poll_until(pool, 2)
    assert sorted(t for t, _, _ in done) == [0, 2]
    assert all(isinstance(e, NotServed) and w == "/w_0" for _, e, w in done)
    assert any("max_duration (10 s)" in str(e) for _, e, _ in done)
    assert small.client.futures[1].cancelled and not small.calls
    assert any("/w_0 not used" in m and "beyond its limits" in m for m in pool.node.warnings)
    assert pool.free() == 1                      # /w_1 alone: one of its two slots taken
    pool.submit(3, batch())
    assert len(pool.workers[1].calls) == 2 and not small.calls


def test_when_every_worker_refuses_the_runs_requests_as_beyond_its_limits_the_run_stops(pool):
    pool.submit(0, batch())
    pool.submit(1, batch())
    for w in pool.workers:
        w.client.futures[0]._result = limit_refusal()
    with pytest.raises(WorkerError, match=r"no worker can serve this run's requests: none is "
                                          r"left \(the last, /w_1: it refused a request as "
                                          r"beyond its limits: "):
        poll_until(pool, 2)


def values(*vs):
    from rcl_interfaces.msg import ParameterValue
    from rcl_interfaces.srv import GetParameters

    out = []
    for v in vs:
        if isinstance(v, bool):
            out.append(ParameterValue(type=1, bool_value=v))
        elif isinstance(v, int):
            out.append(ParameterValue(type=2, integer_value=v))
        elif isinstance(v, float):
            out.append(ParameterValue(type=3, double_value=v))
        else:
            out.append(ParameterValue(type=4, string_value=v))
    return GetParameters.Response(values=out)


def test_a_found_worker_must_have_the_runs_settings_and_limits_that_allow_its_requests():
    expected = {"physics_rate": 240.0, "integrator": "rk4"}
    needs = {"max_duration": 30.0, "max_targets": 3, "max_request_seconds": 90.0}
    fits = values(240.0, "rk4", 3600.0, 100, 36000.0)
    assert settings_problem(expected, fits, needs) == ""
    assert settings_problem(expected, values(240.0, "rk4", 30.0, 3, 90.0), needs) == ""
    assert settings_problem(expected, values(120.0, "rk4", 3600.0, 100, 36000.0), needs) == (
        "physics_rate is 120.0, the run needs 240.0")
    assert settings_problem(expected, values(240.0, "rk4", 10.0, 100, 36000.0), needs) == (
        "its max_duration is 10.0, below the 30 the run's requests need")
    assert settings_problem(expected, values(240.0, "rk4", 3600.0, 2, 36000.0), needs) == (
        "its max_targets is 2, below the 3 the run's requests need")
    assert "max_request_seconds is 60.0" in settings_problem(
        expected, values(240.0, "rk4", 3600.0, 100, 60.0), needs)
    assert "max_duration is 'long'" in settings_problem(
        expected, values(240.0, "rk4", "long", 100, 36000.0), needs)
    assert settings_problem(expected, values(240.0, "rk4"), needs) == (
        "it answered 2 of 5 settings")   # a RunTrials server without the limit parameters


def test_a_broken_answer_is_a_failure_for_the_scheduler_to_retry(pool):
    pool.submit(1, batch())
    fut = pool.workers[0].client.futures[0]
    fut._result = answer(fut.request, n=1)          # 1 result for 2 trials
    [(_, error, worker)] = poll_until(pool, 1)
    assert isinstance(error, WorkerError) and "1 results for 2 trials" in str(error)
    assert worker == "/w_0"


@pytest.mark.parametrize(("edit", "problem"), [
    (lambda rs: setattr(rs[1].target, "x", 9.0), "result 1 of robot-3/iter-0/brains-0-1: it "
                                                 "is brain 0 toward (9.0, 8.66), the request's "
                                                 "is brain 0 toward (-5.0, 8.66)"),
    (lambda rs: setattr(rs[2], "brain_index", 0), "result 2 of robot-3/iter-0/brains-0-1: it "
                                                  "is brain 0"),
    (lambda rs: setattr(rs[0].path[3], "x", float("nan")), "its path is not finite"),
    (lambda rs: rs[0].path.pop(), "5 path samples for a ok trial of 1 s"),
    (lambda rs: setattr(rs[0].path[2], "t", 0.5), "not every sample period from t = 0"),
    (lambda rs: setattr(rs[0], "sample_period", 0.1), "sample period 0.1 s, not 0.2 s"),
])
def test_an_answer_that_is_not_what_a_sim_node_gives_is_a_failure_to_retry(pool, edit,
                                                                           problem):
    """A worker of another version, a broken one or an impostor: its paths are not recorded,
    the request goes to another worker."""
    pool.submit(1, batch(2))
    fut = pool.workers[0].client.futures[0]
    fut._result = answer(fut.request)
    edit(fut._result.results)
    [(_, error, _)] = poll_until(pool, 1)
    assert isinstance(error, WorkerError) and problem in str(error), str(error)


def test_a_worker_answering_garbage_is_dropped_before_it_can_end_the_run(pool):
    """It answers at once, so it is always the least busy: counted as failed attempts, its
    broken answers would draw every retry of a batch and end the run after max_retries. They
    are not counted (BrokenAnswer is Rerouted: served badly, not "not served"), and after two
    in a row the worker is no longer used."""
    bad, good = pool.workers
    for ticket in range(2):
        pool.submit(ticket, batch())             # 0 -> /w_0, 1 -> /w_1
    bad.client.futures[0]._result = answer(bad.client.futures[0].request, n=1)
    [(_, first, _)] = poll_until(pool, 1)
    assert isinstance(first, BrokenAnswer) and isinstance(first, Rerouted)
    assert isinstance(first, WorkerError) and not isinstance(first, NotServed)
    assert not bad.unfit                         # one broken answer: still used
    pool.submit(2, batch())                      # the least busy: /w_0 again
    bad.client.futures[1]._result = answer(bad.client.futures[1].request, n=1)
    [(_, second, worker)] = poll_until(pool, 1)
    assert isinstance(second, BrokenAnswer) and worker == "/w_0"
    assert bad.unfit.startswith("its last 2 answers were broken (the last: 1 results for 2")
    pool.submit(3, batch())
    assert len(good.calls) == 2 and not bad.calls


def test_a_good_answer_between_broken_ones_keeps_the_worker(pool):
    w = pool.workers[0]
    for k in range(3):                            # broken, good, broken: never two in a row
        pool.submit(k, batch())                   # both idle: the first worker takes it
        fut = w.client.futures[-1]
        fut._result = answer(fut.request, n=None if k == 1 else 1)
        poll_until(pool, 1)
    assert len(w.client.futures) == 3 and not w.unfit and w.broken == 1


def test_requests_go_to_the_least_busy_worker_up_to_the_depth(pool):
    for ticket in range(4):
        pool.submit(ticket, batch())
    assert [len(w.calls) for w in pool.workers] == [2, 2]
    assert pool.free() == 0


def test_a_hung_worker_times_out_is_killed_and_started_again_under_a_new_name(pool):
    pool.submit(1, batch())
    hung = pool.workers[0]
    old_process = hung.process
    [(ticket, error, worker)] = poll_until(pool, 1)
    assert ticket == 1 and worker == "/w_0"
    assert isinstance(error, WorkerError) and "timed out" in str(error)
    assert old_process.poll() is not None                     # killed
    assert hung.name == "/w_0_r1" and hung.process.poll() is None
    assert hung.client.name == "/w_0_r1/run_trials"
    assert "/w_0/run_trials" in pool.node.destroyed
    assert hung.client.futures == [] and hung.calls == {}


def test_a_dead_worker_fails_its_requests_at_once_and_is_restarted(pool):
    pool.submit(1, batch())
    pool.submit(2, batch())
    victim = pool.workers[0] if pool.workers[0].calls else pool.workers[1]
    tickets = set(victim.calls)
    victim.process.kill()
    victim.process.wait()
    done = poll_until(pool, len(tickets), timeout=0.2)        # well before any deadline
    assert {t for t, _, _ in done} == tickets
    assert all(isinstance(e, WorkerError) and "died" in str(e) for _, e, _ in done)
    assert victim.name.endswith("_r1") and victim.process.poll() is None
    assert any("is gone" in w for w in pool.node.warnings)


def test_a_worker_that_reports_progress_is_never_killed_for_its_deadline(pool):
    """Watched by worker_status: a slow worker whose steps keep growing keeps its request
    long past the deadline (0.3 s here); once its steps stop, it is hung after stall_timeout."""
    pool.stall_timeout, pool.seconds_per_sim_second = 0.5, 0.001     # deadline: min_timeout
    pool.submit(1, batch())
    w = pool.workers[0]
    start, steps = time.monotonic(), 0
    while time.monotonic() - start < 1.5:                  # 5x the deadline
        steps += 24
        pool.node.report(w.name, steps)
        assert pool.poll(0.05) == []
    assert w.calls and w.name == "/w_0"
    stalled = time.monotonic()
    for _ in range(5):                                      # alive, but no progress
        pool.node.report(w.name, steps)
    [(ticket, error, worker)] = poll_until(pool, 1)
    detected = time.monotonic() - stalled
    assert ticket == 1 and worker == "/w_0"
    assert "made no progress for" in str(error) and "stall_timeout 0.5 s" in str(error)
    assert 0.4 < detected < 1.5
    assert w.name == "/w_0_r1" and "/w_0/worker_status" in pool.node.destroyed
    assert "/w_0_r1/worker_status" in pool.node.subscriptions and not w.heard


def test_a_silent_worker_that_reported_before_is_hung_after_stall_timeout(pool):
    pool.stall_timeout, pool.seconds_per_sim_second = 1.0, 0.001   # deadline: min_timeout
    w = pool.workers[1]
    pool.node.report(w.name, 100)
    pool.submit(1, batch())
    assert pool.workers[0].calls                           # the least busy goes first
    pool.submit(2, batch())
    assert 2 in w.calls
    done = poll_until(pool, 1, timeout=0.7)
    assert [t for t, _, _ in done] == [1]                  # never heard: its deadline, 0.3 s
    assert "reports no worker_status" in str(done[0][1])
    done = poll_until(pool, 1)
    assert [t for t, _, _ in done] == [2] and "no progress" in str(done[0][1])


def test_workers_started_for_a_run_get_limits_that_allow_its_requests():
    """A run's own sim_nodes are started with the limits its requests need where those are
    above a sim_node's defaults (here 150 targets of 3600 s); found ones are checked against
    the same needs."""
    from tol_evolution.ros.evolution_node import worker_needs, worker_params
    from tol_evolution.run.config import load_config

    quick = load_config("quick")
    assert worker_needs(quick) == {"max_duration": 30.0, "max_brains": 1, "max_targets": 3,
                                   "max_request_seconds": 90.0}
    limits = ("max_duration", "max_brains", "max_targets", "max_request_seconds")
    assert not [p for p in worker_params(quick) if p.startswith(limits)]
    wide = load_config({"base": "quick", "trial": {
        "duration": 3600.0, "target_directions_deg": [2.4 * k for k in range(150)]}})
    assert [p for p in worker_params(wide) if p.startswith(limits)] == [
        "max_targets:=150", "max_request_seconds:=540000.0"]


class AnsweringClient(FakeClient):
    """Answers every request at once: a full path per trial, or with ``broken`` one result
    short (what a worker of another version or a broken one might send)."""

    def __init__(self, name: str, broken: bool):
        super().__init__(name)
        self.broken = broken

    def call_async(self, request) -> FakeFuture:
        fut = super().call_async(request)
        n = len(request.request.brains) * len(request.request.targets)
        fut._result = answer(request, n=n - 1 if self.broken else None)
        return fut


def run_over(bad: str | None):
    """Three learning robots, the Scheduler over two answering workers (``bad`` broken)."""
    from tol_evolution.optim.revde import RevDEkNN, RevDEParams
    from tol_evolution.run.assessment import learning_batches
    from tol_evolution.run.fitness import FitnessParams
    from tol_evolution.run.scheduler import Scheduler

    node = FakeNode()
    node.create_client = lambda _type, name: AnsweringClient(name, broken=bad is not None
                                                             and name.startswith(bad + "/"))
    workers = SleepWorkers(node, spin=lambda node, t: time.sleep(t))
    workers.spawn(2, [], prefix="/w")
    workers.wait_ready(timeout=1.0)
    events, scores = [], []
    try:
        params = RevDEParams(population=4, iterations=2)
        tasks = {r: learning_batches(
            r, 0, BODY, np.full(Brain.size_for(BODY), 0.1 * r), True,
            lambda x0, r=r: RevDEkNN(x0, np.random.default_rng([5, r]), params),
            [(10.0, 0.0), (-5.0, 8.66)], [0.0, 2.09], 1.0) for r in (1, 2, 3)}
        scheduler = Scheduler(workers, FitnessParams(), scores.extend,
                              lambda *event: events.append(event), max_retries=1,
                              brains_per_request=1)
        results = scheduler.run(tasks)
    finally:
        workers.close()
    return results, scores, events, workers


def test_a_run_with_a_worker_answering_garbage_ends_over_the_good_one():
    """The end to end of the case above: the Scheduler (max_retries 1) over RosWorkers, one
    worker answering every request at once with a result short, one good: the run ends as
    over two good workers, the bad one dropped after two answers."""
    reference, ref_scores, ref_events, _ = run_over(None)
    results, scores, events, workers = run_over("/w_0")
    assert {r: x.learned_fitness for r, x in results.items()} == {
        r: x.learned_fitness for r, x in reference.items()}
    assert len(scores) == len(ref_scores) and not ref_events
    assert {s.key for s in scores} == {s.key for s in ref_scores}
    assert workers.workers[0].unfit.startswith("its last 2 answers were broken")
    assert len(events) == 2 and all(e[1] == "/w_0" for e in events)
