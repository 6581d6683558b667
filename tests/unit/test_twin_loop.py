"""The twin without ROS: a ServoDriver writing a PCA9685 on the fake bus, the twin's loop
replaying the log into its PyBullet robot, its camera frames read by the real ArUco tracker."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tol_controller.body import load_body, resolve_robot_file
from tol_controller.limits import SERVO_MAX_VELOCITY
from tol_hardware.backends import FakeI2CBus, Pca9685Backend
from tol_hardware.calibration import default_calibration
from tol_hardware.servo import ServoDriver
from tol_hardware.twin.camera import DeskRenderer, OverheadCamera, PlacedMarker
from tol_hardware.twin.desk import Desk
from tol_hardware.twin.loop import TwinLoop
from tol_hardware.twin.registers import RegisterLog
from tol_tracking.aruco import MarkerTracker, camera_from_dict

ANGLES = [0.3, -0.2, 0.1, -0.4, 0.5, 0.25]


@pytest.fixture
def twin(tmp_path):
    body = load_body(resolve_robot_file("lizard"))
    cal = default_calibration(body)
    path = tmp_path / "bus.jsonl"
    bus = FakeI2CBus((cal.address,), path)
    driver = ServoDriver(cal, Pca9685Backend(bus, sleep=lambda s: None), 10.0, 10.0, None)
    desk = Desk(body)
    camera = OverheadCamera(pixels=640, view=2.8)
    position, rotation = desk.reference_pose()
    renderer = DeskRenderer(camera, PlacedMarker(0, 0.15, position, rotation), 1, 0.065)
    loop = TwinLoop(desk, RegisterLog(path), cal, renderer, rate=30.0, latency=0.05)
    yield driver, cal, loop, camera
    desk.close()


def run(driver, cal, loop, angles, seconds, start=0.0, update=True):
    for k in range(int(round(seconds / 0.02))):
        t = start + (k + 1) * 0.02
        if update:
            driver.command(cal.names, angles, t)
            driver.update(t)
        loop.advance(t)
    return start + seconds


def test_the_joints_follow_the_pulses_and_go_limp_when_relaxed(twin):
    driver, cal, loop, _ = twin
    assert set(loop.targets.values()) == {None}
    t = run(driver, cal, loop, ANGLES, 1.5)
    q = loop.desk.world.joint_states()[0]
    decoded = [loop.targets[n] for n in cal.names]
    assert decoded == pytest.approx(ANGLES, abs=0.004)            # half a PCA9685 count
    assert q == pytest.approx(decoded, abs=0.01)
    assert all(loop.desk.world.powered)
    driver.stop()
    run(driver, cal, loop, ANGLES, 0.1, t, update=False)
    assert not any(loop.desk.world.powered)
    assert set(loop.targets.values()) == {None}


def test_the_hobby_servo_is_speed_capped(tmp_path):
    """A driver without its servo model or rate limit (max_velocity 100 rad/s) sends a step of
    0.5 rad; the desk's servo turns at most at its own speed, 5.236 rad/s."""
    body = load_body(resolve_robot_file("lizard"))
    cal = default_calibration(body)
    for name in cal.names:
        cal = cal.with_joint(name, max_velocity=100.0)
    path = tmp_path / "bus.jsonl"
    driver = ServoDriver(cal, Pca9685Backend(FakeI2CBus((cal.address,), path),
                                             sleep=lambda s: None), 10.0, 10.0, None)
    desk = Desk(body)
    camera = OverheadCamera(pixels=128, view=2.8)
    renderer = DeskRenderer(camera, PlacedMarker(0, 0.15, *desk.reference_pose()), 1, 0.065)
    loop = TwinLoop(desk, RegisterLog(path), cal, renderer, rate=1.0)
    t = run(driver, cal, loop, [0.0] * 6, 1.0)
    driver.command(cal.names, [0.5] * 6, t)
    rate = desk.world.settings.physics_rate     # the desk's physics steps per second
    window = int(round(0.025 * rate))            # 25 ms of steps
    speeds, q = [], []
    for k in range(1, int(0.5 * rate) + 1):      # 0.5 s, every physics step
        if k % max(1, int(round(rate / 48))) == 0:
            driver.update(t + k / rate)          # the driver at about 48 Hz
        loop.advance(t + k / rate)
        q.append(desk.world.joint_states()[0])
        speeds.append(np.max(np.abs(desk.world.joint_states()[1])))
    desk.close()
    q = np.array(q)
    assert q[-1] == pytest.approx([0.5] * 6, abs=0.02)
    # over every 25 ms the joints turn at most at about the servo's speed: PyBullet's
    # motor, tracking the model, overshoots it while it takes up the move (the simulator's
    # too: by 8 % at 240 Hz, 17 % at 120 Hz); a servo without the cap would be there in one
    # step (120 rad/s)
    speed = np.max(np.abs(q[window:] - q[:-window])) / (window / rate)
    assert speed <= SERVO_MAX_VELOCITY * 1.2
    assert max(speeds) >= SERVO_MAX_VELOCITY * 0.8            # it did move at full speed
    reached = next(k for k, row in enumerate(q) if np.min(row) >= 0.4) / rate
    assert reached >= 0.38 / SERVO_MAX_VELOCITY


def test_frames_come_a_latency_after_exposure_and_the_tracker_finds_the_core(twin):
    driver, cal, loop, camera = twin
    run(driver, cal, loop, ANGLES, 1.0)
    assert loop.frames == 30
    frames = loop.due(1.0)
    assert [round(f.exposure * 30) for f in frames] == list(range(29))   # 0.05 s not yet
    assert all(f.image.shape == (640, 640) and f.image.dtype == np.uint8 for f in frames)
    tracker = MarkerTracker(camera_from_dict(camera.camera_info()))
    for f in frames[::7]:
        pose = tracker.locate(f.image)
        assert pose is not None, tracker.problem
        x, y, _, heading, _ = f.truth
        assert math.hypot(pose.x - x, pose.y - y) < 0.01
        assert abs(math.remainder(pose.heading - heading, 2 * math.pi)) < math.radians(2)
    # the floor marker's frame: the robot spawns 0.8 m along its x, facing its y
    assert frames[0].truth[0] == pytest.approx(0.8, abs=0.01)
    assert frames[0].truth[3] == pytest.approx(math.pi / 2, abs=0.02)


@pytest.mark.parametrize(("args", "message"), [
    (["--robot", "/nonexistent"], "--robot: '/nonexistent' is not a folder"),
    (["--pixels", "10"], "camera pixels: must be a whole number 64..4096, got 10"),
    (["--rate", "0"], "rate: must be 0 < rate <= 240"),
    (["--latency", "-1"], "latency: must be 0..5 s"),
    (["--view", "inf"], "camera view: must be a number > 0 m"),
    (["--reference", "1", "nan", "0"], "reference: x, y, yaw must be finite"),
    (["--core-size", "0"], "--core-size: must be a number > 0"),
    (["--dictionary", "DICT_9X9"], "--dictionary: not one of"),
    (["--camera-info", "/nonexistent/cam.yaml"], "--camera-info: cannot write"),
])
def test_the_twin_refuses_bad_options_in_one_line(tmp_path, capsys, args, message):
    from tol_hardware.twin import node

    folder = tmp_path / "lizard"
    folder.mkdir()
    src = resolve_robot_file("lizard")
    (folder / "lizard.json").write_text(src.read_text())
    (folder / "lizard.brain.json").write_text(src.with_name("lizard.brain.json").read_text())
    (folder / "lizard.calibration.yaml").write_text("joints: {joint_left: {channel: 0}, "
                                                    "joint_right: {channel: 1}, "
                                                    "joint_back_left: {channel: 2}, "
                                                    "joint_back_right: {channel: 3}, "
                                                    "joint_left_front: {channel: 4}, "
                                                    "joint_right_front: {channel: 5}}\n")
    given = ["--robot", str(folder), "--bus", str(tmp_path / "bus.jsonl"), *args]
    if "--robot" in args:
        given = [*args, "--bus", str(tmp_path / "bus.jsonl")]
    with pytest.raises(SystemExit) as exit_info:
        node.main(given)
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("twin: ") and message in err, err


def test_a_turned_floor_marker_is_the_world_frame_the_tracker_reports():
    """The floor marker at desk (0.3, -0.2) turned 30 deg: the core's pose in its frame, as
    Desk.world_pose gives it, is what the tracker finds in the twin's frame."""
    body = load_body(resolve_robot_file("lizard"))
    desk = Desk(body, (0.3, -0.2, math.radians(30)))
    desk.world.step(120)
    camera = OverheadCamera(pixels=640, view=2.2)
    renderer = DeskRenderer(camera, PlacedMarker(0, 0.15, *desk.reference_pose()), 1, 0.065)
    boxes, position, rotation, core_box = desk.scene()
    image = renderer.render(boxes, position, rotation, desk.core_top, core_box)
    x, y, _, heading, q = desk.world_pose()
    # by hand: the core at the desk origin, facing desk +y (90 deg)
    c, s = math.cos(math.radians(30)), math.sin(math.radians(30))
    assert (x, y) == pytest.approx((c * -0.3 + s * 0.2, -s * -0.3 + c * 0.2), abs=0.01)
    assert heading == pytest.approx(math.radians(60), abs=0.02)
    assert np.linalg.norm(q) == pytest.approx(1.0)
    pose = MarkerTracker(camera_from_dict(camera.camera_info())).locate(image)
    desk.close()
    assert pose is not None
    assert math.hypot(pose.x - x, pose.y - y) < 0.01
    assert abs(math.remainder(pose.heading - heading, 2 * math.pi)) < math.radians(2)
    # the same orientation (q or -q), to the tracker's few degrees of tilt from a small marker
    sign = 1.0 if np.dot(pose.quaternion, q) >= 0 else -1.0
    assert pose.quaternion == pytest.approx(tuple(sign * v for v in q), abs=0.06)


def markers_missed(pixels: int | None = None) -> list[tuple[tuple[float, float], float]]:
    """The lizard at rest at two places and every 2.5 deg of heading, seen by the twin's
    camera (its default size unless ``pixels``): the poses where the tracker finds no core."""
    import pybullet as pb
    desk = Desk(load_body(resolve_robot_file("lizard")))
    camera = OverheadCamera() if pixels is None else OverheadCamera(pixels=pixels)
    position, rotation = desk.reference_pose()
    renderer = DeskRenderer(camera, PlacedMarker(0, 0.15, position, rotation), 1, 0.065)
    tracker = MarkerTracker(camera_from_dict(camera.camera_info()))
    world, z = desk.world, float(desk.world.core_pose()[0][2])
    missed = []
    try:
        for xy in ((0.013, 0.031), (0.5, 0.4)):
            for heading in np.arange(0.0, 360.0, 2.5):
                turn = pb.getQuaternionFromEuler([0, 0, math.radians(heading)])
                pb.resetBasePositionAndOrientation(world.robot, [*xy, z], turn,
                                                   physicsClientId=world._client)
                boxes, core, core_rotation, core_box = desk.scene()
                image = renderer.render(boxes, core, core_rotation, desk.core_top, core_box)
                if tracker.locate(image) is None:
                    missed.append((xy, float(heading)))
    finally:
        desk.close()
    return missed


def test_the_twins_camera_sees_the_core_marker_at_every_heading():
    # A robot that stops where its marker is not seen gets no pose, so its controller holds
    # neutral and it never moves into view again. The twin lost the lizard this way at its
    # old 1024 px, whose 2.5 px marker cells were missed at 5 of these 288 poses.
    assert markers_missed() == []


def test_the_tracker_reads_markers_of_2_5_px_a_cell_at_every_heading():
    # The same at 1024 px: the tracker reads the bits at 8 px a cell of the warped marker
    # (OpenCV's 4 missed 5 of the 288), for cameras that see the robot's marker small.
    assert markers_missed(1024) == []
