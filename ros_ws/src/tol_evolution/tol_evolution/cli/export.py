"""`export`: take a robot out of a run (or a shipped example) to build it on a desk.

    ros2 run tol_evolution export runs/x/evolution_learning-seed1 --best --out robot/
    ros2 run tol_evolution export RUN_DIR --robot 17 --brain inherited --out r17/
    ros2 run tol_evolution export --example lizard --out lizard/

The folder (created; an existing one must be empty) holds, for a robot named STEM
(``robot-17``, or the example's name):

- ``STEM.json`` and ``STEM.brain.json``: the body and its brain, the files controller_node and
  servo_driver_node load as they are (``-p robot:=DIR/STEM.json``; the brain is found beside
  it); an example's are copies of the shipped files;
- ``STEM.urdf`` (tol_controller.urdf);
- ``STEM.calibration.yaml``: a calibration template, one entry per joint in joint order on
  PCA9685 channels 0, 1, ... (the keys not written take tol_hardware.calibration's defaults;
  ``ros2 run tol_hardware calibrate --from`` refines it);
- ``BUILD.md`` with ``body_top.png`` and ``paths.png``: modules, parts, mass budget, wiring
  table, the physics the brain was learned under and the simulated paths toward each target
  (tol_evolution.cli.build_sheet). For a run the paths are the run's recorded trials of that
  brain; for an example, fast trials run here under the paper preset's settings.

Bad input (no run, an unknown robot or example, --best with --robot, an --out that is a file
or not empty, ...) gets one line on stderr naming it, and exit code 2; nothing is written.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
from pathlib import Path
from typing import NoReturn

import numpy as np

from tol_controller.body import (
    RobotFileError,
    brain_file_for,
    load_body,
    robots_dir,
)
from tol_controller.brain import load_brain
from tol_controller.urdf import to_urdf
from tol_evolution.bag.reader import read_run
from tol_evolution.bag.recorder import BagError
from tol_evolution.cli.build_sheet import BuildSheet, TargetPath, build_text, write_pictures
from tol_evolution.cli.terminal import command
from tol_evolution.run.config import ConfigError, ExperimentConfig, load_config
from tol_evolution.run.fitness import aggregate_fitness, score_path, target_point

# One PCA9685 drives this many servos (tol_hardware.pca9685.PCA9685_CHANNELS).
BOARD_CHANNELS = 16
EXAMPLE_PRESET = "paper"
# tol_evolution.run.replay.BRAINS (a test checks): that module, like the example's fast trials,
# loads the simulator, which is imported only once the input has been checked.
BRAINS = ("learned", "inherited")


class ExportError(ValueError):
    """What cannot be exported (the message names it)."""


def examples() -> list[str]:
    return sorted(f.stem for f in robots_dir().glob("*.json") if ".brain" not in f.name)


def check_out(out: Path) -> None:
    """Refuse an --out that is a file or a folder with something in it."""
    if out.exists() and not out.is_dir():
        raise ExportError(f"--out {out}: is a file, not a folder")
    if out.is_dir() and any(out.iterdir()):
        raise ExportError(f"--out {out}: is not empty (export writes into a new or empty "
                          f"folder)")


def _target_path(direction_deg: float, distance: float, path: np.ndarray, fitness: float,
                 cfg: ExperimentConfig) -> TargetPath:
    score = score_path(path[:, 1:3], math.radians(direction_deg), cfg.fitness_params()) \
        if len(path) >= 2 else None
    return TargetPath(direction_deg, target_point(math.radians(direction_deg), distance), path,
                      score.gamma if score else 0.0, score.beta if score else 0.0,
                      float(fitness))


def _sheet(title: str, stem: str, body, cfg: ExperimentConfig, paths: list[TargetPath],
           origin: str) -> BuildSheet:
    terms = {"fitness": [p.fitness for p in paths], "beta": [p.beta for p in paths],
             "theta": [0.0] * len(paths), "alpha": [0.0] * len(paths),
             "path_length": [0.0] * len(paths)}
    if cfg.fitness_params().aggregate == "signed":   # reads every term: score the paths
        scores = [score_path(p.path[:, 1:3], math.radians(p.direction_deg),
                             cfg.fitness_params()) for p in paths]
        terms.update(theta=[s.theta for s in scores], alpha=[s.alpha for s in scores],
                     path_length=[s.path_length for s in scores])
    return BuildSheet(title, stem, body, dict(cfg.physics), dict(cfg.controller),
                      json.loads(json.dumps(dataclasses.asdict(cfg.trial))),
                      dict(cfg.fitness), float(aggregate_fitness(terms, cfg.fitness_params())),
                      tuple(paths), origin)


def from_run(run_dir: str, robot: int | None, best: bool, brain: str):
    """(body, brain, sheet) of a run's robot, its paths the recorded trials of that brain."""
    from tol_evolution.run.replay import pick

    run = read_run(run_dir)
    trials = [pick(run, robot=robot, best=best, target=0, brain=brain)]
    cfg = trials[0].config
    trials += [pick(run, robot=trials[0].robot_id, target=k, brain=brain)
               for k in range(1, len(cfg.trial.target_directions_deg))]
    first = trials[0]
    stem = f"robot-{first.robot_id}"
    body = dataclasses.replace(first.body, name=stem)
    brain_obj = dataclasses.replace(first.brain, body_name=stem)
    paths = [_target_path(math.degrees(t.direction), cfg.trial.target_distance, t.path,
                          t.fitness, cfg) for t in trials]
    title = (f"robot {first.robot_id} (generation {first.generation}) of {run_dir}, "
             f"{brain} brain")
    return body, brain_obj, _sheet(title, stem, body, cfg, paths, "the run's recorded trials")


def from_example(name: str):
    """(body file, brain file, sheet) of a shipped example; its paths from fast trials."""
    if name not in examples():
        raise ExportError(f"--example: no example robot {name!r} (examples: "
                          f"{', '.join(examples())})")
    from tol_sim.trial import TrialRunner

    body_file = robots_dir() / f"{name}.json"
    brain_file = brain_file_for(body_file)
    body, brain = load_body(body_file), load_brain(brain_file)
    brain.check_fits(body)
    cfg = load_config(EXAMPLE_PRESET)
    runner = TrialRunner(cfg.physics_settings(), cfg.controller_settings())
    paths = []
    try:
        for d in cfg.trial.target_directions_deg:
            target = target_point(math.radians(d), cfg.trial.target_distance)
            outcome = runner.run(body, brain, target, cfg.trial.duration)
            score = score_path(outcome.path[:, 1:3], math.radians(d), cfg.fitness_params()) \
                if outcome.ok and len(outcome.path) >= 2 else None
            paths.append(_target_path(d, cfg.trial.target_distance, outcome.path,
                                      score.fitness if score else 0.0, cfg))
    finally:
        runner.close()
    sheet = _sheet(f"example {name}", name, body, cfg, paths,
                   f"fast trials run by export, {EXAMPLE_PRESET} preset")
    return body_file, brain_file, sheet


def calibration_template(body) -> str:
    """The calibration template: every joint on its channel in joint order, not inverted, no
    offset; the other keys are tol_hardware.calibration's defaults (1000/2000 us, +-45 deg,
    the servo's speed)."""
    lines = [f"# Calibration template of robot {body.name}: joint k on PCA9685 channel k.",
             "# Refine it on the desk: ros2 run tol_hardware calibrate --robot "
             f"{body.name}.json --from {body.name}.calibration.yaml --out ...",
             "# Keys not written take their defaults (tol_hardware/calibration.py):",
             "# pulse_min_us 1000, pulse_max_us 2000, min/max +-0.785398, max_velocity 5.236.",
             f"robot: {json.dumps(body.name)}", "backend: pca9685", "frequency_hz: 50",
             "i2c_bus: 1", "address: 0x40", "joints:" if body.joints else "joints: {}"]
    for k, name in enumerate(body.joint_names):
        lines += [f"  {name}:", f"    channel: {k}", "    inverted: false", "    offset: 0.0"]
    return "\n".join(lines) + "\n"


def write_folder(out: Path, body, brain_text: str, body_text: str, sheet: BuildSheet) -> None:
    if len(body.joints) > BOARD_CHANNELS:
        raise ExportError(f"robot {body.name} has {len(body.joints)} joints: more than the "
                          f"{BOARD_CHANNELS} channels of one PCA9685")
    out.mkdir(parents=True, exist_ok=True)
    stem = sheet.stem
    (out / f"{stem}.json").write_text(body_text)
    (out / f"{stem}.brain.json").write_text(brain_text)
    (out / f"{stem}.urdf").write_text(to_urdf(body, name=stem))
    (out / f"{stem}.calibration.yaml").write_text(calibration_template(body))
    write_pictures(sheet, out)
    (out / "BUILD.md").write_text(build_text(sheet))


def export(out: str | Path, run_dir: str | None = None, robot: int | None = None,
           best: bool = False, brain: str = "learned", example: str | None = None) -> Path:
    """Write the export folder of a run's robot or of an example; ExportError (or the
    reader's and picker's errors) naming what is wrong, before anything is written."""
    out = Path(out)
    check_out(out)
    if example is not None:
        body_file, brain_file, sheet = from_example(example)
        body = load_body(body_file)
        body_text, brain_text = body_file.read_text(), brain_file.read_text()
    else:
        if run_dir is None or not Path(run_dir).exists():
            raise ExportError(f"no run {run_dir!r}: RUN_DIR must be a run's folder")
        body, brain_obj, sheet = from_run(run_dir, robot, best, brain)
        body_text = json.dumps({"name": sheet.stem, **body.to_tree()}, indent=2) + "\n"
        brain_text = json.dumps(brain_obj.to_dict(), indent=2) + "\n"
    write_folder(out, body, brain_text, body_text, sheet)
    return out


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors: ``export: MESSAGE``, exit 2."""

    def error(self, message: str) -> NoReturn:
        print(f"export: {message}", file=sys.stderr)
        raise SystemExit(2)


def parse(argv: list[str] | None) -> argparse.Namespace:
    ap = _Parser(prog="export", description=__doc__.split("\n")[0])
    ap.add_argument("run", nargs="?", metavar="RUN_DIR", help="a run directory")
    who = ap.add_mutually_exclusive_group()
    who.add_argument("--best", action="store_true", help="the run's best robot")
    who.add_argument("--robot", type=int, metavar="ID", help="the robot's id in the run")
    who.add_argument("--example", metavar="NAME", help="a shipped example robot (spider, "
                                                      "snake, gecko, lizard)")
    ap.add_argument("--brain", choices=BRAINS, default=None,
                    help="learned (default): the brain whose fitness counts; inherited: the "
                         "brain it was born with")
    ap.add_argument("--out", required=True, metavar="DIR", help="a new or empty folder")
    args = ap.parse_args(argv)
    if args.example is not None:
        if args.run is not None:
            ap.error("--example takes no RUN_DIR")
        if args.brain is not None:
            ap.error("--brain: an example has one brain, its shipped one")
    else:
        if args.run is None:
            ap.error("give RUN_DIR with --best or --robot ID, or --example NAME")
        if not args.best and args.robot is None:
            ap.error("say which robot: --best or --robot ID")
    return args


@command
def main(argv: list[str] | None = None) -> None:
    args = parse(argv)
    try:
        out = export(args.out, args.run, args.robot, args.best, args.brain or "learned",
                     args.example)
    # ValueError: ReplayError (the run lacks what was asked), ExportError, ...
    except (BagError, ConfigError, RobotFileError, ValueError, OSError) as exc:
        print(f"export: {exc}", file=sys.stderr)
        raise SystemExit(2) from None
    print(f"exported to {out}: {', '.join(sorted(p.name for p in out.iterdir()))}")


if __name__ == "__main__":
    main()
