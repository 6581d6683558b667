"""Geometry of the modular robots: module sizes and masses, and a body's rigid links.

Pure numpy (no simulator), so the simulator, the URDF export and a physical robot's tools share
one description. Sizes and masses follow the authors' RoboGen modules (docs/decisions.md).
Every rigid group of modules (the core, or a hinge's moving side, with the bricks and hinge
frames fixed to it) is one link; a robot has one link more than it has hinges. Frames: the
body frame is the core's centre with x along its front face; a module's x axis points away
from its parent, and a hinge turns about its module's y axis.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from tol_controller.body import BRICK, CORE, FACE_YAW_DEG, HINGE, Body

# Module geometry (m) and mass (kg), RoboGen subset as in the authors' code.
CORE_SIZE = (0.089, 0.089, 0.045)
CORE_MASS = 0.090
BRICK_SIZE = (0.041, 0.041, 0.0355)
BRICK_MASS = 0.0102
HINGE_FRAME_SIZE = (0.022, 0.03575, 0.010)
HINGE_FRAME_MASS = 0.0017
HINGE_SERVO_SIZE = (0.0245, 0.02575, 0.015)
HINGE_SERVO_MASS = 0.009
# Display colours (RGBA) by module type: the simulator's visuals, markers and the URDF.
COLOURS = {CORE: (1.0, 0.85, 0.1, 1.0), BRICK: (0.2, 0.45, 0.9, 1.0),
           HINGE: (0.9, 0.3, 0.2, 1.0)}


@dataclass
class Box:
    """One box of a module: half extents, pose in the body frame at zero joint angles."""

    half: np.ndarray
    pos: np.ndarray
    rot: np.ndarray
    mass: float
    kind: str              # module type (core, brick, hinge)
    module: int            # index of the module in Body.modules

    @property
    def colour(self) -> tuple[float, float, float, float]:
        return COLOURS[self.kind]


@dataclass
class Link:
    """A rigid group of modules; its frame is the hinge axis point (the body frame for the
    base), in the body frame at zero joint angles."""

    frame_pos: np.ndarray
    frame_rot: np.ndarray
    parent: int            # index into links, -1 = none (the base: the core's group)
    boxes: list[Box] = field(default_factory=list)


def rz(deg: float) -> np.ndarray:
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def quaternion(rot: np.ndarray) -> list[float]:
    """xyzw quaternion of a rotation matrix (Shepperd's method, stable for any rotation; not
    renormalised: the simulator builds its robots from these exact values)."""
    m = rot
    tr = m[0, 0] + m[1, 1] + m[2, 2]
    if tr > 0:
        s = math.sqrt(tr + 1.0) * 2
        q = [(m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, s / 4]
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = math.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2]) * 2
        q = [s / 4, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s, (m[2, 1] - m[1, 2]) / s]
    elif m[1, 1] > m[2, 2]:
        s = math.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2]) * 2
        q = [(m[0, 1] + m[1, 0]) / s, s / 4, (m[1, 2] + m[2, 1]) / s, (m[0, 2] - m[2, 0]) / s]
    else:
        s = math.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1]) * 2
        q = [(m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, s / 4, (m[1, 0] - m[0, 1]) / s]
    return [float(v) for v in q]


def unit_quaternion(rot: np.ndarray) -> tuple[float, float, float, float]:
    """``quaternion`` of any rotation matrix, normalised, with w >= 0 (messages, poses)."""
    x, y, z, w = quaternion(np.asarray(rot, dtype=float))
    n = math.sqrt(x * x + y * y + z * z + w * w) * (1.0 if w >= 0 else -1.0)
    return (x / n, y / n, z / n, w / n)


def face_offset(mtype: str, face: str) -> np.ndarray:
    """Attachment point of a face in the module frame (x away from the module's parent)."""
    if mtype == CORE:
        half = CORE_SIZE[0] / 2
        d = rz(FACE_YAW_DEG[face])[:, 0]
        return d * half
    if mtype == BRICK:
        length, width = BRICK_SIZE[0], BRICK_SIZE[1]
        return {"front": np.array([length, 0, 0]), "left": np.array([length / 2, width / 2, 0]),
                "right": np.array([length / 2, -width / 2, 0])}[face]
    return np.array([HINGE_FRAME_SIZE[0] + HINGE_SERVO_SIZE[0], 0.0, 0.0])


def layout(body: Body) -> tuple[list[Link], list[int]]:
    """Rigid groups of the body as links, and the link index of each joint (body order)."""
    links = [Link(np.zeros(3), np.eye(3), -1)]
    origin: dict[int, np.ndarray] = {}   # module index -> module frame origin (body frame)
    link_of: dict[int, int] = {}         # module index -> link holding its children
    joint_links: list[int] = []
    for m in body.modules:
        rot = m.orientation
        if m.type == CORE:
            origin[m.index] = np.zeros(3)
            links[0].boxes.append(Box(np.array(CORE_SIZE) / 2, np.zeros(3), np.eye(3),
                                      CORE_MASS, CORE, m.index))
            link_of[m.index] = 0
            continue
        parent = body.modules[m.parent]
        o = origin[m.parent] + parent.orientation @ face_offset(parent.type, m.face)
        origin[m.index] = o
        plink = link_of[m.parent]
        if m.type == BRICK:
            links[plink].boxes.append(Box(np.array(BRICK_SIZE) / 2,
                                          o + rot @ np.array([BRICK_SIZE[0] / 2, 0, 0]), rot,
                                          BRICK_MASS, BRICK, m.index))
            link_of[m.index] = plink
        else:
            fl, sl = HINGE_FRAME_SIZE[0], HINGE_SERVO_SIZE[0]
            links[plink].boxes.append(Box(np.array(HINGE_FRAME_SIZE) / 2,
                                          o + rot @ np.array([fl / 2, 0, 0]), rot,
                                          HINGE_FRAME_MASS, HINGE, m.index))
            joint_pos = o + rot @ np.array([fl, 0, 0])
            link = Link(joint_pos, rot, plink)
            link.boxes.append(Box(np.array(HINGE_SERVO_SIZE) / 2,
                                  joint_pos + rot @ np.array([sl / 2, 0, 0]), rot,
                                  HINGE_SERVO_MASS, HINGE, m.index))
            links.append(link)
            link_of[m.index] = len(links) - 1
            joint_links.append(len(links) - 1)
    return links, joint_links


def local_frame(link: Link, pos: np.ndarray, rot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A pose given in the body frame, expressed in the link's frame."""
    return link.frame_rot.T @ (pos - link.frame_pos), link.frame_rot.T @ rot
