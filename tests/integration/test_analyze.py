"""`analyze` as a user runs it: on recorded runs of both methods, on a run cut short, and on a
folder with no runs."""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import pytest
from rosproc import ROS2, ros_env

from tol_evolution.bag.reader import read_run

pytestmark = pytest.mark.slow  # ./scripts/test fast leaves this file out

TINY = str(Path(__file__).resolve().parents[1] / "data" / "tiny.yaml")
FIGURES = ("fitness", "fitness_eval", "traits", "landscape_evolution_only",
           "landscape_evolution_learning", "learning_delta", "velocity", "trajectory",
           "phylogeny", "best_robots")


def ros2(*args: str, domain: int = 0) -> subprocess.CompletedProcess:
    return subprocess.run([str(ROS2), *args], env=ros_env(domain), capture_output=True,
                          text=True, timeout=600)


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> Path:
    """Two seeds of each method, recorded in-process (no ROS needed for the runs)."""
    base = tmp_path_factory.mktemp("runs")
    for mode in ("evolution_only", "evolution_learning"):
        for seed in (1, 2):
            out = ros2("run", "tol_evolution", "experiment", "--preset", TINY, "--mode", mode,
                       "--seed", str(seed), "--in-process", "--out",
                       str(base / f"{mode}-seed{seed}"))
            assert out.returncode == 0, out.stderr[-2000:]
    return base


def test_analyze_writes_every_figure_and_a_report_that_matches_the_records(runs, tmp_path):
    out = ros2("run", "tol_evolution", "analyze", str(runs), "--out", str(tmp_path / "a"))
    assert out.returncode == 0, out.stderr[-2000:]
    report = Path(out.stdout.strip().splitlines()[-1])
    assert report.name == "report.md" and report.parent == tmp_path / "a"
    text = report.read_text()
    for heading in ("RQ1", "RQ2", "RQ3", "Data"):
        assert heading in text
    for key in FIGURES:
        assert (tmp_path / "a" / f"{key}.png").stat().st_size > 1000, key
        assert (tmp_path / "a" / f"{key}.svg").exists(), key
        assert f"({key}.png)" in text, f"{key} is not in the report"
    # A GIF of each method's best robot toward each target, embedded in the report.
    videos = sorted(p.name for p in (tmp_path / "a" / "videos").glob("*.gif"))
    assert videos == sorted(f"best-{m}-target{k}.gif" for m in ("evolution_only",
                                                                "evolution_learning")
                            for k in range(3))
    assert all(f"(videos/{v})" in text for v in videos)
    assert "every replayed path equals the recorded one" in text
    # The numbers behind fig:fitness are the recorded generation summaries.
    numbers = json.loads((tmp_path / "a" / "report.json").read_text())
    fig = next(f for f in numbers["figures"] if f["key"] == "fitness")
    el = fig["numbers"]["evolution_learning"]
    recorded = [[g.max_fitness for g in read_run(runs / f"evolution_learning-seed{s}"
                                                 ).generations] for s in (1, 2)]
    assert el["max_fitness_mean"] == pytest.approx([sum(v) / 2 for v in zip(*recorded)])
    # That the same runs give the same report, byte for byte, the unit tests prove in process
    # (test_report: the same inputs; test_figures: the same runs, numbers and files).


def test_a_run_cut_short_is_analysed_as_far_as_it_goes(runs, tmp_path):
    cut = tmp_path / "runs"
    shutil.copytree(runs, cut)
    bag = cut / "evolution_learning-seed2" / "bag" / "bag_0.mcap"
    data = bag.read_bytes()
    bag.write_bytes(data[: int(len(data) * 0.6)])
    (cut / "evolution_learning-seed2" / "bag" / "metadata.yaml").unlink()
    out = ros2("run", "tol_evolution", "analyze", str(cut), "--out", str(tmp_path / "a"),
               "--no-robots")
    assert out.returncode == 0, out.stderr[-2000:]
    text = (tmp_path / "a" / "report.md").read_text()
    assert "incomplete" in text and "analysed as far as they go" in text


def test_analyze_refuses_a_folder_with_no_runs(tmp_path):
    out = ros2("run", "tol_evolution", "analyze", str(tmp_path))
    assert out.returncode == 2
    assert "no runs" in out.stderr and str(tmp_path) in out.stderr
    out = ros2("run", "tol_evolution", "analyze", str(tmp_path / "missing"))
    assert out.returncode == 2 and "does not exist" in out.stderr
    (tmp_path / "notes.txt").write_text("mine")
    out = ros2("run", "tol_analysis", "analyze", str(tmp_path), "--out",
               str(tmp_path / "notes.txt"))
    assert out.returncode == 2 and "notes.txt is a file, not a folder for the report" in (
        out.stderr), out.stderr[-2000:]
    assert (tmp_path / "notes.txt").read_text() == "mine"
