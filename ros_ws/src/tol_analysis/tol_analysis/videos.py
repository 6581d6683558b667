"""Videos of the best robots: the fittest robot of each method replayed toward each target.

Each robot's trials are re-simulated from its run's bag with tol_evolution's replay (the run's
own physics and controller settings; the path is checked against the recorded one) and filmed
offscreen with PyBullet (tol_sim.video): a following camera, the path and the target drawn, the
time and the trial's fitness written on. The report embeds the GIFs. Needs pybullet; skipped
with ``--no-robots`` / ``--no-videos``.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from tol_analysis.plotting import Figure, mode_label, ordered_groups, plot_json
from tol_analysis.runs import RunData, fittest
from tol_analysis.stat_tools import SHORT_LABELS

FPS = 5.0
SIZE = (320, 240)


def best_robot_videos(groups: dict[str, list[RunData]], out_dir: Path, fps: float = FPS,
                      size: tuple[int, int] = SIZE) -> Figure | None:
    """GIFs of each method's best robot toward each of its run's targets (videos/)."""
    from tol_evolution.bag.reader import read_run
    from tol_evolution.run.replay import pick, replay

    folder = Path(out_dir) / "videos"
    files: list[Path] = []
    numbers: dict[str, Any] = {}
    for mode, runs in ordered_groups(groups).items():
        pool = fittest(runs)
        if not pool:
            continue
        run, robot = pool[0]
        records = read_run(run.path)
        directions = run.config.get("trial", {}).get("target_directions_deg", [])
        entries = []
        for k, direction in enumerate(directions):
            video = folder / f"best-{mode}-target{k}.gif"
            if video.exists():
                video.unlink()          # the analysis redraws everything it writes
            folder.mkdir(parents=True, exist_ok=True)
            trial = pick(records, robot=robot.id, target=k)
            title = (f"{SHORT_LABELS.get(mode, mode)} robot {robot.id}, target "
                     f"{float(direction):g} deg")
            result = replay(trial, video=video, fps=fps, size=size, title=title)
            files.append(video)
            entries.append({"target": k, "direction_deg": float(direction),
                            "fitness": trial.fitness, "file": video.name,
                            "path_equals_recorded": result.identical,
                            "max_deviation": (result.deviation
                                              if math.isfinite(result.deviation) else None)})
        numbers[mode] = {"seed": run.seed, "robot": robot.id, "generation": robot.generation,
                         "fitness": robot.fitness, "trials": entries}
    if not files:
        return None
    who = "; ".join(f"{mode_label(m)}: seed {n['seed']} robot {n['robot']} (fitness "
                    f"{n['fitness']:.3g})" for m, n in numbers.items())
    same = all(e["path_equals_recorded"] for n in numbers.values() for e in n["trials"])
    check = ("every replayed path equals the recorded one" if same
             else "SOME REPLAYED PATHS DIFFER FROM THE RECORDED ONES (see the numbers)")
    return Figure("trajectory_videos", "", "The best robots walking toward each target",
                 f"The fittest robot of each method replayed toward each target ({who}), "
                 f"{fps:g} frames per simulated second: the magenta line is its path, the green "
                 f"ring or edge arrow the target; {check}.", files, plot_json(numbers),
                  gallery=True)
