"""The whole physical pipeline on the digital twin: ``trial --twin`` starts the twin (PyBullet
desk and overhead camera), servo_driver_node on the fake PCA9685 bus, aruco_pose_node on the
twin's frames and controller_node, each its own process over DDS; the lizard's shipped brain
walks toward its target only if every link works -- register writes decoded into the twin's
joints, frames into poses, poses into commands."""

from __future__ import annotations

import json
import math
import subprocess

import numpy as np
import pytest
from mcap.reader import make_reader
from rosproc import ROS2, ros_env

from tol_controller.body import load_body, resolve_robot_file
from tol_hardware.calibration import calibration_text, default_calibration, load_calibration
from tol_hardware.twin.registers import RegisterLog, joint_targets

pytestmark = pytest.mark.ros


@pytest.mark.slow
def test_the_lizard_walks_toward_its_target_on_the_twin(ros_domain, tmp_path):
    src = resolve_robot_file("lizard")
    folder = tmp_path / "lizard"
    folder.mkdir()
    (folder / "lizard.json").write_text(src.read_text())
    (folder / "lizard.brain.json").write_text(src.with_name("lizard.brain.json").read_text())
    body = load_body(folder / "lizard.json")
    (folder / "lizard.calibration.yaml").write_text(calibration_text(default_calibration(body)))
    out = tmp_path / "trial"
    # a camera over the way toward 0 deg (and the floor marker): the default's 2.75 mm a
    # pixel (the core marker's cells 3.9 px) over less floor, cheaper to render and track
    camera = ["--pixels", "960", "--view", "2.6", "--camera-centre", "0.25", "0"]
    proc = subprocess.run(
        [str(ROS2), "run", "tol_hardware", "trial", "--robot", str(folder), "--twin",
         "--direction", "0", "--duration", "30", "--out", str(out),
         *(f"--twin-arg={a}" for a in camera)],
        env=ros_env(ros_domain), capture_output=True, text=True, timeout=170)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    assert "servos relaxed" in proc.stdout
    result = json.loads((out / "result.json").read_text())
    assert result["complete"] and result["duration"] == pytest.approx(30.0, abs=0.01)
    # The bound: 0.3 m toward the target in 30 s. Standing still, flailing or steering
    # wrong gives about 0 (the simulated trial of the same brain: about 1 m).
    assert result["desk"]["beta"] >= 0.3, result["desk"]
    assert result["twin_truth"]["beta"] >= 0.3
    assert result["simulation"]["beta"] >= 0.3
    # What the tracker saw is where the twin's robot was.
    desk, truth = np.array(result["desk"]["path"]), np.array(result["twin_truth"]["path"])
    n = min(len(desk), len(truth))
    assert np.median(np.hypot(*(desk[:n, 1:3] - truth[:n, 1:3]).T)) < 0.02
    assert math.isfinite(result["latency_ms"]["camera_to_command"]["median"])
    assert result["pose_frames"] == ["world"]       # the floor marker's, not odom
    assert (out / "sim_vs_real.png").stat().st_size > 10_000

    # The servos were driven through the PCA9685's registers and relaxed at the end.
    log = RegisterLog(out / "twin" / "bus.jsonl")
    log.poll()
    assert log.writes > 1000 and log.bad_lines == 0
    cal = load_calibration(folder / "lizard.calibration.yaml", body)
    assert set(joint_targets(log.registers, cal).values()) == {None}

    with open(out / "trial.mcap", "rb") as f:
        summary = make_reader(f).get_summary()
    counts = {summary.channels[c].topic: n
              for c, n in summary.statistics.channel_message_counts.items()}
    assert counts["/joint_commands"] >= 8 * 25          # 8 Hz for 30 s
    assert counts["/joint_states"] >= 50 * 25           # the driver's 50 Hz
    assert counts["/pose"] >= 5 * 30                    # the tracker: at least 5 Hz
    assert counts["/twin/pose"] >= 25 * 30
