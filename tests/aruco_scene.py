"""Synthetic overhead-camera frames of ArUco markers at known poses (tol_tracking's tests).

A pinhole camera (optionally with plumb_bob distortion) above a textured floor; each marker is
its generated image (cv2.aruco.generateImageMarker) with a white paper margin, mapped into the
frame by the homography of its paper's 3-D corners projected through the camera. Markers are
rendered supersampled (``supersample`` x ``supersample`` samples per pixel, averaged) so their
edges are anti-aliased as a real sensor's are; then mild blur and sensor noise. With
distortion, every pixel is traced back through the camera's distortion model first.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import cv2
import numpy as np


def rot_x(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def rot_y(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def rot_z(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


@dataclass
class SceneCamera:
    """Intrinsics (matrix, plumb_bob distortion) and the pose: x_camera = R x_world + t."""

    matrix: np.ndarray
    distortion: np.ndarray
    width: int
    height: int
    rotation: np.ndarray
    translation: np.ndarray
    _floor: np.ndarray | None = field(default=None, repr=False)  # (render's cache)

    def camera_info(self) -> dict:
        """The camera's ROS camera_info YAML, as a mapping."""
        k = self.matrix.ravel().tolist()
        p = np.hstack([self.matrix, np.zeros((3, 1))]).ravel().tolist()
        return {"image_width": self.width, "image_height": self.height,
                "camera_name": "synthetic",
                "camera_matrix": {"rows": 3, "cols": 3, "data": k},
                "distortion_model": "plumb_bob",
                "distortion_coefficients": {"rows": 1, "cols": 5,
                                            "data": self.distortion.tolist()},
                "rectification_matrix": {"rows": 3, "cols": 3,
                                         "data": np.eye(3).ravel().tolist()},
                "projection_matrix": {"rows": 3, "cols": 4, "data": p}}


def overhead_camera(height: float = 1.5, tilt_deg: float = 5.0, yaw_deg: float = 4.0,
                    position: tuple[float, float] = (0.03, -0.05),
                    size: tuple[int, int] = (1600, 1200), focal: float = 640.0,
                    distortion=(0.0, 0.0, 0.0, 0.0, 0.0)) -> SceneCamera:
    """A camera ``height`` m above the floor looking down, its optical axis tilted
    ``tilt_deg`` from vertical, turned ``yaw_deg`` about the vertical."""
    down = np.array([[1.0, 0, 0], [0, -1, 0], [0, 0, -1]])     # columns: camera axes in world
    r_wc = rot_z(math.radians(yaw_deg)) @ down @ rot_x(math.radians(tilt_deg))
    centre = np.array([position[0], position[1], height])
    r_cw = r_wc.T
    w, h = size
    k = np.array([[focal, 0, (w - 1) / 2 + 3.3], [0, focal * 1.002, (h - 1) / 2 - 2.1],
                  [0, 0, 1]])
    return SceneCamera(k, np.asarray(distortion, dtype=float), w, h, r_cw, -r_cw @ centre)


@dataclass
class Marker:
    """A marker lying at ``rotation``/``position`` in the world (its frame: x right, y up the
    printed page, z out of it), ``size`` m black square, ``margin`` m of white paper around."""

    marker_id: int
    size: float
    rotation: np.ndarray
    position: np.ndarray
    margin: float | None = None


def core_marker(marker_id: int, size: float, x: float, y: float, heading: float,
                centre_z: float = 0.06, core_height: float = 0.045, roll: float = 0.0,
                pitch: float = 0.0) -> Marker:
    """The marker on top of a core whose centre is at (x, y, centre_z) with that heading
    (radians) and tilt: the marker's centre is core_height / 2 above the core's along its z."""
    r = rot_z(heading) @ rot_y(pitch) @ rot_x(roll)
    return Marker(marker_id, size, r, np.array([x, y, centre_z]) + r[:, 2] * core_height / 2)


def floor_marker(marker_id: int, size: float, x: float = 0.0, y: float = 0.0,
                 yaw: float = 0.0) -> Marker:
    return Marker(marker_id, size, rot_z(yaw), np.array([x, y, 0.0]))


def _project(k: np.ndarray, cam: SceneCamera, points: np.ndarray) -> np.ndarray:
    pc = points @ cam.rotation.T + cam.translation
    if np.any(pc[:, 2] <= 0.05):
        raise ValueError("a point behind the camera")
    uv = pc @ k.T
    return uv[:, :2] / uv[:, 2:]


FLOOR_TEXTURE = 1000    # pixels of the 5 m floor texture a side


def _floor_texture(rng: np.random.Generator, plain: bool) -> np.ndarray:
    n = FLOOR_TEXTURE
    if plain:
        return np.full((n, n), 128, np.uint8)
    blobs = cv2.resize(rng.random((40, 40)), (n, n), interpolation=cv2.INTER_CUBIC)
    grain = cv2.GaussianBlur(rng.random((n, n)), (0, 0), 1.5)
    tex = 70 + 90 * np.clip(blobs, 0, 1) + 40 * (grain - 0.5)
    tex[::100, :] = tex[:, ::100] = 45                 # tile joints every 0.5 m
    return np.clip(tex, 0, 255).astype(np.uint8)


def _ideal(cam: SceneCamera, pixels: np.ndarray) -> np.ndarray:
    """Raw-image pixel coordinates (N x 2) -> where the pinhole camera without distortion
    sees those rays (N x 2)."""
    if not np.any(cam.distortion):
        return pixels
    normal = cv2.undistortPoints(pixels.reshape(-1, 1, 2), cam.matrix, cam.distortion,
                                 criteria=(cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS,
                                           100, 1e-12)).reshape(-1, 2)
    return normal @ cam.matrix[:2, :2].T + cam.matrix[:2, 2]


def _through(hom: np.ndarray, points: np.ndarray) -> np.ndarray:
    p = points @ hom[:, :2].T + hom[:, 2]
    return p[:, :2] / p[:, 2:]


def _sample(source: np.ndarray, coords: np.ndarray, shape, border: float) -> np.ndarray:
    xy = coords.astype(np.float32).reshape(*shape, 2)
    return cv2.remap(source, xy[..., 0], xy[..., 1], cv2.INTER_LINEAR,
                     borderMode=cv2.BORDER_CONSTANT, borderValue=border)


def render(cam: SceneCamera, markers: list[Marker], dictionary: str = "DICT_4X4_50",
           seed: int = 0, plain_floor: bool = False, noise: float = 1.5, blur: float = 0.5,
           supersample: int = 4) -> np.ndarray:
    """A grey uint8 frame (height x width) of the markers on the floor, seen by ``cam``.

    Every pixel is traced back: raw pixel -> undistorted pixel (the camera's distortion) ->
    the floor's or the marker's plane (the inverse of the homography of its corners'
    projections) -> its texture. Markers take ``supersample``² samples per pixel."""
    rng = np.random.default_rng(seed)
    w, h = cam.width, cam.height
    if cam._floor is None:         # where each pixel sees the floor texture (5 m x 5 m)
        half, n = 2.5, FLOOR_TEXTURE
        src = np.array([[-0.5, -0.5], [n - 0.5, -0.5], [n - 0.5, n - 0.5], [-0.5, n - 0.5]])
        world = np.array([[-half, half, 0], [half, half, 0], [half, -half, 0],
                          [-half, -half, 0]])
        to_floor = cv2.getPerspectiveTransform(
            _project(cam.matrix, cam, world).astype(np.float32), src.astype(np.float32))
        v, u = np.mgrid[0:h, 0:w].astype(np.float64)
        pixels = _ideal(cam, np.stack([u.ravel(), v.ravel()], axis=1))
        cam._floor = _through(to_floor, pixels).astype(np.float32).reshape(h, w, 2)
    if plain_floor:
        frame = np.full((h, w), 128.0, np.float32)
    else:
        tex = _floor_texture(rng, plain_floor).astype(np.float32)
        frame = cv2.remap(tex, cam._floor[..., 0], cam._floor[..., 1], cv2.INTER_LINEAR,
                          borderMode=cv2.BORDER_CONSTANT, borderValue=40.0)

    aruco_dict = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, dictionary))
    cells = aruco_dict.markerSize + 2
    s = supersample
    for m in sorted(markers, key=lambda m: m.position[2]):   # the higher occludes the lower
        # Source pixels about as large as the supersampled frame's, so that the bilinear
        # lookup samples the marker as an area (a much finer source would alias: edges that
        # wander by a tenth of a pixel along their length).
        approx = _project(cam.matrix, cam, np.array([[0, 0, 0], [m.size, 0, 0]])
                          @ m.rotation.T + m.position)
        ppc = max(4, int(round(np.linalg.norm(approx[1] - approx[0]) / cells * s)))
        margin_cells = 1.0 if m.margin is None else m.margin / (m.size / cells)
        margin_px = int(round(margin_cells * ppc))
        img = cv2.aruco.generateImageMarker(aruco_dict, m.marker_id, cells * ppc)
        img = cv2.copyMakeBorder(img, margin_px, margin_px, margin_px, margin_px,
                                 cv2.BORDER_CONSTANT, value=255).astype(np.float32)
        big = img.shape[0]
        half_paper = m.size / 2 * big / (cells * ppc)
        edge = np.linspace(-half_paper, half_paper, 9)
        outline = np.array([(a, b, 0.0) for a in edge for b in edge])
        outline = outline @ m.rotation.T + m.position
        pc = outline @ cam.rotation.T + cam.translation
        raw, _ = cv2.projectPoints(pc, np.zeros(3), np.zeros(3), cam.matrix, cam.distortion)
        raw = raw.reshape(-1, 2)
        if np.any(raw < 3) or np.any(raw[:, 0] > w - 4) or np.any(raw[:, 1] > h - 4):
            raise ValueError(f"marker {m.marker_id} is not wholly in the frame")
        x0, y0 = np.floor(raw.min(axis=0)).astype(int) - 2
        x1, y1 = np.ceil(raw.max(axis=0)).astype(int) + 3
        corners = np.array([[-half_paper, half_paper, 0], [half_paper, half_paper, 0],
                            [half_paper, -half_paper, 0], [-half_paper, -half_paper, 0]])
        ideal = _project(cam.matrix, cam, corners @ m.rotation.T + m.position)
        src = np.array([[-0.5, -0.5], [big - 0.5, -0.5], [big - 0.5, big - 0.5],
                        [-0.5, big - 0.5]])
        to_marker = cv2.getPerspectiveTransform(ideal.astype(np.float32),
                                                src.astype(np.float32))
        rows, cols = (y1 - y0) * s, (x1 - x0) * s
        v, u = np.mgrid[0:rows, 0:cols].astype(np.float64)
        sub = np.stack([x0 - 0.5 + (u.ravel() + 0.5) / s, y0 - 0.5 + (v.ravel() + 0.5) / s], 1)
        coords = _through(to_marker, _ideal(cam, sub))
        tile = _sample(img, coords, (rows, cols), 0.0)
        alpha = _sample(np.ones_like(img), coords, (rows, cols), 0.0)
        tile = cv2.resize(tile, (x1 - x0, y1 - y0), interpolation=cv2.INTER_AREA)
        alpha = cv2.resize(alpha, (x1 - x0, y1 - y0), interpolation=cv2.INTER_AREA)
        part = frame[y0:y1, x0:x1]
        frame[y0:y1, x0:x1] = tile + (1 - alpha) * part    # tile: already alpha-weighted

    if blur > 0:
        frame = cv2.GaussianBlur(frame, (0, 0), blur)
    frame += noise * rng.standard_normal(frame.shape, dtype=np.float32)
    return np.clip(np.rint(frame), 0, 255).astype(np.uint8)


def random_core_poses(rng: np.random.Generator, count: int, reach: float = 1.0,
                      clear: float = 0.25, tilt_deg: float = 0.0):
    """``count`` core poses (x, y, heading, centre_z, roll, pitch): x, y within ±reach m but
    ``clear`` m away from the origin (the reference marker), any heading, the core's centre
    3 to 8 cm above the floor, roll and pitch within ±tilt_deg."""
    poses = []
    while len(poses) < count:
        x, y = rng.uniform(-reach, reach, 2)
        if math.hypot(x, y) < clear:
            continue
        tilt = math.radians(tilt_deg)
        poses.append((float(x), float(y), float(rng.uniform(-math.pi, math.pi)),
                      float(rng.uniform(0.03, 0.08)), float(rng.uniform(-tilt, tilt)),
                      float(rng.uniform(-tilt, tilt))))
    return poses


def angle_error(a: float, b: float) -> float:
    """|a - b| wrapped to [0, pi]."""
    return abs(math.remainder(a - b, 2 * math.pi))
