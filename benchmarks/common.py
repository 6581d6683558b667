"""What the benchmarks share, written once.

- ``Benchmark``: a benchmark as read from its module, which defines ``NAME`` (the subcommand),
  ``MEASURES`` (one line), ``DURATION`` (rough, defaults, 2 cores), a docstring (its --help
  description), ``add_arguments(parser)`` declaring only the options its ``run`` reads (so
  ``./scripts/bench NAME --help`` shows each option's scope), and ``run(args)``, which prints
  figures and returns nothing: a benchmark never asserts a timing.
- The example robots, the paper's 50 s trial and its assessment (one trial toward each of the
  three targets), random brains in a gait scale's box.
- ``option`` (one typed value, default shown by ``HelpFormatter``) and the options several
  benchmarks take (robots, physics), declared here once.
- Measuring helpers: the median wall time of a call, an experiment run as a command and its
  summary, read from the file its ``summary: PATH`` line names.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType

import numpy as np

from tol_controller.body import Body, brain_file_for, load_body, resolve_robot_file
from tol_controller.brain import Brain, load_brain
from tol_evolution.genome.decode import DEFAULT_GAIT_SCALE, GaitScale
from tol_evolution.run.fitness import (
    TARGET_DIRECTIONS_RAD,
    mean_fitness,
    score_path,
    target_point,
)
from tol_sim.trial import TrialRunner
from tol_sim.world import PhysicsSettings

ROOT = Path(__file__).resolve().parents[1]
ROS2 = ROOT / "scripts" / "bin" / "ros2"
ROBOTS = ("spider", "snake", "gecko", "lizard")
TRIAL_SECONDS = 50.0      # the paper's trial
DEFAULT_SCALE = GaitScale.of(DEFAULT_GAIT_SCALE)
SUMMARY_PREFIX = "summary: "   # how a command's output names its summary file


@dataclass(frozen=True)
class Benchmark:
    """One benchmark: a subcommand of ./scripts/bench, read from its module (``of``)."""

    name: str                                             # the subcommand
    measures: str                                         # one line: what it measures
    duration: str                                         # rough time of the defaults, 2 cores
    description: str                                      # the module's docstring
    add_arguments: Callable[[argparse.ArgumentParser], None]
    run: Callable[[argparse.Namespace], None]

    @classmethod
    def of(cls, module: ModuleType) -> Benchmark:
        """The benchmark a module defines: NAME, MEASURES, DURATION, add_arguments, run."""
        return cls(module.NAME, module.MEASURES, module.DURATION, module.__doc__ or "",
                   module.add_arguments, module.run)


class HelpFormatter(argparse.RawDescriptionHelpFormatter,
                    argparse.ArgumentDefaultsHelpFormatter):
    """Descriptions as written (module docstrings), every option's default in its help."""


# -- options -----------------------------------------------------------------------------------

def option(parser: argparse.ArgumentParser, flag: str, default: float | str, what: str) -> None:
    """An option taking one value of ``default``'s type (its help shows the default)."""
    parser.add_argument(flag, type=type(default), default=default, help=what)


def add_robots_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--robots", nargs="+", default=list(ROBOTS), metavar="ROBOT",
                        help="example robots")


def add_physics_options(parser: argparse.ArgumentParser, solver: bool = True) -> None:
    option(parser, "--physics-rate", PhysicsSettings.physics_rate,
           "physics steps per simulated second")
    if solver:
        option(parser, "--solver-iterations", PhysicsSettings.solver_iterations,
               "constraint solver iterations per step")


def physics_from(args: argparse.Namespace) -> PhysicsSettings:
    return PhysicsSettings(physics_rate=args.physics_rate,
                           solver_iterations=args.solver_iterations)


# -- robots, brains, trials ----------------------------------------------------------------------

def example_robot(name: str) -> tuple[Body, Brain]:
    """An example robot's body and its shipped brain."""
    path = resolve_robot_file(name)
    return load_body(path), load_brain(brain_file_for(path))


def random_brain(body: Body, scale: GaitScale, rng: np.random.Generator) -> Brain:
    """A brain with every weight uniform in the gait scale's box."""
    return Brain.from_weights(body, rng.uniform(scale.low, scale.high, Brain.size_for(body)))


def random_brains(body: Body, scale: GaitScale, count: int, seed: int = 7) -> list[Brain]:
    """``count`` random brains for ``body``, the same ones for the same body and seed."""
    rng = np.random.default_rng([seed, sum(map(ord, body.name))])
    return [random_brain(body, scale, rng) for _ in range(count)]


def assess(runner: TrialRunner, body: Body, brain: Brain) -> dict:
    """The paper's assessment: one 50 s trial toward each of the three targets. Returns beta
    per target, the fitness (0 if a trial failed), and the mean displacement ``disp`` and path
    length ``length`` (m) of the trials that scored."""
    scores, disp, length = [], [], []
    for d in TARGET_DIRECTIONS_RAD:
        out = runner.run(body, brain, target_point(d), TRIAL_SECONDS)
        s = score_path(out.path[:, 1:3], d) if out.ok else None
        scores.append(s)
        if s is not None:
            disp.append(s.gamma)
            length.append(s.path_length)
    ok = [s for s in scores if s is not None]
    return {"beta": [s.beta if s else float("nan") for s in scores],
            "fitness": mean_fitness(scores) if len(ok) == len(scores) else 0.0,
            "disp": float(np.mean(disp)) if disp else float("nan"),
            "length": float(np.mean(length)) if length else float("nan")}


# -- measuring -----------------------------------------------------------------------------------

def median_time(fn: Callable[[], object], repeats: int) -> float:
    """The median wall time (s) of ``repeats`` calls of ``fn``."""
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def quiet(_: str) -> None:
    """A run's or campaign's log that drops every line."""


def summary_of(output: str) -> dict:
    """The summary an experiment or campaign wrote: the JSON file named by the last
    ``summary: PATH`` line of its ``output`` (PATH is its --out's, absolute here)."""
    lines = [line for line in output.splitlines() if line.startswith(SUMMARY_PREFIX)]
    if not lines:
        raise SystemExit(f"no '{SUMMARY_PREFIX}PATH' line in the output: {output[-2000:]}")
    return json.loads(Path(lines[-1].removeprefix(SUMMARY_PREFIX)).read_text())


def run_experiment(cmd: list[str], env: dict[str, str] | None = None) -> dict:
    """Run an experiment command to its end and return its summary; its stderr's tail ends the
    benchmark if it fails."""
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env)
    if proc.returncode:
        raise SystemExit(proc.stderr[-2000:])
    return summary_of(proc.stdout)
