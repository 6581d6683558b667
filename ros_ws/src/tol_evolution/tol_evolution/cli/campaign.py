"""Run a whole campaign -- every method x repetition -- over one pool of workers, then analyse.

    ros2 run tol_evolution campaign --preset quick --repetitions 5 --out runs/c1
    ros2 run tol_evolution campaign --preset paper --methods evolution_learning \\
        --repetitions 10 --workers 0 --discover --min-workers 64 \\
        --out runs/paper                                            # workers on other hosts
    ros2 run tol_evolution campaign ... --out runs/c1               # again: resumes
    ros2 run tol_evolution campaign --methods evolution_learning \\
        --aggregates mean min signed --out runs/ablation            # one run per aggregate
    ros2 run tol_evolution campaign --methods evolution_learning lamarckian \
        --encodings cppn grid --out runs/lamarck      # the follow-up's three-way study

Every run (``OUT/<method>-seed<k>``, seeds 1..N) runs at once over the shared workers, so none
sits idle while one run is short of work (tol_evolution.run.campaign). One progress line for
the whole campaign every 10 s; at the end one line per run, the analysis (tol_analysis's
`analyze` on OUT, into OUT/analysis) and where its report is; the campaign's summary (every
run's, and the report's path) goes to OUT/summary.json as JSON, and the last line says so:
``summary: OUT/summary.json``. Given the same --out again, the campaign resumes every run
where it stopped (kill -9 included); a finished one replays from its bag in seconds.

``--view`` (over ROS) starts foxglove_bridge beside it and prints the one line to paste into
Foxglove; every run then publishes its progress under ``/<run>/`` (``/evolution_only_seed1/
generations``, ``.../individuals``, ``.../best_path_K``; tol_evolution.ros.evolution_node).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from datetime import datetime
from pathlib import Path

from tol_evolution.cli.executables import executable
from tol_evolution.cli.experiment import (
    PRESET_HELP,
    add_pool_options,
    add_view_options,
    command_errors,
    pool_spec,
    run_line,
    split_ros_args,
    view_port,
)
from tol_evolution.cli.terminal import command, summary_line
from tol_evolution.run.campaign import Campaign, aggregate_variants, encoding_variants
from tol_evolution.run.config import ENCODINGS, MODES, RUN_MODES, ConfigError, load_config
from tol_evolution.run.evolution import RunError
from tol_evolution.run.fitness import AGGREGATES

# Seeds per method one campaign runs (all of them at once, each with its bag open).
MAX_REPETITIONS = 100


def parser(prog: str = "campaign") -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog=prog, description=__doc__.split("\n")[0])
    ap.add_argument("--preset", default="quick", help=PRESET_HELP)
    ap.add_argument("--methods", nargs="+", default=list(MODES), choices=list(RUN_MODES),
                    help="methods to run (default: the paper's two; lamarckian needs grid "
                         "brains)")
    ap.add_argument("--repetitions", type=int, default=5, help="seeds per method (5)")
    ap.add_argument("--aggregates", nargs="+", default=None, choices=list(AGGREGATES),
                    help="run every method and seed once per fitness aggregate "
                         "(fitness.aggregate; default: the config's own)")
    ap.add_argument("--encodings", nargs="+", default=None, choices=list(ENCODINGS),
                    help="run every method and seed once per brain encoding "
                         "(brain.encoding; lamarckian only with grid; default: the config's "
                         "own)")
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1,
                    help="sim_node workers to start here (default: one per core; 0: only "
                         "discovered ones)")
    ap.add_argument("--discover", action="store_true",
                    help="also use the run_trials workers on the ROS graph (other hosts)")
    add_pool_options(ap)
    ap.add_argument("--in-process", action="store_true",
                    help="run the trials in this process, without ROS (debugging)")
    ap.add_argument("--out", type=Path, default=None,
                    help="campaign directory (default: runs/<timestamp>); the same again "
                         "resumes")
    ap.add_argument("--no-analysis", action="store_true", help="skip the analysis at the end")
    ap.add_argument("--no-robots", action="store_true", help="no rendered robot pictures")
    add_view_options(ap)
    return ap


def analyse(out: Path, no_robots: bool) -> str:
    """tol_analysis's `analyze` on the campaign (a separate package: run as its executable);
    returns where the report is."""
    cmd = [executable("tol_analysis", "analyze"), str(out), "--out", str(out / "analysis")]
    proc = subprocess.run(cmd + (["--no-robots"] if no_robots else []),
                          capture_output=True, text=True)
    if proc.returncode != 0:
        raise RunError(f"the analysis failed:\n{proc.stderr[-3000:]}")
    return proc.stdout.strip().splitlines()[-1]


@command
def main(argv: list[str] | None = None, prog: str = "campaign",
         machine_speed: bool = False) -> None:
    """The campaign command; ``machine_speed``: measure and print this machine's PyBullet
    speed first and beside the time taken (tol_sim.machine_speed; the main job does)."""
    ap = parser(prog)
    own, ros_args = split_ros_args(sys.argv[1:] if argv is None else list(argv))
    args = ap.parse_args(own)
    if args.repetitions < 1:
        ap.error("--repetitions must be >= 1")
    if args.repetitions > MAX_REPETITIONS:
        ap.error(f"--repetitions {args.repetitions}: more than {MAX_REPETITIONS} (every run of a "
                 f"campaign holds its bag open and runs at once; the paper has 10): run a "
                 f"larger study as several campaigns")
    if args.aggregates and args.encodings:
        ap.error("--aggregates and --encodings: one kind of variant per campaign")
    if args.workers == 0 and not (args.discover or args.in_process):
        ap.error("--workers 0 needs --discover (workers on other hosts)")
    spec = pool_spec(ap, args)
    port = view_port(args, prog)
    try:
        cfg = load_config(args.preset)
    except (ConfigError, FileNotFoundError, ValueError) as exc:
        print(f"{prog}: {exc}", file=sys.stderr)
        raise SystemExit(2) from None
    out = args.out or Path("runs") / datetime.now().strftime("%Y-%m-%dT%H-%M-%S")
    with command_errors(prog):
        campaign = Campaign(cfg, args.methods, args.repetitions, out, None,
                            log=lambda line: print(line, flush=True),
                            variants=aggregate_variants(cfg, args.aggregates)
                            or encoding_variants(cfg, args.encodings))
        workers = "in this process" if args.in_process else (
            f"{args.workers} workers" + (" + discovered ones" if args.discover else ""))
        print(f"{prog}: preset {cfg.name}, {args.repetitions} repetitions of "
              f"{', '.join(args.methods)}"
              + (f" x aggregates {', '.join(args.aggregates)}" if args.aggregates else "")
              + (f" x encodings {', '.join(args.encodings)}" if args.encodings else "")
              + f" ({len(campaign.runs)} runs at once, at most "
              f"{campaign.trials_total} trials), {workers}, into {out}", flush=True)
        speed = say_machine_speed(prog) if machine_speed else None
        started = time.monotonic()
        if args.in_process:
            from tol_evolution.run.scheduler import InProcessBackend
            from tol_sim.trial import TrialRunner

            campaign.backend = InProcessBackend(
                TrialRunner(cfg.physics_settings(), cfg.controller_settings()))
            summary = campaign.run()
        else:
            from tol_evolution.ros.evolution_node import campaign_over_ros

            summary = campaign_over_ros(campaign, spec, ros_args, port)
        for r in summary["runs"]:
            print(f"  {r['name']:32} {run_line(r)}", flush=True)
        if not args.no_analysis:
            summary["report"] = analyse(out, args.no_robots)
            print(f"report: {summary['report']}", flush=True)
        took = (time.monotonic() - started) / 60
        # Read again at the end: a reading taken while something else shared the cores, or
        # a machine that changed speed during the job, shows as two figures apart.
        end = measure_machine_speed() if speed else None
        print(f"{prog}: runs{'' if args.no_analysis else ' and analysis'} took {took:.1f} min"
              + (f" on a machine stepping the spider's 50 s trial in {speed:.2f} s (at the "
                 f"start; {end:.2f} s at the end)" if speed else ""), flush=True)
        if speed:
            summary["machine_speed_s"], summary["machine_speed_end_s"] = speed, end
    print(summary_line(out, summary))


def measure_machine_speed() -> float:
    """How fast this machine steps PyBullet now (tol_sim.machine_speed; about 2 s)."""
    from tol_sim.machine_speed import machine_speed

    return machine_speed()


def say_machine_speed(prog: str) -> float:
    """Measure (about 2 s) and print how fast this machine steps PyBullet today."""
    speed = measure_machine_speed()
    print(f"{prog}: machine speed today: bare PyBullet stepping of the spider, {speed:.2f} s per "
          f"50 s trial at 240 Hz (./scripts/bench speed --physics-rate 240 --solver-iterations "
          f"10; 0.50 s on 2026-12-21, a slow day)", flush=True)
    return speed


if __name__ == "__main__":
    main()
