"""Unit tests for replays (tol_evolution.run.replay, `replay` command) and the viewers' messages
(tol_controller.markers): a recorded trial re-simulated gives the recorded path, its bag reads
with rosbags, the markers sit where the simulator's links are.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pybullet as pb
import pytest
from rosbags.highlevel import AnyReader

from tol_controller.body import load_body, resolve_robot_file
from tol_controller.geometry import layout, local_frame, unit_quaternion
from tol_controller.markers import PathTrace, robot_markers, target_marker
from tol_controller.messages import stamp
from tol_evolution.bag.reader import read_run
from tol_evolution.cli import replay as replay_cli
from tol_evolution.run.config import load_config
from tol_evolution.run.evolution import EvolutionRun
from tol_evolution.run.replay import (
    TOPICS,
    ReplayError,
    path_deviation,
    pick,
    replay,
)
from tol_evolution.run.scheduler import InProcessBackend
from tol_sim.trial import TrialRunner
from tol_sim.world import World

DURATION = 2.0
CFG = load_config("quick", {"evolution": {"population": 4, "offspring": 2, "generations": 1},
                            "learning": {"population": 4, "iterations": 1},
                            "trial": {"duration": DURATION},
                            "fitness": {"min_progress": 0.002}})


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("runs") / "learning-seed1"
    EvolutionRun(CFG, "evolution_learning", 1, out, InProcessBackend(TrialRunner()),
                 log=lambda _: None).run()
    return out


@pytest.fixture(scope="module")
def run(run_dir):
    return read_run(run_dir)


def rot_of(q) -> np.ndarray:
    return np.array(pb.getMatrixFromQuaternion([q.x, q.y, q.z, q.w])).reshape(3, 3)


# --- markers -------------------------------------------------------------------------------

@pytest.mark.parametrize("robot", ["spider", "lizard"])   # the lizard's hinges branch
def test_markers_sit_on_the_simulators_links_at_the_same_step(robot):
    body = load_body(resolve_robot_file(robot))
    links, joint_links = layout(body)
    with World(body) as world:
        rng = np.random.default_rng(3)
        for _ in range(5):
            world.set_joint_targets(rng.uniform(-0.7, 0.7, len(joint_links)))
            world.step(40)
        msg = robot_markers(world.boxes(), stamp(world.time))
        c = world._client
        expected = []
        # PyBullet's link of each geometry link: the link its joint drives.
        bullet = {li: j for li, j in zip(joint_links, world.joint_indices)}
        for li, link in enumerate(links):
            if li == 0:
                pos, orn = world.core_pose()
                fp, fr = pos, np.array(pb.getMatrixFromQuaternion(orn)).reshape(3, 3)
            else:
                # The URDF link frame (single precision in PyBullet's answer: 1e-6 below).
                st = pb.getLinkState(world.robot, bullet[li], computeForwardKinematics=1,
                                     physicsClientId=c)
                fp = np.array(st[4])
                fr = np.array(pb.getMatrixFromQuaternion(st[5])).reshape(3, 3)
            for box in link.boxes:
                p, r = local_frame(link, box.pos, box.rot)
                expected.append((box, fp + fr @ p, fr @ r))
    assert len(msg.markers) == len(expected) == sum(len(lk.boxes) for lk in links)
    moved = 0.0
    for m, (box, pos, rot) in zip(msg.markers, expected):
        assert m.header.frame_id == "odom" and m.ns == "robot" and m.type == m.CUBE
        got = np.array([m.pose.position.x, m.pose.position.y, m.pose.position.z])
        np.testing.assert_allclose(got, pos, atol=1e-6)
        np.testing.assert_allclose(rot_of(m.pose.orientation), rot, atol=1e-6)
        np.testing.assert_allclose([m.scale.x, m.scale.y, m.scale.z], 2 * box.half)
        assert (m.color.r, m.color.g, m.color.b, m.color.a) == pytest.approx(box.colour)
        moved = max(moved, float(np.abs(rot - box.rot).max()))
    assert moved > 0.1, "the robot should have moved its links"


def test_at_the_start_the_markers_are_the_layout_turned_to_the_start_heading():
    body = load_body(resolve_robot_file("gecko"))
    links, _ = layout(body)
    with World(body) as world:
        yaw = math.radians(world.settings.start_heading)
        spawn = np.array([[math.cos(yaw), -math.sin(yaw), 0], [math.sin(yaw), math.cos(yaw), 0],
                          [0, 0, 1]])
        core = world.core_pose()[0]
        boxes = world.boxes()
    flat = [b for lk in links for b in lk.boxes]
    for (box, pos, rot), ref in zip(boxes, flat):
        assert (box.module, box.kind) == (ref.module, ref.kind)
        np.testing.assert_allclose(pos, core + spawn @ ref.pos, atol=1e-9)
        np.testing.assert_allclose(rot, spawn @ ref.rot, atol=1e-9)


def test_unit_quaternion_of_any_rotation_gives_that_rotation_back():
    rng = np.random.default_rng(0)
    for _ in range(200):
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        rot = np.array(pb.getMatrixFromQuaternion(q.tolist())).reshape(3, 3)
        back = np.array(pb.getMatrixFromQuaternion(list(unit_quaternion(rot)))).reshape(3, 3)
        np.testing.assert_allclose(back, rot, atol=1e-12)


def test_the_path_trace_keeps_the_last_poses_and_the_target_is_a_disc_at_the_target():
    trace = PathTrace(limit=3)
    for k in range(5):
        trace.add(stamp(k * 0.2), k, -k, math.pi / 2)
    assert [p.pose.position.x for p in trace.msg.poses] == [2.0, 3.0, 4.0]
    assert trace.msg.header.stamp == stamp(0.8) and trace.msg.header.frame_id == "odom"
    assert trace.msg.poses[0].pose.orientation.z == pytest.approx(math.sqrt(0.5))
    with pytest.raises(ValueError, match="path limit"):
        PathTrace(limit=0)
    m = target_marker((1.5, -2.0), stamp(0.0))
    assert (m.pose.position.x, m.pose.position.y, m.type) == (1.5, -2.0, m.CYLINDER)


# --- replay --------------------------------------------------------------------------------

def test_the_best_robot_replayed_follows_its_recorded_path_and_its_bag_reads_with_rosbags(
        run, tmp_path):
    trial = pick(run, best=True, target=1)
    best = max(run.individuals, key=lambda i: (float(i.learned_fitness), -int(i.id)))
    assert trial.robot_id == int(best.id) and trial.brain_kind == "learned"
    assert trial.brain.weights.tolist() == list(best.best_weights)
    out = tmp_path / "best.mcap"
    result = replay(trial, bag=out)
    assert result.identical and result.deviation == 0.0
    assert result.compared == len(trial.path) == int(DURATION / 0.2) + 1
    np.testing.assert_array_equal(result.outcome.path, trial.path)

    seen: dict[str, list] = {}
    with AnyReader([out]) as reader:
        types = {c.topic: c.msgtype for c in reader.connections}
        for c, t, raw in reader.messages():
            seen.setdefault(c.topic, []).append((t, reader.deserialize(raw, c.msgtype)))
    assert types == TOPICS
    assert sum(len(v) for v in seen.values()) == result.messages
    # Sim-time stamps: states every 0.05 s (12 steps at 240 Hz) and at every control tick
    # (30 steps) from 0 to the end, commands every control tick, the path every 0.2 s.
    steps = int(DURATION * 240)
    n_states = len(set(range(0, steps + 1, 12)) | set(range(0, steps, 30)))
    assert len(seen["/clock"]) == len(seen["/odom"]) == len(seen["/joint_states"]) == n_states
    assert len(seen["/joint_commands"]) == int(DURATION * 8)
    assert len(seen["/path"]) == int(DURATION / 0.2) + 1
    assert len(seen["/robot_description"]) == len(seen["/target_marker"]) == 1
    assert seen["/robot_description"][0][1].data.startswith("<?xml")
    last_odom = seen["/odom"][-1][1]
    assert last_odom.header.stamp.sec + last_odom.header.stamp.nanosec * 1e-9 == pytest.approx(
        DURATION)
    assert seen["/odom"][-1][0] == int(DURATION * 1e9)          # log time = sim time
    xy = [(p.pose.position.x, p.pose.position.y) for p in seen["/path"][-1][1].poses]
    np.testing.assert_allclose(xy, trial.path[:, 1:3], atol=1e-12)
    names = list(trial.body.joint_names)
    assert all(list(m.name) == names for _, m in seen["/joint_commands"])
    markers = seen["/robot_markers"][-1][1].markers
    assert len(markers) == sum(len(lk.boxes) for lk in layout(trial.body)[0])
    target = seen["/target_marker"][0][1]
    assert (target.pose.position.x, target.pose.position.y) == pytest.approx(trial.target)


def test_an_evolution_only_robot_is_said_to_replay_its_inherited_brain(tmp_path):
    """Evolution Only learns nothing, so its video must not say "learned brain"."""
    out = tmp_path / "eo"
    cfg = load_config("quick", {"evolution": {"population": 2, "offspring": 1,
                                              "generations": 0},
                                "trial": {"duration": 1.0}})
    EvolutionRun(cfg, "evolution_only", 1, out, InProcessBackend(TrialRunner()),
                 log=lambda _: None).run()
    trial = pick(read_run(out), best=True)
    assert trial.brain_kind == "inherited"
    assert "inherited brain" in trial.label and "learned" not in trial.label


def test_the_inherited_brain_toward_another_target_replays_too(run, tmp_path):
    ind = run.individuals[0]
    trial = pick(run, robot=int(ind.id), target=2, brain="inherited")
    assert trial.brain.weights.tolist() == list(ind.inherited_weights)
    assert trial.direction == pytest.approx(math.radians(240.0))
    result = replay(trial, bag=tmp_path / "r.mcap")
    assert result.identical


def test_a_path_that_differs_from_the_recorded_one_is_reported():
    t = np.arange(6) * 0.2
    path = np.column_stack([t, t, -t, np.zeros(6)])
    assert path_deviation(path, path, 0.2) == (0.0, 6)
    moved = path.copy()
    moved[3, 2] += 1e-4
    assert path_deviation(path, moved, 0.2) == (pytest.approx(1e-4), 6)
    turned = path.copy()
    turned[2, 3] += 2 * math.pi       # the same heading
    assert path_deviation(path, turned, 0.2)[0] == pytest.approx(0.0, abs=1e-12)
    # A thinned recording (record.path_every) is compared at its own sample times.
    assert path_deviation(path, path[::2], 0.2) == (0.0, 3)
    assert path_deviation(path[:3], path, 0.2)[0] == math.inf


def test_what_the_run_does_not_hold_is_refused_by_name(run, tmp_path):
    with pytest.raises(ReplayError, match="robot 999 is not in"):
        pick(run, robot=999)
    with pytest.raises(ReplayError, match=r"targets 0\.\.2"):
        pick(run, best=True, target=3)
    with pytest.raises(ReplayError, match="brain: must be one of"):
        pick(run, best=True, brain="best")
    with pytest.raises(ReplayError, match="say which robot"):
        pick(run)
    existing = tmp_path / "there.mcap"
    existing.write_bytes(b"x")
    with pytest.raises(ReplayError, match="exists already"):
        replay(pick(run, best=True), bag=existing)
    assert existing.read_bytes() == b"x"


# --- the command ---------------------------------------------------------------------------

def test_the_command_writes_the_bag_and_says_the_path_was_checked(run_dir, tmp_path, capsys):
    out = tmp_path / "cli.mcap"
    replay_cli.main([str(run_dir), "--best", "--target", "1", "--out", str(out)])
    text = capsys.readouterr().out
    assert "the path equals the recorded one (11 samples)" in text
    assert f"bag: {out}" in text and out.stat().st_size > 0


@pytest.mark.parametrize("args, message", [
    (["--best"], "nothing to write"),
    (["--best", "--out", "x.bag"], "is an MCAP file"),
    (["--out", "x.mcap"], "one of the arguments --robot --best is required"),
    (["--robot", "999", "--out", "{tmp}/x.mcap"], "robot 999 is not in"),
    (["--best", "--target", "7", "--out", "{tmp}/x.mcap"], "targets 0..2"),
])
def test_the_command_refuses_bad_arguments_in_one_line(run_dir, tmp_path, capsys, args,
                                                       message):
    with pytest.raises(SystemExit) as exc:
        replay_cli.main([str(run_dir), *[a.format(tmp=tmp_path) for a in args]])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err


def test_a_directory_without_a_run_is_refused(tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        replay_cli.main([str(tmp_path), "--best", "--out", str(tmp_path / "x.mcap")])
    assert exc.value.code == 2
    assert "no run bag in" in capsys.readouterr().err


def test_a_replay_films_the_trial_with_the_same_path(run, tmp_path):
    import imageio.v3 as iio

    trial = pick(run, best=True, target=0)
    gif = tmp_path / "best.gif"
    result = replay(trial, bag=tmp_path / "best.mcap", video=gif, fps=5.0, size=(160, 120))
    assert result.identical
    frames = iio.imread(gif, index=None)
    assert frames.shape[:3] == (int(DURATION * 5) + 1, 120, 160)
    assert not all((f == frames[0]).all() for f in frames[1:])
