"""The pose of a robot's core from an overhead camera, with two ArUco markers (OpenCV, no rclpy).

The **reference** marker lies flat on the floor and is the world frame: its centre is the
origin, its x axis the world x, z up out of the floor (y = z × x). The **core** marker lies
flat on top of the robot's core, centred, its x axis along the core's front: the core's frame
(x forward, y left, z up, as in the robot files and the simulator) is the marker's, shifted
down by half the core's height.

A marker's axes are OpenCV's: with the marker upright as printed (as ``aruco_marker`` writes
it), x points to the right-hand edge of the page, y to the top edge, z out of the paper toward
the viewer. So the core marker goes on the core with the printed page's right-hand edge toward
the robot's front, and the target coordinates the controller steers to are metres along the
reference marker's right-hand (x) and top (y) edges.

Each marker's pose in the camera frame comes from its four corners (``cv2.solvePnP`` with
``SOLVEPNP_IPPE_SQUARE``, corners refined to subpixel); the core's pose in the world is the
core marker's pose relative to the reference marker's. The heading is the yaw of the core's
front in the floor plane. The camera needs its intrinsics (:func:`load_camera`: a ROS
camera_info YAML or OpenCV's calibration YAML), for the raw (distorted) image.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from tol_controller.checks import fail, require_int, require_number
from tol_controller.geometry import unit_quaternion
from tol_controller.yaml_files import read_yaml_file

#: Distortion models of a ROS camera_info file and their number of coefficients; OpenCV's
#: own calibration files give 4, 5, 8, 12 or 14 coefficients of its rational model.
DISTORTION_MODELS = {"plumb_bob": (5,), "rational_polynomial": (8,), "equidistant": (4,),
                     "opencv": (4, 5, 8, 12, 14)}
DICTIONARIES = {name: getattr(cv2.aruco, name) for name in dir(cv2.aruco)
                if name.startswith("DICT_") and name.upper() == name}
# The largest image side a camera file may declare (a 16K sensor): memory is bounded by it.
MAX_IMAGE_SIDE = 16384
CORE_HEIGHT_M = 0.045   # the simulated core: 0.089 x 0.089 x 0.045 m (tol_controller.geometry)


class CameraFileError(ValueError):
    """A camera calibration file that cannot be used; the message names the file and key."""


@dataclass(frozen=True)
class Camera:
    """Intrinsics of the raw image: ``matrix`` K (3x3), distortion coefficients in OpenCV's
    order for ``model`` (``plumb_bob``: k1 k2 p1 p2 k3; ``equidistant``: the fisheye k1..k4)."""

    width: int
    height: int
    matrix: np.ndarray
    distortion: np.ndarray
    model: str = "plumb_bob"
    name: str = ""

    def undistort(self, pixels: np.ndarray) -> np.ndarray:
        """Raw-image pixels (N x 2) -> where an ideal pinhole camera with the same matrix
        would see them (N x 2)."""
        points = np.asarray(pixels, dtype=np.float64).reshape(-1, 1, 2)
        if self.model == "equidistant":
            out = cv2.fisheye.undistortPoints(points, self.matrix, self.distortion,
                                              P=self.matrix)
        elif not np.any(self.distortion):
            return points.reshape(-1, 2)
        else:
            out = cv2.undistortPoints(points, self.matrix, self.distortion, P=self.matrix,
                                      criteria=_UNDISTORT_CRITERIA)
        return out.reshape(-1, 2)


_UNDISTORT_CRITERIA = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 50, 1e-10)


def load_camera(path: str | Path) -> Camera:
    """Intrinsics from a calibration file: a ROS camera_info YAML (camera_calibration's
    ``ost.yaml``, camera_calibration_parsers' format: image_width, image_height, camera_matrix
    {rows, cols, data}, distortion_model, distortion_coefficients {rows, cols, data}; the
    rectification and projection matrices are not used) or OpenCV's calibration output (a
    FileStorage YAML, ``%YAML:1.0`` or ``%YAML 1.2``, with image_width, image_height and
    ``!!opencv-matrix`` camera_matrix and distortion_coefficients {rows, cols, dt, data}).
    Both are read by the project's one YAML reader (tol_controller.yaml_files: a regular
    file of at most 1 MiB, YAML 1.2, no alias bombs, keys named once), not by OpenCV's
    parser. Raises CameraFileError naming the file and the bad key."""
    path = Path(path)
    if not path.exists():
        raise CameraFileError(f"{path}: no such camera calibration file")
    data = read_yaml_file(path, "camera calibration", CameraFileError, opencv=True)
    matrix = data.get("camera_matrix") if isinstance(data, Mapping) else None
    if isinstance(matrix, Mapping) and "dt" in matrix:
        return _from_opencv(data, str(path))        # an !!opencv-matrix: OpenCV's file
    return camera_from_dict(data, source=str(path))


def camera_from_dict(data: Any, source: str = "camera") -> Camera:
    """A Camera from the mapping of a ROS camera_info YAML (see :func:`load_camera`)."""
    try:
        if not isinstance(data, Mapping):
            raise fail("(top level)", "a mapping of image_width, image_height, camera_matrix, "
                       "...", data)
        width, height = _size(data)
        matrix = _matrix(data, "camera_matrix", 3, 3)
        model = _get(data, "distortion_model")
        if not (isinstance(model, str) and model in DISTORTION_MODELS and model != "opencv"):
            raise fail("distortion_model", "plumb_bob, rational_polynomial or equidistant",
                       model)
        count = DISTORTION_MODELS[model][0]
        distortion = _matrix(data, "distortion_coefficients", 1, count).ravel()
        return _camera(width, height, matrix, distortion, model, _name(data))
    except ValueError as exc:
        raise CameraFileError(f"{source}: {exc}") from None


def _size(data: Mapping) -> tuple[int, int]:
    width = require_int("image_width", _get(data, "image_width"), 1, maximum=MAX_IMAGE_SIDE)
    height = require_int("image_height", _get(data, "image_height"), 1, maximum=MAX_IMAGE_SIDE)
    return width, height


def _name(data: Mapping) -> str:
    name = data.get("camera_name", "")
    if not isinstance(name, str) or len(name) > 200:
        raise fail("camera_name", "the camera's name (text, at most 200 characters)", name)
    return name


def _get(data: Mapping, key: str) -> Any:
    if key not in data:
        raise ValueError(f"{key}: missing")
    return data[key]


def _matrix(data: Mapping, key: str, rows: int | None, cols: int | None,
            fields: tuple[str, ...] = ("rows", "cols", "data")) -> np.ndarray:
    """The matrix ``key`` {rows, cols, data} of ``rows`` x ``cols`` (None: any from 1 to 16),
    its size checked before its data."""
    node = _get(data, key)
    if not isinstance(node, Mapping):
        raise fail(key, f"a mapping of {', '.join(fields[:-1])} and data", node)
    for name in fields:
        if name not in node:
            raise ValueError(f"{key}.{name}: missing")
    shape = []
    for name, want in (("rows", rows), ("cols", cols)):
        got = require_int(f"{key}.{name}", node[name], 1, maximum=16)
        if want is not None and got != want:
            raise fail(f"{key}.{name}", str(want), node[name])
        shape.append(got)
    values = node["data"]
    count = shape[0] * shape[1]
    if not (isinstance(values, list) and len(values) == count):
        raise fail(f"{key}.data", f"a list of {count} numbers ({shape[0]} x {shape[1]})",
                   values)
    for k, v in enumerate(values):
        require_number(f"{key}.data[{k}]", v)
    return np.array(values, dtype=float).reshape(shape)


def _camera(width: int, height: int, matrix: np.ndarray, distortion: np.ndarray, model: str,
            name: str = "") -> Camera:
    fx, fy, cx, cy = matrix[0, 0], matrix[1, 1], matrix[0, 2], matrix[1, 2]
    if not (fx > 0 and fy > 0 and matrix[1, 0] == 0 and list(matrix[2]) == [0, 0, 1]):
        raise fail("camera_matrix.data", "[fx, 0, cx, 0, fy, cy, 0, 0, 1] with fx, fy > 0",
                   matrix.ravel().tolist())
    if not (0 <= cx <= width and 0 <= cy <= height):
        raise fail("camera_matrix.data", f"a principal point (cx, cy) inside the "
                   f"{width}x{height} image", [float(cx), float(cy)])
    return Camera(width, height, matrix, distortion, model, name)


_OPENCV_FIELDS = ("rows", "cols", "dt", "data")


def _from_opencv(data: Mapping, source: str) -> Camera:
    """A Camera from the mapping of OpenCV's calibration file (see :func:`load_camera`)."""
    try:
        width, height = _size(data)
        for key in ("camera_matrix", "distortion_coefficients"):
            node = _get(data, key)
            if isinstance(node, Mapping) and node.get("dt", "d") not in ("d", "f"):
                raise fail(f"{key}.dt", "d or f (one channel of numbers)", node.get("dt"))
        matrix = _matrix(data, "camera_matrix", 3, 3, _OPENCV_FIELDS)
        distortion = _matrix(data, "distortion_coefficients", None, None, _OPENCV_FIELDS)
        if min(distortion.shape) != 1 or distortion.size not in DISTORTION_MODELS["opencv"]:
            raise fail("distortion_coefficients", "1 x N with N = 4, 5, 8, 12 or 14",
                       f"{distortion.shape[0]} x {distortion.shape[1]}")
        return _camera(width, height, matrix, distortion.ravel(), "opencv", _name(data))
    except ValueError as exc:
        raise CameraFileError(f"{source}: {exc}") from None


@dataclass(frozen=True)
class CorePose:
    """The core's pose in the world (the reference marker's frame), metres and radians."""

    x: float
    y: float
    z: float
    heading: float                                   # yaw of the core's front from world x
    quaternion: tuple[float, float, float, float]    # x, y, z, w: the core's orientation
    reference_age: float = 0.0                       # s since the reference was last seen


def dictionary_size(name: str) -> int:
    return int(cv2.aruco.getPredefinedDictionary(DICTIONARIES[name]).bytesList.shape[0])


@dataclass(frozen=True)
class MarkerSettings:
    """The markers a MarkerTracker looks for, with its defaults (aruco_pose_node's parameters
    of these names; the tracker checks them)."""

    dictionary: str = "DICT_4X4_50"
    core_id: int = 1
    core_size: float = 0.065             # m, the side of the black square
    reference_id: int = 0
    reference_size: float = 0.15
    core_height: float = CORE_HEIGHT_M
    reference_hold: float = 0.0          # s

    def tracker(self, camera: Camera) -> MarkerTracker:
        return MarkerTracker(camera, self.dictionary, self.core_id, self.core_size,
                             self.reference_id, self.reference_size, self.core_height,
                             self.reference_hold)


_MARKERS = MarkerSettings()


class MarkerTracker:
    """Finds the core and reference markers in a frame and returns the core's pose.

    ``core_size_m`` and ``reference_size_m`` are the sides of the markers' black squares (the
    white margin around them not included: a 4x4 marker of 0.065 m with a margin of one cell,
    10.8 mm, is 8.7 cm across and fits on the 8.9 cm top of the core); ``core_height_m`` is
    the core's height: the pose returned is the core's centre, half of it below the marker
    (along the core's own z axis, so a tilted core is placed right too).
    ``reference_hold_s`` > 0 keeps the last reference pose for that many seconds (of the
    ``t`` given to :meth:`locate`) while the reference marker is not seen -- right only
    while the camera does not move (a robot walking over the reference, a hand); 0 needs
    the reference in every frame.
    """

    def __init__(self, camera: Camera, dictionary: str = _MARKERS.dictionary,
                 core_id: int = _MARKERS.core_id, core_size_m: float = _MARKERS.core_size,
                 reference_id: int = _MARKERS.reference_id,
                 reference_size_m: float = _MARKERS.reference_size,
                 core_height_m: float = _MARKERS.core_height,
                 reference_hold_s: float = _MARKERS.reference_hold) -> None:
        if not (isinstance(dictionary, str) and dictionary in DICTIONARIES):
            raise fail("dictionary", "an OpenCV ArUco dictionary such as DICT_4X4_50 "
                       "(cv2.aruco.DICT_*)", dictionary)
        count = dictionary_size(dictionary)
        self.core_id = require_int("core_id", core_id, 0)
        self.reference_id = require_int("reference_id", reference_id, 0)
        for name, value in (("core_id", core_id), ("reference_id", reference_id)):
            if value >= count:
                raise fail(name, f"a marker id of {dictionary} (0 to {count - 1})", value)
        if core_id == reference_id:
            raise fail("reference_id", f"another id than core_id ({core_id})", reference_id)
        self.core_size = require_number("core_size_m", core_size_m, 0.0, strict=True)
        self.reference_size = require_number("reference_size_m", reference_size_m, 0.0,
                                             strict=True)
        self.core_height = require_number("core_height_m", core_height_m, 0.0)
        self.reference_hold = require_number("reference_hold_s", reference_hold_s, 0.0)
        self.camera = camera
        self.dictionary = dictionary
        params = cv2.aruco.DetectorParameters()
        params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
        # The marker's bits are read from its square warped to 8 px a cell, not OpenCV's 4:
        # a marker seen at 2.5 px a cell (the lizard's core marker under the twin's camera at
        # 1024 px) was missed at 5 of 288 headings with 4 and at none with 8, at 800 px at 49
        # instead of 77 (tests/unit/test_twin_loop.py), for about 0.3 ms more a frame. The
        # pose comes from the corners, so its accuracy does not depend on it.
        params.perspectiveRemovePixelPerCell = 8
        aruco_dictionary = cv2.aruco.getPredefinedDictionary(DICTIONARIES[dictionary])
        self._detector = cv2.aruco.ArucoDetector(aruco_dictionary, params)
        self._cells = aruco_dictionary.markerSize + 2
        self._reference: tuple[np.ndarray, np.ndarray, float] | None = None
        self.problem = ""      # why the last frame gave no pose ("" after a pose)

    def detect(self, image: np.ndarray) -> dict[int, list[np.ndarray]]:
        """Every marker of the dictionary in ``image`` (grey or BGR): id -> its corners, each
        a 4 x 2 array in OpenCV's order (top-left, top-right, bottom-right, bottom-left of
        the upright marker)."""
        corners, ids, _ = self._detector.detectMarkers(_grey(image))
        found: dict[int, list[np.ndarray]] = {}
        for c, i in zip(corners, [] if ids is None else ids.ravel()):
            found.setdefault(int(i), []).append(np.asarray(c, dtype=np.float64).reshape(4, 2))
        return found

    def marker_pose(self, corners: np.ndarray, size: float,
                    grey: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(R, t) of a marker of side ``size`` in the camera frame (x_camera = R x_marker +
        t) from its 4 detected corners; with the frame ``grey``, the corners are first
        refined by :func:`refine_corners`."""
        h = size / 2
        square = np.array([[-h, h, 0], [h, h, 0], [h, -h, 0], [-h, -h, 0]], dtype=np.float64)
        pixels = (refine_corners(grey, corners, self.camera, self._cells) if grey is not None
                  else self.camera.undistort(corners))
        ok, rvec, tvec = cv2.solvePnP(square, pixels, self.camera.matrix, None,
                                      flags=cv2.SOLVEPNP_IPPE_SQUARE)
        if not ok:
            raise ValueError("solvePnP found no pose")
        return cv2.Rodrigues(rvec)[0], tvec.ravel()

    def locate(self, image: np.ndarray, t: float = 0.0) -> CorePose | None:
        """The core's pose in the world from one frame (taken at ``t`` seconds, for
        ``reference_hold_s``), or None when a marker is missing (``problem`` says which).
        Raises ValueError for a frame of another size than the camera file's."""
        rows, cols = image.shape[:2]
        if (cols, rows) != (self.camera.width, self.camera.height):
            raise ValueError(f"the frame is {cols}x{rows}, the camera calibration is for "
                             f"{self.camera.width}x{self.camera.height}")
        grey = _grey(image)
        found = self.detect(grey)
        reference, age = None, 0.0
        ref = found.get(self.reference_id, [])
        if len(ref) == 1:
            reference = self.marker_pose(ref[0], self.reference_size, grey)
            self._reference = (*reference, t)
        elif len(ref) > 1:
            return self._none(f"reference marker {self.reference_id} seen {len(ref)} times")
        elif (self.reference_hold > 0 and self._reference is not None
              and 0 <= t - self._reference[2] <= self.reference_hold):
            reference, age = self._reference[:2], t - self._reference[2]
        core = found.get(self.core_id, [])
        if len(core) != 1:
            return self._none(f"core marker {self.core_id} " + (
                "not seen" if not core else f"seen {len(core)} times"))
        if reference is None:
            return self._none(f"reference marker {self.reference_id} not seen" + (
                f" for {t - self._reference[2]:.2f} s" if self._reference is not None
                and self.reference_hold > 0 else ""))
        self.problem = ""
        return self.core_pose(reference, self.marker_pose(core[0], self.core_size, grey),
                              age)

    def core_pose(self, reference: tuple[np.ndarray, np.ndarray],
                  core: tuple[np.ndarray, np.ndarray], reference_age: float = 0.0) -> CorePose:
        """The core's pose in the reference frame from both markers' camera-frame poses."""
        r_ref, t_ref = reference
        r_core, t_core = core
        rotation = r_ref.T @ r_core                     # core marker axes in the world
        marker = r_ref.T @ (t_core - t_ref)             # core marker centre in the world
        centre = marker - rotation[:, 2] * (self.core_height / 2)
        heading = math.atan2(rotation[1, 0], rotation[0, 0])
        return CorePose(float(centre[0]), float(centre[1]), float(centre[2]), heading,
                        unit_quaternion(rotation), reference_age)

    def _none(self, problem: str) -> None:
        self.problem = problem
        return None


def _grey(image: np.ndarray) -> np.ndarray:
    return cv2.cvtColor(image, cv2.COLOR_BGR2GRAY) if image.ndim == 3 else image


def refine_corners(grey: np.ndarray, corners: np.ndarray, camera: Camera,
                   cells: int = 6) -> np.ndarray:
    """A marker's 4 corners (4 x 2, undistorted pixels: see Camera.undistort) as the
    intersections of its 4 sides, each a line fitted to subpixel edge points along it.

    The detector's own subpixel corners (cornerSubPix) sit about 0.2-0.3 px inside a
    blurred square's corners -- the corner's rounded tip pulls them in -- which makes a small
    marker look a percent or two smaller, hence that much farther (2 cm at 1.5 m for a marker
    of 28 px). An edge is not biased that way: along each side, between 15 % and 85 % of its
    length, the edge point is where the intensity across it crosses halfway from the black
    border to the white margin, which the profile's area across the edge gives (the level
    on either side from its ends); the side is the least-squares line through those points.
    Three passes: the first two (in raw pixels) move the corners onto the edges, so the
    profiles end up centred on them (off-centre, a blurred edge's ends are not yet level);
    the last fits the sides in undistorted pixels, where they are straight. ``cells``: the
    marker's cells across, its black border included (6 for a 4x4 dictionary). The marker
    needs its white margin (a cell wide is plenty). A side with too few edge points keeps the
    detector's corners.
    """
    corners = np.asarray(corners, dtype=np.float64).reshape(4, 2)
    fallback = camera.undistort(corners)
    image = grey.astype(np.float32)
    raw = corners
    for _ in range(2):
        first = _edge_lines(image, raw, cells, lambda p: p)
        if first is None:
            return fallback
        raw = np.array([_intersect(first[k - 1], first[k]) for k in range(4)])
        if not np.all(np.isfinite(raw)) or np.max(np.abs(raw - corners)) > 2.5:
            return fallback
    lines = _edge_lines(image, raw, cells, camera.undistort)
    if lines is None:
        return fallback
    refined = np.array([_intersect(lines[k - 1], lines[k]) for k in range(4)])
    if not np.all(np.isfinite(refined)) or np.max(np.abs(refined - fallback)) > 2.5:
        return fallback
    return refined


def _edge_lines(image: np.ndarray, corners: np.ndarray, cells: int, transform):
    """The 4 sides of the quadrilateral ``corners`` as lines (point, direction) fitted to
    the ``transform`` of their edge points, or None when a side has fewer than 4."""
    centre = corners.mean(axis=0)
    lines = []
    for k in range(4):
        a, b = corners[k], corners[(k + 1) % 4]
        along = (b - a) / np.linalg.norm(b - a)
        normal = np.array([along[1], -along[0]])
        if np.dot(normal, (a + b) / 2 - centre) < 0:
            normal = -normal                 # outward: from the black border to the margin
        # The profile spans half a cell either side of the edge (a cell measured across
        # this side: a marker seen at a slant is narrower one way), clear of the data cells
        # inside and of the margin's far edge outside.
        opposite = (corners[(k + 2) % 4] + corners[(k + 3) % 4]) / 2
        cell = abs(np.dot(opposite - a, normal)) / cells
        reach = float(np.clip(0.5 * cell, 0.8, 2.5))
        steps = np.linspace(-reach, reach, int(round(reach / 0.125)) * 2 + 1)
        quarter = max(1, len(steps) // 4)
        count = int(np.clip(np.linalg.norm(b - a) * 0.7, 4, 200))
        base = a + np.outer(np.linspace(0.15, 0.85, count), b - a)
        samples = (base[:, None, :] + steps[None, :, None] * normal).astype(np.float32)
        profile = cv2.remap(image, samples[..., 0], samples[..., 1], cv2.INTER_LINEAR,
                            borderMode=cv2.BORDER_REPLICATE).astype(np.float64)
        dark = profile[:, :quarter].mean(axis=1)
        light = profile[:, -quarter:].mean(axis=1)
        mid = (dark + light) / 2
        above = profile > mid[:, None]
        rising = ~above[:, :-1] & above[:, 1:]
        good = (light - dark >= 12) & (rising.sum(axis=1) == 1)
        if good.sum() < 4:
            return None
        rows = np.flatnonzero(good)
        # The edge of a step from dark to light with the profile's area: unlike the halfway
        # crossing of the interpolated samples, it does not depend on where the edge falls
        # between two pixels (which a side along a pixel row would not average out).
        area = np.trapezoid(profile[rows], steps, axis=1)
        lo, hi = dark[rows], light[rows]
        offset = (hi * steps[-1] - lo * steps[0] - area) / (hi - lo)
        lines.append(_fit_line(transform(base[rows] + offset[:, None] * normal)))
    return lines


def _fit_line(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(a point, a unit direction) of the total-least-squares line through ``points``, after
    dropping points more than 3 robust deviations (and 0.3 px) off a first fit."""
    for _ in range(2):
        c = points.mean(axis=0)
        d = np.linalg.svd(points - c)[2][0]
        off = np.abs((points - c) @ np.array([-d[1], d[0]]))
        keep = off <= max(0.3, 3 * 1.4826 * np.median(off))
        if keep.sum() < 4 or keep.all():
            break
        points = points[keep]
    return c, d


def _intersect(l1: tuple[np.ndarray, np.ndarray], l2: tuple[np.ndarray, np.ndarray]):
    (c1, d1), (c2, d2) = l1, l2
    m = np.array([d1, -d2]).T
    if abs(np.linalg.det(m)) < 1e-9:
        return np.array([np.nan, np.nan])
    s = np.linalg.solve(m, c2 - c1)
    return c1 + s[0] * d1
