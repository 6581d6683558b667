"""The command lines refuse what they cannot do, before any work starts (no ROS needed)."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from tol_evolution.cli import campaign, demo, evaluate, experiment
from tol_sim.outcome import STATUS_UNSTABLE, TrialOutcome

TINY = str(Path(__file__).resolve().parents[1] / "data" / "tiny.yaml")
CORES = os.cpu_count() or 1


def exit_code(main, argv: list[str]) -> int:
    with pytest.raises(SystemExit) as info:
        main(argv)
    return info.value.code


def test_a_mistyped_option_is_refused_not_handed_to_rclpy(tmp_path, capsys):
    argv = ["--preset", TINY, "--mode", "evolution_only", "--sed", "7", "--out",
            str(tmp_path / "run")]
    assert exit_code(experiment.main, argv) == 2
    assert "unrecognized arguments: --sed 7" in capsys.readouterr().err
    assert not (tmp_path / "run").exists()


def test_ros_arguments_after_ros_args_go_to_rclpy():
    own, ros = experiment.split_ros_args(["--mode", "x", "--ros-args", "-r", "__ns:=/a"])
    assert own == ["--mode", "x"] and ros == ["--ros-args", "-r", "__ns:=/a"]
    assert experiment.split_ros_args(["--seed", "3"]) == (["--seed", "3"], [])


def test_out_must_be_a_run_directory(tmp_path, capsys):
    a_file = tmp_path / "notes.txt"
    a_file.write_text("mine")
    base = ["--preset", TINY, "--mode", "evolution_only", "--in-process", "--out"]
    assert exit_code(experiment.main, [*base, str(a_file)]) == 2
    assert "notes.txt is a file, not a run directory" in capsys.readouterr().err
    assert exit_code(experiment.main, [*base, str(tmp_path)]) == 2
    assert "holds other files (notes.txt), not a run" in capsys.readouterr().err
    assert a_file.read_text() == "mine"


def test_an_empty_preset_file_is_refused(tmp_path, capsys):
    empty = tmp_path / "empty.yaml"
    empty.write_text("")
    argv = ["--preset", str(empty), "--mode", "evolution_only", "--out", str(tmp_path / "r")]
    assert exit_code(experiment.main, argv) == 2
    assert "empty; a config file sets at least one key" in capsys.readouterr().err


@pytest.mark.parametrize(("main", "options", "error"), [
    (experiment.main, ["--workers", "-1"], "--workers must be >= 0"),
    (experiment.main, ["--workers", "2", "--min-workers", "3"],
     "--min-workers 3 is more than the 2 workers started here: add --discover"),
    (campaign.main, ["--workers", "1", "--discover", "--min-workers", "-2"],
     "--min-workers must be >= 0"),
    (campaign.main, ["--workers", "0", "--discover", "--min-workers", "2", "--discover-wait",
                     "nan"], "--discover-wait must be > 0 seconds"),
    # A typo must not fork the machine to death (it started 57 sim_nodes in 60 s, then died).
    (experiment.main, ["--workers", "100000"],
     f"--workers 100000: more than the {4 * CORES} sim_node workers this machine may run"),
    (campaign.main, ["--workers", str(4 * CORES + 1)], "for more workers run worker_pool on "
                                                       "other machines and --discover them"),
    (campaign.main, ["--repetitions", "100000"], "--repetitions 100000: more than 100"),
])
def test_a_worker_pool_that_cannot_be_is_refused_before_anything_starts(main, options, error,
                                                                        tmp_path, capsys):
    mode = ["--mode", "evolution_only"] if main is experiment.main else []
    argv = ["--preset", TINY, *mode, *options, "--out", str(tmp_path / "run")]
    assert exit_code(main, argv) == 2
    assert error in capsys.readouterr().err
    assert not (tmp_path / "run").exists()


def test_worker_pool_refuses_more_workers_than_the_machine_may_run(capsys):
    from tol_sim import worker_pool

    assert exit_code(worker_pool.main, ["--workers", str(4 * CORES + 1)]) == 2
    assert f"more than the {4 * CORES} sim_node workers" in capsys.readouterr().err
    assert worker_pool.local_worker_problem(4 * CORES) == ""


@pytest.mark.parametrize(("options", "error"), [
    (["--robot", "nosuch"], "no robot file 'nosuch' (examples: gecko, lizard, snake, spider)"),
    (["--robot", "spider", "--brain", "nosuch.json"], "nosuch.json"),
    (["--duration", "1e9"], "--duration: must be a finite number > 0 and <= 3600"),
    (["--distance", "nan"], "--distance: must be a finite number > 0"),
    (["--target-direction", "inf"], "--target-direction: must be a finite number"),
    (["--every", "0"], "--every: must be a finite number > 0"),
])
def test_demo_refuses_what_it_cannot_walk_before_any_node_starts(options, error, capsys):
    assert exit_code(demo.main, options) == 2
    assert error in capsys.readouterr().err


@pytest.mark.parametrize("distance", ["-1", "0", "inf"])
def test_evaluate_refuses_a_target_distance_that_is_not_positive(distance, capsys):
    # -1 m at 0 degrees would have been a target at 180 degrees, scored as 0 degrees.
    assert exit_code(evaluate.main, ["spider", "--distance", distance, "--duration", "1"]) == 2
    assert "distance: must be a finite number > 0" in capsys.readouterr().err


@pytest.mark.parametrize("duration", ["1e307", "1e9", "-1", "nan"])
def test_evaluate_refuses_a_duration_out_of_range(duration, capsys):
    assert exit_code(evaluate.main, ["spider", "--duration", duration]) == 2
    assert "--duration: must be a finite number > 0 and <= 3600" in capsys.readouterr().err


def test_evaluate_exits_1_when_a_trial_did_not_run_to_its_end(monkeypatch, capsys):
    def blow_up(self, body, brain, target, duration=50.0):
        return TrialOutcome(np.zeros((1, 4)), target, STATUS_UNSTABLE,
                            "core speed 9.1 m/s at t = 0.412 s")

    monkeypatch.setattr(evaluate.TrialRunner, "run", blow_up)
    assert exit_code(evaluate.main, ["spider", "--target-direction", "0", "--duration", "1"]) == 1
    out = capsys.readouterr()
    assert '"status": "unstable"' in out.out
    assert "trial toward 0 deg: unstable: core speed 9.1 m/s" in out.err
