"""The bodies the trial-cost benchmarks (split, collision) profile: the four example robots and
evolved bodies, the final populations of recorded runs.

Contract: ``evolved(run_dirs, count)`` reads each run's bag (tol_evolution.bag.reader), takes
the population of its last recorded generation and gives, per individual, its body (decoded
from the body record, as replay does) and the brain whose fitness counts (``best_weights``:
the learned brain with learning, the inherited one without); bodies repeated across runs count
once, at most ``count`` in all, in run order. ``examples(names)`` gives each example robot
with its shipped brain. Both return ``Robot``s; ``add_bodies_options`` declares the options
that choose them (``--robots``, ``--runs``, ``--evolved``) and ``robots_from`` reads them.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from pathlib import Path

from benchmarks.common import ROBOTS, example_robot, option
from tol_controller.body import Body
from tol_controller.brain import Brain
from tol_evolution.bag.reader import read_run
from tol_evolution.bag.records import body_from_record, body_record


@dataclass(frozen=True)
class Robot:
    """A body to profile, its group (``example`` or ``evolved``), a label and one brain."""

    group: str
    label: str
    body: Body
    brain: Brain


def examples(names: list[str]) -> list[Robot]:
    return [Robot("example", n, *example_robot(n)) for n in names]


def final_population(run_dir: str | Path) -> list[Robot]:
    """Every individual of a run's last recorded generation, with its counting brain."""
    run = read_run(run_dir)
    if not run.generations:
        raise SystemExit(f"{run_dir}: no generation recorded yet")
    last = run.generations[-1]
    by_id = {int(i.id): i for i in run.individuals}
    robots = []
    for rid in last.population:
        ind = by_id[int(rid)]
        body = body_from_record(ind.body)
        label = f"{Path(run_dir).name}/r{int(rid)}"
        robots.append(Robot("evolved", label, body, Brain.from_weights(body, ind.best_weights)))
    return robots


def evolved(run_dirs: list[str], count: int) -> list[Robot]:
    """Up to ``count`` distinct bodies of the runs' final populations, in run order."""
    seen, robots = set(), []
    for run_dir in run_dirs:
        for r in final_population(run_dir):
            key = repr(body_record(r.body)["modules"])
            if key not in seen and len(robots) < count:
                seen.add(key)
                robots.append(r)
    return robots


def add_bodies_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--robots", nargs="*", default=list(ROBOTS), metavar="ROBOT",
                        help="example robots (none: only the evolved bodies)")
    parser.add_argument("--runs", nargs="*", default=[], metavar="RUN_DIR",
                        help="recorded runs whose final populations give the evolved bodies")
    option(parser, "--evolved", 24, "evolved bodies at most (distinct, in run order)")


def robots_from(args: argparse.Namespace) -> list[Robot]:
    return examples(args.robots) + evolved(args.runs, args.evolved)
