"""The figures of individual robots: trajectories of the best robots toward the three targets,
the genealogical tree, and pictures of the best robots rendered offscreen with PyBullet
(imported only to draw them; ``analyze --no-robots`` skips it)."""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.collections import LineCollection
from matplotlib.colors import LogNorm, Normalize
from matplotlib.patches import Circle

from tol_analysis.plotting import (
    BEST_ROBOTS,
    DENSITY_CMAPS,
    LETTERS,
    Figure,
    mode_colour,
    mode_label,
    new_figure,
    plot_json,
    save_figure,
)
from tol_analysis.runs import Robot, RunData, fittest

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
    fig = new_figure(3.6 * ncols, 3.6 * len(rows))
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
            title = f"({LETTERS[k]}) {mode_label(mode)}, target {math.degrees(d):.0f}°"
            if len(title) > 45:       # a long arm name: the target on its own line
                title = title.replace(", target", ",\ntarget")
            ax.set_title(title, fontsize=9)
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
                  "direction, red dot: the start.", save_figure(fig, out_dir, "trajectory"),
                  plot_json(numbers))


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
    fig = new_figure(6.2 * len(runs), 6)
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
        ax.set_title(f"({letter}) {mode_label(mode)}, seed {run.seed}: {len(ids)} robots, "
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
                  save_figure(fig, out_dir, "phylogeny"), plot_json(numbers))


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
        pool = [(run.seed, x) for run, x in fittest(runs)]
        if pool:
            rows[mode] = pool[:BEST_ROBOTS]
    if not rows:
        return None
    ncols = max(len(p) for p in rows.values())
    fig = new_figure(2.6 * ncols, 2.3 * len(rows))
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
                         fontsize=8, color=mode_colour(mode))
        for ax in row:
            ax.set_xticks([])
            ax.set_yticks([])
        row[0].set_ylabel(mode_label(mode), color=mode_colour(mode))
        numbers[mode] = {"robots": [{"seed": s, "id": r.id, "generation": r.generation,
                                     "fitness": r.fitness, "descriptors": r.descriptors}
                                    for s, r in pool]}
    return Figure("best_robots", "fig:best robots", "The best robots",
                  f"The {BEST_ROBOTS} fittest robots of the last generation of each method "
                  "(all its runs pooled), rendered in PyBullet: core yellow, bricks blue, "
                  "hinges red.", save_figure(fig, out_dir, "best_robots"), plot_json(numbers))
