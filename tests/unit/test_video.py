"""Unit tests for trial videos (tol_sim.video): frame schedule, projection, overlays, GIF and
MP4 files. Short trials at a small size keep them fast; a fake world (a flat grey picture, a
core moved by hand) tests the drawing without physics."""

import math

import imageio.v2 as iio2
import imageio.v3 as iio
import numpy as np
import pybullet as pb
import pytest

from tol_controller.body import brain_file_for, load_body, resolve_robot_file
from tol_controller.brain import load_brain
from tol_sim.trial import TrialRunner
from tol_sim.video import (
    PATH_COLOUR,
    TARGET_COLOUR,
    VideoRecorder,
    project,
    render_trial,
)
from tol_sim.world import World

SPIDER_FILE = resolve_robot_file("spider")
SPIDER = load_body(SPIDER_FILE)
BRAIN = load_brain(brain_file_for(SPIDER_FILE))
TARGET = (1.5 * math.cos(math.radians(120)), 1.5 * math.sin(math.radians(120)))
SIZE = (160, 120)
FPS, DURATION = 5.0, 1.0
FRAMES = int(DURATION * FPS) + 1


@pytest.fixture(scope="module")
def filmed():
    """A 1 s spider trial filmed at 5 fps, 160 x 120, and the same trial unfilmed."""
    runner = TrialRunner(visuals=True)
    try:
        rec = VideoRecorder(TARGET, FPS, SIZE, title="spider, target 120°")
        out = runner.run(SPIDER, BRAIN, TARGET, DURATION, observer=rec, observe_period=1 / FPS)
        bare = runner.run(SPIDER, BRAIN, TARGET, DURATION)
    finally:
        runner.close()
    return rec, out, bare


class FakeWorld:
    """What a VideoRecorder reads of a World: the time, the core's pose and a camera image
    (flat grey, no robot pixels unless ``robot_everywhere``)."""

    def __init__(self, robot_everywhere: bool = False) -> None:
        self.time, self.x, self.y = 0.0, 0.0, 0.0
        self.robot_everywhere = robot_everywhere

    def pose2d(self):
        return self.x, self.y, 0.0

    def core_pose(self):
        return np.array([self.x, self.y, 0.02]), np.array([0.0, 0.0, 0.0, 1.0])

    def camera_image(self, width, height, view, proj):
        rgb = np.full((height, width, 3), 200, dtype=np.uint8)
        return rgb, np.full((height, width), self.robot_everywhere)


def fake_recording(size=SIZE, target=(0.5, 0.0), end=1.0, robot_everywhere=False):
    """A recorder fed by a fake world whose core moves along +x at 0.3 m/s, called every
    0.05 s (as a runner's control ticks and observation points would)."""
    rec = VideoRecorder(target, FPS, size, distance=1.0, follow=0.0)
    world = FakeWorld(robot_everywhere)
    for k in range(int(round(end / 0.05)) + 1):
        world.time = k * 0.05
        world.x = 0.3 * world.time
        rec(world, None)
    return rec, world


def colour_pixels(image, colour):
    return int(np.all(image == np.array(colour, dtype=np.uint8), axis=-1).sum())


# -- projection ---------------------------------------------------------------------------

def camera(look=(0.2, -0.1, 0.02), width=160, height=120):
    """A view and a projection as VideoRecorder makes them (PyBullet: float32 values)."""
    view = pb.computeViewMatrixFromYawPitchRoll(list(look), 1.0, 30.0, -45.0, 0, 2)
    proj = pb.computeProjectionMatrixFOV(50, width / height, 0.01, 20)
    # The camera's axes in world coordinates: the rows of the view matrix's rotation.
    rotation = np.asarray(view).reshape(4, 4).T[:3, :3]
    return np.array(look), view, proj, rotation


def test_project_puts_the_camera_target_at_the_centre_and_right_on_the_right():
    look, view, proj, rotation = camera()
    right, up, back = rotation
    px = project(np.array([look, look + 0.1 * right, look + 0.1 * up, look - 5 * back]),
                 view, proj, 160, 120)
    assert px[0] == pytest.approx([80, 60], abs=1e-3)
    assert px[1][0] > 80 and px[1][1] == pytest.approx(60, abs=1e-3)
    assert px[2][1] < 60 and px[2][0] == pytest.approx(80, abs=1e-3)
    behind = project(np.array([look + 5 * back]), view, proj, 160, 120)
    assert np.isnan(behind).all()
    assert project(np.zeros((0, 3)), view, proj, 160, 120).shape == (0, 2)


def test_project_matches_the_rendered_image():
    world = World(SPIDER, visuals=True)
    try:
        core, _ = world.core_pose()
        _, view, proj, rotation = camera(tuple(core))
        rgb, mask = world.camera_image(160, 120, view, proj)
        assert rgb.shape == (120, 160, 3) and mask.shape == (120, 160)
        x, y = project(core[None, :] + 0.4 * rotation[0], view, proj, 160, 120)[0]
        assert 0 < x < 160 and not mask[int(y), int(x)]   # beside the robot
        x, y = project(core[None, :], view, proj, 160, 120)[0]
        assert mask[int(y), int(x)]                        # the core is the robot
    finally:
        world.close()


# -- recording ----------------------------------------------------------------------------

def test_a_frame_every_period_from_zero_to_the_end(filmed):
    rec, out, _ = filmed
    assert out.ok
    assert len(rec) == FRAMES
    assert [f.time for f in rec.frames] == pytest.approx(np.arange(FRAMES) / FPS)
    # Every call records the core (control ticks and observation points): more than frames.
    assert len(rec.path) > FRAMES
    assert rec.path[-1][1:] == pytest.approx(tuple(out.path[-1, 1:3]))


def test_the_recorder_does_not_change_the_trial(filmed):
    _, out, bare = filmed
    np.testing.assert_array_equal(out.path, bare.path)


def test_frames_are_compressed_renders():
    rec, _ = fake_recording()
    assert rec.render(0).shape == (120, 160, 3)
    assert rec.nbytes < len(rec) * 160 * 120 * 3 / 20


def test_finish_adds_the_last_state_once_and_one_recorder_films_one_trial():
    rec, world = fake_recording(end=1.0)
    assert len(rec) == FRAMES
    rec.finish(world)   # already filmed at t = 1.0
    assert len(rec) == FRAMES
    world.time = 1.03
    rec.finish(world)
    assert len(rec) == FRAMES + 1 and rec.frames[-1].time == pytest.approx(1.03)
    world.time = 0.0
    with pytest.raises(RuntimeError, match="one trial"):
        rec(world, None)


# -- drawing ------------------------------------------------------------------------------

def test_the_path_is_drawn_in_its_colour_and_hidden_by_the_robot():
    rec, _ = fake_recording()
    assert colour_pixels(rec.render(len(rec) - 1), PATH_COLOUR) == 0
    assert colour_pixels(rec.compose(0), PATH_COLOUR) == 0      # one point: no line yet
    assert colour_pixels(rec.compose(len(rec) - 1), PATH_COLOUR) > 50
    hidden, _ = fake_recording(robot_everywhere=True)
    assert colour_pixels(hidden.compose(len(hidden) - 1), PATH_COLOUR) == 0


def test_the_target_is_drawn_on_screen_or_pointed_at_off_screen():
    near, _ = fake_recording(target=(0.5, 0.0))
    far, _ = fake_recording(target=(0.0, -20.0))
    for rec in (near, far):
        assert colour_pixels(rec.compose(0), TARGET_COLOUR) > 10
    assert not np.array_equal(near.compose(0), far.compose(0))


def test_time_and_caption_change_the_frames():
    rec, _ = fake_recording()
    frames = [rec.compose(i) for i in range(len(rec))]
    assert not np.array_equal(frames[0], frames[1])
    rec.caption = "fitness 0.31"
    assert not np.array_equal(rec.compose(0), frames[0])


# -- files --------------------------------------------------------------------------------

def test_gif_has_every_frame_at_the_frame_rate(filmed, tmp_path):
    rec, _, _ = filmed
    path = rec.save(tmp_path / "trial.gif", caption="fitness 0.31")
    assert iio.improps(path).shape == (FRAMES, 120, 160, 3)
    frames = iio.imread(path, index=None)
    assert frames.shape == (FRAMES, 120, 160, 3)
    assert any(not np.array_equal(frames[0], f) for f in frames[1:])
    meta = iio.immeta(path)
    assert meta["loop"] == 0 and meta["duration"] == pytest.approx(1000 / FPS)


def test_mp4_has_every_frame(filmed, tmp_path):
    rec, _, _ = filmed
    path = rec.save(tmp_path / "trial.mp4")
    frames = iio.imread(path, index=None, plugin="FFMPEG")
    assert frames.shape == (FRAMES, 120, 160, 3)
    assert np.abs(frames[0].astype(int) - frames[-1].astype(int)).max() > 30
    assert iio2.get_reader(path).get_meta_data()["fps"] == pytest.approx(FPS)


def test_mp4_pads_an_odd_size_to_even(tmp_path):
    rec, _ = fake_recording(size=(161, 121), end=0.4)
    path = rec.save(tmp_path / "odd.mp4")
    assert iio.imread(path, index=None, plugin="FFMPEG").shape == (3, 122, 162, 3)


def test_a_bad_suffix_is_refused(tmp_path):
    rec, _ = fake_recording(end=0.2)
    with pytest.raises(ValueError, match=r"\.gif or \.mp4"):
        rec.save(tmp_path / "trial.avi")
    with pytest.raises(ValueError, match="no suffix"):
        rec.save(tmp_path / "trial")
    with pytest.raises(ValueError, match="no frames"):
        VideoRecorder(TARGET).save(tmp_path / "empty.gif")
    with pytest.raises(ValueError, match=r"\.gif or \.mp4"):   # before running the trial
        render_trial(SPIDER, BRAIN, TARGET, 1.0, tmp_path / "trial.webm")
    assert not list(tmp_path.iterdir())


def test_render_trial_writes_the_video_and_returns_the_outcome(tmp_path):
    path = tmp_path / "spider.gif"
    out = render_trial(SPIDER, BRAIN, TARGET, 0.4, path, fps=5, size=SIZE, title="spider",
                       caption=lambda o: f"path {o.path_length:.2f} m")
    assert out.ok and out.sim_time == pytest.approx(0.4)
    assert iio.improps(path).shape == (3, 120, 160, 3)
