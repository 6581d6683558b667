"""`evaluate BODY [BRAIN]`: run fast trials of a robot toward targets and score them (JSON).

    ros2 run tol_evolution evaluate spider                         # 3 targets, 50 s each
    ros2 run tol_evolution evaluate spider.json spider.brain.json --target-direction 120
    ros2 run tol_evolution evaluate snake --target-direction 0 120 240 --duration 20
    ros2 run tol_evolution evaluate lizard | jq .fitness            # machine output

One direction prints that trial: ``{"path": [{"t", "x", "y", "heading"}, ...], "path_length",
"beta", "alpha", "theta", "fitness", ...}``. Several (default: the paper's 0, 120 and 240
degrees) print ``{"trials": [...], "fitness": mean}``, the robot's fitness in the paper.
BRAIN defaults to the brain paired with BODY (spider.json -> spider.brain.json). The JSON is
one line in a pipe; on a terminal one key per line and one path sample per line (``--indent N``
for the usual indented form).
"""

from __future__ import annotations

import argparse
import math
import sys
from typing import Any

from tol_controller.body import RobotFileError, brain_file_for, load_body, resolve_robot_file
from tol_controller.brain import load_brain
from tol_controller.checks import require_number
from tol_controller.controller import ControllerSettings
from tol_evolution.cli.terminal import command, print_json
from tol_evolution.run.fitness import (
    TARGET_DIRECTIONS_DEG,
    TARGET_DISTANCE,
    FitnessParams,
    score_path,
    target_point,
)
from tol_sim.outcome import MAX_DURATION, STATUS_OK, TrialOutcome
from tol_sim.trial import TrialRunner
from tol_sim.world import PhysicsSettings


def trial_report(outcome: TrialOutcome, direction_deg: float,
                 params: FitnessParams = FitnessParams()) -> dict[str, Any]:
    """Score one trial toward a target direction. A trial that did not run to the end (physics
    blow-up, invalid input) scores 0 and says why."""
    report: dict[str, Any] = {
        "target_direction": direction_deg,
        "target": list(outcome.target),
        "status": outcome.status,
    }
    if outcome.error:
        report["error"] = outcome.error
    if outcome.ok and len(outcome.path) >= 2:
        score = score_path(outcome.path[:, 1:3], math.radians(direction_deg), params)
        report.update(score.as_dict())
    else:
        report.update(beta=0.0, alpha=0.0, theta=0.0, gamma=0.0,
                      path_length=outcome.path_length, fitness=0.0)
    report["path"] = [{"t": round(float(s[0]), 9), "x": float(s[1]), "y": float(s[2]),
                       "heading": float(s[3])} for s in outcome.path]
    report["sim_time"] = outcome.sim_time
    report["wall_time"] = outcome.wall_time
    return report


def evaluate(body_file: str, brain_file: str | None, directions: list[float],
             duration: float, physics: PhysicsSettings, control: ControllerSettings,
             distance: float = TARGET_DISTANCE) -> dict[str, Any]:
    body_path = resolve_robot_file(body_file)
    body = load_body(body_path)
    brain = load_brain(brain_file or brain_file_for(body_path))
    brain.check_fits(body)
    runner = TrialRunner(physics, control)
    try:
        trials = []
        for d in directions:
            outcome = runner.run(body, brain, target_point(math.radians(d), distance), duration)
            trials.append(trial_report(outcome, d))
    finally:
        runner.close()
    header = {"robot": body.name, "body_file": str(body_path), "duration": duration,
              "start_heading": physics.start_heading}
    if len(trials) == 1:
        return {**header, **trials[0]}
    return {**header, "fitness": float(sum(t["fitness"] for t in trials) / len(trials)),
            "trials": trials}


@command
def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(prog="evaluate", description=__doc__.split("\n")[0])
    ap.add_argument("body", help="robot description file (JSON/YAML) or example name")
    ap.add_argument("brain", nargs="?", help="brain file (default: BODY's paired .brain file)")
    ap.add_argument("--target-direction", type=float, nargs="+", metavar="DEG",
                    default=list(TARGET_DIRECTIONS_DEG),
                    help="target direction(s) in degrees (default: 0 120 240)")
    ap.add_argument("--all-targets", action="store_true",
                    help="the paper's three targets, 0, 120 and 240 degrees")
    ap.add_argument("--distance", type=float, default=TARGET_DISTANCE,
                    help="target distance from the origin, m (default 10)")
    ap.add_argument("--duration", type=float, default=50.0, help="seconds per trial (50)")
    ap.add_argument("--physics-rate", type=float, default=PhysicsSettings.physics_rate)
    ap.add_argument("--start-heading", type=float, default=PhysicsSettings.start_heading,
                    metavar="DEG", help="the robot's front at spawn, degrees from world +x "
                    f"(default {PhysicsSettings.start_heading:g}: the authors', facing +y)")
    ap.add_argument("--control-rate", type=float, default=ControllerSettings.control_rate)
    ap.add_argument("--integrator", default=ControllerSettings.integrator)
    ap.add_argument("--indent", type=int, default=None,
                    help="indent the JSON (default: one line in a pipe, one key and one path "
                         "sample per line on a terminal)")
    args = ap.parse_args(argv)
    directions = list(TARGET_DIRECTIONS_DEG) if args.all_targets else args.target_direction
    try:
        require_number("--duration", args.duration, 0, strict=True, maximum=MAX_DURATION)
        physics = PhysicsSettings(physics_rate=args.physics_rate,
                                  start_heading=args.start_heading)
        control = ControllerSettings(control_rate=args.control_rate, integrator=args.integrator)
        result = evaluate(args.body, args.brain, directions, args.duration, physics, control,
                          args.distance)
    except (RobotFileError, FileNotFoundError, ValueError) as exc:
        print(f"evaluate: {exc}", file=sys.stderr)
        raise SystemExit(2) from None
    print_json(result, args.indent)
    failed = [t for t in result.get("trials", [result]) if t["status"] != STATUS_OK]
    if failed:     # the JSON says what happened; the exit code says that it did
        for t in failed:
            print(f"evaluate: trial toward {t['target_direction']:g} deg: {t['status']}: "
                  f"{t.get('error', '')}", file=sys.stderr)
        raise SystemExit(1)


if __name__ == "__main__":
    main()
