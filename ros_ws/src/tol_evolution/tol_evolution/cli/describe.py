"""`describe BODY`: the morphological descriptors of a robot file or example, as JSON.

    ros2 run tol_evolution describe spider --indent 2
    ros2 run tol_evolution describe my_robot.yaml

The descriptors are the paper's (tol_evolution.run.descriptors): size, bricks, hinges,
proportion, limbs, symmetry, branching, and a few counts behind them.
"""

from __future__ import annotations

import argparse
import sys

from tol_controller.body import RobotFileError, load_body, resolve_robot_file
from tol_evolution.cli.terminal import command, print_json
from tol_evolution.run.descriptors import NO_OFF_AXIS_SYMMETRY, describe


@command
def main(argv: list[str] | None = None) -> None:
    """`describe BODY`: print the descriptors of a robot file or example as JSON (exit 2 on a
    file that cannot be read as a body, or an option out of range); one line in a pipe, one
    key per line on a terminal."""
    ap = argparse.ArgumentParser(prog="describe", description=__doc__.split("\n")[0])
    ap.add_argument("body", help="robot description file (JSON/YAML) or example name")
    ap.add_argument("--indent", type=int, default=None,
                    help="indent the JSON (default: one line in a pipe, one key per line on a "
                         "terminal)")
    ap.add_argument("--no-off-axis-symmetry", type=float, default=NO_OFF_AXIS_SYMMETRY,
                    metavar="S", help="symmetry of a mirror with no module off its axis "
                                      f"(default {NO_OFF_AXIS_SYMMETRY}, as the authors)")
    args = ap.parse_args(argv)
    try:
        body = load_body(resolve_robot_file(args.body))
        result = describe(body, no_off_axis_symmetry=args.no_off_axis_symmetry)
    except (RobotFileError, FileNotFoundError, ValueError) as exc:
        print(f"describe: {exc}", file=sys.stderr)
        raise SystemExit(2) from None
    print_json(result, args.indent)


if __name__ == "__main__":
    main()
