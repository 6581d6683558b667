"""scheduler: can one orchestrator keep 64-256 workers busy? Scheduling, scoring and recording
at scale over a fake backend (FakeWorkers: a timer heap, 50 s trials at ``--speedup`` with
log-normal jitter, synthetic 251-sample paths, no physics).

Printed first, measured alone: what the fake backend sustains by itself, the ROS conversion
RosWorkers adds per trial, the bag writer's and reader's records/s. Then per worker count a
row each for one EvolutionRun, a Campaign over the SharedBackend, and (unless ``--no-ros``) the
same campaign with every answer decoded as RosWorkers does: worker utilisation, lag, the
orchestrator's CPU per trial. Then how much of that CPU the parts measured alone explain, and
(unless ``--top 0``) a cProfile of the largest campaign by component and function.
"""

from __future__ import annotations

import argparse
import gc
import itertools
import shutil
import tempfile
import time
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import Any

from benchmarks.common import TRIAL_SECONDS, option, quiet
from benchmarks.fake_workers import (
    FAKE_SPEEDUP,
    FakeWorkers,
    add_fake_worker_options,
    example_batch,
)
from benchmarks.scheduler_costs import recorder_costs, ros_conversion
from benchmarks.scheduler_profile import profile_report, profiled_campaign
from tol_evolution.run.campaign import Campaign
from tol_evolution.run.config import load_config
from tol_evolution.run.evolution import EvolutionRun
from tol_evolution.run.scheduler import TrialBackend

NAME = "scheduler"
DURATION = "~3.5 min"
MEASURES = ("the orchestrator at 64-256 fake workers: utilisation and CPU per trial of a run "
            "and a campaign, recorder records/s, ROS conversion, a profile")


def fake_alone(workers: int, trial_time: float, seconds: float, depth: int) -> str:
    """The fake backend driven by the thinnest loop (no scheduling, scoring or recording): what
    it sustains at ``workers`` and its own CPU per trial (must be far below the orchestrator's)."""
    backend = FakeWorkers(workers, trial_time, depth=depth)
    batch = example_batch(TRIAL_SECONDS)
    tickets = itertools.count()
    cpu0, t0 = time.process_time(), time.monotonic()
    while time.monotonic() - t0 < seconds:
        while backend.free() > 0:
            backend.submit(next(tickets), batch)
        backend.poll(0.05)
    t1, cpu = time.monotonic(), time.process_time() - cpu0
    n = backend.trials
    return (f"fake backend alone, {workers} workers x {depth} requests of 3 trials, "
            f"{seconds:g} s: {n / (t1 - t0):.0f} trials/s, utilisation "
            f"{backend.busy_between(t0, t1) / (workers * (t1 - t0)):.1%}, its CPU "
            f"{1e6 * backend.cpu / n:.0f} us/trial (with the driving loop "
            f"{1e6 * cpu / n:.0f} us/trial)")


@dataclass
class SchedRow:
    label: str
    workers: int
    runs: int
    trials: int
    wall: float
    busy: float                     # worker-seconds of trials
    util90: float                   # utilisation until 90 % of the trials were done
    lag: float                      # mean s from an answer being due to the orchestrator
    cpu: float                      # orchestrator CPU s (the fake backend's own excluded)
    trial_time: float

    @property
    def ideal(self) -> float:
        return self.busy / self.workers

    def line(self) -> str:
        demand = self.workers / self.trial_time
        return (f"{self.label:12} {self.workers:7d} {self.runs:4d} {self.trials:7d} "
                f"{self.wall:7.1f} {self.ideal:7.1f} {self.ideal / self.wall:6.1%} "
                f"{self.util90:6.1%} {1000 * self.lag:6.1f} {1000 * self.cpu / self.trials:8.2f} "
                f"{self.cpu / self.wall:5.2f} {self.trials / self.wall:8.0f} {demand:8.0f}")


SCHED_HEADER = (f"{'config':12} {'workers':>7} {'runs':>4} {'trials':>7} {'wall s':>7} "
                f"{'ideal s':>7} {'util':>6} {'util90':>6} {'lag ms':>6} {'CPU ms/t':>8} "
                f"{'cores':>5} {'trials/s':>8} {'demand/s':>8}")


def sched_configs(args: argparse.Namespace, workers: int) -> tuple[Any, Any]:
    """(one run's config, a campaign run's config) for ``workers``: both with 50 s trials and
    RevDEknn X = args.learn_population, g = args.learn_iterations. One run: a population of
    workers / 2 robots (X requests each: more than the workers' slots), workers / 4 offspring,
    one offspring generation. Campaign: quick-sized runs (12 + 6 robots)."""
    common = {"trial": {"duration": TRIAL_SECONDS}, "fitness": {"min_progress": 0.10},
              "learning": {"population": args.learn_population,
                           "iterations": args.learn_iterations}}
    one = load_config("quick", {**common, "evolution": {
        "population": max(4, workers // 2), "offspring": max(2, workers // 4),
        "generations": 1}})
    each = load_config("quick", {**common, "evolution": {
        "population": 12, "offspring": 6, "generations": 1}})
    return one, each


def campaign_reps(workers: int) -> int:
    """Seeds of both methods: a learning run asks for 120 requests at its start and 60 in its
    offspring generation (X = 10); a worker has 2 slots; so ~2-5x the slots."""
    return max(2, round(workers / 24))


def sched_measure(label: str, workers: int, runs: int, backend: FakeWorkers, go) -> SchedRow:
    """Run ``go()`` over ``backend`` and measure it."""
    gc.collect()
    cpu0, bcpu0, t0 = time.process_time(), backend.cpu, time.monotonic()
    go()
    t1 = time.monotonic()
    cpu = time.process_time() - cpu0 - (backend.cpu - bcpu0)
    t90 = backend.done_by(0.9)
    util90 = backend.busy_between(t0, t90) / (workers * (t90 - t0))
    return SchedRow(label, workers, runs, backend.trials, t1 - t0,
                    backend.busy_between(t0, t1), util90, backend.lag / len(backend.spans),
                    cpu, backend.trial_time)


def one_run(cfg, backend: TrialBackend, out: Path) -> None:
    EvolutionRun(cfg, "evolution_learning", 1, out, backend, log=quiet).run()


def campaign_run(cfg, reps: int, backend: TrialBackend, out: Path,
                 campaign_cls: type = Campaign) -> None:
    campaign_cls(cfg, ["evolution_learning", "evolution_only"], reps, out, backend,
                 log=quiet).run()


def measured_alone(args: argparse.Namespace, trial_time: float) -> tuple[dict[str, float], float]:
    """Print the parts measured alone; return the recorder's parts and the ROS conversion, s
    per trial."""
    print(f"scheduler at scale: fake workers ({args.depth} requests each, 1 brain x 3 targets "
          f"per request), 50 s trials at {args.speedup:g}x = {trial_time:.3f} s (log-normal "
          f"jitter sigma {args.jitter:g}), 251-sample paths; RevDEknn X = "
          f"{args.learn_population}, g = {args.learn_iterations}; bags written to a temp dir")
    print("  " + fake_alone(max(args.workers), trial_time, 3.0, args.depth))
    line, ros_cost = ros_conversion(TRIAL_SECONDS)
    print("  " + line)
    lines, parts = recorder_costs(args.records, TRIAL_SECONDS)
    for line in lines:
        print("  " + line)
    return parts, ros_cost


def print_legend(args: argparse.Namespace) -> None:
    reps = " / ".join(str(campaign_reps(w)) for w in args.workers)
    print(f"run = one EvolutionRun (evolution_learning, workers / 2 robots + workers / 4 "
          f"offspring); campaign = both methods x {reps} seeds (quick-sized runs: 12 + 6 "
          f"robots), every run at once over one SharedBackend; +ros = the same with every "
          f"answer deserialised and converted as RosWorkers does")
    print("ideal = worker-seconds of trials / workers; util = ideal / wall; util90 = the same "
          "until 90 % of the trials were done (no end tail); lag = answer due -> taken; CPU "
          "ms/t = orchestrator CPU per trial (fake backend excluded); cores = orchestrator "
          "CPU / wall; demand/s = workers / trial time")
    print(SCHED_HEADER, flush=True)


def rows_at(args: argparse.Namespace, w: int, trial_time: float, tmp: Path) -> SchedRow:
    """Print the rows at ``w`` workers (run, campaign, campaign+ros); return the last one."""
    one, each = sched_configs(args, w)
    reps = campaign_reps(w)
    configs = [("run", 1, False), ("campaign", 2 * reps, False)]
    if not args.no_ros:
        configs.append(("campaign+ros", 2 * reps, True))
    for label, runs, ros in configs:
        backend = FakeWorkers(w, trial_time, args.jitter, args.depth, seed=w, ros_answers=ros)
        out = tmp / f"{label}-{w}"
        if label == "run":
            go = partial(one_run, one, backend, out)
        else:
            go = partial(campaign_run, each, reps, backend, out)
        row = sched_measure(label, w, runs, backend, go)
        print(row.line(), flush=True)
        shutil.rmtree(out, ignore_errors=True)
    return row


def cpu_split_line(parts: dict[str, float], row: SchedRow) -> str:
    """The CPU per trial of ``row`` against the parts measured alone."""
    alone, per_trial = sum(parts.values()), row.cpu / row.trials
    return (f"CPU per trial of campaign+ros at {row.workers} workers, {1e3 * per_trial:.2f} ms: "
            f"measured alone above " + " + ".join(f"{k} {1e3 * v:.2f}" for k, v in parts.items())
            + f" = {1e3 * alone:.2f} ms; the rest (EA, genomes, RevDEknn, Scheduler, "
            f"SharedBackend, threads) {1e3 * (per_trial - alone):.2f} ms")


def print_profile(args: argparse.Namespace, trial_time: float, tmp: Path) -> None:
    """A cProfile of the campaign at the most workers, one seed of both methods."""
    w, reps = max(args.workers), 1
    _, each = sched_configs(args, w)
    backend = FakeWorkers(w, trial_time, args.jitter, args.depth, seed=w,
                          ros_answers=not args.no_ros)
    print(f"profile: campaign{'' if args.no_ros else '+ros'} at {w} workers, both "
          f"methods x {reps} seed, under cProfile (every run thread and the pump; "
          f"cProfile's cost per call inflates code of many small calls, as the CDR "
          f"encoder, ~10x: the shares are rough, the figures measured alone above are "
          f"not)")
    stats = profiled_campaign(partial(campaign_run, each, reps, backend, tmp / "profiled"))
    for line in profile_report(stats, backend.trials, args.top):
        print(line)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_fake_worker_options(parser, [64, 128, 256])
    option(parser, "--speedup", FAKE_SPEEDUP, "real-time factor of a fake 50 s trial")
    option(parser, "--learn-population", 10, "RevDEknn population X")
    option(parser, "--learn-iterations", 2, "RevDEknn iterations g")
    option(parser, "--records", 3000, "/trials records for the recorder's throughput")
    parser.add_argument("--no-ros", action="store_true",
                        help="leave out the campaigns with answers decoded as RosWorkers")
    option(parser, "--top", 15, "functions listed from the profile (0: no profile)")


def run(args: argparse.Namespace) -> None:
    trial_time = TRIAL_SECONDS / args.speedup
    parts, ros_cost = measured_alone(args, trial_time)
    print_legend(args)
    tmp = Path(tempfile.mkdtemp(prefix="tol-bench-"))
    try:
        for w in args.workers:
            row = rows_at(args, w, trial_time, tmp)
        if not args.no_ros:
            print(cpu_split_line({**parts, "ROS conversion": ros_cost}, row))
        if args.top > 0:
            print_profile(args, trial_time, tmp)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
