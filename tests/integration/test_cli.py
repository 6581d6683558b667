"""Command-line tools as a user runs them: `ros2 run tol_evolution evaluate ...` and the
ros2 fallback front end."""

from __future__ import annotations

import itertools
import json
import math
import subprocess

import pytest
from rosproc import ROS2, ros_env


def run(*args: str, domain: int) -> subprocess.CompletedProcess:
    return subprocess.run([str(ROS2), *args], env=ros_env(domain), capture_output=True,
                          text=True, timeout=300)


def test_evaluate_one_target_prints_the_trial_as_json(ros_domain):
    out = run("run", "tol_evolution", "evaluate", "spider", "--target-direction", "120",
              "--duration", "3", domain=ros_domain)
    assert out.returncode == 0, out.stderr
    trial = json.loads(out.stdout)
    for key in ("path", "path_length", "beta", "alpha", "theta", "fitness"):
        assert key in trial
    path = trial["path"]
    assert [p["t"] for p in path] == pytest.approx([0.2 * k for k in range(16)])
    assert set(path[0]) == {"t", "x", "y", "heading"}
    assert trial["target"] == pytest.approx([10 * math.cos(math.radians(120)),
                                             10 * math.sin(math.radians(120))])
    length = sum(math.dist((a["x"], a["y"]), (b["x"], b["y"]))
                 for a, b in itertools.pairwise(path))
    assert trial["path_length"] == pytest.approx(length)
    assert trial["fitness"] >= 0.0


def test_evaluate_all_targets_reports_the_mean_fitness(ros_domain):
    out = run("run", "tol_evolution", "evaluate", "snake", "--all-targets", "--duration", "2",
              domain=ros_domain)
    assert out.returncode == 0, out.stderr
    result = json.loads(out.stdout)
    assert [t["target_direction"] for t in result["trials"]] == [0.0, 120.0, 240.0]
    assert result["fitness"] == pytest.approx(
        sum(t["fitness"] for t in result["trials"]) / 3)


def test_evaluate_refuses_a_brain_that_does_not_fit(ros_domain, tmp_path):
    from tol_controller.body import brain_file_for, resolve_robot_file

    snake_brain = brain_file_for(resolve_robot_file("snake"))
    out = run("run", "tol_evolution", "evaluate", "spider", str(snake_brain), domain=ros_domain)
    assert out.returncode == 2
    assert "does not fit body 'spider'" in out.stderr and out.stdout == ""
    bad = tmp_path / "bad.json"
    bad.write_text('{"type": "core", "children": {"front": {"type": "wheel"}}}')
    out = run("run", "tol_evolution", "evaluate", str(bad), str(snake_brain),
              domain=ros_domain)
    assert out.returncode == 2 and "children.front.type" in out.stderr


def test_ros2_fallback_resolves_executables_through_the_ament_index(ros_domain):
    out = run("pkg", "executables", "tol_sim", domain=ros_domain)
    assert out.returncode == 0 and "tol_sim sim_node" in out.stdout
    assert "fallback" in out.stderr
    out = run("run", "tol_sim", "no_such_node", domain=ros_domain)
    assert out.returncode != 0 and "sim_node" in out.stderr
    out = run("run", "no_such_package", "x", domain=ros_domain)
    assert out.returncode != 0 and "not found" in out.stderr


def test_a_worker_pool_whose_workers_refuse_their_settings_stops_and_says_why(ros_domain):
    """Not a pool restarting its workers every second for ever while they exit at once."""
    out = run("run", "tol_sim", "worker_pool", "--workers", "2", "--ros-args", "-p",
              "physics_rate:=-5.0", domain=ros_domain)
    assert out.returncode == 2, out.stdout + out.stderr
    assert "refused its settings (-p physics_rate:=-5.0): sim_node: physics_rate: must be a " \
           "finite number > 0, got -5.0" in out.stderr
    assert "starting it again" not in out.stdout
