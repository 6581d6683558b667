"""The best robot of every run and the paper's claims checked against the data.

    claims = paper_claims(groups, research_questions(groups))
    claims["rows"]: [{"claim", "this run", "holds"}, ...], claims["scale"]

Each claim of the paper (RQ1 three ways, RQ2's directions, RQ3, the trajectories) gets the
same quantity from these runs and a verdict, with the scale of the runs beside it: a claim
holds only when the data shows it.
"""

from __future__ import annotations

import math
import warnings

import numpy as np

from tol_analysis.runs import Robot, RunData
from tol_analysis.stat_tools import (
    ALPHA,
    EL,
    EO,
    SHORT_LABELS,
    fmt,
    mean_or_none,
    ordered_modes,
    used_runs,
)
from tol_controller.steering import LEFT, RIGHT
from tol_evolution.run.fitness import FitnessParams, score_path

# RQ2 in the paper (figure "6 traits", fitness landscapes): with learning, more branching,
# relatively more limbs, more symmetry and more bricks than Evolution Only.
PAPER_RQ2 = {"branching": +1, "limbs": +1, "symmetry": +1, "bricks": +1}


def _fitness_params(r: RunData) -> FitnessParams:
    return FitnessParams(**r.config.get("fitness", {}))


def lateral_hinges(robot: Robot) -> tuple[int, int]:
    """Hinges left and right of the robot's forward axis: the joints the steering policy
    slows to turn (a body without hinges on both sides cannot be steered both ways)."""
    if not robot.body.get("modules"):
        return 0, 0                  # no body recorded (an analysis of hand-made records)
    sides = [j.side for j in robot.to_body().joints]
    return sides.count(LEFT), sides.count(RIGHT)


def steerable_bodies(groups: dict[str, list[RunData]]) -> dict:
    """Per method: robots built and how many had hinges on both sides of the forward axis."""
    out = {}
    for mode in ordered_modes(groups):
        robots = [rb for r in used_runs(groups[mode]) for rb in r.robots.values()]
        both = sum(1 for rb in robots if min(lateral_hinges(rb)) >= 1)
        out[mode] = {"robots": len(robots), "hinges_on_both_sides": both}
    return out


def _scored(rb: Robot, params: FitnessParams) -> list:
    """(fitness terms, trial time) of a robot's best brain toward each of its targets; trials
    that did not run are left out."""
    return [(score_path(path[:, 1:3], direction, params), path[-1, 0])
            for direction, path in rb.best_trials if len(path) >= 2 and path[-1, 0] > 0]


def steers(rb: Robot, params: FitnessParams) -> bool:
    """Whether a robot's best brain makes progress (beta > 0) toward every target (a target
    whose trial did not run counts as no progress)."""
    scored = _scored(rb, params)
    return 0 < len(scored) == len(rb.best_trials) and all(sc.beta > 0 for sc, _ in scored)


def best_robots(groups: dict[str, list[RunData]]) -> list[dict]:
    """Per run, its best robot (fittest of the last generation): fitness, speed (cm/s) and its
    progress beta toward each target and the targets it scores on (F > 0, equation 8). It
    steers when beta > 0 toward every target. Beside it,
    how many of the run's robots steer and the fittest of them (``best_steerer``: its id,
    fitness and rank by fitness among all the run's robots, 1 = fittest; None if none steers):
    at small scale whether the best robot steers can turn on one robot near the top."""
    out = []
    for mode in ordered_modes(groups):
        for r in used_runs(groups[mode]):
            best = r.best(1)
            if not best:
                continue
            rb, params = best[0], _fitness_params(r)
            scored = _scored(rb, params)
            left, right = lateral_hinges(rb)
            ranked = sorted((x for x in r.robots.values() if x.best_trials),
                            key=lambda x: (-x.fitness, x.id))
            steering = [(k, x) for k, x in enumerate(ranked, 1) if steers(x, params)]
            top = steering[0] if steering else None
            out.append({"mode": mode, "seed": r.seed, "robot": rb.id, "fitness": rb.fitness,
                        "hinges_left": left, "hinges_right": right,
                        "directions_deg": [math.degrees(d) for d, _ in rb.best_trials],
                        "beta": [sc.beta for sc, _ in scored],
                        "targets_scored": sum(1 for sc, _ in scored if sc.fitness > 0),
                        "displacement": mean_or_none([sc.gamma for sc, _ in scored]),
                        "speed_cm_s": mean_or_none([100.0 * sc.gamma / t for sc, t in scored]),
                        "steers": steers(rb, params),
                        "robots": len(ranked), "robots_steering": len(steering),
                        "best_steerer": None if top is None else {
                            "robot": top[1].id, "fitness": top[1].fitness, "rank": top[0]}})
    return out


def _scale(groups: dict[str, list[RunData]]) -> str:
    runs = [r for m in ordered_modes(groups) for r in used_runs(groups[m])]
    if not runs:
        return "no runs"
    c = runs[0].config
    ev, le, tr = c.get("evolution", {}), c.get("learning", {}), c.get("trial", {})
    brains = le.get("population", 0) * (1 + le.get("iterations", 0))
    counts = ", ".join(f"{len(used_runs(groups[m]))} {SHORT_LABELS[m]}"
                       for m in ordered_modes(groups))
    scored = sorted({r.scored_by for r in runs})
    fitness = ("" if scored == ["mean"] else
               f", fitness aggregate {' and '.join(scored)}"
               + (" (re-scored)" if any(r.rescored for r in runs) else ""))
    return (f"{counts} runs; mu = {ev.get('population')}, lambda = {ev.get('offspring')}, "
            f"{ev.get('generations')} generations, {brains} brains learned per robot, "
            f"{fmt(tr.get('duration'))} s trials{fitness} (paper: 10 + 10 runs; mu = 100, "
            f"lambda = 50, 30 generations, 110 brains, 50 s{'' if not fitness else ', mean'})")


def _holds(value: bool | None) -> str:
    return "n/a" if value is None else ("yes" if value else "no")


def _mean_curve(runs: list[RunData], key: str) -> tuple[np.ndarray, np.ndarray]:
    """Across-run mean of a generation_table column over the generations every run has."""
    tables = [r.generation_table() for r in runs]
    last = min(int(t["generation"][-1]) for t in tables)
    gens = np.arange(int(tables[0]["generation"][0]), last + 1)
    values = [np.array([t[key][t["generation"] == g][0] for g in gens]) for t in tables]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # a generation without any speed
        return gens, np.nanmean(np.vstack(values), axis=0)


Row = dict[str, str]


def _row(claim: str, paper: str, this_run: str, holds: str) -> Row:
    return {"claim": claim, "paper": paper, "this_run": this_run, "holds": holds}


def _rq1_claims(eo: list[RunData], el: list[RunData], stats: dict) -> list[Row]:
    """RQ1 three ways: first-generation E+L vs last-generation EO, the best robots at an equal
    budget of evaluations, and the generations to reach EO's final speed."""
    first_el = mean_or_none([r.generations[0].mean_fitness for r in el])
    last_eo = mean_or_none([r.generations[-1].mean_fitness for r in eo])
    last_gen = min(r.generations[-1].generation for r in eo)
    ee = stats["rq1"]["equal_evaluations"]
    best = {m: [p["max_fitness"] for p in ee["per_run"][m] if p["max_fitness"] is not None]
            for m in (EO, EL)}
    top = {m: max(v) if v else None for m, v in best.items()}
    g_eo, v_eo = _mean_curve(eo, "mean_velocity")
    g_el, v_el = _mean_curve(el, "mean_velocity")
    level = float(v_eo[-1])
    reach_eo = next((int(g) for g, v in zip(g_eo, v_eo) if v >= level), None)
    reach_el = next((int(g) for g, v in zip(g_el, v_el) if v >= level), None)
    el_text = f"E+L in generation {reach_el}" if reach_el is not None else "E+L never"
    return [
        _row("RQ1: E+L's mean fitness in its first generation is at least Evolution Only's "
             "after all generations",
             "yes (E+L generation 0 above EO generation 30)",
             f"E+L generation 0: {fmt(first_el)}; EO generation {last_gen}: {fmt(last_eo)}",
             _holds(first_el is not None and last_eo is not None and first_el >= last_eo)),
        _row("RQ1: at an equal budget of evaluations the best E+L robot beats the best EO "
             "robot", "31.90 vs 1.92 at 30,000 evaluations",
             f"{fmt(top[EL])} vs {fmt(top[EO])} at {fmt(ee['evaluations'])} evaluations",
             _holds(None if None in top.values() else top[EL] > top[EO])),
        _row("RQ1: E+L reaches Evolution Only's final speed in fewer generations",
             "E+L in 8 generations, EO in 21",
             f"EO's final mean speed {fmt(100 * level)} cm/s: EO reached it in generation "
             f"{reach_eo}, {el_text}",
             _holds(reach_el is not None and reach_eo is not None and reach_el < reach_eo)),
    ]


def _rq2_claim(stats: dict) -> Row:
    """RQ2: which descriptors differ significantly, against the paper's directions."""
    tests = stats["rq2"]["pooled"]["descriptors"] if stats["rq2"].get("available") else {}
    sig = {d: 1 if t["effect_size"] > 0 else -1 for d, t in tests.items()
           if t.get("p_holm") is not None and t["p_holm"] < ALPHA}
    agree = [d for d in sig if PAPER_RQ2.get(d) == sig[d]]
    text = ("; ".join(f"{d} {'higher' if v > 0 else 'lower'} with learning"
                      for d, v in sig.items()) or "no descriptor differs significantly")
    if agree and len(agree) == len(sig) and set(agree) == set(PAPER_RQ2):
        holds = "yes"    # every difference the paper reports, and no other
    elif agree:
        holds = "partly"
    else:
        holds = "no"     # nothing differs, or only in other ways than the paper's
    return _row("RQ2: learning leads to different morphologies",
                "E+L: more branching, limbs, symmetry and bricks",
                f"{text} (pooled final populations, Holm p < {fmt(ALPHA)})", holds)


def _rq3_claim(stats: dict) -> Row | None:
    fit = stats["rq3"].get("linregress", {}) if stats["rq3"].get("available") else {}
    if fit.get("slope") is None:
        return None
    grows = fit["p_value"] is not None and fit["p_value"] < ALPHA and fit["slope"] > 0
    return _row("RQ3: the learning delta grows over the generations",
                "steady growth over 30 generations",
                f"slope {fmt(fit['slope'])} per generation, p = {fmt(fit['p_value'])}",
                _holds(grows))


def _trajectory_claim(bests: list[dict]) -> Row:
    """EO's best travel far but not toward the targets; E+L's best efficiently toward them."""
    stat = {}
    for m in (EO, EL):
        mine = [b for b in bests if b["mode"] == m and b["displacement"]]
        disp = mean_or_none([b["displacement"] for b in mine])
        eff = mean_or_none([float(np.mean(b["beta"])) / b["displacement"] for b in mine])
        stat[m] = (disp, eff, sum(b["steers"] for b in mine), len(mine))
    (d_eo, e_eo, s_eo, n_eo), (d_el, e_el, s_el, n_el) = stat[EO], stat[EL]
    ok = None if None in (d_eo, d_el, e_eo, e_el) else d_eo > d_el and e_el > e_eo
    return _row("Trajectories: EO's best robots travel far but not toward the targets; E+L's "
                "best travel less, efficiently toward them",
                "yes (trajectory figure)",
                f"mean displacement EO {fmt(d_eo)} m, E+L {fmt(d_el)} m; mean progress per "
                f"metre travelled (beta / displacement) EO {fmt(e_eo)}, E+L {fmt(e_el)}; best "
                f"robots with beta > 0 toward every target: EO {s_eo} of {n_eo}, E+L {s_el} "
                f"of {n_el}", _holds(ok))


def paper_claims(groups: dict[str, list[RunData]], stats: dict) -> dict:
    """The paper's claims next to what these runs show: one row per claim (claim, paper,
    this run, holds = yes / no / partly / n/a) and the scale of the runs. ``stats`` holds
    rq1..rq3 and best_robots (research_questions). Claims comparing the methods need runs of
    both."""
    eo, el = used_runs(groups.get(EO, [])), used_runs(groups.get(EL, []))
    both = bool(eo) and bool(el)
    rows = [*_rq1_claims(eo, el, stats), _rq2_claim(stats)] if both else []
    rq3 = _rq3_claim(stats)
    if rq3 is not None:
        rows.append(rq3)
    if both:
        rows.append(_trajectory_claim(stats["best_robots"]))
    return {"scale": _scale(groups), "rows": rows}
