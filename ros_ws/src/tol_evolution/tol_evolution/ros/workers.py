"""Simulator workers over ROS: a TrialBackend for the Scheduler that sends each batch of trials to
an idle ``sim_node`` (service ``run_trials``) and keeps every worker busy.

Workers are either started here (``spawn``: ``sim_node`` processes in namespaces
``/tol_worker_<pid>_<k>`` with ``live:=false``) or discovered on the ROS graph (any node serving a
tol_msgs/srv/RunTrials service in the domain: other machines included -- DDS is the
distributed layer). A batch whose worker dies, times out or answers with an error goes back to
the Scheduler, which sends it to another worker and records the failure; a worker that was
spawned here and died is started again. A worker is watched by the progress it reports on
``worker_status`` (hung after 10 s without, see RosWorkers), not by the trial duration.
"""

from __future__ import annotations

import os
import signal
import subprocess
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from geometry_msgs.msg import Point
from rcl_interfaces.srv import GetParameters
from rclpy import spin_once
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from tol_msgs.msg import TrialRequest, WorkerStatus
from tol_msgs.srv import RunTrials

from tol_controller.messages import body_to_msg, brain_to_msg
from tol_controller.processes import signal_group, stop_groups
from tol_evolution.run.assessment import Batch
from tol_evolution.run.scheduler import NotServed, Rerouted
from tol_sim.outcome import SAMPLE_PERIOD, STATUS_INVALID, TrialOutcome, outcome_from_result
from tol_sim.worker_pool import start_worker

SERVICE_TYPE = "tol_msgs/srv/RunTrials"


class WorkerError(RuntimeError):
    """A batch that a worker could not answer (died, timed out, broke the protocol)."""


class BrokenAnswer(WorkerError, Rerouted):
    """A worker's answer that is not what a sim_node gives (wrong count, order, paths): the
    worker served the request, badly. It is Rerouted: the request goes to another worker
    without counting as a failed attempt -- a worker answering garbage at once would otherwise
    draw every retry of a batch and end the run -- and after BROKEN_ANSWERS in a row the worker
    is no longer used."""


# Broken answers in a row after which a worker is no longer used.
BROKEN_ANSWERS = 2


def batch_request(batch: Batch) -> RunTrials.Request:
    req = RunTrials.Request()
    req.request = TrialRequest(id=batch.label, body=body_to_msg(batch.body),
                               brains=[brain_to_msg(b) for b in batch.brains],
                               targets=[Point(x=float(x), y=float(y)) for x, y in batch.targets],
                               duration=float(batch.duration))
    return req


def outcomes_from(batch: Batch, response: RunTrials.Response) -> list[TrialOutcome]:
    """Trial outcomes of a response. A refused request (the worker says the body or brain
    cannot be simulated) becomes invalid trials carrying the reason: fitness 0, recorded. A
    request refused as beyond the worker's own limits says nothing of the trials (a worker
    with higher limits runs them): NotServed, so it goes to another worker."""
    if not response.ok and response.refusal == RunTrials.Response.REFUSED_LIMIT:
        raise NotServed(response.error)
    if not response.ok:
        return [TrialOutcome(np.zeros((0, 4)), target, STATUS_INVALID, response.error,
                             extras={"worker": ""})
                for _ in batch.brains for target in batch.targets]
    if len(response.results) != batch.size:
        raise WorkerError(f"{len(response.results)} results for {batch.size} trials")
    outcomes = [outcome_from_result(r) for r in response.results]
    for k, (r, out) in enumerate(zip(response.results, outcomes, strict=True)):
        if problem := result_problem(batch, k, r.brain_index, out):
            raise WorkerError(f"result {k} of {batch.label}: {problem}")
    return outcomes


def result_problem(batch: Batch, k: int, brain_index: int, out: TrialOutcome) -> str:
    """What is wrong with the k-th result of a worker's answer to ``batch`` ('' if nothing):
    a worker of another version, a broken one or an impostor on the graph must not slip a
    path into the run that its own sim_node would not give."""
    n_t = len(batch.targets)
    if brain_index != k // n_t or out.target != tuple(batch.targets[k % n_t]):
        return (f"it is brain {brain_index} toward {out.target}, the request's is brain "
                f"{k // n_t} toward {tuple(batch.targets[k % n_t])}")
    if out.sample_period != SAMPLE_PERIOD:
        return f"sample period {out.sample_period!r} s, not {SAMPLE_PERIOD:g} s"
    full = round(batch.duration / SAMPLE_PERIOD) + 1
    path = out.path
    if not np.isfinite(path).all():
        return "its path is not finite"
    if len(path) > full or (out.ok and len(path) != full):
        return f"{len(path)} path samples for a {out.status} trial of {batch.duration:g} s"
    if len(path) and np.abs(path[:, 0] - SAMPLE_PERIOD * np.arange(len(path))).max() > 1e-6:
        return "its path samples are not every sample period from t = 0"
    return ""


@dataclass
class _Check:
    """A worker found on the graph whose settings are being read."""

    since: float
    client: object = None
    future: object = None


def settings_problem(expected: dict[str, Any], response: Any,
                     needs: dict[str, float] | None = None) -> str:
    """What differs between the settings a run needs and a worker's parameters (a
    GetParameters response for the names of ``expected`` then of ``needs``, in their order),
    '' when nothing does. ``expected`` values must be equal; ``needs`` are the least a
    worker's limits must allow (max_duration >= the run's trial duration, ...)."""
    needs = needs or {}
    names = [*expected, *needs]
    values = list(getattr(response, "values", []) or [])
    if len(values) != len(names):
        return f"it answered {len(values)} of {len(names)} settings"
    for name, v in zip(names, values, strict=True):
        got = {1: v.bool_value, 2: v.integer_value, 3: v.double_value,
               4: v.string_value}.get(v.type)
        number = got is not None and not isinstance(got, (str, bool))
        if name in needs:
            if not (number and float(got) >= float(needs[name])):
                return (f"its {name} is {got!r}, below the {needs[name]:g} the run's requests "
                        f"need")
            continue
        want = expected[name]
        same = (number and not isinstance(want, str) and float(got) == float(want)) or (
            got == want)
        if not same:
            return f"{name} is {got!r}, the run needs {want!r}"
    return ""


@dataclass
class _Call:
    future: object
    deadline: float
    batch: Batch


@dataclass
class _Worker:
    name: str                      # namespace, e.g. /tol_worker_0
    client: object
    process: subprocess.Popen | None = None
    calls: dict = field(default_factory=dict)   # ticket -> _Call, requests in flight
    ready: bool = False
    restarts: int = 0
    params: list[str] = field(default_factory=list)
    base: str = ""                 # the name it was first started under
    status_sub: object = None
    heard: bool = False            # it has reported on worker_status: watched by progress
    steps: int = -1                # physics steps it last reported
    progress_at: float = 0.0       # when its report last changed (monotonic)
    heard_at: float = 0.0          # when it last reported at all
    busy_since: float = 0.0        # when its oldest request in flight was sent
    away: bool = False             # found on the graph, then silent: unused until heard again
    unfit: str = ""                # why it is no longer used: it refused the run's requests as
                                   # beyond its limits, or its answers are broken
    broken: int = 0                # broken answers in a row

    def __post_init__(self) -> None:
        self.base = self.base or self.name


def _spin_once(node: Node, timeout: float) -> None:
    spin_once(node, timeout_sec=timeout)


class RosWorkers:
    """sim_node workers as the Scheduler's TrialBackend.

    ``node`` makes the service clients and is spun by ``spin(node, timeout)`` (rclpy's
    spin_once; tests pass their own).

    Hung workers. A sim_node reports on ``<ns>/worker_status`` every second the physics steps
    it has simulated. A worker with requests in flight whose steps have not moved for
    ``stall_timeout`` s (10 s) -- stopped, deadlocked, or its host unreachable -- is declared
    hung: worst-case detection time stall_timeout + one status period + one poll (~11 s),
    whatever the trial duration. A worker that never reports (another RunTrials server) is
    judged by a deadline instead: ``min_timeout`` or 10x its expected time at
    ``seconds_per_sim_second`` of wall time per simulated second, whichever is longer, counted
    from when the requests queued before it on that worker should be done.
    """

    def __init__(self, node: Node, seconds_per_sim_second: float = 0.05,
                 min_timeout: float = 60.0, depth: int = 2,
                 spin: Callable[[Node, float], None] = _spin_once,
                 stall_timeout: float = 10.0) -> None:
        self.node = node
        self._spin = spin
        # Requests in flight per worker: with 2, a worker starts its next batch while the
        # experiment is still scoring and recording the last one.
        self.depth = depth
        self.workers: list[_Worker] = []
        self.seconds_per_sim_second = seconds_per_sim_second
        self.min_timeout = min_timeout
        self.stall_timeout = stall_timeout
        self._done: list[tuple[int, list[TrialOutcome] | Exception, str]] = []
        self.log_dir: str | os.PathLike | None = None
        # Discovery (see discover): what workers must be set to, the ones being checked, the
        # ones left out, and how often the graph is looked at again while the run goes.
        self._expected: dict[str, Any] = {}
        self._needs: dict[str, float] = {}
        self._checks: dict[str, _Check] = {}
        self._rejected: set[str] = set()
        # Found, but their settings could not be read in settings_timeout s (discovery through
        # a server, or a loaded host, can be slow): asked again at the next scan, not rejected.
        self._unread: set[str] = set()
        self.settings_timeout = 10.0
        self._looking = False
        self._last_scan = 0.0
        self.rediscover_every = 2.0
        self._started = False

    # -- pool -------------------------------------------------------------------------
    def _watch(self, w: _Worker) -> None:
        """Follow a worker's worker_status (see the class docstring)."""
        w.heard, w.steps = False, -1

        def on_status(msg: WorkerStatus, w: _Worker = w) -> None:
            steps = int(msg.steps)
            now = time.monotonic()
            if steps != w.steps or not w.heard:
                w.progress_at = now
            w.heard, w.steps, w.heard_at = True, steps, now

        w.status_sub = self.node.create_subscription(WorkerStatus, f"{w.name}/worker_status",
                                                     on_status, qos_profile_sensor_data)

    def spawn(self, count: int, params: list[str], prefix: str | None = None,
              log_dir: str | os.PathLike | None = None) -> None:
        """Start ``count`` sim_node workers named PREFIX_<k> (default /tol_worker_<pid>, so
        two experiments in one ROS domain never share workers); their output goes to
        LOG_DIR/<name>.log."""
        self.log_dir = log_dir
        prefix = prefix or f"/tol_worker_{os.getpid()}"
        for k in range(count):
            name = f"{prefix}_{k}"
            w = _Worker(name, self.node.create_client(RunTrials, f"{name}/run_trials"),
                        params=params)
            self._watch(w)
            self._start(w)
            self.workers.append(w)

    def _start(self, w: _Worker) -> None:
        w.process = start_worker(w.name, [a for p in w.params for a in ("-p", p)],
                                 self.log_dir or None)
        w.ready = False

    def discover(self, wait: float = 5.0, expected: dict[str, Any] | None = None,
                 keep_looking: bool = True, min_workers: int = 0,
                 timeout: float = 60.0, needs: dict[str, float] | None = None) -> list[str]:
        """Add the RunTrials services on the graph as workers (not started here: other
        processes, other hosts), and with ``keep_looking`` keep adding those that appear
        later, while the run goes (checked every ``rediscover_every`` s in ``poll``).

        Looks for ``wait`` s; with ``min_workers``, goes on looking until the pool (workers
        started here included) has that many, and raises WorkerError after ``timeout`` s if it
        has not: discovery data from other hosts can take seconds to arrive (more through a
        discovery server), and a run started on the first host found would leave the others
        idle until they join.

        ``expected`` (parameter name -> value: the run's physics and controller settings) is
        checked against each worker's own parameters before it is used: a worker simulating
        another world would give other results, so it is left out, with a warning naming the
        setting. ``needs`` (limit parameter -> the least the run's requests need, e.g.
        max_duration -> the trial duration) is checked with them: a worker whose limits would
        refuse the run's requests is left out too. Returns the names of all workers."""
        self._expected = dict(expected or {})
        self._needs = dict(needs or {})
        self._looking = keep_looking
        start = time.monotonic()
        end = start + wait
        while time.monotonic() < end:
            self._spin(self.node, 0.1)
        self._scan()
        checks_end, deadline = time.monotonic() + max(wait, 5.0), start + timeout
        while True:
            now = time.monotonic()
            short = len(self.workers) < min_workers
            if not ((self._checks and now < checks_end) or (short and now < deadline)):
                break
            if short and now - self._last_scan > 0.5:
                self._scan()
                checks_end = max(checks_end, now + 5.0)
            self._spin(self.node, 0.05)
            self._finish_checks()
        if len(self.workers) < min_workers:
            found = ", ".join(sorted(w.name for w in self.workers)) or "none"
            left_out = f"; left out: {', '.join(self.left_out)}" if self.left_out else ""
            raise WorkerError(f"found {len(self.workers)} of the {min_workers} workers asked "
                              f"for in {timeout:g} s of discovery: {found}{left_out}")
        return sorted(w.name for w in self.workers)

    @property
    def left_out(self) -> list[str]:
        """Workers found on the graph but not used (their settings or limits are not the
        run's, or could not be read yet; the log says why for each)."""
        return sorted(self._rejected | (self._unread - {w.name for w in self.workers}))

    def _scan(self) -> None:
        """Start checking every RunTrials service on the graph not known yet."""
        self._last_scan = time.monotonic()
        known = {w.name for w in self.workers} | set(self._checks) | self._rejected
        for service, types in self.node.get_service_names_and_types():
            if SERVICE_TYPE in types and service.endswith("/run_trials"):
                name = service[: -len("/run_trials")]
                if name not in known:
                    self._checks[name] = _Check(time.monotonic())

    def _finish_checks(self) -> None:
        """Advance the parameter checks of discovered workers; add those that pass."""
        now = time.monotonic()
        for name, check in list(self._checks.items()):
            if not self._expected and not self._needs:
                self._add_found(name)
                del self._checks[name]
                continue
            if check.client is None:
                check.client = self.node.create_client(GetParameters,
                                                       f"{name}/sim_node/get_parameters")
            if check.future is None and check.client.service_is_ready():
                check.future = check.client.call_async(
                    GetParameters.Request(names=[*self._expected, *self._needs]))
            if check.future is not None and check.future.done():
                problem = settings_problem(self._expected, check.future.result(), self._needs)
                self.node.destroy_client(check.client)
                del self._checks[name]
                if problem:
                    self._rejected.add(name)
                    self.node.get_logger().warning(f"worker {name} not used: {problem}")
                else:
                    self._add_found(name)
            elif now - check.since > self.settings_timeout:
                self.node.destroy_client(check.client)
                del self._checks[name]          # the next scan asks again
                if name not in self._unread:
                    self._unread.add(name)
                    self.node.get_logger().warning(
                        f"worker {name} not used yet: its settings could not be read in "
                        f"{self.settings_timeout:g} s (no {name}/sim_node/get_parameters "
                        f"service so far); asking again")

    def _add_found(self, name: str) -> None:
        if name in self._unread:
            self.node.get_logger().info(f"worker {name}: its settings read at last")
        w = _Worker(name, self.node.create_client(RunTrials, f"{name}/run_trials"))
        self._watch(w)
        self.workers.append(w)
        if self._started:
            self.node.get_logger().info(f"worker {name} joined")

    def wait_ready(self, timeout: float = 60.0) -> None:
        end = time.monotonic() + timeout
        while not all(w.client.service_is_ready() for w in self.workers):
            for w in self.workers:
                if w.process is not None and w.process.poll() is not None:
                    where = f" (see {self.log_dir})" if self.log_dir else ""
                    raise WorkerError(f"worker {w.name} exited with code "
                                      f"{w.process.returncode} while starting{where}")
            if time.monotonic() > end:
                missing = [w.name for w in self.workers if not w.client.service_is_ready()]
                raise WorkerError(f"workers not ready after {timeout:g} s: {missing}")
            self._spin(self.node, 0.1)
        for w in self.workers:
            w.ready = True
        self._started = True

    # -- TrialBackend -----------------------------------------------------------------
    def free(self) -> int:
        return sum(self.depth - len(w.calls) for w in self.workers if self._usable(w))

    def _usable(self, w: _Worker) -> bool:
        if w.unfit:
            return False
        if w.process is not None and w.process.poll() is not None:
            return False
        if w.process is None:
            # Found on the graph: one that went silent (its host gone) waits to be heard.
            silent = w.heard and time.monotonic() - w.heard_at > self.stall_timeout
            if silent and not w.away:
                w.away = True
                self.node.get_logger().warning(f"worker {w.name} went silent: not used until "
                                               f"it reports again")
            if w.away:
                if not w.heard or silent:
                    return False
                w.away = False
                self.node.get_logger().info(f"worker {w.name} is back")
        if not w.ready:
            w.ready = w.client.service_is_ready()
        return w.ready

    def submit(self, ticket: int, batch: Batch) -> None:
        w = min((w for w in self.workers if self._usable(w) and len(w.calls) < self.depth),
                key=lambda w: len(w.calls))
        timeout = max(self.min_timeout,
                      batch.size * batch.duration * self.seconds_per_sim_second * 10)
        if not w.calls:
            w.busy_since = time.monotonic()
        # A queued request waits for the ones before it on that worker.
        w.calls[ticket] = _Call(w.client.call_async(batch_request(batch)),
                                time.monotonic() + timeout * (len(w.calls) + 1), batch)

    def _fail_all(self, w: _Worker, error: Exception) -> None:
        for ticket, call in w.calls.items():
            call.future.cancel()
            self._done.append((ticket, error, w.name))
        w.calls.clear()

    def poll(self, timeout: float) -> list[tuple[int, list[TrialOutcome] | Exception, str]]:
        """Spin the node for up to ``timeout`` s and return the requests that finished since
        the last call: (ticket, outcomes, worker) for an answer, (ticket, WorkerError, worker)
        for a broken answer, a worker that died (its process exited) or one whose oldest
        request passed its deadline. A worker started here that died or hung is killed and
        started again under a new name; every request it held is returned as failed, for the
        Scheduler to send elsewhere."""
        self._spin(self.node, timeout)
        now = time.monotonic()
        if self._checks:
            self._finish_checks()
        if self._looking and now - self._last_scan > self.rediscover_every:
            self._scan()
        for w in self.workers:
            for ticket, call in list(w.calls.items()):
                if call.future.done():
                    del w.calls[ticket]
                    try:
                        self._done.append((ticket, outcomes_from(call.batch,
                                                                 call.future.result()), w.name))
                        w.broken = 0
                    except NotServed as exc:
                        self._done.append((ticket, exc, w.name))
                        self._unfit(w, f"it refused a request as beyond its limits: {exc}")
                        break              # its other requests were handed back with it
                    except Exception as exc:  # noqa: BLE001 - a broken answer is a failure
                        self._done.append((ticket, BrokenAnswer(f"bad answer: {exc}"), w.name))
                        w.broken += 1
                        if w.broken >= BROKEN_ANSWERS:
                            self._unfit(w, f"its last {w.broken} answers were broken (the "
                                           f"last: {exc})")
                            break
            dead = w.process is not None and w.process.poll() is not None
            if w.calls and dead:
                self._fail_all(w, WorkerError(f"worker {w.name} died (exit code "
                                              f"{w.process.returncode})"))
            elif w.calls and (why := self._hung(w, now)):
                self._fail_all(w, WorkerError(why))
                if w.process is not None:  # ours: it may hang; start a fresh one
                    self._kill(w)
                    dead = True
                else:                      # another host's: unused until it reports again
                    w.away, w.heard = True, False
                    self.node.get_logger().warning(f"{why}: not used until it reports again")
            if dead and w.process is not None:
                self._restart(w)
        done, self._done = self._done, []
        return done

    def _unfit(self, w: _Worker, why: str) -> None:
        """Stop using a worker that cannot serve the run (beyond its limits, or broken
        answers): its other requests go elsewhere, uncounted. WorkerError when no worker is
        left that might serve: the run cannot go on, and says why rather than wait."""
        if not w.unfit:
            w.unfit = why
            self.node.get_logger().warning(f"worker {w.name} not used: {why}")
        for ticket, call in w.calls.items():
            call.future.cancel()
            self._done.append((ticket, NotServed(f"worker {w.name} is not used: {why}"),
                               w.name))
        w.calls.clear()
        if all(x.unfit for x in self.workers):
            raise WorkerError(f"no worker can serve this run's requests: none is left (the last, "
                              f"{w.name}: {why}); start workers that fit the run (their "
                              f"settings, and limits that allow its requests)")

    def _hung(self, w: _Worker, now: float) -> str:
        """Why a worker with requests in flight counts as hung ('' when it does not)."""
        if w.heard:
            quiet = now - max(w.progress_at, w.busy_since)
            if quiet > self.stall_timeout:
                return (f"worker {w.name} made no progress for {quiet:.1f} s (hung or "
                        f"unreachable; stall_timeout {self.stall_timeout:g} s)")
            return ""
        if any(now > c.deadline for c in w.calls.values()):
            return f"worker {w.name} timed out (it reports no worker_status)"
        return ""

    def _restart(self, w: _Worker) -> None:
        """Start a dead worker again under a new name: the graph still lists the dead one's
        service for a while, and a request sent to it would be lost."""
        w.restarts += 1
        old = w.name
        w.name = f"{w.base}_r{w.restarts}"
        self.node.destroy_client(w.client)
        if w.status_sub is not None:
            self.node.destroy_subscription(w.status_sub)
        w.client = self.node.create_client(RunTrials, f"{w.name}/run_trials")
        self._watch(w)
        self.node.get_logger().warning(f"worker {old} is gone: starting {w.name}")
        self._start(w)

    def _kill(self, w: _Worker) -> None:
        if w.process is not None:
            signal_group(w.process, signal.SIGKILL)
            w.process.wait()

    def close(self) -> None:
        stop_groups((w.process for w in self.workers if w.process is not None), 10.0)
