"""Videos of trials: offscreen frames (PyBullet's TinyRenderer) with the path, the target and
the time drawn on, written as a GIF or an MP4.

A ``VideoRecorder`` is a TrialRunner observer::

    rec = VideoRecorder(target, fps=10, title="robot 17, target 120°")
    out = TrialRunner(visuals=True).run(body, brain, target, 50, observer=rec,
                                        observe_period=1 / rec.fps)
    rec.save("trial.mp4", caption="fitness 0.31")

or, all in one, ``render_trial(body, brain, target, 50, "trial.mp4")``. The recorder only
reads the world (its pose and a camera image), so the trial's path is the same with or without
it.

The camera follows the core from a fixed yaw and pitch, at a distance from the robot's size;
it looks at the core's position smoothed exponentially over ``follow`` seconds of simulated
time (the gait's wobble does not shake the picture; the same trial gives the same video).
A target off the picture is shown by an arrow at the image edge with its distance.

Memory: a frame is kept as its raw render compressed with zlib (level 1, lossless), the
robot's pixel mask (1 bit a pixel, compressed) and the camera matrices; the overlays are drawn
when the video is written, so a caption set after the trial is on every frame. TinyRenderer's
flat-shaded frames compress some 70 times: a 480 x 360 frame takes about 7 kB instead of
518 kB (spider and gecko, measured), so a 50 s trial at 10 fps (501 frames) holds 3.6 MB
rather than 260 MB (``nbytes`` tells); compressing costs ~2 ms of the ~55 ms a frame takes to
render. Writing: an MP4 streams frame by frame into ffmpeg (constant memory: +6 MB); a GIF
goes through imageio's pillow plugin, which, as pillow's GIF writer, holds every frame until
the file is written, as 256-colour palette images: about 2 bytes a pixel a frame while
``save`` runs (+180 MB measured for 501 frames at 480 x 360), so prefer MP4, or a smaller
size, for long trials.
"""

from __future__ import annotations

import math
import zlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pybullet as pb
from PIL import Image, ImageDraw, ImageFont

from tol_controller.body import Body
from tol_controller.brain import Brain
from tol_controller.checks import require_int, require_number
from tol_controller.controller import ControllerSettings
from tol_sim.outcome import TrialOutcome
from tol_sim.trial import TrialRunner
from tol_sim.world import PhysicsSettings, World

SUFFIXES = (".gif", ".mp4")
# Overlay colours (RGB). The path and the target are drawn without antialiasing, so their
# pixels have exactly these colours (before a GIF's palette or an MP4's compression).
PATH_COLOUR = (230, 0, 160)
TARGET_COLOUR = (0, 150, 60)
TEXT_COLOUR = (255, 255, 255)
TEXT_OUTLINE = (20, 20, 20)
# Camera: fixed yaw and pitch (deg, PyBullet's computeViewMatrixFromYawPitchRoll), vertical
# field of view (deg) and clipping planes (m).
YAW, PITCH, FOV, NEAR, FAR = 30.0, -45.0, 50.0, 0.01, 20.0
PATH_HEIGHT = 0.001          # m: the path and the target are drawn just above the ground
TARGET_RADIUS = 0.06         # m: radius of the target's ring on the ground
_MIN_W = 0.05                # m: ground points nearer the camera plane than this are clipped


def camera_distance(body: Body) -> float:
    """Camera distance (m) for a robot: 2.5 times robot_figures' framing distance, so the
    robot takes about a third of the picture's height and its path around it shows (the
    picture spans some 0.9 m of ground for the spider)."""
    origin = np.array(body.modules[0].cell)
    reach = max([0] + [int(np.abs(np.array(m.cell)[:2] - origin[:2]).max())
                       for m in body.modules])
    return 2.5 * max(0.3, 0.12 + 0.11 * reach)


def _matrix(m: Sequence[float]) -> np.ndarray:
    """A PyBullet column-major 4 x 4 list as a row-major array (clip = P @ V @ point)."""
    return np.asarray(m, dtype=float).reshape(4, 4).T


def clip_coordinates(points: np.ndarray, view: Sequence[float],
                     proj: Sequence[float]) -> np.ndarray:
    """Homogeneous clip coordinates (n, 4) of world points (n, 3); w is the depth in front of
    the camera (m)."""
    p = np.asarray(points, dtype=float).reshape(-1, 3)
    h = np.hstack([p, np.ones((len(p), 1))])
    return h @ (_matrix(proj) @ _matrix(view)).T


def _pixels(clip: np.ndarray, width: int, height: int) -> np.ndarray:
    w = clip[:, 3:4]
    ndc = clip[:, :2] / w
    return np.column_stack([(ndc[:, 0] + 1) / 2 * width, (1 - ndc[:, 1]) / 2 * height])


def project(points: np.ndarray, view: Sequence[float], proj: Sequence[float], width: int,
            height: int) -> np.ndarray:
    """Pixel coordinates (n, 2: x to the right, y down, (0, 0) the top-left corner of the
    image) of world points (n, 3) through PyBullet's column-major view and projection
    matrices, as getCameraImage draws them; NaN for a point behind the camera."""
    clip = clip_coordinates(points, view, proj)
    with np.errstate(divide="ignore", invalid="ignore"):
        px = _pixels(clip, width, height)
    px[clip[:, 3] <= 0] = np.nan
    return px


def _clipped_polyline(points: np.ndarray, view: Sequence[float], proj: Sequence[float],
                      width: int, height: int) -> list[list[tuple[float, float]]]:
    """The pieces of a world polyline in front of the camera, in pixels: each segment is cut
    where it crosses the plane ``_MIN_W`` in front of the camera."""
    clip = clip_coordinates(points, view, proj)
    pieces: list[list[np.ndarray]] = []
    current: list[np.ndarray] = []
    for i, a in enumerate(clip):
        inside = a[3] >= _MIN_W
        if i and inside != (clip[i - 1][3] >= _MIN_W):
            prev = clip[i - 1]
            cut = prev + (a - prev) * (_MIN_W - prev[3]) / (a[3] - prev[3])
            if inside:      # entering: a new piece starts at the cut
                current = [cut]
            else:           # leaving: the piece ends at the cut
                pieces.append(current + [cut])
                current = []
        if inside:
            current.append(a)
    if current:
        pieces.append(current)
    out = []
    for piece in pieces:
        px = _pixels(np.array(piece), width, height)
        out.append([(float(x), float(y)) for x, y in px])
    return out


def _font(size: int) -> ImageFont.ImageFont | ImageFont.FreeTypeFont:
    try:
        return ImageFont.load_default(size=size)
    except (TypeError, ImportError, OSError):   # pillow without FreeType: the bitmap font
        return ImageFont.load_default()


def check_suffix(path: str | Path) -> Path:
    """``path`` as a Path if it ends in a video suffix this module writes, else ValueError."""
    p = Path(path)
    if p.suffix.lower() not in SUFFIXES:
        raise ValueError(f"{str(path)!r}: a video must end in {' or '.join(SUFFIXES)}, got "
                         f"{p.suffix or 'no suffix'!r}")
    return p


@dataclass(frozen=True)
class _Frame:
    time: float
    rgb: bytes                  # zlib of the (height, width, 3) uint8 render
    mask: bytes                 # zlib of the robot's pixel mask, packed bits
    view: tuple[float, ...]
    proj: tuple[float, ...]
    look: tuple[float, float, float]   # where the camera looks (smoothed core position)
    core: tuple[float, float]          # the core's (x, y)
    path_points: int                   # points of the path recorded up to this frame


class VideoRecorder:
    """A TrialRunner observer that films the trial: a frame whenever the simulated time
    reaches the next frame time (every 1 / fps s from t = 0), so ``run(..., observer=rec,
    observe_period=1 / fps)`` gives ``duration * fps + 1`` frames; ``finish(world)`` adds the
    last state when it is off that grid (an unstable trial). Every call also records the
    core's (x, y), the path drawn so far. One recorder films one trial.

    ``distance`` (m) defaults to ``camera_distance(body)``; ``follow`` (s) is the time
    constant of the camera's smoothing of the core position (0: no smoothing)."""

    def __init__(self, target: tuple[float, float], fps: float = 10.0,
                 size: tuple[int, int] = (480, 360), title: str = "", caption: str = "",
                 distance: float | None = None, yaw: float = YAW, pitch: float = PITCH,
                 follow: float = 0.5) -> None:
        self.target = (require_number("target x", target[0]),
                       require_number("target y", target[1]))
        self.fps = require_number("fps", fps, 0, strict=True)
        if len(size) != 2:
            raise ValueError(f"size: must be (width, height), got {size!r}")
        self.width = require_int("size width", size[0], 16)
        self.height = require_int("size height", size[1], 16)
        self.title = title
        self.caption = caption
        self.distance = None if distance is None else require_number(
            "distance", distance, 0, strict=True)
        self.yaw = require_number("yaw", yaw)
        self.pitch = require_number("pitch", pitch)
        self.follow = require_number("follow", follow, 0)
        self.path: list[tuple[float, float, float]] = []    # (t, x, y) at every call
        self.frames: list[_Frame] = []
        self._next = 0.0
        self._proj = tuple(pb.computeProjectionMatrixFOV(FOV, self.width / self.height,
                                                         NEAR, FAR))
        scale = self.height / 360
        self._font = _font(max(9, round(16 * scale)))
        self._line = max(2, round(3 * scale))

    # -- recording ----------------------------------------------------------------------
    def __call__(self, world: World, command: np.ndarray | None = None) -> None:
        t = world.time
        if self.path and t < self.path[-1][0] - 1e-9:
            raise RuntimeError(f"a VideoRecorder films one trial: the time went back from "
                               f"{self.path[-1][0]:.3f} s to {t:.3f} s")
        x, y, _ = world.pose2d()
        if not self.path or t > self.path[-1][0] + 1e-9:
            self.path.append((t, float(x), float(y)))
        if t >= self._next - 1e-6:
            self._capture(world, t)
            self._next = (math.floor(t * self.fps + 1e-6) + 1) / self.fps

    def finish(self, world: World) -> None:
        """Film the world's current state if it is later than the last frame (the end of a
        trial that did not stop on the frame grid)."""
        if not self.frames or world.time > self.frames[-1].time + 1e-9:
            x, y, _ = world.pose2d()
            if not self.path or world.time > self.path[-1][0] + 1e-9:
                self.path.append((world.time, float(x), float(y)))
            self._capture(world, world.time)

    def _capture(self, world: World, t: float) -> None:
        core, _ = world.core_pose()
        if self.distance is None:
            self.distance = camera_distance(world.body)
        if not self.frames or self.follow == 0:
            look = np.asarray(core, dtype=float)
        else:
            last = self.frames[-1]
            alpha = 1.0 - math.exp(-(t - last.time) / self.follow)
            look = np.asarray(last.look) + alpha * (np.asarray(core) - np.asarray(last.look))
        view = tuple(pb.computeViewMatrixFromYawPitchRoll(look.tolist(), self.distance,
                                                          self.yaw, self.pitch, 0, 2))
        rgb, mask = world.camera_image(self.width, self.height, list(view), list(self._proj))
        self.frames.append(_Frame(
            t, zlib.compress(np.ascontiguousarray(rgb, dtype=np.uint8).tobytes(), 1),
            zlib.compress(np.packbits(mask).tobytes(), 1), view, self._proj,
            tuple(float(v) for v in look), (float(core[0]), float(core[1])), len(self.path)))

    def __len__(self) -> int:
        return len(self.frames)

    @property
    def nbytes(self) -> int:
        """Bytes the stored frames take (compressed renders and masks)."""
        return sum(len(f.rgb) + len(f.mask) for f in self.frames)

    # -- drawing ------------------------------------------------------------------------
    def render(self, index: int) -> np.ndarray:
        """The raw render of frame ``index``, (height, width, 3) uint8, without overlays."""
        f = self.frames[index]
        return np.frombuffer(zlib.decompress(f.rgb), dtype=np.uint8).reshape(
            self.height, self.width, 3)

    def _mask(self, index: int) -> np.ndarray:
        bits = np.frombuffer(zlib.decompress(self.frames[index].mask), dtype=np.uint8)
        return np.unpackbits(bits, count=self.width * self.height).reshape(
            self.height, self.width).astype(bool)

    def compose(self, index: int) -> np.ndarray:
        """Frame ``index`` as written: the render with the path and the target on the ground
        (hidden by the robot where it stands in front of them), the time, title, caption and,
        for a target off the picture, an arrow toward it. (height, width, 3) uint8."""
        f = self.frames[index]
        raw = self.render(index)
        img = Image.fromarray(raw.copy())
        draw = ImageDraw.Draw(img)
        w, h = self.width, self.height
        tx, ty = self.target
        # The target: a ring and a cross on the ground.
        ring = [(tx + TARGET_RADIUS * math.cos(a), ty + TARGET_RADIUS * math.sin(a),
                 PATH_HEIGHT) for a in np.linspace(0, 2 * math.pi, 33)]
        r = TARGET_RADIUS * 0.7
        marks = [np.array(ring),
                 np.array([(tx - r, ty, PATH_HEIGHT), (tx + r, ty, PATH_HEIGHT)]),
                 np.array([(tx, ty - r, PATH_HEIGHT), (tx, ty + r, PATH_HEIGHT)])]
        for m in marks:
            for piece in _clipped_polyline(m, f.view, f.proj, w, h):
                draw.line(piece, fill=TARGET_COLOUR, width=self._line)
        # The path so far.
        pts = np.array([(x, y, PATH_HEIGHT) for _, x, y in self.path[:f.path_points]])
        if len(pts) >= 2:
            for piece in _clipped_polyline(pts, f.view, f.proj, w, h):
                if len(piece) >= 2:
                    draw.line(piece, fill=PATH_COLOUR, width=self._line, joint="curve")
        # The robot in front of its path and the target.
        out = np.array(img)
        mask = self._mask(index)
        out[mask] = raw[mask]
        img = Image.fromarray(out)
        draw = ImageDraw.Draw(img)
        centre = project(np.array([[tx, ty, PATH_HEIGHT]]), f.view, f.proj, w, h)[0]
        if not (np.all(np.isfinite(centre)) and 0 <= centre[0] < w and 0 <= centre[1] < h):
            self._arrow(draw, f)
        self._text(draw, f)
        return np.asarray(img)

    def _arrow(self, draw: ImageDraw.ImageDraw, f: _Frame) -> None:
        """An arrow at the image edge pointing toward the target, with its distance."""
        w, h = self.width, self.height
        tx, ty = self.target
        dx, dy = tx - f.core[0], ty - f.core[1]
        dist = math.hypot(dx, dy)
        if dist < 1e-9:
            return
        # The screen direction of the ground direction toward the target, taken at the point
        # the camera looks at (in front of the camera whatever the target's position).
        look = np.array(f.look)
        a = np.array([look[0], look[1], PATH_HEIGHT])
        b = a + 0.05 * np.array([dx / dist, dy / dist, 0.0])
        p = project(np.array([a, b]), f.view, f.proj, w, h)
        d = p[1] - p[0]
        n = float(np.hypot(*d))
        if not math.isfinite(n) or n < 1e-9:
            return
        d /= n
        size = max(8.0, h / 18)
        margin = 4 + size
        c = np.array([w / 2, h / 2])
        reach = [((w - margin if d[0] > 0 else margin) - c[0]) / d[0] if abs(d[0]) > 1e-9
                 else math.inf,
                 ((h - margin if d[1] > 0 else margin) - c[1]) / d[1] if abs(d[1]) > 1e-9
                 else math.inf]
        tip = c + min(reach) * d
        perp = np.array([-d[1], d[0]])
        base = tip - size * d
        draw.polygon([tuple(tip), tuple(base + size / 2 * perp), tuple(base - size / 2 * perp)],
                     fill=TARGET_COLOUR, outline=TEXT_OUTLINE)
        label = f"target {dist:.2f} m"
        box = draw.textbbox((0, 0), label, font=self._font)
        tw, th = box[2] - box[0], box[3] - box[1]
        at = base - (th + 4) * d
        x = min(max(at[0] - tw / 2, 2), w - tw - 2)
        y = min(max(at[1] - th / 2, 2), h - th - 2)
        self._write(draw, (x, y), label)

    def _write(self, draw: ImageDraw.ImageDraw, xy: tuple[float, float], text: str) -> None:
        try:
            draw.text(xy, text, fill=TEXT_COLOUR, font=self._font, stroke_width=2,
                      stroke_fill=TEXT_OUTLINE)
        except (TypeError, ValueError):   # a bitmap font has no stroke
            draw.text(xy, text, fill=TEXT_COLOUR, font=self._font)

    def _text(self, draw: ImageDraw.ImageDraw, f: _Frame) -> None:
        w, h = self.width, self.height
        decimals = 1 if self.fps <= 10 else 2
        stamp = f"t = {f.time:.{decimals}f} s"
        box = draw.textbbox((0, 0), stamp, font=self._font)
        self._write(draw, (w - (box[2] - box[0]) - 6, 4), stamp)
        if self.title:
            self._write(draw, (6, 4), self.title)
        if self.caption:
            box = draw.textbbox((0, 0), self.caption, font=self._font)
            self._write(draw, (6, h - box[3] - 6), self.caption)

    # -- writing ------------------------------------------------------------------------
    def save(self, path: str | Path, caption: str | None = None) -> Path:
        """Write the video: ``.gif`` (imageio's pillow plugin, looping forever, 1000 / fps ms
        a frame) or ``.mp4`` (imageio's ffmpeg plugin, H.264 in yuv420p at fps frames a
        second; an odd width or height is padded by one pixel, as yuv420p needs even ones).
        ``caption`` replaces ``self.caption`` (drawn on every frame). Returns the path."""
        p = check_suffix(path)
        if not self.frames:
            raise ValueError("no frames recorded: pass the recorder as the observer of a "
                             "TrialRunner.run first")
        if caption is not None:
            self.caption = caption
        if p.suffix.lower() == ".gif":
            self._write_gif(p)
        else:
            self._write_mp4(p)
        return p

    def _write_gif(self, path: Path) -> None:
        import imageio.v3 as iio

        # bits=8: imageio keeps each frame as a 256-colour palette image until the file is
        # written (a third of RGB); TinyRenderer's flat colours and the overlays fit in it.
        with iio.imopen(path, "w", plugin="pillow") as f:
            for i in range(len(self.frames)):
                f.write(self.compose(i), duration=1000.0 / self.fps, loop=0, bits=8)

    def _write_mp4(self, path: Path) -> None:
        import imageio.v2 as iio2

        writer = iio2.get_writer(path, format="FFMPEG", mode="I", fps=self.fps,
                                 codec="libx264", pixelformat="yuv420p", quality=7,
                                 macro_block_size=1, ffmpeg_log_level="error")
        try:
            for i in range(len(self.frames)):
                frame = self.compose(i)
                pad = ((0, frame.shape[0] % 2), (0, frame.shape[1] % 2), (0, 0))
                writer.append_data(np.pad(frame, pad, mode="edge"))
        finally:
            writer.close()


def render_trial(body: Body, brain: Brain, target: tuple[float, float], duration: float,
                 path: str | Path, physics: PhysicsSettings | None = None,
                 control: ControllerSettings | None = None, fps: float = 10.0,
                 size: tuple[int, int] = (480, 360), title: str = "",
                 caption: str | Callable[[TrialOutcome], str] = "") -> TrialOutcome:
    """Run one trial (a fresh TrialRunner with visuals) filmed by a VideoRecorder and write
    the video to ``path`` (.gif or .mp4, checked before the trial runs); 1 / fps must be a
    whole number of physics steps. ``caption``: a text, or a function of the outcome (e.g.
    its fitness). Returns the trial's outcome; ValueError if the trial was invalid (no
    frames)."""
    check_suffix(path)
    rec = VideoRecorder(target, fps, size, title)
    runner = TrialRunner(physics, control, visuals=True)
    try:
        out = runner.run(body, brain, target, duration, observer=rec,
                         observe_period=1.0 / fps)
        if not rec.frames:
            raise ValueError(f"no video: the trial is {out.status}: {out.error}")
        rec.finish(runner.world_for(body))
        rec.save(path, caption(out) if callable(caption) else caption)
    finally:
        runner.close()
    return out
