"""`./scripts/run ablation` as a user runs it (issue 25), at the smallest scale: smallest.yaml,
one seed, in process (about 25 s on 2 cores): Evolution + Learning once per fitness aggregate in
one campaign, then the analysis comparing them; and `analyze --rescore` on one of its runs."""

from __future__ import annotations

import json
import re
import subprocess
from pathlib import Path

import pytest
from rosproc import ROS2, ros_env

from tol_evolution.bag.reader import read_run
from tol_evolution.run.fitness import AGGREGATES

pytestmark = pytest.mark.slow  # ./scripts/test fast leaves this file out

SMALLEST = str(Path(__file__).resolve().parents[1] / "data" / "smallest.yaml")
LEARNING = "evolution_learning"


def ros2(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([str(ROS2), *args], env=ros_env(0), capture_output=True, text=True,
                          timeout=600)


@pytest.fixture(scope="module")
def ablation(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("ablation") / "a"
    done = ros2("run", "tol_evolution", "main_job", "ablation", "--preset", SMALLEST,
                "--repetitions", "1", "--in-process", "--no-robots", "--out", str(out))
    assert done.returncode == 0, done.stderr[-3000:]
    assert f"report: {out / 'analysis' / 'report.md'}" in done.stdout
    # The machine's speed that day, first and beside the time taken (issue 24).
    assert "ablation: machine speed today: bare PyBullet stepping of the spider" in done.stdout
    assert re.search(r"on a machine stepping the spider's 50 s trial in \d+\.\d\d s \(at the "
                     r"start; \d+\.\d\d s at the end\)", done.stdout), done.stdout[-2000:]
    return out


def test_the_ablation_runs_learning_once_per_aggregate_in_one_campaign(ablation):
    runs = sorted(p.name for p in ablation.iterdir() if (p / "run.json").exists())
    assert runs == sorted(f"{a}-{LEARNING}-seed1" for a in AGGREGATES)
    for a in AGGREGATES:
        info = json.loads((ablation / f"{a}-{LEARNING}-seed1" / "run.json").read_text())
        assert (info["mode"], info["seed"], info["config"]["fitness"]["aggregate"]) == (
            LEARNING, 1, a)
        assert info["config"]["name"] == "smallest"
    campaign = json.loads((ablation / "campaign.json").read_text())
    assert campaign["methods"] == [LEARNING] and sorted(campaign["variants"]) == sorted(
        AGGREGATES)
    summary = json.loads((ablation / "summary.json").read_text())
    assert [r["name"] for r in summary["runs"]] == [f"{a}-{LEARNING}-seed1" for a in AGGREGATES]
    assert summary["machine_speed_s"] > 0 and summary["machine_speed_end_s"] > 0


def test_its_report_compares_the_aggregates_side_by_side_from_the_records(ablation):
    analysis = ablation / "analysis"
    text = (analysis / "report.md").read_text()
    assert "## The aggregates side by side" in text and "**Verdict:** Best robots" in text
    numbers = json.loads((analysis / "report.json").read_text())["stats"]["ablation"]
    assert numbers["aggregates"] == list(AGGREGATES)
    for row in numbers["rows"]:
        run = read_run(ablation / f"{row['aggregate']}-{LEARNING}-seed1")
        ind = next(i for i in run.individuals if i.id == row["robot"])
        last = run.generations[-1]
        assert ind.learned_fitness == last.max_fitness == row["fitness"]
        assert row["fitness_under"][row["aggregate"]] == ind.learned_fitness
        best = sorted((t for t in run.trials if t.robot_id == ind.id and
                       tuple(t.weights) == tuple(ind.best_weights)),
                      key=lambda t: (t.iteration, t.candidate, t.target_index))[:3]
        assert row["beta"] == pytest.approx([t.beta for t in best], abs=1e-9)
        assert row["steers"] == all(t.beta > 0 for t in best)
    for s in numbers["summary"]:
        mine = [r for r in numbers["rows"] if r["aggregate"] == s["aggregate"]]
        assert s["steer"] == sum(r["steers"] for r in mine) and s["runs"] == len(mine) == 1
    for a in AGGREGATES:
        assert f"({a}/trajectory.png)" in text
        assert (analysis / a / "trajectory.png").stat().st_size > 1000
        head = (analysis / a / "report.md").read_text().split("## Data")[0]
        assert ("Fitness aggregate not the paper's mean" in head) == (a != "mean"), a


def test_a_run_rescored_under_the_papers_mean_says_so_and_matches_the_comparison(ablation,
                                                                                tmp_path):
    done = ros2("run", "tol_analysis", "analyze", str(ablation / f"min-{LEARNING}-seed1"),
                "--rescore", "mean", "--no-robots", "--out", str(tmp_path / "re"))
    assert done.returncode == 0, done.stderr[-3000:]
    text = (tmp_path / "re" / "report.md").read_text()
    assert "**Fitness re-scored** under `mean`" in text.split("## Data")[0]
    assert "Fitness: re-scored under mean" in text      # the fitness figures' captions
    doc = json.loads((tmp_path / "re" / "report.json").read_text())
    assert doc["stats"]["fitness"] == {"selected_by": ["min"], "scored_by": ["mean"],
                                       "rescored": True, "paper": False}
    refused = ros2("run", "tol_analysis", "analyze", str(ablation), "--rescore", "median")
    assert refused.returncode == 2 and "--rescore" in refused.stderr
