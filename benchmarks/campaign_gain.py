"""campaign-gain: the main job one run after another against the same runs as one campaign.

Issue 9's campaign target where a campaign matters: the main job (both methods x
``--repetitions`` seeds of ``--preset``) run one run after another (as the main job did before
the campaign, each run over its own workers) and as one campaign, over W fake workers
(FakeWorkers with trials picked by brain, so both ways do the same trials). A fake trial takes
max(``--trial-time``, W / ``--demand``) s, so the orchestrator's own limit (~830 trials/s) is
not what is measured. Per W: wall time and worker utilisation of both ways, the time the
campaign saves, and whether every run's trials and best fitness agree.
"""

from __future__ import annotations

import argparse
import shutil
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

from benchmarks.common import option, quiet
from benchmarks.fake_workers import FakeWorkers, add_fake_worker_options
from tol_evolution.run.campaign import Campaign
from tol_evolution.run.config import load_config
from tol_evolution.run.evolution import EvolutionRun

NAME = "campaign-gain"
DURATION = "~13 min"
MEASURES = ("the quick main job one run after another vs as one campaign over 2-64 fake "
            "workers: wall time, utilisation, time saved, same results")

MODES = ["evolution_only", "evolution_learning"]


@dataclass
class MainJob:
    """The main job run one way at W workers: wall s, worker-seconds of trials, and (trials,
    best fitness) per run name."""

    wall: float = 0.0
    busy: float = 0.0
    runs: dict[str, tuple[int, float]] = field(default_factory=dict)


def gain_trial_time(workers: int, floor: float, demand: float) -> float:
    """The fake trial time at ``workers``: ``floor`` s, or longer where the workers would ask
    the orchestrator for more than ``demand`` trials/s (its ~830 trials/s must not be the
    bottleneck measured)."""
    return max(floor, workers / demand)


def one_after_another(cfg, seeds: list[int], workers: int, trial_time: float,
                      args: argparse.Namespace, tmp: Path) -> MainJob:
    """Each run alone over its own ``workers`` fake workers, one after another."""
    job = MainJob()
    for mode in MODES:
        for seed in seeds:
            backend = FakeWorkers(workers, trial_time, args.jitter, args.depth, seed=seed,
                                  by_brain=True)
            out = tmp / f"seq-{workers}-{mode}-{seed}"
            t0 = time.monotonic()
            summary = EvolutionRun(cfg, mode, seed, out, backend, log=quiet).run()
            t1 = time.monotonic()
            job.wall += t1 - t0
            job.busy += backend.busy_between(t0, t1)
            job.runs[f"{mode}-seed{seed}"] = (summary["trials"], summary["best_fitness"])
            shutil.rmtree(out, ignore_errors=True)
    return job


def as_campaign(cfg, seeds: list[int], workers: int, trial_time: float,
                args: argparse.Namespace, tmp: Path) -> MainJob:
    """Every run at once, one campaign over one pool of ``workers`` fake workers."""
    backend = FakeWorkers(workers, trial_time, args.jitter, args.depth, seed=0, by_brain=True)
    out = tmp / f"campaign-{workers}"
    t0 = time.monotonic()
    summary = Campaign(cfg, MODES, len(seeds), out, backend, log=quiet).run()
    t1 = time.monotonic()
    shutil.rmtree(out, ignore_errors=True)
    return MainJob(t1 - t0, backend.busy_between(t0, t1),
                   {r["name"]: (r["trials"], r["best_fitness"]) for r in summary["runs"]})


def print_intro(cfg, seeds: list[int], args: argparse.Namespace) -> None:
    print(f"campaign gain: {args.preset} preset, {' + '.join(MODES)} x seeds "
          f"{seeds[0]}-{seeds[-1]}, {cfg.trial.duration:g} s trials; fake workers "
          f"({args.depth} requests each, log-normal jitter sigma {args.jitter:g}); a trial takes "
          f"max({args.trial_time:g} s, W / {args.demand:g}/s); no start-up cost per "
          f"run (the real sequential main job started each run's workers anew)")
    print("sequential = each run alone over its own W workers, one after another; campaign = "
          "all runs at once over one pool of W; util = worker-seconds of trials / (W x wall)")
    print(f"{'workers':>7} {'trial s':>7} {'trials':>7} {'seq s':>7} {'seq util':>8} "
          f"{'camp s':>7} {'camp util':>9} {'time saved':>10} {'same runs':>9}", flush=True)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_fake_worker_options(parser, [2, 4, 8, 16, 64])
    option(parser, "--preset", "quick", "the main job's preset or config file")
    option(parser, "--repetitions", 5, "seeds 1..N of each method")
    option(parser, "--trial-time", 0.02, "a fake trial's seconds, at least W / --demand")
    option(parser, "--demand", 400.0, "trials/s the fake workers may ask of the orchestrator")


def run(args: argparse.Namespace) -> None:
    cfg = load_config(args.preset)
    seeds = list(range(1, args.repetitions + 1))
    print_intro(cfg, seeds, args)
    tmp = Path(tempfile.mkdtemp(prefix="tol-bench-gain-"))
    try:
        for w in args.workers:
            tt = gain_trial_time(w, args.trial_time, args.demand)
            seq = one_after_another(cfg, seeds, w, tt, args, tmp)
            camp = as_campaign(cfg, seeds, w, tt, args, tmp)
            trials = sum(n for n, _ in seq.runs.values())
            same = "yes" if camp.runs == seq.runs else "NO"
            print(f"{w:7d} {tt:7.3f} {trials:7d} {seq.wall:7.1f} "
                  f"{seq.busy / (w * seq.wall):8.1%} {camp.wall:7.1f} "
                  f"{camp.busy / (w * camp.wall):9.1%} "
                  f"{1 - camp.wall / seq.wall:10.1%} {same:>9}", flush=True)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
