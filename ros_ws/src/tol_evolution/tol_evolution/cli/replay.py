"""`replay RUN_DIR`: re-simulate a recorded trial into a bag to watch (Foxglove, RViz) or a video.

    ros2 run tol_evolution replay runs/x/evolution_learning-seed1 --best --out best.mcap
    ros2 run tol_evolution replay RUN_DIR --robot 17 --target 2 --brain inherited --video r17.gif
    ros2 run tol_evolution replay RUN_DIR --best --target 1 --out best.mcap --video best.mp4

The bag (one MCAP file) holds what a live sim_node and controller_node publish, stamped in sim
time from 0: ``/clock``, ``/odom``, ``/joint_states`` (20 Hz), ``/joint_commands`` (every control
tick), ``/robot_markers`` (a box per module), ``/path`` (every 0.2 s), ``/target_marker`` and
``/robot_description`` (the URDF; both transient local). Open it in Foxglove's 3D panel with
display frame ``odom``, or play it (``ros2 bag play best.mcap``) to RViz. The replayed path is
checked against the recorded one; a difference is reported and the exit code is 1.
"""

from __future__ import annotations

import argparse
import sys

from tol_evolution.bag.reader import read_run
from tol_evolution.bag.recorder import BagError
from tol_evolution.cli.terminal import command
from tol_evolution.run.config import ConfigError
from tol_evolution.run.replay import BRAINS, ReplayError, pick, replay


def _size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected WIDTHxHEIGHT, e.g. 480x360, got {text!r}") from None
    if not (16 <= w <= 4096 and 16 <= h <= 4096):
        raise argparse.ArgumentTypeError(f"width and height must be 16..4096, got {text!r}")
    return w, h


@command
def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(prog="replay", description=__doc__.split("\n")[0])
    ap.add_argument("run", metavar="RUN_DIR", help="a run directory (or its bag directory)")
    who = ap.add_mutually_exclusive_group(required=True)
    who.add_argument("--robot", type=int, metavar="ID", help="the robot's id")
    who.add_argument("--best", action="store_true",
                     help="the run's best robot (highest fitness that counts)")
    ap.add_argument("--target", type=int, default=0, metavar="K",
                    help="the target's index in the run's target directions (default 0)")
    ap.add_argument("--brain", choices=BRAINS, default="learned",
                    help="learned: the brain whose fitness counts (default); inherited: the "
                         "brain the robot was born with")
    ap.add_argument("--out", metavar="FILE.mcap", help="write the replay bag here")
    ap.add_argument("--video", metavar="FILE.gif|FILE.mp4", help="render a video here")
    ap.add_argument("--fps", type=float, default=10.0, help="video frames per second (10)")
    ap.add_argument("--size", type=_size, default=(480, 360), metavar="WxH",
                    help="video size in pixels (480x360)")
    args = ap.parse_args(argv)
    if args.out is None and args.video is None:
        ap.error("nothing to write: give --out FILE.mcap and/or --video FILE.gif")
    if args.out is not None and not args.out.endswith(".mcap"):
        ap.error(f"--out: a replay bag is an MCAP file (FILE.mcap), got {args.out!r}")
    try:
        trial = pick(read_run(args.run), robot=args.robot, best=args.best, target=args.target,
                     brain=args.brain)
        result = replay(trial, bag=args.out, video=args.video, fps=args.fps, size=args.size)
    except (BagError, ConfigError, ReplayError, ValueError, OSError) as exc:
        print(f"replay: {exc}", file=sys.stderr)
        raise SystemExit(2) from None
    print(result.summary())
    if args.out:
        print(f"bag: {args.out} ({result.messages} messages)")
    if args.video:
        print(f"video: {args.video}")
    if not result.identical:
        raise SystemExit(1)


if __name__ == "__main__":
    main()
