"""video: wall time per frame of trial videos (tol_sim.video) at 480x360 and 320x240.

Per robot and size, one ``--duration`` s trial of the shipped brain toward the 120° target at
10 fps with TinyRenderer. Per frame (ms): capture = render + compress (the trial with the
recorder minus the trial without it, over the frames), overlays, and GIF and MP4 encoding alone
(save minus the overlays); the stored kB per frame; and whether the filmed path equals the
unfilmed one, with and without visual shapes. The videos are left in ``--dir``.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from benchmarks.common import add_robots_option, example_robot, option
from tol_evolution.run.fitness import TARGET_DIRECTIONS_RAD, target_point
from tol_sim.trial import TrialRunner
from tol_sim.video import VideoRecorder

NAME = "video"
DURATION = "~2 min"
MEASURES = ("ms per frame of trial videos at 480x360 and 320x240 (capture, overlays, GIF, "
            "MP4 encoding), kB per frame, filmed path = unfilmed")

FPS = 10.0
SIZES = ((480, 360), (320, 240))


def elapsed(fn):
    """(what ``fn()`` returns, its wall time s)."""
    start = time.perf_counter()
    result = fn()
    return result, time.perf_counter() - start


def compose_every_frame(rec: VideoRecorder) -> None:
    """The overlays of every frame, drawn and dropped (as saving draws them)."""
    for i in range(len(rec)):
        rec.compose(i)


def size_line(name: str, size: tuple[int, int], duration: float, out_dir: Path) -> str:
    """One robot's figures at one video size."""
    body, brain = example_robot(name)
    target = target_point(TARGET_DIRECTIONS_RAD[1])
    runner = TrialRunner(visuals=True)
    bare, plain = elapsed(lambda: runner.run(body, brain, target, duration))
    rec = VideoRecorder(target, FPS, size, title=f"{name}, target 120°")
    filmed, with_rec = elapsed(lambda: runner.run(body, brain, target, duration, observer=rec,
                                                  observe_period=1 / FPS))
    runner.close()
    n = len(rec)
    _, overlays = elapsed(lambda: compose_every_frame(rec))
    times = []
    for suffix in (".gif", ".mp4"):
        _, saving = elapsed(lambda s=suffix: rec.save(out_dir / f"{name}-{size[0]}x{size[1]}{s}"))
        times.append(saving - overlays)
    # The filmed path equals the unfilmed one, with or without visual shapes.
    headless = TrialRunner()
    same = (np.array_equal(bare.path, filmed.path)
            and np.array_equal(headless.run(body, brain, target, duration).path, filmed.path))
    headless.close()
    ms = [1000 * v / n for v in (with_rec - plain, overlays, *times)]
    return (f"{name:8} {size[0]:4d}x{size[1]:<3d} {n:6d} | "
            f"{' '.join(f'{v:8.1f}' for v in ms)} | {rec.nbytes / n / 1000:8.1f} | {same}")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_robots_option(parser)
    option(parser, "--duration", 10.0, "simulated seconds of each filmed trial")
    option(parser, "--dir", "/tmp/tol-bench-videos", "where the videos are written")


def run(args: argparse.Namespace) -> None:
    print(f"{args.duration:g} s trials at {FPS:g} fps, TinyRenderer; per frame (ms): capture = "
          f"render + compress (trial with minus trial without the recorder) / frames")
    print(f"{'robot':8} {'size':>8} {'frames':>6} | {'capture':>8} {'overlays':>8} "
          f"{'gif':>8} {'mp4':>8} | {'kB/frame':>8} | same path")
    out_dir = Path(args.dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    for name in args.robots:
        for size in SIZES:
            print(size_line(name, size, args.duration, out_dir), flush=True)
    print(f"gif, mp4: encoding alone (save minus the overlays); videos in {out_dir}")
