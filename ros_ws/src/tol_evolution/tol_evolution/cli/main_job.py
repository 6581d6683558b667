"""The project's main job (`./scripts/run`): run both methods, analyse, report.

    ./scripts/run                                  # quick preset, 5 repetitions, all cores
    ./scripts/run --preset paper --repetitions 10 --workers 16 --out runs/paper
    ./scripts/run --out runs/2026-12-13T01-00      # continue an interrupted main job

For each repetition (seed 1..R) and each method it runs `experiment` (Evolution Only and
Evolution + Learning, R seeds each) into ``OUT/<mode>-seed<k>`` with N sim_node workers, then
tol_analysis's `analyze` on OUT, and prints where the report is. A run directory that already
holds a run is resumed (a finished one replays in seconds), so an interrupted main job
continues where it stopped when given the same --out.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from datetime import datetime
from pathlib import Path

from tol_evolution.cli.executables import executable
from tol_evolution.run.config import MODES, ConfigError, load_config


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(prog="main_job", description=__doc__.split("\n")[0])
    ap.add_argument("--preset", default="quick", help="quick (default), paper or a YAML file")
    ap.add_argument("--repetitions", type=int, default=5, help="seeds per method (5)")
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1,
                    help="sim_node workers per run (default: all local cores)")
    ap.add_argument("--out", type=Path, default=None,
                    help="output directory (default: runs/<timestamp>)")
    ap.add_argument("--modes", nargs="+", default=list(MODES), choices=list(MODES))
    ap.add_argument("--no-robots", action="store_true", help="no rendered robot pictures")
    args = ap.parse_args(argv)
    if args.repetitions < 1 or args.workers < 1:
        ap.error("--repetitions and --workers must be >= 1")
    try:
        cfg = load_config(args.preset)
    except (ConfigError, FileNotFoundError, ValueError) as exc:
        sys.exit(f"main_job: {exc}")
    out = args.out or Path("runs") / datetime.now().strftime("%Y-%m-%dT%H-%M-%S")
    out.mkdir(parents=True, exist_ok=True)
    preset = str(Path(args.preset).resolve()) if Path(args.preset).exists() else args.preset
    total = {m: cfg.trials_per_run(m) * args.repetitions for m in args.modes}
    print(f"main job: preset {cfg.name}, {args.repetitions} repetitions of "
          f"{', '.join(args.modes)}, {args.workers} workers per run, into {out}\n"
          f"  at most {sum(total.values())} trials "
          f"({', '.join(f'{m}: {n}' for m, n in total.items())})", flush=True)
    started = time.monotonic()
    for seed in range(1, args.repetitions + 1):
        for mode in args.modes:
            run_dir = out / f"{mode}-seed{seed}"
            cmd = [executable("tol_evolution", "experiment"), "--preset", preset,
                   "--mode", mode, "--seed", str(seed), "--workers", str(args.workers),
                   "--out", str(run_dir)]
            if (run_dir / "bag").is_dir():
                cmd.append("--resume")
            t0 = time.monotonic()
            proc = subprocess.run(cmd, capture_output=True, text=True)
            if proc.returncode != 0:
                sys.exit(f"main_job: {mode} seed {seed} failed:\n{proc.stderr[-3000:]}")
            s = json.loads(proc.stdout.strip().splitlines()[-1])
            print(f"  {mode:18} seed {seed}: best fitness {s['best_fitness']:.4f}, "
                  f"{s['robots_built']} robots, {s['trials']} trials "
                  f"({s['trials_replayed']} replayed) in {time.monotonic() - t0:.0f} s",
                  flush=True)
    cmd = [executable("tol_analysis", "analyze"), str(out), "--out", str(out / "analysis")]
    proc = subprocess.run(cmd + (["--no-robots"] if args.no_robots else []),
                          capture_output=True, text=True)
    if proc.returncode != 0:
        sys.exit(f"main_job: the analysis failed:\n{proc.stderr[-3000:]}")
    report = proc.stdout.strip().splitlines()[-1]
    print(f"runs and analysis took {(time.monotonic() - started) / 60:.1f} min\n"
          f"report: {report}")


if __name__ == "__main__":
    main()
