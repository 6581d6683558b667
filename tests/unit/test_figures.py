"""Unit tests for tol_analysis.figures: the paper's figures drawn from small recorded runs.

Four tiny runs (two seeds of each method, 4 + 2 x 2 robots over generations 0-2, 2 s trials,
min_progress lowered to 2 mm so that fitness is not all zero) are recorded once per module
in-process and loaded with runs.load_runs; the figure numbers are checked against the bags
read back with reader.read_run.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import matplotlib
import matplotlib.image as mpimg
import numpy as np
import pytest

from tol_analysis.figures import TRAITS, Figure, make_figures
from tol_analysis.runs import group_by_mode, load_runs
from tol_evolution.bag.reader import read_run
from tol_evolution.run.config import MODES, load_config
from tol_evolution.run.evolution import EvolutionRun
from tol_evolution.run.scheduler import InProcessBackend
from tol_sim.trial import TrialRunner

pytestmark = pytest.mark.slow  # ./scripts/test fast leaves this file out

matplotlib.use("Agg")

CFG = load_config("quick", {"evolution": {"population": 4, "offspring": 2, "generations": 2},
                            "learning": {"population": 4, "iterations": 1},
                            "trial": {"duration": 2.0}, "fitness": {"min_progress": 0.002}})
SEEDS = (1, 2)
PER_GENERATION = ("fitness", "fitness_eval", "traits", "learning_delta", "velocity")
ALL_KEYS = {"fitness", "fitness_eval", "traits", "landscape_evolution_only",
            "landscape_evolution_learning", "learning_delta", "velocity", "trajectory",
            "phylogeny", "best_robots"}


@pytest.fixture(scope="module")
def run_root(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("runs")
    for mode in MODES:
        for seed in SEEDS:
            EvolutionRun(CFG, mode, seed, root / f"{mode}-seed{seed}",
                         InProcessBackend(TrialRunner()), log=lambda _: None).run()
    return root


@pytest.fixture(scope="module")
def groups(run_root):
    return group_by_mode(load_runs([run_root]))


@pytest.fixture(scope="module")
def figures(groups, tmp_path_factory) -> dict[str, Figure]:
    out = tmp_path_factory.mktemp("figures")
    return {f.key: f for f in make_figures(groups, out, videos=False)}


def by_generation(mode: str, run_root: Path) -> list:
    """The bags of a method's runs read back: [(generation summaries, individuals by id)]."""
    out = []
    for seed in SEEDS:
        rec = read_run(run_root / f"{mode}-seed{seed}")
        out.append((sorted(rec.generations, key=lambda g: g.generation),
                    {int(i.id): i for i in rec.individuals}))
    return out


def test_every_figure_is_written_as_png_and_svg(figures):
    assert set(figures) == ALL_KEYS
    for key, fig in figures.items():
        assert [p.name for p in fig.files] == [f"{key}.png", f"{key}.svg"]
        png, svg = fig.files
        image = mpimg.imread(png)
        assert image.ndim == 3 and image.shape[0] > 100 and image.shape[1] > 100
        assert image.shape[2] in (3, 4)
        assert image[..., :3].std() > 0  # not a blank canvas
        assert svg.read_text().lstrip().startswith("<?xml") and "</svg>" in svg.read_text()
        assert fig.paper_label.startswith("fig:") and fig.title and fig.caption
        json.dumps(fig.numbers, allow_nan=False)


def test_figures_carry_the_paper_labels(figures):
    labels = {k: f.paper_label for k, f in figures.items()}
    assert labels["fitness"] == "fig:fitness"
    assert labels["fitness_eval"] == "fig:fitness-eval"
    assert labels["traits"] == "fig:6 traits"
    assert labels["landscape_evolution_only"] == "fig:fitness_landscape_1"
    assert labels["landscape_evolution_learning"] == "fig:fitness_landscape_2"
    assert labels["learning_delta"] == "fig:learning delta"
    assert labels["velocity"] == "fig:verlocity"
    assert labels["trajectory"] == "fig:trajectory"
    assert labels["phylogeny"] == "fig:phylogeny"
    assert labels["best_robots"] == "fig:best robots"


def test_fitness_numbers_are_the_recorded_generation_summaries(figures, run_root):
    numbers = figures["fitness"].numbers
    assert list(numbers) == list(MODES)
    for mode in MODES:
        runs = by_generation(mode, run_root)
        n = numbers[mode]
        assert n["runs"] == len(SEEDS) and n["seeds"] == list(SEEDS)
        assert n["generation"] == [g.generation for g in runs[0][0]] == [0, 1, 2]
        assert n["n_runs"] == [len(SEEDS)] * 3
        for col in ("mean_fitness", "max_fitness"):
            values = np.array([[getattr(g, col) for g in gens] for gens, _ in runs])
            assert n[f"{col}_mean"] == pytest.approx(values.mean(axis=0).tolist())
            assert n[f"{col}_std"] == pytest.approx(values.std(axis=0, ddof=1).tolist())


def test_fitness_against_evaluations_uses_the_recorded_counts(figures, run_root):
    numbers = figures["fitness_eval"].numbers
    for mode in MODES:
        runs = by_generation(mode, run_root)
        n = numbers[mode]
        for per, (gens, _) in zip(n["per_run"], runs):
            assert per["evaluations"] == [g.evaluations for g in gens]
            assert per["mean_fitness"] == pytest.approx([g.mean_fitness for g in gens])
        grid = n["evaluations"]
        assert grid == sorted(grid) and len(grid) == len(n["mean_fitness_mean"])
        lo = max(per["evaluations"][0] for per in n["per_run"])
        hi = min(per["evaluations"][-1] for per in n["per_run"])
        assert all(lo <= e <= hi for e in grid)
        for j, e in enumerate(grid):
            expect = np.mean([np.interp(e, p["evaluations"], p["max_fitness"])
                              for p in n["per_run"]])
            assert n["max_fitness_mean"][j] == pytest.approx(expect)
    # Evolution Only assesses one brain per robot: evaluations = robots built.
    for per in numbers["evolution_only"]["per_run"]:
        assert per["evaluations"] == [4, 6, 8]
    assert numbers["evolution_only"]["common_budget"] == 8


def test_learning_delta_numbers_are_the_population_means(figures, run_root):
    numbers = figures["learning_delta"].numbers
    for mode in MODES:
        per_run = []
        for gens, ind in by_generation(mode, run_root):
            per_run.append([np.mean([ind[int(i)].learning_delta for i in g.population])
                            for g in gens])
        expect = np.mean(per_run, axis=0)
        assert numbers[mode]["mean_delta_mean"] == pytest.approx(expect.tolist())
    assert numbers["evolution_only"]["mean_delta_mean"] == [0.0, 0.0, 0.0]
    assert "0 by construction" in figures["learning_delta"].caption


def test_trait_bands_are_bootstrap_intervals_over_runs(figures, groups):
    numbers = figures["traits"].numbers
    for mode, runs in groups.items():
        n = numbers[mode]
        assert n["descriptors"] == list(TRAITS)
        assert n["ci_over"] == ["runs"] * 3
        for trait in TRAITS:
            values = np.array([r.generation_table()[trait] for r in runs])
            assert n[f"{trait}_mean"] == pytest.approx(values.mean(axis=0).tolist())
            for low, mean, high, col in zip(n[f"{trait}_ci_low"], n[f"{trait}_mean"],
                                            n[f"{trait}_ci_high"], values.T):
                assert col.min() - 1e-12 <= low <= mean + 1e-12
                assert mean - 1e-12 <= high <= col.max() + 1e-12
    assert "(a) size, (b) branching, (c) symmetry" in figures["traits"].caption


def test_landscape_trajectory_phylogeny_and_robots_follow_the_runs(figures, groups):
    for mode, runs in groups.items():
        land = figures[f"landscape_{mode}"].numbers[mode]
        robots = [x for r in runs for x in r.robots.values()]
        assert land["robots"] == len(robots) == len(SEEDS) * 8
        assert (land["a"]["x"], land["a"]["y"]) == ("limbs", "bricks")
        assert (land["b"]["x"], land["b"]["y"]) == ("symmetry", "size")
        assert sum(map(sum, land["a"]["count"])) == len(robots)
        assert land["a"]["best"]["fitness"] == max(x.fitness for x in robots)

        traj = figures["trajectory"].numbers[mode]
        assert [(b["seed"], b["id"]) for b in traj["robots"]] == [
            (r.seed, r.best(1)[0].id) for r in runs]
        assert [t["direction_deg"] for t in traj["targets"]] == pytest.approx([0, 120, 240])
        assert all(len(t["progress"]) == len(runs) for t in traj["targets"])

        tree = figures["phylogeny"].numbers[mode]
        first = runs[0]
        assert tree["seed"] == first.seed and tree["robots"] == len(first.robots)
        assert tree["best_fitness"] == max(x.fitness for x in first.robots.values())
        assert tree["edges"] == sum(len(set(x.parents)) for x in first.robots.values())
        assert [f["id"] for f in tree["founders"]] == [0, 1, 2, 3]

        best = figures["best_robots"].numbers[mode]["robots"]
        pool = sorted((x.fitness for r in runs for x in r.final_population()), reverse=True)
        assert [b["fitness"] for b in best] == pool[:5]


@pytest.fixture(scope="module")
def without_robots(groups, tmp_path_factory) -> tuple[Path, dict[str, Figure]]:
    out = tmp_path_factory.mktemp("again")
    return out, {f.key: f for f in make_figures(groups, out, render_robots=False)}


def test_render_robots_false_skips_the_pictures(without_robots):
    out, again = without_robots
    assert set(again) == ALL_KEYS - {"best_robots"}
    assert not (out / "best_robots.png").exists()
    assert sorted(p.name for p in out.iterdir()) == sorted(
        p.name for f in again.values() for p in f.files)


def test_the_same_runs_give_the_same_numbers_and_files(figures, without_robots):
    for key, fig in without_robots[1].items():
        assert fig.numbers == figures[key].numbers, key
        for mine, theirs in zip(fig.files, figures[key].files):
            assert mine.read_bytes() == theirs.read_bytes(), mine.name


@pytest.mark.parametrize("mode", MODES)
def test_one_method_alone_still_gives_its_figures(groups, tmp_path, mode):
    figs = {f.key: f for f in make_figures({mode: groups[mode]}, tmp_path,
                                           render_robots=False)}
    other = next(m for m in MODES if m != mode)
    expected = ALL_KEYS - {"best_robots", f"landscape_{other}"}
    if mode == "evolution_only":
        expected -= {"learning_delta"}  # nothing to show: the delta is 0 by construction
    assert set(figs) == expected
    assert all(list(f.numbers) == [mode] for f in figs.values())
    assert "no Evolution" in figs["fitness"].caption
    for f in figs.values():
        assert all(p.is_file() for p in f.files)


def test_runs_with_one_generation_skip_the_per_generation_figures(groups, tmp_path):
    cut = {m: [dataclasses.replace(r, generations=r.generations[:1]) for r in runs]
           for m, runs in groups.items()}
    keys = {f.key for f in make_figures(cut, tmp_path, render_robots=False)}
    assert keys == ALL_KEYS - {"best_robots", *PER_GENERATION}


def test_one_run_per_method_draws_lines_without_bands(groups, tmp_path):
    single = {m: runs[:1] for m, runs in groups.items()}
    figs = {f.key: f for f in make_figures(single, tmp_path, render_robots=False)}
    assert figs["fitness"].numbers["evolution_learning"]["mean_fitness_std"] == [None] * 3
    assert "no band" in figs["fitness"].caption
    traits = figs["traits"].numbers["evolution_only"]
    assert traits["ci_over"] == ["robots"] * 3
    assert "robots" in figs["traits"].caption


def test_the_best_robot_of_each_method_is_filmed_toward_each_target(groups, tmp_path):
    import imageio.v3 as iio

    from tol_analysis.report import figure_block
    from tol_analysis.runs import fittest
    from tol_analysis.videos import FPS, SIZE, best_robot_videos

    fig = best_robot_videos(groups, tmp_path)
    assert [p.name for p in fig.files] == [f"best-{m}-target{k}.gif" for m in MODES
                                           for k in range(3)]
    for mode in MODES:
        run, robot = fittest(groups[mode])[0]
        assert robot.fitness == max(x.fitness for r in groups[mode] for x in r.final_population())
        n = fig.numbers[mode]
        assert (n["seed"], n["robot"]) == (run.seed, robot.id)
        # Each video replays the robot's recorded trial: same path, same fitness.
        for k, entry in enumerate(n["trials"]):
            assert entry["path_equals_recorded"] and entry["max_deviation"] == 0.0
            assert entry["fitness"] == pytest.approx(
                next(s for s in _trial_fitness(run, robot.id, k)))
            frames = iio.imread(tmp_path / "videos" / entry["file"], index=None)
            assert frames.shape[:3] == (int(CFG.trial.duration * FPS) + 1, SIZE[1], SIZE[0])
    assert "SOME" not in fig.caption
    block = "\n".join(figure_block(fig, tmp_path))
    assert all(f"(videos/{p.name})" in block for p in fig.files)   # every GIF embedded


def _trial_fitness(run, robot_id: int, target: int):
    rec = read_run(run.path)
    ind = next(i for i in rec.individuals if int(i.id) == robot_id)
    return [float(t.fitness) for t in rec.trials if int(t.robot_id) == robot_id
            and int(t.target_index) == target and tuple(t.weights) == tuple(ind.best_weights)]
