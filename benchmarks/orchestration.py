"""orchestration: trials per second of a whole (short) experiment, in-process against 1 and 2
ROS workers.

The experiment is ``--preset`` with ``--generations`` offspring generations, ``--mode``, seed 1,
run by ``ros2 run tol_evolution experiment`` three times: ``--in-process`` (no ROS), over 1
and over 2 sim_node workers. Printed per backend: trials, the run's own wall time and rate,
the rate against in-process and the wall time with start-up; then the orchestration overhead
of 1 worker against in-process and the speed-up of 2 workers against 1.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import yaml

from benchmarks.common import ROS2, option, run_experiment
from tol_evolution.run.config import config_to_dict, load_config

NAME = "orchestration"
DURATION = "~8 min"
MEASURES = ("trials/s of a short experiment (quick preset, 1 offspring generation): "
            "in-process vs over 1 and 2 ROS workers")

BACKENDS = (("in-process", ["--in-process"]), ("1 worker", ["--workers", "1"]),
            ("2 workers", ["--workers", "2"]))


def add_arguments(parser: argparse.ArgumentParser) -> None:
    option(parser, "--preset", "quick", "the experiment's preset or config file")
    option(parser, "--mode", "evolution_learning", "the experiment's method")
    option(parser, "--generations", 1, "offspring generations, overriding the preset's")


def run(args: argparse.Namespace) -> None:
    cfg = load_config(args.preset, {"evolution": {"generations": args.generations}})
    cfg_file = Path(tempfile.mkdtemp()) / "bench.yaml"
    cfg_file.write_text(yaml.safe_dump(config_to_dict(cfg)))
    print(f"orchestration: preset {args.preset} with {args.generations} offspring generations, "
          f"mode {args.mode}, seed 1 ({cfg.trials_per_run(args.mode)} trials at most)")
    rows = {}
    for label, extra in BACKENDS:
        out = Path(tempfile.mkdtemp()) / "run"
        t0 = time.perf_counter()
        summary = run_experiment([str(ROS2), "run", "tol_evolution", "experiment", "--preset",
                                  str(cfg_file), "--mode", args.mode, "--seed", "1", "--out",
                                  str(out), *extra])
        rows[label] = (time.perf_counter() - t0, summary["trials"], summary["wall_time"])
    base_rate = rows["in-process"][1] / rows["in-process"][2]
    for label, (wall, trials, run_wall) in rows.items():
        rate = trials / run_wall
        print(f"  {label:10}: {trials} trials in {run_wall:6.1f} s ({rate:5.1f} trials/s, "
              f"{rate / base_rate:4.2f}x in-process; {wall:5.1f} s with start-up)")
    one = rows["1 worker"][2]
    inproc = rows["in-process"][2]
    print(f"  orchestration overhead, 1 worker vs in-process: {(one - inproc) / inproc:+.1%}; "
          f"speed-up 2 workers vs 1: {one / rows['2 workers'][2]:.2f}x")
