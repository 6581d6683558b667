"""collision: the merged collision geometry (PhysicsSettings.merge_collision_boxes) against
today's settings and the high-fidelity reference, side by side in one run.

Per robot (the example robots and, with ``--runs``, the evolved bodies of recorded runs' final
populations, benchmarks/bodies.py): its own brain (shipped or evolved) and ``--brains`` - 1
random brains in today's gait scale (an example robot at least 6 brains in all), each assessed
as the paper does (50 s toward each of the three targets) under three settings: ``today`` (the
defaults), ``merged`` (the defaults with merged collision boxes) and ``ref`` (960 Hz, 30 solver
iterations, the module boxes: the reference of docs/physics.md). Today and merged alternate
brain by brain (ABBA), on the same bodies and brains; time per trial is CPU seconds
(time.process_time), less disturbed by the machine's other load than wall time.

Per robot: collision boxes before / after merging, CPU per trial of each setting, the
reference's brain-to-brain spread (IQR over brains) of displacement and path length, each
setting's median |diff| to the reference and fitness rank correlation with it, and the own
brain's beta per target. Per group (example, evolved): the medians, and how many robots stay
within the spread. ``--jobs`` robots run in parallel processes (each its own trials, so the
per-process CPU time is unaffected).
"""

from __future__ import annotations

import argparse
import multiprocessing
import statistics
import time

import numpy as np
from scipy.stats import spearmanr

from benchmarks.bodies import Robot, add_bodies_options, robots_from
from benchmarks.common import DEFAULT_SCALE, assess, option, random_brains
from tol_controller.geometry import layout, local_frame
from tol_sim.trial import TrialRunner
from tol_sim.world import PhysicsSettings, merged_boxes

NAME = "collision"
DURATION = "~20 min"
MEASURES = ("merged collision boxes vs today's settings: CPU per 50 s trial (interleaved) and "
            "fidelity against the 960 Hz / 30-iteration reference, examples and evolved bodies")

SETTINGS = {"today": PhysicsSettings(),
            "merged": PhysicsSettings(merge_collision_boxes=True),
            "ref": PhysicsSettings(physics_rate=960.0, solver_iterations=30)}
FIGURES = ("disp", "length", "fitness")
EXAMPLE_BRAINS = 6            # at least, per example robot (shipped + random)
_ROBOTS: list[Robot] = []     # set before the worker processes fork


def box_counts(robot: Robot) -> tuple[int, int]:
    """Collision boxes of the body: one per module box, and after merging."""
    links = layout(robot.body)[0]
    merged = sum(len(merged_boxes([(b.half, *local_frame(link, b.pos, b.rot))
                                   for b in link.boxes])) for link in links)
    return sum(len(link.boxes) for link in links), merged


def measure(index: int, brains: int) -> dict:
    """One robot: every setting's figures per brain (arrays) and CPU per trial (list)."""
    robot = _ROBOTS[index]
    brains = brains if robot.group == "evolved" else max(brains, EXAMPLE_BRAINS)
    chosen = [robot.brain, *random_brains(robot.body, DEFAULT_SCALE, brains - 1)]
    runners = {k: TrialRunner(s) for k, s in SETTINGS.items()}
    rows = {k: [] for k in SETTINGS}
    cpu = {k: [] for k in SETTINGS}
    for i, brain in enumerate(chosen):
        order = ["today", "merged"] if i % 2 == 0 else ["merged", "today"]
        for k in [*order, "ref"]:
            t0 = time.process_time()
            rows[k].append(assess(runners[k], robot.body, brain))
            cpu[k].append((time.process_time() - t0) / 3)
    for r in runners.values():
        r.close()
    out = {"cpu": cpu, "boxes": box_counts(robot),
           "beta": {k: rows[k][0]["beta"] for k in SETTINGS}}
    for k in SETTINGS:
        out[k] = {f: np.array([r[f] for r in rows[k]]) for f in FIGURES}
    return out


def fidelity(m: dict, k: str) -> dict:
    """Setting ``k`` against the reference: median |diff| of disp and L, their spread, rho."""
    ref = m["ref"]
    out = {f"spread_{f}": float(np.subtract(*np.nanpercentile(ref[f], [75, 25])))
           for f in ("disp", "length")}
    for f in ("disp", "length"):
        out[f] = float(np.nanmedian(np.abs(m[k][f] - ref[f])))
    rho = spearmanr(m[k]["fitness"], ref["fitness"])[0]
    out["rho"] = float(rho) if np.isfinite(rho) else float("nan")
    out["within"] = out["disp"] <= out["spread_disp"] and out["length"] <= out["spread_length"]
    return out


def robot_line(robot: Robot, m: dict) -> str:
    old, new = m["boxes"]
    t, g = fidelity(m, "today"), fidelity(m, "merged")
    ct, cm = (statistics.median(m["cpu"][k]) for k in ("today", "merged"))
    beta = " ".join(f"{b:+.2f}" for b in m["beta"]["merged"])
    return (f"  {robot.label:22} {len(robot.body.joints)} h, boxes {old:2}->{new:2}  CPU/trial "
            f"today {ct:.3f} merged {cm:.3f} ({ct / cm:.2f}x) ref "
            f"{statistics.median(m['cpu']['ref']):.3f}  spread disp {t['spread_disp']:.3f} "
            f"L {t['spread_length']:.3f}  |diff| disp/L today {t['disp']:.3f}/{t['length']:.3f}"
            f" merged {g['disp']:.3f}/{g['length']:.3f}  rho today {t['rho']:.2f} merged "
            f"{g['rho']:.2f}  own brain beta (merged) {beta}"
            f"{' (steers: beta > 0 to all)' if min(m['beta']['merged']) > 0 else ''}")


def group_line(group: str, results: list[dict]) -> str:
    """Medians over a group's robots and brains; robots within the spread."""
    cpu = {k: statistics.median(c for m in results for c in m["cpu"][k]) for k in SETTINGS}
    fid = {k: [fidelity(m, k) for m in results] for k in ("today", "merged")}
    within = {k: sum(f["within"] for f in fid[k]) for k in fid}
    rho = {k: np.nanmedian([f["rho"] for f in fid[k]]) for k in fid}
    changed = sum(m["boxes"][1] < m["boxes"][0] for m in results)
    return (f"  {group} ({len(results)} robots, {changed} with merged boxes): median CPU/trial "
            f"today {cpu['today']:.3f} s, merged {cpu['merged']:.3f} s "
            f"({cpu['today'] / cpu['merged']:.2f}x), ref {cpu['ref']:.3f} s; within the "
            f"spread (disp and L): today {within['today']}, merged {within['merged']}; median "
            f"rho today {rho['today']:.2f}, merged {rho['merged']:.2f}")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_bodies_options(parser)
    option(parser, "--brains", 3, "brains per robot: its own and random ones")
    option(parser, "--jobs", 2, "robots measured in parallel processes")


def run(args: argparse.Namespace) -> None:
    _ROBOTS[:] = robots_from(args)
    print(f"merged collision boxes: {len(_ROBOTS)} robots x {args.brains} brains (own + "
          f"random), 3 x 50 s trials each under today / merged / ref (960 Hz, 30 iterations)",
          flush=True)
    results: dict[int, dict] = {}
    ctx = multiprocessing.get_context("fork")
    with ctx.Pool(args.jobs) as pool:
        jobs = {i: pool.apply_async(measure, (i, args.brains)) for i in range(len(_ROBOTS))}
        for i, job in jobs.items():
            results[i] = job.get()
            print(robot_line(_ROBOTS[i], results[i]), flush=True)
    for group in dict.fromkeys(r.group for r in _ROBOTS):
        print(group_line(group, [results[i] for i, r in enumerate(_ROBOTS) if r.group == group]))
