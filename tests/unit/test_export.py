"""Unit tests for `export` (tol_evolution.cli.export, cli.build_sheet): the folder of the best
robot of a tiny run and of every example loads with the loaders controller_node and
servo_driver_node use; BUILD.md's joint table is the URDF's and the simulator's joint order;
its paths are the run's recorded trials; bad input is one line and exit code 2.
"""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from tol_controller.body import brain_file_for, load_body, resolve_robot_file
from tol_controller.brain import load_brain
from tol_evolution.bag.reader import read_run
from tol_evolution.cli import export as export_cli
from tol_evolution.cli.build_sheet import BODY_PICTURE, PATH_PICTURE, wiring
from tol_evolution.cli.evaluate import evaluate
from tol_evolution.run.config import load_config
from tol_evolution.run.evolution import EvolutionRun
from tol_evolution.run.replay import best_robot
from tol_evolution.run.scheduler import InProcessBackend
from tol_hardware.calibration import default_calibration, load_calibration
from tol_sim.trial import TrialRunner
from tol_sim.world import World

TINY = Path(__file__).resolve().parents[1] / "data" / "tiny.yaml"
EXAMPLES = ("spider", "snake", "gecko", "lizard")


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("runs") / "tiny-seed1"
    EvolutionRun(load_config(TINY), "evolution_learning", 1, out,
                 InProcessBackend(TrialRunner()), log=lambda _: None).run()
    return out


@pytest.fixture(scope="module")
def best_export(run_dir, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("export") / "best"
    export_cli.main([str(run_dir), "--best", "--out", str(out)])
    return out


@pytest.fixture(scope="module")
def example_exports(tmp_path_factory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("examples")
    for name in EXAMPLES:
        export_cli.main(["--example", name, "--out", str(root / name)])
    return {name: root / name for name in EXAMPLES}


def stem_of(folder: Path) -> str:
    return next(p.name[:-len(".brain.json")] for p in folder.glob("*.brain.json"))


def load_as_the_nodes_do(folder: Path):
    """What controller_node (robot:=FILE, its brain beside it) and servo_driver_node
    (robot:=FILE, calibration:=FILE) load from an exported folder."""
    stem = stem_of(folder)
    body_path = resolve_robot_file(str(folder / f"{stem}.json"))
    body = load_body(body_path)
    brain = load_brain(brain_file_for(body_path))
    brain.check_fits(body)
    cal = load_calibration(folder / f"{stem}.calibration.yaml", body)
    dry = load_calibration(folder / f"{stem}.calibration.yaml", body, "dry")
    return body, brain, cal, dry


def joint_table(folder: Path) -> list[list[str]]:
    text = (folder / "BUILD.md").read_text()
    section = text.split("## Wiring", 1)[1].split("##", 1)[0]
    rows = [[c.strip() for c in line.strip().strip("|").split("|")]
            for line in section.splitlines() if line.startswith("| joint_")]
    return rows


def paths_table(folder: Path) -> list[list[str]]:
    text = (folder / "BUILD.md").read_text()
    section = text.split("## What the desk should show", 1)[1]
    return [[c.strip() for c in line.strip().strip("|").split("|")]
            for line in section.splitlines() if re.match(r"\| -?\d", line)]


def test_the_export_of_a_runs_best_robot_loads_in_the_controllers_and_drivers_loaders(
        run_dir, best_export):
    run = read_run(run_dir)
    best = best_robot(run)
    body, brain, cal, dry = load_as_the_nodes_do(best_export)
    assert stem_of(best_export) == f"robot-{int(best.id)}" == body.name
    recorded = export_cli.from_run(str(run_dir), None, True, "learned")[0]
    assert body == recorded
    assert np.array_equal(brain.weights, np.asarray(best.best_weights, dtype=float))
    assert cal.joints == default_calibration(body).joints
    assert [j.channel for j in cal.joints.values()] == list(range(len(body.joints)))
    assert dry.backend == "dry"
    files = {p.name for p in best_export.iterdir()}
    stem = stem_of(best_export)
    assert files == {f"{stem}.json", f"{stem}.brain.json", f"{stem}.urdf",
                     f"{stem}.calibration.yaml", "BUILD.md", BODY_PICTURE, PATH_PICTURE}
    for picture in (BODY_PICTURE, PATH_PICTURE):
        assert (best_export / picture).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize("name", EXAMPLES)
def test_every_examples_export_loads_and_holds_the_shipped_files(name, example_exports):
    folder = example_exports[name]
    body, _, cal, _ = load_as_the_nodes_do(folder)
    shipped = resolve_robot_file(name)
    assert (folder / f"{name}.json").read_text() == shipped.read_text()
    assert (folder / f"{name}.brain.json").read_text() == brain_file_for(shipped).read_text()
    assert cal.joints == default_calibration(body).joints


@pytest.mark.parametrize("name", EXAMPLES)
def test_the_joint_table_is_the_urdfs_and_the_simulators_joint_order(name, example_exports):
    folder = example_exports[name]
    body = load_body(folder / f"{name}.json")
    table = joint_table(folder)
    urdf = ET.fromstring((folder / f"{name}.urdf").read_text())
    urdf_joints = [j.get("name") for j in urdf.iter("joint")]
    with World(body) as world:
        simulated = list(world.body.joint_names)
        assert len(world.joint_indices) == len(simulated)
    assert [row[0] for row in table] == urdf_joints == simulated == body.joint_names
    assert [int(row[1]) for row in table] == list(range(len(body.joints)))


def test_the_best_robots_joint_table_is_its_urdfs_joint_order(best_export):
    stem = stem_of(best_export)
    urdf = ET.fromstring((best_export / f"{stem}.urdf").read_text())
    body = load_body(best_export / f"{stem}.json")
    assert [r[0] for r in joint_table(best_export)] == [j.get("name") for j in
                                                        urdf.iter("joint")] == body.joint_names


def test_the_wiring_says_where_each_hinge_sits_on_the_lizard():
    rows = {r["joint"]: r for r in wiring(load_body(resolve_robot_file("lizard")))}
    assert rows["joint_left"]["where"] == "first hinge of the left limb"
    assert rows["joint_left_front"]["where"] == "second hinge of the left limb"
    assert rows["joint_right_front"]["side"] == "right"
    # The back limb's branch to its own left lies on the body's right.
    assert rows["joint_back_left"]["side"] == "right"
    assert "branch back/left" in rows["joint_back_left"]["where"]


def test_the_runs_export_shows_the_recorded_trials_fitness_toward_each_target(run_dir,
                                                                           best_export):
    run = read_run(run_dir)
    best = best_robot(run)
    table = paths_table(best_export)
    directions = load_config(TINY).trial.target_directions_deg
    assert [float(r[0]) for r in table] == list(directions)
    weights = tuple(best.best_weights)
    for k, row in enumerate(table):
        recorded = [t for t in run.trials if int(t.robot_id) == int(best.id)
                    and int(t.target_index) == k and tuple(t.weights) == weights]
        assert float(row[-1]) == pytest.approx(recorded[0].fitness, abs=1e-4)
    text = (best_export / "BUILD.md").read_text()
    assert f"the robot's fitness: {float(best.learned_fitness):.4f}" in text
    assert "| trial.duration | 3.0 |" in text


def test_the_calibration_template_of_a_body_without_hinges_loads_too(tmp_path):
    from tol_controller.body import parse_body

    body = parse_body({"type": "core", "children": {"front": {"type": "brick"}}}, name="blob")
    path = tmp_path / "blob.calibration.yaml"
    path.write_text(export_cli.calibration_template(body))
    assert load_calibration(path, body).joints == {}


def test_the_brain_choices_are_the_replays():
    from tol_evolution.run import replay

    assert export_cli.BRAINS == replay.BRAINS


def test_the_inherited_brain_is_exported_when_asked(run_dir, tmp_path):
    best = best_robot(read_run(run_dir))
    out = tmp_path / "inherited"
    export_cli.main([str(run_dir), "--robot", str(int(best.id)), "--brain", "inherited",
                     "--out", str(out)])
    _, brain, _, _ = load_as_the_nodes_do(out)
    assert np.array_equal(brain.weights, np.asarray(best.inherited_weights, dtype=float))


def test_an_examples_paths_are_the_fast_trials_evaluate_runs(example_exports):
    from tol_controller.controller import ControllerSettings

    cfg = load_config("paper")
    result = evaluate("lizard", None, list(cfg.trial.target_directions_deg),
                      cfg.trial.duration, cfg.physics_settings(), ControllerSettings(
                          **cfg.controller))
    table = paths_table(example_exports["lizard"])
    assert [float(r[-1]) for r in table] == pytest.approx(
        [t["fitness"] for t in result["trials"]], abs=1e-4)
    assert [float(r[2]) for r in table] == pytest.approx(
        [t["gamma"] for t in result["trials"]], abs=1e-3)


@pytest.fixture
def full_folder(tmp_path) -> Path:
    folder = tmp_path / "full"
    folder.mkdir()
    (folder / "something").write_text("x")
    return folder


@pytest.mark.parametrize("argv, message", [
    (["{tmp}/no_run", "--best"], "no run"),
    (["{run}", "--robot", "999999"], "robot 999999 is not in"),
    (["{run}", "--best", "--robot", "1"], "not allowed with argument"),
    (["{run}"], "say which robot"),
    (["--example", "wheel"], "no example robot 'wheel'"),
    (["--example", "lizard", "--brain", "inherited"], "an example has one brain"),
    (["{run}", "--example", "lizard"], "--example takes no RUN_DIR"),
    (["--example", "lizard", "--out-is-a-file"], "is a file, not a folder"),
    (["--example", "lizard", "--out-is-full"], "is not empty"),
])
def test_bad_input_gets_one_line_naming_it_and_exit_code_2(argv, message, run_dir, tmp_path,
                                                           full_folder, capsys):
    out = tmp_path / "out"
    args = [a.format(tmp=tmp_path, run=run_dir) for a in argv]
    if "--out-is-a-file" in args:
        args.remove("--out-is-a-file")
        out.write_text("a file")
    if "--out-is-full" in args:
        args.remove("--out-is-full")
        out = full_folder
    before = sorted(p.name for p in out.iterdir()) if out.is_dir() else None
    with pytest.raises(SystemExit) as exit_info:
        export_cli.main([*args, "--out", str(out)])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("export: ") and message in err[0], err
    if before is None:
        assert not out.is_dir()
    else:
        assert sorted(p.name for p in out.iterdir()) == before
