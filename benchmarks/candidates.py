"""candidates: physics settings that could make a trial cheaper, against today's settings and
the high-fidelity reference, side by side in one run.

A candidate is a name and the PhysicsSettings fields it changes, ``NAME:FIELD=VALUE,...``
(``--candidate half-rate:physics_rate=120,solver_iterations=20``); the defaults are the ones
docs/physics.md reports. Per robot (the example robots and, with ``--runs``, the evolved bodies
of recorded runs' final populations, benchmarks/bodies.py): its own brain (shipped or evolved)
and ``--brains`` - 1 random brains in today's gait scale (an example robot at least 6 brains in
all), each assessed as the paper does (50 s toward each of the three targets) under ``today``
(the defaults), every candidate, and ``ref`` (960 Hz, 30 solver iterations: the reference of
docs/physics.md). Today and the candidates are interleaved brain by brain, their order rotated
from one brain to the next, on the same bodies and brains; time per trial is CPU seconds
(time.process_time), less disturbed by the machine's other load than wall time.

Per robot and setting: CPU per trial, the reference's brain-to-brain spread (IQR over brains)
of displacement and path length, the setting's median |diff| to the reference and its fitness
rank correlation with it, and the own brain's beta per target. Per group (example, evolved):
the median CPU per trial of each setting and its speed against today, how many robots stay
within the spread, and the median rank correlation. ``--jobs`` robots run in parallel
processes (each its own trials, so the per-process CPU time is unaffected).
"""

from __future__ import annotations

import argparse
import dataclasses
import multiprocessing
import statistics
import time

import numpy as np
from scipy.stats import spearmanr

from benchmarks.bodies import Robot, add_bodies_options, robots_from
from benchmarks.common import DEFAULT_SCALE, assess, option, random_brains
from tol_sim.trial import TrialRunner
from tol_sim.world import PhysicsSettings

NAME = "candidates"
DURATION = "~25 min"
MEASURES = ("physics candidates vs today's settings: CPU per 50 s trial (interleaved) and "
            "fidelity against the 960 Hz / 30-iteration reference, examples and evolved bodies")

REFERENCE = PhysicsSettings(physics_rate=960.0, solver_iterations=30, solver_residual=1e-7)
DEFAULT_CANDIDATES = ("merged:merge_collision_boxes=true",
                      "half-rate:physics_rate=120,solver_iterations=20")
FIGURES = ("disp", "length", "fitness")
EXAMPLE_BRAINS = 6            # at least, per example robot (shipped + random)
_ROBOTS: list[Robot] = []     # set before the worker processes fork
_SETTINGS: dict[str, PhysicsSettings] = {}


def parse_candidate(text: str) -> tuple[str, PhysicsSettings]:
    """``NAME:FIELD=VALUE,...`` -> (NAME, today's settings with those fields changed)."""
    name, _, changes = text.partition(":")
    fields = {f.name: f for f in dataclasses.fields(PhysicsSettings)}
    values: dict[str, object] = {}
    for item in filter(None, changes.split(",")):
        key, _, value = item.partition("=")
        if key not in fields:
            raise SystemExit(f"candidate {name!r}: no physics setting {key!r} (one of "
                             f"{', '.join(fields)})")
        default = fields[key].default
        values[key] = (value.lower() in ("1", "true", "yes") if isinstance(default, bool)
                       else type(default)(value))
    if not name or name in ("today", "ref"):
        raise SystemExit(f"candidate {text!r}: give it a name other than today/ref, NAME:...")
    try:
        return name, PhysicsSettings(**values)
    except ValueError as exc:
        raise SystemExit(f"candidate {name!r}: {exc}") from None


def measure(index: int, brains: int) -> dict:
    """One robot: every setting's figures per brain (arrays) and CPU per trial (list)."""
    robot = _ROBOTS[index]
    brains = brains if robot.group == "evolved" else max(brains, EXAMPLE_BRAINS)
    chosen = [robot.brain, *random_brains(robot.body, DEFAULT_SCALE, brains - 1)]
    runners = {k: TrialRunner(s) for k, s in _SETTINGS.items()}
    rows: dict[str, list] = {k: [] for k in _SETTINGS}
    cpu: dict[str, list] = {k: [] for k in _SETTINGS}
    compared = [k for k in _SETTINGS if k != "ref"]
    for i, brain in enumerate(chosen):
        shift = i % len(compared)
        for k in [*compared[shift:], *compared[:shift], "ref"]:
            t0 = time.process_time()
            rows[k].append(assess(runners[k], robot.body, brain))
            cpu[k].append((time.process_time() - t0) / 3)
    for r in runners.values():
        r.close()
    out = {"cpu": cpu, "beta": {k: rows[k][0]["beta"] for k in _SETTINGS}}
    for k in _SETTINGS:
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
    today = statistics.median(m["cpu"]["today"])
    parts = [f"  {robot.label:22} {len(robot.body.joints)} h  today {today:.3f} s"]
    for k in _SETTINGS:
        f = fidelity(m, k)
        cpu = statistics.median(m["cpu"][k])
        beta = "/".join(f"{b:+.2f}" for b in m["beta"][k])
        speed = f" ({today / cpu:.2f}x)" if k != "ref" else ""
        fit = (f" |diff| {f['disp']:.3f}/{f['length']:.3f} rho {f['rho']:.2f}"
               if k != "ref" else f" spread {f['spread_disp']:.3f}/{f['spread_length']:.3f}")
        parts.append(f"{k} {cpu:.3f} s{speed}{fit} beta {beta}"
                     f"{' steers' if min(m['beta'][k]) > 0 else ''}")
    return " | ".join(parts)


def group_line(group: str, results: list[dict]) -> str:
    """Medians over a group's robots and brains; robots within the spread."""
    cpu = {k: statistics.median(c for m in results for c in m["cpu"][k]) for k in _SETTINGS}
    lines = [f"  {group} ({len(results)} robots): median CPU/trial ref {cpu['ref']:.3f} s"]
    for k in _SETTINGS:
        if k == "ref":
            continue
        fid = [fidelity(m, k) for m in results]
        within = sum(f["within"] for f in fid)
        rho = np.nanmedian([f["rho"] for f in fid])
        lines.append(f"    {k:12} {cpu[k]:.3f} s ({cpu['today'] / cpu[k]:.2f}x today); "
                     f"within the spread (disp and L) {within} of {len(results)}; median rho "
                     f"{rho:.2f}")
    return "\n".join(lines)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_bodies_options(parser)
    option(parser, "--brains", 3, "brains per robot: its own and random ones")
    option(parser, "--jobs", 2, "robots measured in parallel processes")
    parser.add_argument("--candidate", action="append", metavar="NAME:FIELD=VALUE,...",
                        help="a candidate (repeatable; default: "
                             f"{' and '.join(DEFAULT_CANDIDATES)})")


def run(args: argparse.Namespace) -> None:
    _ROBOTS[:] = robots_from(args)
    _SETTINGS.clear()
    _SETTINGS["today"] = PhysicsSettings()
    _SETTINGS.update(parse_candidate(c) for c in args.candidate or DEFAULT_CANDIDATES)
    _SETTINGS["ref"] = REFERENCE
    print(f"physics candidates: {len(_ROBOTS)} robots x {args.brains} brains (own + random), "
          f"3 x 50 s trials each under {' / '.join(_SETTINGS)} (ref: 960 Hz, 30 iterations)",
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
