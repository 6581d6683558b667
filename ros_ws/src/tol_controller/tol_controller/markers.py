"""What RViz and Foxglove draw: the robot as boxes, its path and its target (no rclpy needed).

The simulator (live and in replays) publishes ``robot_markers`` (visualization_msgs/MarkerArray:
one CUBE per module box at its current pose, coloured by module type: core yellow, bricks
blue, hinges red) and ``path`` (nav_msgs/Path of the core); the controller publishes
``target_marker`` (visualization_msgs/Marker: a flat green disc at its target). All are in
frame ``odom`` (the world), so a viewer shows them without a URDF or TF: set the fixed/display
frame to ``odom``.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence

import numpy as np
from builtin_interfaces.msg import Time as TimeMsg
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from tol_controller.geometry import COLOURS, Box, unit_quaternion

FRAME = "odom"
ROBOT_NS = "robot"
TARGET_NS = "target"
TARGET_COLOUR = (0.1, 0.8, 0.2, 0.9)
TARGET_RADIUS = 0.05   # m: the disc drawn at the target


def _colour(rgba: Sequence[float]) -> ColorRGBA:
    return ColorRGBA(r=float(rgba[0]), g=float(rgba[1]), b=float(rgba[2]), a=float(rgba[3]))


_BOX_COLOURS = {kind: _colour(rgba) for kind, rgba in COLOURS.items()}


def robot_markers(boxes: Iterable[tuple[Box, np.ndarray, np.ndarray]], stamp: TimeMsg,
                  frame: str = FRAME) -> MarkerArray:
    """One CUBE marker per module box (tol_sim World.boxes(): box, world position, rotation
    matrix); marker ids are the boxes' order, so a viewer moves each box in place."""
    out = MarkerArray()
    for k, (box, pos, rot) in enumerate(boxes):
        m = Marker(ns=ROBOT_NS, id=k, type=Marker.CUBE, action=Marker.ADD)
        m.header.stamp, m.header.frame_id = stamp, frame
        m.pose.position.x, m.pose.position.y, m.pose.position.z = (float(v) for v in pos)
        (m.pose.orientation.x, m.pose.orientation.y, m.pose.orientation.z,
         m.pose.orientation.w) = unit_quaternion(rot)
        m.scale.x, m.scale.y, m.scale.z = (float(2 * h) for h in box.half)
        m.color = _BOX_COLOURS[box.kind]
        out.markers.append(m)
    return out


def target_marker(target: tuple[float, float], stamp: TimeMsg, frame: str = FRAME) -> Marker:
    """A flat disc on the ground at the target."""
    m = Marker(ns=TARGET_NS, id=0, type=Marker.CYLINDER, action=Marker.ADD)
    m.header.stamp, m.header.frame_id = stamp, frame
    m.pose.position.x, m.pose.position.y = float(target[0]), float(target[1])
    m.pose.position.z = 0.0025
    m.pose.orientation.w = 1.0
    m.scale.x = m.scale.y = 2 * TARGET_RADIUS
    m.scale.z = 0.005
    m.color = _colour(TARGET_COLOUR)
    return m


class PathTrace:
    """The core's path as a growing nav_msgs/Path: ``add`` one pose, ``message`` to publish.
    Keeps the last ``limit`` poses (a live simulation runs for days)."""

    def __init__(self, frame: str = FRAME, limit: int = 5000) -> None:
        if limit < 1:
            raise ValueError(f"path limit: must be >= 1 pose, got {limit}")
        self.msg = Path()
        self.msg.header.frame_id = frame
        self.limit = limit

    def add(self, stamp: TimeMsg, x: float, y: float, heading: float, z: float = 0.0) -> None:
        p = PoseStamped()
        p.header.stamp, p.header.frame_id = stamp, self.msg.header.frame_id
        p.pose.position.x, p.pose.position.y, p.pose.position.z = float(x), float(y), float(z)
        p.pose.orientation.z = math.sin(heading / 2)
        p.pose.orientation.w = math.cos(heading / 2)
        self.msg.poses.append(p)
        if len(self.msg.poses) > self.limit:
            del self.msg.poses[: len(self.msg.poses) - self.limit]
        self.msg.header.stamp = stamp

    def clear(self) -> None:
        self.msg.poses = []

    def __len__(self) -> int:
        return len(self.msg.poses)
