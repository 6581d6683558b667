"""The paper's figures from analysed runs: PNG + SVG files and the numbers behind each.

    figs = make_figures(group_by_mode(load_runs(["runs/x"])), Path("runs/x/analysis"))
    {f.key: f.numbers for f in figs}        # what each figure plots, JSON-able

One function per figure of the paper's results section (fitness per generation and per
evaluation, six morphological traits, fitness landscapes, learning delta, velocity,
trajectories, genealogical trees, the best robots). Evolution Only is blue, Evolution + Learning
purple. ``Figure.numbers`` maps each method drawn to a dict of the plotted values (lists, NaN
written as None). A figure whose data are missing is left out of the result (see
make_figures). Drawing uses matplotlib's object API (no pyplot state) and fixed seeds, so the
same runs give the same numbers and files.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import matplotlib as mpl
import numpy as np
from matplotlib.collections import LineCollection
from matplotlib.colors import LogNorm, Normalize
from matplotlib.figure import Figure as MplFigure
from matplotlib.patches import Circle
from matplotlib.ticker import MaxNLocator
from scipy import stats

from tol_analysis.runs import MODE_LABELS, MODES, Robot, RunData

COLOURS = {"evolution_only": "tab:blue", "evolution_learning": "tab:purple"}
DENSITY_CMAPS = {"evolution_only": "Blues", "evolution_learning": "Purples"}
TRAITS = ("size", "branching", "symmetry", "limbs", "proportion", "bricks")
TRAIT_LABELS = {"size": "absolute size", "branching": "branching", "symmetry": "symmetry",
                "limbs": "relative no. of limbs", "proportion": "proportion",
                "bricks": "no. of bricks"}
LANDSCAPE_PANELS = (("a", "limbs", "bricks"), ("b", "symmetry", "size"))
SCATTER_BELOW = 150      # landscapes of fewer robots are scatters, larger ones binned means
BOOTSTRAP_RESAMPLES = 2000
BEST_ROBOTS = 5
DPI = 120
LETTERS = "abcdefghijklmnopqrstuvwxyz"


@dataclass
class Figure:
    key: str
    paper_label: str
    title: str
    caption: str
    files: list[Path]
    numbers: dict


# --- helpers -------------------------------------------------------------------------------

def _label(mode: str) -> str:
    return MODE_LABELS.get(mode, mode)


def _colour(mode: str) -> str:
    return COLOURS.get(mode, "tab:gray")


def _ordered(groups: dict[str, list[RunData]]) -> dict[str, list[RunData]]:
    """The methods in the paper's order (others after), runs without a generation dropped."""
    order = [m for m in MODES if m in groups] + sorted(m for m in groups if m not in MODES)
    out = {m: [r for r in groups[m] if r.generations] for m in order}
    return {m: rs for m, rs in out.items() if rs}


def _json(values: Any) -> Any:
    """Lists of plain floats/ints with NaN as None (JSON-able)."""
    if isinstance(values, dict):
        return {k: _json(v) for k, v in values.items()}
    if isinstance(values, (list, tuple, np.ndarray)):
        return [_json(v) for v in values]
    if isinstance(values, (np.integer, int)) and not isinstance(values, bool):
        return int(values)
    if isinstance(values, (np.floating, float)):
        return None if not math.isfinite(values) else float(values)
    return values


def _save(fig: MplFigure, out_dir: Path, key: str) -> list[Path]:
    out_dir.mkdir(parents=True, exist_ok=True)
    files = [out_dir / f"{key}.png", out_dir / f"{key}.svg"]
    with mpl.rc_context({"svg.hashsalt": key}):
        fig.savefig(files[0], dpi=DPI, bbox_inches="tight")
        fig.savefig(files[1], bbox_inches="tight", metadata={"Date": None})
    return files


def _new_figure(width: float, height: float) -> MplFigure:
    return MplFigure(figsize=(width, height), layout="constrained")


def _aligned(tables: list[dict[str, np.ndarray]], column: str
             ) -> tuple[np.ndarray, np.ndarray]:
    """(generations, values[run, generation]) of a column of the runs' generation tables,
    NaN where a run did not reach a generation."""
    gens = np.array(sorted({int(g) for t in tables for g in t["generation"]}), dtype=int)
    values = np.full((len(tables), len(gens)), np.nan)
    index = {g: i for i, g in enumerate(gens)}
    for k, t in enumerate(tables):
        for g, v in zip(t["generation"], t[column]):
            values[k, index[int(g)]] = v
    return gens, values


def _mean_std(values: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per column: mean over the finite values, sample std (NaN below 2 values), count."""
    finite = np.isfinite(values)
    n = finite.sum(axis=0)
    total = np.where(finite, values, 0.0).sum(axis=0)
    mean = np.divide(total, n, out=np.full(n.shape, np.nan), where=n > 0)
    dev = np.where(finite, values - mean, 0.0)
    var = np.divide((dev ** 2).sum(axis=0), n - 1, out=np.full(n.shape, np.nan), where=n > 1)
    return mean, np.sqrt(var), n


def _band(ax: Any, x: np.ndarray, mean: np.ndarray, low: np.ndarray, high: np.ndarray,
          mode: str) -> None:
    colour = _colour(mode)
    ax.plot(x, mean, color=colour, marker="o", markersize=3, label=_label(mode))
    ok = np.isfinite(low) & np.isfinite(high)
    if ok.any():
        ax.fill_between(x, np.where(ok, low, mean), np.where(ok, high, mean), where=ok,
                        color=colour, alpha=0.25, linewidth=0)


def _per_generation(groups: dict[str, list[RunData]], columns: Sequence[str]) -> dict:
    """{mode: {runs, seeds, generation, n_runs, <col>_mean, <col>_std}} over the runs."""
    out = {}
    for mode, runs in groups.items():
        entry: dict[str, Any] = {"runs": len(runs), "seeds": [r.seed for r in runs]}
        tables = [r.generation_table() for r in runs]
        for col in columns:
            gens, values = _aligned(tables, col)
            mean, std, n = _mean_std(values)
            entry.update({"generation": gens, "n_runs": n, f"{col}_mean": mean,
                          f"{col}_std": std})
        out[mode] = entry
    return out


def _generation_axis(ax: Any) -> None:
    ax.set_xlabel("generation")
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.grid(alpha=0.3)


def _enough_generations(groups: dict[str, list[RunData]]) -> bool:
    return any(len(r.generations) >= 2 for runs in groups.values() for r in runs)


def _band_note(groups: dict[str, list[RunData]]) -> str:
    single = [_label(m) for m, rs in groups.items() if len(rs) < 2]
    missing = [_label(m) for m in MODES if m not in groups]
    notes = []
    if missing:
        notes.append(f"no {' or '.join(missing)} runs")
    if single:
        notes.append(f"one run of {', '.join(single)}: no band")
    return f" ({'; '.join(notes)})" if notes else ""


def _runs_phrase(groups: dict[str, list[RunData]]) -> str:
    return ", ".join(f"{len(rs)} {_label(m)}" for m, rs in groups.items()) + " run(s)"


def _two_panel_series(groups: dict[str, list[RunData]], out_dir: Path, key: str,
                      columns: tuple[str, str], ylabels: tuple[str, str]) -> tuple[list, dict]:
    numbers = _per_generation(groups, columns)
    fig = _new_figure(10, 3.8)
    axes = fig.subplots(1, 2)
    for ax, col, ylabel, letter in zip(axes, columns, ylabels, "ab"):
        for mode, n in numbers.items():
            m, s = n[f"{col}_mean"], n[f"{col}_std"]
            _band(ax, n["generation"], m, m - s, m + s, mode)
        _generation_axis(ax)
        ax.set_ylabel(ylabel)
        ax.set_title(f"({letter}) {ylabel}")
        ax.legend(fontsize=8)
    return _save(fig, out_dir, key), _json(numbers)


# --- 1, 2: fitness -------------------------------------------------------------------------

def fitness_figure(groups: dict[str, list[RunData]], out_dir: Path) -> Figure | None:
    """Mean (a) and max (b) fitness of the population per generation, mean over runs +- std."""
    if not _enough_generations(groups):
        return None
    files, numbers = _two_panel_series(groups, out_dir, "fitness",
                                       ("mean_fitness", "max_fitness"),
                                       ("mean fitness", "max fitness"))
    return Figure("fitness", "fig:fitness", "Fitness per generation",
                  "(a) Mean and (b) maximum fitness of the population per generation, averaged "
                  f"over {_runs_phrase(groups)}; shaded: ±1 standard deviation over runs"
                  f"{_band_note(groups)}.", files, numbers)


def _interpolated(tables: list[dict[str, np.ndarray]], column: str
                  ) -> tuple[np.ndarray, np.ndarray, list[np.ndarray], list[np.ndarray]]:
    """(grid, values[run, grid], per-run evaluations, per-run values): each run's column
    interpolated linearly onto the union of the runs' evaluation counts inside the range all
    runs cover (empty when they share none)."""
    xs = [t["evaluations"] for t in tables]
    ys = [t[column] for t in tables]
    lo, hi = max(x[0] for x in xs), min(x[-1] for x in xs)
    grid = np.unique(np.concatenate(xs))
    grid = grid[(grid >= lo) & (grid <= hi)]
    values = np.array([np.interp(grid, x, y) for x, y in zip(xs, ys)]).reshape(len(xs), -1)
    return grid, values, xs, ys


def fitness_eval_figure(groups: dict[str, list[RunData]], out_dir: Path) -> Figure | None:
    """Mean (a) and max (b) fitness against the number of evaluations (brains assessed)."""
    if not _enough_generations(groups):
        return None
    numbers: dict[str, Any] = {}
    for mode, runs in groups.items():
        entry: dict[str, Any] = {"runs": len(runs), "seeds": [r.seed for r in runs],
                                 "per_run": [{"seed": r.seed} for r in runs]}
        tables = [r.generation_table() for r in runs]
        for col in ("mean_fitness", "max_fitness"):
            grid, values, xs, ys = _interpolated(tables, col)
            mean, std, _ = _mean_std(values)
            entry.update({"evaluations": grid, f"{col}_mean": mean, f"{col}_std": std})
            for per, x, y in zip(entry["per_run"], xs, ys):
                per.update({"evaluations": x, col: y})
        numbers[mode] = entry
    reached = [max(p["evaluations"][-1] for p in n["per_run"]) for n in numbers.values()]
    budget = min(reached) if len(numbers) > 1 else None
    log_x = max(reached) >= 10 * min(reached) > 0
    fig = _new_figure(10, 3.8)
    axes = fig.subplots(1, 2)
    for ax, col, letter in zip(axes, ("mean_fitness", "max_fitness"), "ab"):
        for mode, n in numbers.items():
            m, s = n[f"{col}_mean"], n[f"{col}_std"]
            if len(n["evaluations"]):
                _band(ax, n["evaluations"], m, m - s, m + s, mode)
            for per in n["per_run"]:
                ax.plot(per["evaluations"], per[col], linestyle="none", marker=".",
                        markersize=4, color=_colour(mode), alpha=0.5)
        if budget is not None:
            ax.axvline(budget, color="0.4", linestyle=":", linewidth=1,
                       label="largest budget both reached")
        name = col.replace("_", " ")
        ax.set_xlabel("evaluations (brains assessed)" + (", log scale" if log_x else ""))
        if log_x:
            ax.set_xscale("log")
        ax.set_ylabel(name)
        ax.set_title(f"({letter}) {name}")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    for n in numbers.values():
        n["common_budget"] = budget
    return Figure("fitness_eval", "fig:fitness-eval", "Fitness per number of evaluations",
                  "(a) Mean and (b) maximum fitness of the population against the number of "
                  "evaluations (brains assessed so far). Runs of a method differ slightly in "
                  "their counts (a jointless body is assessed once), so each run is "
                  "interpolated linearly onto the union of the counts inside the range all "
                  "its runs cover; the line is the mean over runs, shaded ±1 std, dots the "
                  "runs' own generations; the dotted line is the largest count both methods "
                  f"reached{_band_note(groups)}."
                  + (" The x axis is logarithmic: the methods' counts differ tenfold or more."
                     if log_x else ""), _save(fig, out_dir, "fitness_eval"),
                  _json(numbers))


# --- 3: traits -----------------------------------------------------------------------------

def _bootstrap_ci(values: np.ndarray, seed: int) -> tuple[float, float]:
    v = values[np.isfinite(values)]
    if len(v) < 2:
        return (float("nan"), float("nan"))
    if np.ptp(v) == 0:
        return (float(v[0]), float(v[0]))
    res = stats.bootstrap((v,), np.mean, confidence_level=0.95,
                          n_resamples=BOOTSTRAP_RESAMPLES, method="percentile",
                          rng=np.random.default_rng(seed))
    return (float(res.confidence_interval.low), float(res.confidence_interval.high))


def traits_figure(groups: dict[str, list[RunData]], out_dir: Path) -> Figure | None:
    """The six morphological descriptors' population means per generation, 95 % bootstrap CI."""
    if not _enough_generations(groups):
        return None
    numbers: dict[str, Any] = {}
    for mode, runs in groups.items():
        entry: dict[str, Any] = {"runs": len(runs), "seeds": [r.seed for r in runs],
                                 "descriptors": list(TRAITS)}
        tables = [r.generation_table() for r in runs]
        for trait in TRAITS:
            gens, values = _aligned(tables, trait)
            mean, _, n = _mean_std(values)
            low, high, over = [], [], []
            for j, g in enumerate(gens):
                if n[j] >= 2:
                    sample, what = values[:, j], "runs"
                else:
                    run = next(r for r, v in zip(runs, values[:, j]) if math.isfinite(v))
                    gen = next(x for x in run.generations if x.generation == g)
                    sample = np.array([r.descriptors.get(trait, np.nan)
                                       for r in run.population(gen)], dtype=float)
                    what = "robots"
                lo, hi = _bootstrap_ci(sample, seed=int(g))
                low.append(lo)
                high.append(hi)
                over.append(what)
            entry.update({"generation": gens, "n_runs": n, f"{trait}_mean": mean,
                          f"{trait}_ci_low": np.array(low), f"{trait}_ci_high": np.array(high),
                          "ci_over": over})
        numbers[mode] = entry
    fig = _new_figure(12, 6.5)
    axes = fig.subplots(2, 3).ravel()
    for ax, trait, letter in zip(axes, TRAITS, LETTERS):
        for mode, e in numbers.items():
            _band(ax, e["generation"], e[f"{trait}_mean"], e[f"{trait}_ci_low"],
                  e[f"{trait}_ci_high"], mode)
        ax.set_title(f"({letter}) {TRAIT_LABELS[trait]}")
        _generation_axis(ax)
    axes[0].legend(fontsize=8)
    over = sorted({w for e in numbers.values() for w in e["ci_over"]})
    how = {"runs": "over runs (resampling the runs' population means)",
           "robots": "over the population's robots where only one run reached a generation"}
    return Figure("traits", "fig:6 traits", "Morphological descriptors per generation",
                  "Population mean of (a) size, (b) branching, (c) symmetry, (d) relative "
                  "number of limbs, (e) proportion and (f) number of bricks per generation, "
                  f"averaged over {_runs_phrase(groups)}; shaded: 95 % percentile bootstrap "
                  f"confidence interval {' and '.join(how[w] for w in over)}.",
                  _save(fig, out_dir, "traits"), _json(numbers))


# --- 4: fitness landscapes -----------------------------------------------------------------

def _edges(values: np.ndarray) -> np.ndarray:
    """Unit bins around integers for a count-valued descriptor, else ten bins over [0, 1]."""
    if len(values) and np.all(values == np.round(values)) and values.max() > 1:
        return np.arange(values.min() - 0.5, values.max() + 1.0)
    return np.round(np.linspace(0.0, 1.0, 11), 6)


def landscape_figure(mode: str, runs: list[RunData], out_dir: Path) -> Figure | None:
    """Fitness over (a) limbs x bricks and (b) symmetry x size, all robots of the method."""
    robots = [(r.seed, x) for r in runs for x in r.robots.values()]
    if not robots:
        return None
    fitness = np.array([x.fitness for _, x in robots])
    scatter = len(robots) < SCATTER_BELOW
    key = f"landscape_{mode}"
    entry: dict[str, Any] = {"runs": len(runs), "seeds": [r.seed for r in runs],
                             "robots": len(robots), "style": "scatter" if scatter else "binned"}
    fig = _new_figure(10, 4.2)
    axes = fig.subplots(1, 2)
    for ax, (letter, xd, yd) in zip(axes, LANDSCAPE_PANELS):
        x = np.array([r.descriptors.get(xd, np.nan) for _, r in robots])
        y = np.array([r.descriptors.get(yd, np.nan) for _, r in robots])
        ok = np.isfinite(x) & np.isfinite(y)
        xe, ye = _edges(x[ok]), _edges(y[ok])
        count, _, _ = np.histogram2d(y[ok], x[ok], bins=(ye, xe))
        total, _, _ = np.histogram2d(y[ok], x[ok], bins=(ye, xe), weights=fitness[ok])
        mean = np.divide(total, count, out=np.full(count.shape, np.nan), where=count > 0)
        best = int(np.argmax(np.where(ok, fitness, -np.inf)))
        panel = {"x": xd, "y": yd, "x_edges": xe, "y_edges": ye, "mean_fitness": mean,
                 "count": count.astype(int),
                 "best": {"seed": robots[best][0], "id": robots[best][1].id, "x": x[best],
                          "y": y[best], "fitness": fitness[best]}}
        if scatter:
            order = np.argsort(fitness[ok], kind="stable")
            sc = ax.scatter(x[ok][order], y[ok][order], c=fitness[ok][order], cmap="viridis",
                            s=40, edgecolors="0.3", linewidths=0.4)
            fig.colorbar(sc, ax=ax, label="fitness")
            panel["points"] = {"x": x[ok], "y": y[ok], "fitness": fitness[ok]}
        else:
            mesh = ax.pcolormesh(xe, ye, np.ma.masked_invalid(mean), cmap="viridis",
                                 shading="flat")
            fig.colorbar(mesh, ax=ax, label="mean fitness")
        ax.plot(x[best], y[best], marker="*", markerfacecolor="none", markeredgecolor="red",
                markersize=16, linestyle="none",
                label=f"fittest (seed {robots[best][0]}, robot {robots[best][1].id})")
        ax.set_xlabel(TRAIT_LABELS[xd])
        ax.set_ylabel(TRAIT_LABELS[yd])
        ax.set_title(f"({letter}) {TRAIT_LABELS[yd]} over {TRAIT_LABELS[xd]}")
        ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.14), frameon=False)
        entry[letter] = panel
    fig.suptitle(f"Fitness landscape: {_label(mode)}")
    style = ("each dot a robot, coloured by its fitness (fittest on top)" if scatter else
             "each cell the mean fitness of the robots in it (empty cells blank)")
    label = {"evolution_only": "fig:fitness_landscape_1",
             "evolution_learning": "fig:fitness_landscape_2"}.get(mode, "fig:fitness_landscape")
    return Figure(key, label, f"Fitness landscape of {_label(mode)}",
                  f"Fitness of all {len(robots)} robots of {len(runs)} {_label(mode)} run(s) "
                  "over (a) number of bricks against relative number of limbs and (b) absolute "
                  f"size against symmetry: {style}; red star: the fittest robot.",
                  _save(fig, out_dir, key), _json({mode: entry}))


# --- 5: learning delta ---------------------------------------------------------------------

def learning_delta_figure(groups: dict[str, list[RunData]], out_dir: Path) -> Figure | None:
    """Mean learning delta of the population per generation (Evolution + Learning)."""
    if "evolution_learning" not in groups or not _enough_generations(groups):
        return None
    numbers = _per_generation(groups, ["mean_delta"])
    fig = _new_figure(6, 4)
    ax = fig.subplots()
    for mode, n in numbers.items():
        m, s = n["mean_delta_mean"], n["mean_delta_std"]
        _band(ax, n["generation"], m, m - s, m + s, mode)
    _generation_axis(ax)
    ax.set_ylabel("mean learning Δ (learned − inherited fitness)")
    ax.legend(fontsize=8)
    flat = (" Evolution Only is drawn for reference: its delta is 0 by construction."
            if "evolution_only" in numbers else "")
    return Figure("learning_delta", "fig:learning delta", "Learning delta per generation",
                  "Mean learning delta (fitness of the learned brain minus that of the inherited "
                  "brain) of the population per generation, averaged over "
                  f"{_runs_phrase(groups)}; shaded ±1 std over runs{_band_note(groups)}.{flat}",
                  _save(fig, out_dir, "learning_delta"), _json(numbers))


# --- 6: velocity ---------------------------------------------------------------------------

def velocity_figure(groups: dict[str, list[RunData]], out_dir: Path) -> Figure | None:
    """Mean (a) and max (b) displacement velocity of the population per generation."""
    if not _enough_generations(groups):
        return None
    files, numbers = _two_panel_series(groups, out_dir, "velocity",
                                       ("mean_velocity", "max_velocity"),
                                       ("mean velocity (m/s)", "max velocity (m/s)"))
    return Figure("velocity", "fig:verlocity", "Displacement velocity per generation",
                  "(a) Mean and (b) maximum displacement velocity (straight-line distance from "
                  "start to end over trial time, mean over the best brain's target trials) of "
                  f"the population per generation, averaged over {_runs_phrase(groups)}; "
                  f"shaded ±1 std{_band_note(groups)}.", files, numbers)


# --- 7: trajectories -----------------------------------------------------------------------

def _target_index(directions: list[float], d: float) -> int | None:
    for i, x in enumerate(directions):
        if abs(math.remainder(d - x, 2 * math.pi)) < 1e-6:
            return i
    return None


def trajectory_figure(groups: dict[str, list[RunData]], out_dir: Path) -> Figure | None:
    """Paths of the best robot of the last generation of every run, per method and target."""
    rows: dict[str, tuple[list[tuple[int, Robot]], list[float], list[list[np.ndarray]]]] = {}
    for mode, runs in groups.items():
        best = [(r.seed, b) for r in runs for b in r.best(1) if b.best_trials]
        if not best:
            continue
        directions: list[float] = []
        for _, b in best:
            for d, _ in b.best_trials:
                if _target_index(directions, d) is None:
                    directions.append(d)
        paths: list[list[np.ndarray]] = [[] for _ in directions]
        for _, b in best:
            for d, p in b.best_trials:
                paths[_target_index(directions, d)].append(p)
        rows[mode] = (best, directions, paths)
    if not rows:
        return None
    coords = [np.abs(p[:, 1:3]) for _, _, ps in rows.values() for pl in ps for p in pl
              if len(p)]
    reach = max([0.05] + [float(c.max()) for c in coords]) * 1.15
    ncols = max(len(d) for _, d, _ in rows.values())
    fig = _new_figure(3.6 * ncols, 3.6 * len(rows))
    axes = np.atleast_2d(fig.subplots(len(rows), ncols, squeeze=False))
    bins = np.linspace(-reach, reach, 41)
    numbers: dict[str, Any] = {}
    k = 0
    for row, (mode, (best, directions, paths)) in zip(axes, rows.items()):
        entry: dict[str, Any] = {"robots": [{"seed": s, "id": b.id, "fitness": b.fitness}
                                            for s, b in best], "targets": []}
        for ax, d, pl in zip(row, directions, paths):
            xy = np.concatenate([p[:, 1:3] for p in pl]) if pl else np.zeros((0, 2))
            if len(xy):
                counts, _, _ = np.histogram2d(xy[:, 0], xy[:, 1], bins=(bins, bins))
                masked = np.ma.masked_equal(counts.T, 0)
                norm = LogNorm(vmin=1, vmax=max(2.0, counts.max()))
                ax.pcolormesh(bins, bins, masked, cmap=DENSITY_CMAPS.get(mode, "Greys"),
                              norm=norm, shading="flat")
            lines = [p[:, 1:3] for p in pl if len(p) >= 2]
            ax.add_collection(LineCollection(lines, colors="0.1", linewidths=0.7, alpha=0.7))
            ax.plot([0, reach * 1.5 * math.cos(d)], [0, reach * 1.5 * math.sin(d)],
                    color="red", linestyle="--", linewidth=1.2)
            start = np.mean([p[0, 1:3] for p in pl if len(p)], axis=0) if pl else (0, 0)
            ax.plot(*start, marker="o", color="red", markersize=5)
            ax.set_xlim(-reach, reach)
            ax.set_ylim(-reach, reach)
            ax.set_aspect("equal")
            ax.set_xlabel("x (m)")
            ax.set_ylabel("y (m)")
            ax.set_title(f"({LETTERS[k]}) {_label(mode)}, target {math.degrees(d):.0f}°",
                         fontsize=9)
            k += 1
            ends = np.array([p[-1, 1:3] - p[0, 1:3] for p in pl if len(p)]).reshape(-1, 2)
            unit = np.array([math.cos(d), math.sin(d)])
            entry["targets"].append({
                "direction_deg": math.degrees(d), "end_dx": ends[:, 0], "end_dy": ends[:, 1],
                "progress": ends @ unit,
                "path_length": [float(np.hypot(*np.diff(p[:, 1:3], axis=0).T).sum())
                                for p in pl if len(p)]})
        for ax in row[len(directions):]:
            ax.set_axis_off()
        numbers[mode] = entry
    return Figure("trajectory", "fig:trajectory", "Trajectories of the best robots",
                  "Paths of the fittest robot of the last generation of every run (its best "
                  "brain), one column per target direction: blue/purple density of the path "
                  "samples (log scale) with each path as a line; red dashed: the target "
                  "direction, red dot: the start.", _save(fig, out_dir, "trajectory"),
                  _json(numbers))


# --- 8: phylogeny --------------------------------------------------------------------------

def _radial_layout(robots: dict[int, Robot]) -> dict[int, tuple[float, float]]:
    """(x, y) per robot: radius 1 + birth generation, angle the centre of an angular sector
    shared among a robot's children (through their first parent) by their number of leaves."""
    ids = sorted(robots)
    tree_parent = {i: next((p for p in robots[i].parents if p in robots), None) for i in ids}
    children: dict[int | None, list[int]] = {}
    for i in ids:
        children.setdefault(tree_parent[i], []).append(i)
    leaves: dict[int, int] = {}
    for i in sorted(ids, key=lambda i: (robots[i].generation, i), reverse=True):
        leaves[i] = sum(leaves[c] for c in children.get(i, [])) or 1
    roots = children.get(None, [])
    # Founders share the circle half equally, half by their leaves, so generation 0 stays a
    # ring while large lineages get room.
    even = sum(leaves[r] for r in roots) / max(1, len(roots))
    weight = {r: leaves[r] + even for r in roots}
    total = sum(weight.values()) or 1
    sector: dict[int, tuple[float, float]] = {}
    start = 0.0
    for r in roots:
        sector[r] = (start, start + 2 * math.pi * weight[r] / total)
        start = sector[r][1]
    for i in sorted(ids, key=lambda i: (robots[i].generation, i)):
        if i not in sector:
            continue
        a0, a1 = sector[i]
        kids = children.get(i, [])
        span = sum(leaves[c] for c in kids) or 1
        for c in kids:
            sector[c] = (a0, a0 + (a1 - a0) * leaves[c] / span)
            a0 = sector[c][1]
    pos = {}
    for i, (a0, a1) in sector.items():
        radius, angle = 1.0 + robots[i].generation, (a0 + a1) / 2
        pos[i] = (radius * math.cos(angle), radius * math.sin(angle))
    return pos


def _descendants(robots: dict[int, Robot]) -> dict[int, int]:
    """Number of robots descending (through any parent) from each robot."""
    kids: dict[int, list[int]] = {}
    for r in robots.values():
        for p in set(r.parents):
            kids.setdefault(p, []).append(r.id)
    out = {}
    for i in robots:
        seen: set[int] = set()
        stack = list(kids.get(i, []))
        while stack:
            c = stack.pop()
            if c not in seen:
                seen.add(c)
                stack.extend(kids.get(c, []))
        out[i] = len(seen)
    return out


def phylogeny_figure(groups: dict[str, list[RunData]], out_dir: Path) -> Figure | None:
    """Genealogical tree of the first run of each method, nodes coloured by fitness."""
    runs = {m: rs[0] for m, rs in groups.items() if rs[0].robots}
    if not runs:
        return None
    fig = _new_figure(6.2 * len(runs), 6)
    axes = np.atleast_1d(fig.subplots(1, len(runs), squeeze=False).ravel())
    numbers: dict[str, Any] = {}
    for ax, letter, (mode, run) in zip(axes, LETTERS, runs.items()):
        robots = run.robots
        pos = _radial_layout(robots)
        ids = sorted(pos)
        links = [(k, pos[p], pos[i]) for i in ids
                 for k, p in enumerate(dict.fromkeys(robots[i].parents)) if p in pos]
        edges = [(a, b) for _, a, b in links]
        fit = np.array([robots[i].fitness for i in ids])
        last = max(r.generation for r in robots.values())
        for g in range(last + 1):
            ax.add_patch(Circle((0, 0), 1 + g, fill=False, color="0.85",
                                            linewidth=0.5, zorder=0))
        ax.add_collection(LineCollection([(a, b) for k, a, b in links if k > 0],
                                         colors="0.75", linewidths=0.4, zorder=1))
        ax.add_collection(LineCollection([(a, b) for k, a, b in links if k == 0],
                                         colors="0.35", linewidths=0.6, zorder=1))
        norm = Normalize(vmin=float(fit.min()), vmax=max(float(fit.max()),
                                                         float(fit.min()) + 1e-12))
        size = float(np.clip(4000 / len(ids), 4, 60))
        order = np.argsort(fit, kind="stable")
        xy = np.array([pos[i] for i in ids])
        sc = ax.scatter(xy[order, 0], xy[order, 1], c=fit[order], cmap="plasma_r", norm=norm,
                        s=size, edgecolors="0.4", linewidths=0.3, zorder=2)
        best = max(ids, key=lambda i: (robots[i].fitness, -i))
        ax.scatter(*pos[best], s=size * 4, facecolors="none", edgecolors="red",
                   linewidths=1.5, zorder=3)
        ax.annotate(f"robot {best}\nfitness {robots[best].fitness:.3g}", pos[best],
                    xytext=(8, 8), textcoords="offset points", color="red", fontsize=8,
                    bbox={"boxstyle": "round", "fc": "white", "alpha": 0.8, "lw": 0}, zorder=4)
        fig.colorbar(sc, ax=ax, label="fitness", shrink=0.8)
        ax.set_aspect("equal")
        ax.set_axis_off()
        ax.set_title(f"({letter}) {_label(mode)}, seed {run.seed}: {len(ids)} robots, "
                     f"generations 0-{last}", fontsize=9)
        desc = _descendants(robots)
        founders = [i for i in ids if not any(p in robots for p in robots[i].parents)]
        numbers[mode] = {
            "seed": run.seed, "run": str(run.path), "robots": len(ids), "edges": len(edges),
            "last_generation": last, "best_id": best, "best_fitness": robots[best].fitness,
            "best_generation": robots[best].generation,
            "founders": [{"id": i, "fitness": robots[i].fitness, "descendants": desc[i]}
                         for i in founders]}
    return Figure("phylogeny", "fig:phylogeny", "Genealogical trees",
                  "Genealogical tree of the first run of each method: one node per robot, "
                  "placed on the ring of its birth generation (generation 0 innermost), edges "
                  "from each parent to its child (dark: first parent, which places the child in "
                  "its sector; light: second parent), colour = fitness (light yellow to dark "
                  "purple; each panel its own scale); red ring: the fittest robot.",
                  _save(fig, out_dir, "phylogeny"), _json(numbers))


# --- 9: best robots ------------------------------------------------------------------------

def _render(robot: Robot, width: int = 320, height: int = 240) -> np.ndarray:
    from tol_sim.world import World

    body = robot.to_body()
    origin = np.array(body.modules[0].cell)
    reach = max([0] + [int(np.abs(np.array(m.cell)[:2] - origin[:2]).max())
                       for m in body.modules])
    world = World(body, visuals=True)
    try:
        return world.render(width, height, distance=max(0.3, 0.12 + 0.11 * reach),
                            yaw=30.0, pitch=-50.0)
    finally:
        world.close()


def best_robots_figure(groups: dict[str, list[RunData]], out_dir: Path,
                       render: Callable[[Robot], np.ndarray] = _render) -> Figure | None:
    """Rendered pictures of the five fittest robots of the last generation, per method."""
    rows = {}
    for mode, runs in groups.items():
        pool = [(r.seed, x) for r in runs for x in r.final_population()]
        pool.sort(key=lambda sx: (-sx[1].fitness, sx[0], sx[1].id))
        if pool:
            rows[mode] = pool[:BEST_ROBOTS]
    if not rows:
        return None
    ncols = max(len(p) for p in rows.values())
    fig = _new_figure(2.6 * ncols, 2.3 * len(rows))
    axes = fig.subplots(len(rows), ncols, squeeze=False)
    numbers: dict[str, Any] = {}
    for row, (mode, pool) in zip(axes, rows.items()):
        for ax, (seed, robot) in zip(row, pool):
            try:
                ax.imshow(render(robot))
            except Exception as exc:  # noqa: BLE001 - a picture must not stop the analysis
                ax.text(0.5, 0.5, f"cannot render:\n{exc}", ha="center", va="center",
                        fontsize=7, wrap=True, transform=ax.transAxes)
            ax.set_title(f"seed {seed}, robot {robot.id}\nfitness {robot.fitness:.3g}",
                         fontsize=8, color=_colour(mode))
        for ax in row:
            ax.set_xticks([])
            ax.set_yticks([])
        row[0].set_ylabel(_label(mode), color=_colour(mode))
        numbers[mode] = {"robots": [{"seed": s, "id": r.id, "generation": r.generation,
                                     "fitness": r.fitness, "descriptors": r.descriptors}
                                    for s, r in pool]}
    return Figure("best_robots", "fig:best robots", "The best robots",
                  f"The {BEST_ROBOTS} fittest robots of the last generation of each method "
                  "(all its runs pooled), rendered in PyBullet: core yellow, bricks blue, "
                  "hinges red.", _save(fig, out_dir, "best_robots"), _json(numbers))


# --- all -----------------------------------------------------------------------------------

def make_figures(groups: dict[str, list[RunData]], out_dir: Path,
                 render_robots: bool = True) -> list[Figure]:
    """Every figure the runs have data for, in the paper's order. Left out: all per-generation
    figures when no run has two generations, learning_delta without Evolution + Learning runs,
    best_robots when render_robots is False; runs without a generation are ignored. A
    figure drawn with one method says so in its caption."""
    groups = _ordered(groups)
    out_dir = Path(out_dir)
    makers: list[Callable[[], Figure | None]] = [
        lambda: fitness_figure(groups, out_dir),
        lambda: fitness_eval_figure(groups, out_dir),
        lambda: traits_figure(groups, out_dir),
        *[(lambda m=m: landscape_figure(m, groups[m], out_dir)) for m in groups],
        lambda: learning_delta_figure(groups, out_dir),
        lambda: velocity_figure(groups, out_dir),
        lambda: trajectory_figure(groups, out_dir),
        lambda: phylogeny_figure(groups, out_dir),
    ]
    if render_robots:
        makers.append(lambda: best_robots_figure(groups, out_dir))
    return [f for f in (make() for make in makers) if f is not None]
