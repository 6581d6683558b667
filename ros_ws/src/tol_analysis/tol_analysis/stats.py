"""The statistics that answer the paper's three research questions, as one JSON-able dict.

    stats = research_questions(group_by_mode(load_runs(["runs"])))
    stats["rq1"]["verdict"], stats["rq2"]["pooled"]["descriptors"]["size"]["p_holm"]

- RQ1 (savings in evolutionary trials): robots built until the population's max fitness first
  reaches 25/50/75/100 % of Evolution Only's best (its runs' best max fitness, averaged), and
  their ratio; max and mean fitness at equal robots built; max fitness at equal evaluations.
- RQ2 (different morphologies?): each descriptor of the final populations, Evolution Only vs
  Evolution + Learning, pooled robots and per-run means, Holm-corrected across descriptors.
- RQ3 (does the learning delta grow?): linear regression (and Spearman) of the population-mean
  learning delta on the generation, over every (run, generation) of Evolution + Learning.

Comparisons are two-sided Mann-Whitney U tests (scipy.stats.mannwhitneyu) with the
rank-biserial correlation r = 1 - 2U/(n1 n2) as effect size, U being Evolution Only's statistic,
so r > 0 means Evolution + Learning is larger (r equals Cliff's delta). With fewer than two
values on a side there is no test: U and r are given, the p-value is None and a caveat says so.
Every verdict is a sentence built from the numbers; None stands for "not available".
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from typing import Any

import numpy as np
from scipy import stats as sps

from tol_analysis.runs import DESCRIPTORS, MODE_LABELS, MODES, RunData
from tol_evolution.run.fitness import FitnessParams, score_path

EO, EL = MODES
SHORT_LABELS = {EO: "EO", EL: "E+L"}
ALPHA = 0.05
LEVELS = (0.25, 0.5, 0.75, 1.0)
HEADLINE_LEVEL = 0.5
FEW = 5     # fewer values than this on a side: a Mann-Whitney test has little power
EFFECT_SIZE = ("rank-biserial r = 1 - 2U/(n1 n2), U of Evolution Only "
               "(r > 0: Evolution + Learning larger; equals Cliff's delta)")
TEST = "Mann-Whitney U, two-sided"
QUESTIONS = {
    "rq1": "How much 'savings' (in terms of evolutionary trials) can we achieve by adding "
           "infant learning as defined by the Triangle of Life architecture?",
    "rq2": "Will the addition of learning lead to different evolved morphologies?",
    "rq3": "How does the morphological intelligence (measured by the learning delta) evolve "
           "over consecutive generations?",
}


def fmt(x: Any) -> str:
    """A number for people: integers as such, other floats to 4 significant digits."""
    if x is None:
        return "n/a"
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, int | np.integer):
        return str(int(x))
    if isinstance(x, float | np.floating):
        x = float(x)
        if not math.isfinite(x):
            return "n/a"
        if x.is_integer() and abs(x) < 1e15:
            return str(int(x))
        if 1e-4 <= abs(x) < 1e6:
            return np.format_float_positional(x, precision=4, unique=False, fractional=False,
                                              trim="-")
        return f"{x:.4g}"
    return str(x)


def jsonable(x: Any) -> Any:
    """x with numpy scalars/arrays as Python values, non-finite floats as None, str keys."""
    if isinstance(x, dict):
        return {str(k): jsonable(v) for k, v in x.items()}
    if isinstance(x, list | tuple | np.ndarray):
        return [jsonable(v) for v in (x.tolist() if isinstance(x, np.ndarray) else x)]
    if isinstance(x, bool | np.bool_):
        return bool(x)
    if isinstance(x, int | np.integer):
        return int(x)
    if isinstance(x, float | np.floating):
        return float(x) if math.isfinite(x) else None
    if x is None or isinstance(x, str):
        return x
    return str(x)


def holm(pvalues: dict[str, float | None]) -> dict[str, float | None]:
    """Holm's step-down adjusted p-values (S. Holm, "A simple sequentially rejective multiple
    test procedure", Scand. J. Statist. 6:65-70, 1979): the i-th smallest of m p-values times
    (m - i + 1), made non-decreasing and capped at 1; None stays None (not counted in m)."""
    ranked = sorted((p, k) for k, p in pvalues.items() if p is not None)
    out: dict[str, float | None] = dict.fromkeys(pvalues)
    running = 0.0
    for i, (p, k) in enumerate(ranked):
        running = max(running, min(1.0, (len(ranked) - i) * p))
        out[k] = running
    return out


def _finite(values: Sequence[float]) -> list[float]:
    return [float(v) for v in values if v is not None and math.isfinite(v)]


def _median(v: list[float]) -> float | None:
    return float(np.median(v)) if v else None


def _mean(v: list[float]) -> float | None:
    return float(np.mean(v)) if v else None


def n_text(n1: int, n2: int) -> str:
    """'n = 3 per method' or 'n = 2 and 3' (Evolution Only first)."""
    return f"n = {n1} per method" if n1 == n2 else f"n = {n1} and {n2}"


def few_note(n1: int, n2: int) -> str:
    """The small-sample caveat of a comparison: 'n = 1 per method: no test', 'n = 3 per
    method: little power', or '' when both sides have at least FEW values."""
    if min(n1, n2) < 2:
        return f"{n_text(n1, n2)}: no test"
    return f"{n_text(n1, n2)}: little power" if min(n1, n2) < FEW else ""


def compare(eo: Sequence[float], el: Sequence[float], keep_values: bool = True) -> dict:
    """Mann-Whitney U (two-sided) of Evolution Only vs Evolution + Learning with effect size."""
    x, y = _finite(eo), _finite(el)
    n1, n2 = len(x), len(y)
    out: dict[str, Any] = {
        "test": TEST, "statistic": None, "p_value": None, "effect_size": None,
        "effect_size_name": "rank-biserial r", "n": {EO: n1, EL: n2},
        "median": {EO: _median(x), EL: _median(y)}, "mean": {EO: _mean(x), EL: _mean(y)},
        "testable": False, "caveat": few_note(n1, n2)}
    if keep_values:
        out["values"] = {EO: x, EL: y}
    if not (n1 and n2):
        out["caveat"] = "needs values of both methods"
        return out
    res = sps.mannwhitneyu(x, y, alternative="two-sided")
    out["statistic"] = float(res.statistic)
    out["effect_size"] = 1.0 - 2.0 * float(res.statistic) / (n1 * n2)
    if min(n1, n2) >= 2 and math.isfinite(res.pvalue):
        out["p_value"], out["testable"] = float(res.pvalue), True
    return out


def _direction(c: dict) -> str:
    r = c["effect_size"]
    if r is None or r == 0:
        return "equal in rank"
    return f"Evolution + Learning {'higher' if r > 0 else 'lower'}"


def compare_verdict(subject: str, c: dict) -> str:
    """One sentence: which method is higher, medians, p and r, and the small-n caveat."""
    if c["effect_size"] is None:
        return f"{subject}: no comparison ({c['caveat']})."
    med = f"median {fmt(c['median'][EL])} vs {fmt(c['median'][EO])} for Evolution Only"
    if c["testable"]:
        sig = c["p_value"] < ALPHA
        head = _direction(c) if sig else "no significant difference"
        text = f"{subject}: {head}, {med} (p = {fmt(c['p_value'])}, r = {fmt(c['effect_size'])})"
    else:
        text = f"{subject}: {_direction(c)}, {med} (r = {fmt(c['effect_size'])})"
    return text + (f"; {c['caveat']}." if c["caveat"] else ".")


def _used(runs: list[RunData]) -> list[RunData]:
    return [r for r in runs if r.generations]


def _needs_both(groups: dict[str, list[RunData]], what: str) -> str | None:
    missing = [MODE_LABELS[m] for m in MODES if not _used(groups.get(m, []))]
    if not missing:
        return None
    have = [MODE_LABELS[m] for m in MODES if _used(groups.get(m, []))]
    found = f"only {have[0]} runs were found" if have else "no runs of either were found"
    return (f"{what} needs both methods (Evolution Only and Evolution + Learning); "
            f"{found}.")


# --- data ------------------------------------------------------------------------------------

def _incomplete_reason(r: RunData) -> str:
    if not r.generations:
        return "no generation recorded"
    last = r.generations[-1].generation
    reasons = []
    if r.partial:
        reasons.append("bag cut short")
    if last != r.planned_generations:
        reasons.append(f"stopped at generation {last} of {r.planned_generations}")
    return ", ".join(reasons)


def data_summary(groups: dict[str, list[RunData]]) -> dict:
    """Runs per method with seeds, generations reached, robots built, evaluations, trials."""
    methods: dict[str, Any] = {}
    incomplete = []
    for mode in ordered_modes(groups):
        rows = []
        for r in sorted(groups[mode], key=lambda r: (r.seed, str(r.path))):
            last = r.generations[-1] if r.generations else None
            rows.append({
                "seed": r.seed, "run": r.path.name, "path": str(r.path),
                "last_generation": last.generation if last else None,
                "planned_generations": r.planned_generations,
                "generations_recorded": len(r.generations), "complete": r.complete,
                "partial": r.partial, "robots": len(r.robots),
                "robots_built": last.robots_built if last else 0,
                "evaluations": last.evaluations if last else 0,
                "trials": last.trials if last else 0, "events": list(r.events)})
            if not r.complete:
                incomplete.append({"mode": mode, "seed": r.seed, "run": r.path.name,
                                   "reason": _incomplete_reason(r)})
        methods[mode] = {"label": MODE_LABELS.get(mode, mode), "n_runs": len(rows),
                         "seeds": [row["seed"] for row in rows], "runs": rows}
    parts = [f"{m['label']} {m['n_runs']} (seed{'s' if m['n_runs'] > 1 else ''} "
             f"{', '.join(map(str, m['seeds']))})" for m in methods.values()]
    n = sum(m["n_runs"] for m in methods.values())
    if not n:
        verdict = "No runs."
    elif not incomplete:
        verdict = f"{n} run{'s' if n > 1 else ''}: {'; '.join(parts)}; all complete."
    else:
        listed = ", ".join(f"{MODE_LABELS.get(i['mode'], i['mode'])} seed {i['seed']} "
                           f"({i['reason']})" for i in incomplete)
        verdict = (f"{n} run{'s' if n > 1 else ''}: {'; '.join(parts)}; {len(incomplete)} "
                   f"incomplete, analysed as far as they go: {listed}.")
    return {"methods": methods, "incomplete": incomplete, "verdict": verdict}


def ordered_modes(groups: dict[str, list[RunData]]) -> list[str]:
    """The modes present: Evolution Only, Evolution + Learning, then any other, sorted."""
    return [m for m in MODES if groups.get(m)] + sorted(
        m for m in groups if m not in MODES and groups[m])


# --- RQ1 -------------------------------------------------------------------------------------

def _first_reach(r: RunData, level: float) -> dict:
    tol = 1e-12 * max(1.0, abs(level))
    for g in r.generations:
        if g.max_fitness >= level - tol:
            return {"seed": r.seed, "reached": True, "generation": g.generation,
                    "robots_built": g.robots_built, "evaluations": g.evaluations}
    return {"seed": r.seed, "reached": False, "generation": None, "robots_built": None,
            "evaluations": None}


def _reach_summary(runs: list[RunData], level: float) -> dict:
    per_run = [_first_reach(r, level) for r in runs]
    built = [p["robots_built"] for p in per_run if p["reached"]]
    evals = [p["evaluations"] for p in per_run if p["reached"]]
    return {"per_run": per_run, "n": len(per_run), "reached": len(built),
            "not_reached": len(per_run) - len(built),
            "mean_robots_built": _mean(built), "mean_evaluations": _mean(evals)}


def _times(ratio: float) -> str:
    if ratio > 1:
        return f"{fmt(ratio)}x fewer"
    if ratio < 1:
        return f"{fmt(1 / ratio)}x more"
    return "the same number"


def _level_verdict(row: dict) -> str:
    pct, level = fmt(100 * row["fraction"]), fmt(row["level"])
    eo, el = row[EO], row[EL]
    target = f"{pct} % of Evolution Only's best ({level})"
    notes = []
    if eo["reached"] and el["reached"]:
        text = (f"Evolution + Learning reached {target} after {fmt(el['mean_robots_built'])} "
                f"robots built vs {fmt(eo['mean_robots_built'])}")
        notes.append(_times(row["savings"]))
    elif el["reached"]:
        text = (f"Evolution Only never reached {target}; Evolution + Learning needed "
                f"{fmt(el['mean_robots_built'])} robots built")
    elif eo["reached"]:
        text = (f"Evolution + Learning never reached {target}; Evolution Only needed "
                f"{fmt(eo['mean_robots_built'])} robots built")
    else:
        text = f"Neither method reached {target}"
    missed = [f"{s['not_reached']} of {s['n']} {MODE_LABELS[m]} runs"
              for m, s in ((EO, eo), (EL, el)) if s["not_reached"] and s["reached"]]
    if missed:
        notes.append(f"mean over the runs that reached it; not reached: {', '.join(missed)}")
    return text + (f" ({'; '.join(notes)})" if notes else "")


def rq1_levels(eo: list[RunData], el: list[RunData]) -> dict:
    """Robots built (and evaluations) until each fitness level is first reached, savings."""
    bests = [max(g.max_fitness for g in r.generations) for r in eo]
    reference = float(np.mean(bests))
    out: dict[str, Any] = {
        "reference": reference, "reference_per_run": bests,
        "reference_definition": "best max fitness of Evolution Only, averaged over its runs",
        "measure": "robots built when the population's max fitness first reaches the level",
        "rows": []}
    if not reference > 0:
        out["verdict"] = (f"Evolution Only's best max fitness is {fmt(reference)}, so there "
                          f"is no positive fitness level to reach.")
        return out
    for fraction in LEVELS:
        level = fraction * reference
        row: dict[str, Any] = {"fraction": fraction, "level": level,
                               EO: _reach_summary(eo, level), EL: _reach_summary(el, level)}
        a, b = row[EO]["mean_robots_built"], row[EL]["mean_robots_built"]
        row["savings"] = a / b if a is not None and b else None
        row["verdict"] = _level_verdict(row)
        out["rows"].append(row)
    head = next(r for r in out["rows"] if r["fraction"] == HEADLINE_LEVEL)
    all_savings = ", ".join(fmt(r["savings"]) + "x" if r["savings"] is not None
                            else "not reached" for r in out["rows"])
    pcts = "/".join(fmt(100 * f) for f in LEVELS)
    few = f"; {n_text(len(eo), len(el))}: few runs" if min(len(eo), len(el)) < FEW else ""
    out["verdict"] = (f"{head['verdict']}; savings (Evolution Only / Evolution + Learning "
                      f"robots built) at {pcts} %: {all_savings}{few}.")
    return out


def _at_or_below(r: RunData, key: str, budget: float):
    below = [g for g in r.generations if getattr(g, key) <= budget]
    return below[-1] if below else None


def rq1_equal_robots(eo: list[RunData], el: list[RunData]) -> dict:
    """Max and mean fitness of each run at the largest robots built that every run reached."""
    budget = min(r.generations[-1].robots_built for r in eo + el)
    values: dict[str, dict[str, list]] = {"max_fitness": {}, "mean_fitness": {}}
    per_run: dict[str, list] = {}
    for mode, runs in ((EO, eo), (EL, el)):
        gens = [(r, _at_or_below(r, "robots_built", budget)) for r in runs]
        per_run[mode] = [{"seed": r.seed, "generation": g.generation if g else None,
                          "robots_built": g.robots_built if g else None,
                          "max_fitness": g.max_fitness if g else None,
                          "mean_fitness": g.mean_fitness if g else None} for r, g in gens]
        for k in values:
            values[k][mode] = [p[k] for p in per_run[mode] if p[k] is not None]
    out: dict[str, Any] = {"robots_built": budget, "per_run": per_run}
    for k, label in (("max_fitness", "Max fitness"), ("mean_fitness", "Mean fitness")):
        c = compare(values[k][EO], values[k][EL])
        c["verdict"] = compare_verdict(f"{label} at {fmt(budget)} robots built", c)
        out[k] = c
    out["verdict"] = f"{out['max_fitness']['verdict']} {out['mean_fitness']['verdict']}"
    return out


def _best_within(r: RunData, budget: float) -> tuple[float | None, int, str]:
    """Best fitness among the robots (in build order) whose evaluations fit in the budget."""
    if sum(rb.assessments for rb in r.robots.values()) > 0:
        spent, best, n = 0, None, 0
        for rid in sorted(r.robots):
            rb = r.robots[rid]
            spent += rb.assessments
            if spent > budget:
                break
            n += 1
            if math.isfinite(rb.fitness):
                best = rb.fitness if best is None else max(best, rb.fitness)
        return best, n, "robots"
    g = _at_or_below(r, "evaluations", budget)
    return (g.max_fitness, g.robots_built, "generations") if g else (None, 0, "generations")


def rq1_equal_evaluations(eo: list[RunData], el: list[RunData]) -> dict:
    """Max fitness of each run at the largest number of evaluations that every run reached."""
    budget = min(r.generations[-1].evaluations for r in eo + el)
    per_run: dict[str, list] = {}
    for mode, runs in ((EO, eo), (EL, el)):
        per_run[mode] = []
        for r in runs:
            best, n, source = _best_within(r, budget)
            per_run[mode].append({"seed": r.seed, "max_fitness": best,
                                  "robots_within_budget": n, "source": source})
    c = compare([p["max_fitness"] for p in per_run[EO] if p["max_fitness"] is not None],
                [p["max_fitness"] for p in per_run[EL] if p["max_fitness"] is not None])
    robots = {m: _mean([p["robots_within_budget"] for p in per_run[m]]) for m in (EO, EL)}
    c["verdict"] = compare_verdict(f"Max fitness at {fmt(budget)} evaluations", c)
    return {"evaluations": budget, "per_run": per_run, "robots_within_budget": robots,
            "method": "per run, the best fitness of the robots whose evaluations, cumulated "
                      "in build order, fit within the budget (the largest every run reached)",
            "max_fitness": c,
            "verdict": (f"{c['verdict']} Within that budget Evolution Only built "
                        f"{fmt(robots[EO])} robots and Evolution + Learning "
                        f"{fmt(robots[EL])} (means per run).")}


def rq1(groups: dict[str, list[RunData]]) -> dict:
    out: dict[str, Any] = {"question": QUESTIONS["rq1"]}
    missing = _needs_both(groups, "RQ1")
    if missing:
        return {**out, "available": False, "verdict": missing}
    eo, el = _used(groups[EO]), _used(groups[EL])
    out.update(available=True, levels=rq1_levels(eo, el),
               equal_robots=rq1_equal_robots(eo, el),
               equal_evaluations=rq1_equal_evaluations(eo, el))
    out["verdict"] = out["levels"]["verdict"]
    return out


# --- RQ2 -------------------------------------------------------------------------------------

def _descriptor_tests(eo: dict[str, list[float]], el: dict[str, list[float]],
                      keep_values: bool) -> dict:
    tests = {d: compare(eo[d], el[d], keep_values) for d in DESCRIPTORS}
    adjusted = holm({d: t["p_value"] for d, t in tests.items()})
    for d, t in tests.items():
        t["p_holm"] = adjusted[d]
    return tests


def _descriptors_verdict(tests: dict, what: str) -> str:
    tested = {d: t for d, t in tests.items() if t["p_holm"] is not None}
    if not tested:
        caveat = next((t["caveat"] for t in tests.values() if t["caveat"]), "no data")
        return f"No test possible for the {what} ({caveat})."
    sig = [d for d, t in tested.items() if t["p_holm"] < ALPHA]
    rest = [d for d in DESCRIPTORS if d not in sig]
    if not sig:
        d = min(tested, key=lambda k: (tested[k]["p_holm"], DESCRIPTORS.index(k)))
        return (f"No descriptor differs significantly between the {what} (smallest "
                f"Holm-corrected p = {fmt(tested[d]['p_holm'])}, for {d}).")
    items = []
    for d in sig:
        t = tested[d]
        word = "higher" if t["effect_size"] > 0 else "lower"
        items.append(f"{d} {word} with learning (median {fmt(t['median'][EL])} vs "
                     f"{fmt(t['median'][EO])}, Holm p = {fmt(t['p_holm'])}, "
                     f"r = {fmt(t['effect_size'])})")
    text = (f"The {what} differ in {len(sig)} of {len(DESCRIPTORS)} descriptors "
            f"(Holm-corrected p < {fmt(ALPHA)}): {'; '.join(items)}")
    return text + (f"; no significant difference in {', '.join(rest)}." if rest else ".")


def rq2(groups: dict[str, list[RunData]]) -> dict:
    out: dict[str, Any] = {"question": QUESTIONS["rq2"]}
    missing = _needs_both(groups, "RQ2")
    if missing:
        return {**out, "available": False, "verdict": missing}
    pooled: dict[str, dict[str, list[float]]] = {}
    means: dict[str, dict[str, list[float]]] = {}
    n_runs = {}
    for mode in (EO, EL):
        runs = _used(groups[mode])
        n_runs[mode] = len(runs)
        pops = [r.final_population() for r in runs]
        pooled[mode], means[mode] = {}, {}
        for d in DESCRIPTORS:
            per_pop = [_finite([rb.descriptors.get(d, math.nan) for rb in p]) for p in pops]
            pooled[mode][d] = [v for values in per_pop for v in values]
            means[mode][d] = [float(np.mean(values)) for values in per_pop if values]
    p_tests = _descriptor_tests(pooled[EO], pooled[EL], keep_values=False)
    r_tests = _descriptor_tests(means[EO], means[EL], keep_values=True)
    pooled_verdict = _descriptors_verdict(p_tests, "final populations (pooled robots)")
    runs_verdict = _descriptors_verdict(r_tests, "per-run means of the final populations")
    note = ""
    if min(n_runs.values()) < FEW:
        note = (f" Caveat: pooled robots of few runs ({n_text(n_runs[EO], n_runs[EL])}); "
                f"robots of one population are related, so the pooled p-values overstate the "
                f"evidence; per-run means: {runs_verdict[0].lower()}{runs_verdict[1:]}")
    out.update(available=True, n_runs=n_runs,
               pooled={"unit": "robots of the final populations, all runs of a method",
                       "descriptors": p_tests, "verdict": pooled_verdict},
               per_run={"unit": "mean of each run's final population",
                        "descriptors": r_tests, "verdict": runs_verdict},
               holm="Holm (1979) step-down correction across the seven descriptors")
    out["verdict"] = pooled_verdict + note
    return out


# --- RQ3 -------------------------------------------------------------------------------------

def rq3(groups: dict[str, list[RunData]]) -> dict:
    out: dict[str, Any] = {"question": QUESTIONS["rq3"]}
    runs = _used(groups.get(EL, []))
    if not runs:
        return {**out, "available": False,
                "verdict": "No learning runs (Evolution + Learning): the learning delta "
                           "cannot be analysed."}
    series = []
    for r in runs:
        t = r.generation_table()
        series.append((r.seed, t["generation"], t["mean_delta"]))
    xs = np.concatenate([g for _, g, _ in series])
    ys = np.concatenate([d for _, _, d in series])
    keep = np.isfinite(ys)
    xs, ys = xs[keep], ys[keep]
    first = int(min(g[0] for _, g, _ in series))
    last = int(min(g[-1] for _, g, _ in series))
    at = {k: _mean(_finite([float(d[g == k][0]) for _, g, d in series if np.any(g == k)]))
          for k in (first, last)}
    per_run = []
    for seed, g, d in series:
        ok = np.isfinite(d)
        fit = _regress(g[ok], d[ok])
        per_run.append({"seed": seed, "slope": fit["slope"], "p_value": fit["p_value"],
                        "generations": int(ok.sum())})
    fit = _regress(xs, ys)
    out.update(available=True, n_runs=len(runs), n_points=int(len(xs)),
               unit="population-mean learning delta per (run, generation)",
               linregress=fit, spearman=_spearman(xs, ys),
               first={"generation": first, "mean_delta": at[first]},
               last={"generation": last, "mean_delta": at[last]}, per_run=per_run)
    out["verdict"] = _rq3_verdict(out)
    return out


def _regress(x: np.ndarray, y: np.ndarray) -> dict:
    out: dict[str, Any] = {"test": "linear regression (scipy.stats.linregress)", "slope": None,
                           "intercept": None, "r": None, "p_value": None, "stderr": None,
                           "n": int(len(x))}
    if len(x) < 3 or len(np.unique(x)) < 2:
        return out
    res = sps.linregress(x, y)
    out.update(slope=float(res.slope), intercept=float(res.intercept),
               r=_or_none(res.rvalue), p_value=_or_none(res.pvalue), stderr=_or_none(res.stderr))
    return out


def _or_none(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def _spearman(x: np.ndarray, y: np.ndarray) -> dict:
    out: dict[str, Any] = {"test": "Spearman rank correlation (scipy.stats.spearmanr)",
                           "rho": None, "p_value": None, "n": int(len(x))}
    if len(x) < 3:
        return out
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", sps.ConstantInputWarning)
        res = sps.spearmanr(x, y)
    out.update(rho=_or_none(res.statistic), p_value=_or_none(res.pvalue))
    return out


def _rq3_verdict(s: dict) -> str:
    fit, rho = s["linregress"], s["spearman"]
    change = (f"mean delta {fmt(s['first']['mean_delta'])} in generation "
              f"{s['first']['generation']} -> {fmt(s['last']['mean_delta'])} in generation "
              f"{s['last']['generation']}")
    if s["n_runs"] < FEW:
        runs = f"{s['n_runs']} run{'s' if s['n_runs'] > 1 else ''}"
        caveat = (f" Caveat: {runs}; successive generations of one population are not "
                  f"independent samples, so the p-value overstates the evidence.")
    else:
        caveat = ""
    if fit["slope"] is None:
        return (f"Too few points ({s['n_points']} (run, generation) means) for a trend test; "
                f"{change}.")
    if fit["p_value"] is None:
        return f"No trend: the population-mean learning delta is constant; {change}."
    stats_text = (f"slope {fmt(fit['slope'])} per generation, p = {fmt(fit['p_value'])}, "
                  f"r = {fmt(fit['r'])}; Spearman rho = {fmt(rho['rho'])}, "
                  f"p = {fmt(rho['p_value'])}")
    if fit["p_value"] < ALPHA:
        word = "grows" if fit["slope"] > 0 else "shrinks"
        return f"The learning delta {word} ({stats_text}); {change}.{caveat}"
    return f"No significant trend ({stats_text}); {change}.{caveat}"


# --- the best robots and the paper's claims ------------------------------------------------

# RQ2 in the paper (figure "6 traits", fitness landscapes): with learning, more branching,
# relatively more limbs, more symmetry and more bricks than Evolution Only.
PAPER_RQ2 = {"branching": +1, "limbs": +1, "symmetry": +1, "bricks": +1}


def _fitness_params(r: RunData) -> FitnessParams:
    return FitnessParams(**r.config.get("fitness", {}))


def best_robots(groups: dict[str, list[RunData]]) -> list[dict]:
    """Per run, its best robot (fittest of the last generation): fitness, speed (cm/s) and its
    progress beta toward each target. It steers when beta > 0 toward every target."""
    out = []
    for mode in ordered_modes(groups):
        for r in _used(groups[mode]):
            best = r.best(1)
            if not best:
                continue
            rb, params = best[0], _fitness_params(r)
            betas, disp, speeds = [], [], []
            for direction, path in rb.best_trials:
                if len(path) < 2 or not path[-1, 0] > 0:
                    continue
                score = score_path(path[:, 1:3], direction, params)
                betas.append(score.beta)
                disp.append(score.gamma)
                speeds.append(100.0 * score.gamma / path[-1, 0])
            out.append({"mode": mode, "seed": r.seed, "robot": rb.id, "fitness": rb.fitness,
                        "directions_deg": [math.degrees(d) for d, _ in rb.best_trials],
                        "beta": betas, "displacement": _mean(disp), "speed_cm_s": _mean(speeds),
                        "steers": bool(betas) and all(b > 0 for b in betas)})
    return out


def _scale(groups: dict[str, list[RunData]]) -> str:
    runs = [r for m in ordered_modes(groups) for r in _used(groups[m])]
    if not runs:
        return "no runs"
    c = runs[0].config
    ev, le, tr = c.get("evolution", {}), c.get("learning", {}), c.get("trial", {})
    brains = le.get("population", 0) * (1 + le.get("iterations", 0))
    counts = ", ".join(f"{len(_used(groups[m]))} {SHORT_LABELS[m]}" for m in ordered_modes(groups))
    return (f"{counts} runs; mu = {ev.get('population')}, lambda = {ev.get('offspring')}, "
            f"{ev.get('generations')} generations, {brains} brains learned per robot, "
            f"{fmt(tr.get('duration'))} s trials (paper: 10 + 10 runs; mu = 100, lambda = 50, "
            f"30 generations, 110 brains, 50 s)")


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


def paper_claims(groups: dict[str, list[RunData]], stats: dict) -> dict:
    """The paper's claims next to what these runs show: one row per claim (claim, paper,
    this run, holds = yes / no / partly / n/a) and the scale of the runs. ``stats`` holds
    rq1..rq3 and best_robots (research_questions)."""
    rows: list[dict] = []
    eo, el = _used(groups.get(EO, [])), _used(groups.get(EL, []))
    both = bool(eo) and bool(el)

    def row(claim: str, paper: str, this_run: str, holds: str) -> None:
        rows.append({"claim": claim, "paper": paper, "this_run": this_run, "holds": holds})

    if both:
        first_el = _mean([r.generations[0].mean_fitness for r in el])
        last_eo = _mean([r.generations[-1].mean_fitness for r in eo])
        last_gen = min(r.generations[-1].generation for r in eo)
        row("RQ1: E+L's mean fitness in its first generation is at least Evolution Only's "
            "after all generations",
            "yes (E+L generation 0 above EO generation 30)",
            f"E+L generation 0: {fmt(first_el)}; EO generation {last_gen}: {fmt(last_eo)}",
            _holds(first_el is not None and last_eo is not None and first_el >= last_eo))
        ee = stats["rq1"]["equal_evaluations"]
        best = {m: [p["max_fitness"] for p in ee["per_run"][m] if p["max_fitness"] is not None]
                for m in (EO, EL)}
        top = {m: max(v) if v else None for m, v in best.items()}
        row("RQ1: at an equal budget of evaluations the best E+L robot beats the best EO robot",
            "31.90 vs 1.92 at 30,000 evaluations",
            f"{fmt(top[EL])} vs {fmt(top[EO])} at {fmt(ee['evaluations'])} evaluations",
            _holds(None if None in top.values() else top[EL] > top[EO]))
        g_eo, v_eo = _mean_curve(eo, "mean_velocity")
        g_el, v_el = _mean_curve(el, "mean_velocity")
        level = float(v_eo[-1])
        reach_eo = next((int(g) for g, v in zip(g_eo, v_eo) if v >= level), None)
        reach_el = next((int(g) for g, v in zip(g_el, v_el) if v >= level), None)
        el_text = (f"E+L in generation {reach_el}" if reach_el is not None
                   else "E+L never")
        row("RQ1: E+L reaches Evolution Only's final speed in fewer generations",
            "E+L in 8 generations, EO in 21",
            f"EO's final mean speed {fmt(100 * level)} cm/s: EO reached it in generation "
            f"{reach_eo}, {el_text}",
            _holds(reach_el is not None and reach_eo is not None and reach_el < reach_eo))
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
        row("RQ2: learning leads to different morphologies",
            "E+L: more branching, limbs, symmetry and bricks",
            f"{text} (pooled final populations, Holm p < {fmt(ALPHA)})", holds)
    fit = stats["rq3"].get("linregress", {}) if stats["rq3"].get("available") else {}
    if fit.get("slope") is not None:
        grows = fit["p_value"] is not None and fit["p_value"] < ALPHA and fit["slope"] > 0
        row("RQ3: the learning delta grows over the generations",
            "steady growth over 30 generations",
            f"slope {fmt(fit['slope'])} per generation, p = {fmt(fit['p_value'])}",
            _holds(grows))
    bests = stats["best_robots"]
    if both:
        stat = {}
        for m in (EO, EL):
            mine = [b for b in bests if b["mode"] == m and b["displacement"]]
            disp = _mean([b["displacement"] for b in mine])
            eff = _mean([float(np.mean(b["beta"])) / b["displacement"] for b in mine])
            steer = sum(b["steers"] for b in mine)
            stat[m] = (disp, eff, steer, len(mine))
        (d_eo, e_eo, s_eo, n_eo), (d_el, e_el, s_el, n_el) = stat[EO], stat[EL]
        ok = None if None in (d_eo, d_el, e_eo, e_el) else d_eo > d_el and e_el > e_eo
        row("Trajectories: EO's best robots travel far but not toward the targets; E+L's best "
            "travel less, efficiently toward them",
            "yes (trajectory figure)",
            f"mean displacement EO {fmt(d_eo)} m, E+L {fmt(d_el)} m; mean progress per metre "
            f"travelled (beta / displacement) EO {fmt(e_eo)}, E+L {fmt(e_el)}; best robots with "
            f"beta > 0 toward every target: EO {s_eo} of {n_eo}, E+L {s_el} of {n_el}",
            _holds(ok))
    return {"scale": _scale(groups), "rows": rows}


# --- all -------------------------------------------------------------------------------------

def research_questions(groups: dict[str, list[RunData]]) -> dict:
    """Every number the report prints: data summary, RQ1, RQ2, RQ3 (JSON-able)."""
    out = {"alpha": ALPHA, "test": TEST, "effect_size": EFFECT_SIZE,
           "methods": {m: MODE_LABELS[m] for m in MODES},
           "data": data_summary(groups), "rq1": rq1(groups), "rq2": rq2(groups),
           "rq3": rq3(groups)}
    out["best_robots"] = best_robots(groups)
    out["claims"] = paper_claims(groups, out)
    return jsonable(out)
