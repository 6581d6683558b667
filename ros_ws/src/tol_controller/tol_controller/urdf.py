"""URDF of a robot body, for robot_state_publisher, RViz and other URDF tools.

    ros2 run tol_controller urdf spider > spider.urdf
    ros2 run tol_controller urdf my_robot.yaml --out my_robot.urdf --name my_robot

The robot is the simulator's (tol_controller.geometry, as tol_sim.world builds it): one link per
rigid group of modules, ``base_link`` the core's group (its frame the core's centre, x forward,
z up), and one link ``<joint>_link`` per active hinge, on a revolute joint named as the body's
joints (the names of joint_commands) turning about its module's y axis within +-JOINT_LIMIT.
Every module is a box (visual and collision), coloured by module type; each link's inertial is
the exact mass, centre of mass and inertia tensor of its boxes. Pure Python and numpy.
"""

from __future__ import annotations

import argparse
import math
import re
import sys
import xml.etree.ElementTree as ET
from collections.abc import Iterable
from pathlib import Path

import numpy as np

from tol_controller.body import Body, RobotFileError, load_body, resolve_robot_file
from tol_controller.geometry import COLOURS, Box, Link, layout, local_frame
from tol_controller.limits import JOINT_LIMIT, SERVO_MAX_EFFORT, SERVO_MAX_VELOCITY

BASE_LINK = "base_link"
DEFAULT_NAME = "robot"


# Numbers are written with 15 significant digits (all a double holds reliably: 0.0555, not
# 0.055499999999999994), and rounding noise below ZERO (1e-12 m or rad, or that fraction of a
# link's largest inertia) as 0; both are far below what any URDF tool resolves.
DIGITS = 15
ZERO = 1e-12


def _num(v: float, zero: float = ZERO) -> str:
    v = float(v)
    return "0" if abs(v) < zero else f"{v:.{DIGITS}g}"


def _nums(values: Iterable[float], zero: float = ZERO) -> str:
    return " ".join(_num(v, zero) for v in values)


def rpy(rot: np.ndarray) -> tuple[float, float, float]:
    """URDF roll, pitch, yaw of a rotation matrix: rot = Rz(yaw) Ry(pitch) Rx(roll)."""
    r = np.asarray(rot, dtype=float)
    if abs(r[2, 0]) < 1.0 - 1e-12:
        return (math.atan2(r[2, 1], r[2, 2]), math.atan2(-r[2, 0], math.hypot(r[0, 0], r[1, 0])),
                math.atan2(r[1, 0], r[0, 0]))
    # Pitch +-90 degrees: roll and yaw turn about one axis; put it all in roll (yaw 0).
    if r[2, 0] < 0:
        return math.atan2(r[0, 1], r[1, 1]), math.pi / 2, 0.0
    return math.atan2(-r[0, 1], r[1, 1]), -math.pi / 2, 0.0


def box_inertia(half: np.ndarray, mass: float) -> np.ndarray:
    """Inertia tensor of a solid box about its centre, in the box's frame."""
    a, b, c = (2 * np.asarray(half, dtype=float)) ** 2
    return mass / 12.0 * np.diag([b + c, a + c, a + b])


def inertial(link: Link) -> tuple[float, np.ndarray, np.ndarray]:
    """(mass, centre of mass, inertia tensor about it) of a link's boxes, in the link frame."""
    mass = sum(b.mass for b in link.boxes)
    frames = [local_frame(link, b.pos, b.rot) for b in link.boxes]
    com = sum(b.mass * p for b, (p, _) in zip(link.boxes, frames)) / mass
    tensor = np.zeros((3, 3))
    for b, (p, r) in zip(link.boxes, frames):
        d = p - com
        tensor += r @ box_inertia(b.half, b.mass) @ r.T
        tensor += b.mass * (float(d @ d) * np.eye(3) - np.outer(d, d))
    return mass, com, tensor


def robot_name(name: str) -> str:
    """A robot name safe in any URDF tool: letters, digits, '_' and '-' ('robot' if empty)."""
    cleaned = re.sub(r"[^A-Za-z0-9_-]+", "_", name).strip("_")
    return cleaned or DEFAULT_NAME


def _origin(parent: ET.Element, pos: np.ndarray, rot: np.ndarray) -> None:
    ET.SubElement(parent, "origin", xyz=_nums(pos), rpy=_nums(rpy(rot)))


def _box(parent: ET.Element, tag: str, box: Box, link: Link) -> ET.Element:
    el = ET.SubElement(parent, tag, name=f"module{box.module}_{box.kind}")
    _origin(el, *local_frame(link, box.pos, box.rot))
    geometry = ET.SubElement(el, "geometry")
    ET.SubElement(geometry, "box", size=_nums(2 * box.half))
    return el


def _link(robot: ET.Element, name: str, link: Link) -> None:
    el = ET.SubElement(robot, "link", name=name)
    mass, com, tensor = inertial(link)
    inert = ET.SubElement(el, "inertial")
    ET.SubElement(inert, "origin", xyz=_nums(com), rpy="0 0 0")
    ET.SubElement(inert, "mass", value=_num(mass))
    zero = ZERO * float(np.abs(tensor).max())
    ET.SubElement(inert, "inertia", **{
        f"i{'xyz'[i]}{'xyz'[j]}": _num(tensor[i, j], zero)
        for i, j in ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))})
    for box in link.boxes:
        visual = _box(el, "visual", box, link)
        ET.SubElement(visual, "material", name=box.kind)
    for box in link.boxes:
        _box(el, "collision", box, link)


def to_urdf(body: Body, name: str | None = None) -> str:
    """The URDF (XML text) of a body; the robot is named ``name`` or the body's name."""
    links, joint_links = layout(body)
    robot = ET.Element("robot", name=robot_name(body.name if name is None else name))
    for kind, rgba in COLOURS.items():
        material = ET.SubElement(robot, "material", name=kind)
        ET.SubElement(material, "color", rgba=_nums(rgba))
    # layout gives one link per hinge, in joint order, after the base.
    link_names = [BASE_LINK] * len(links)
    for joint, index in zip(body.joint_names, joint_links, strict=True):
        link_names[index] = f"{joint}_link"
    for link, link_name in zip(links, link_names):
        _link(robot, link_name, link)
    for joint, index in zip(body.joint_names, joint_links):
        link = links[index]
        el = ET.SubElement(robot, "joint", name=joint, type="revolute")
        ET.SubElement(el, "parent", link=link_names[link.parent])
        ET.SubElement(el, "child", link=link_names[index])
        _origin(el, *local_frame(links[link.parent], link.frame_pos, link.frame_rot))
        # A hinge turns about its module's y axis (the child link frame's).
        ET.SubElement(el, "axis", xyz="0 1 0")
        ET.SubElement(el, "limit", lower=_num(-JOINT_LIMIT), upper=_num(JOINT_LIMIT),
                      effort=_num(SERVO_MAX_EFFORT), velocity=_num(SERVO_MAX_VELOCITY))
    ET.indent(robot, space="  ")
    return '<?xml version="1.0"?>\n' + ET.tostring(robot, encoding="unicode") + "\n"


def main(argv: list[str] | None = None) -> None:
    """`urdf BODY`: print (or write to --out) the URDF of a robot file or example (exit 2 on a
    file that cannot be read as a body, or an output that cannot be written)."""
    ap = argparse.ArgumentParser(prog="urdf", description=__doc__.split("\n")[0])
    ap.add_argument("body", help="robot description file (JSON/YAML) or example name")
    ap.add_argument("--out", metavar="FILE", default=None,
                    help="write the URDF to FILE (default: standard output)")
    ap.add_argument("--name", default=None, help="robot name (default: the body's name)")
    args = ap.parse_args(argv)
    try:
        text = to_urdf(load_body(resolve_robot_file(args.body)), name=args.name)
    except (RobotFileError, FileNotFoundError, ValueError) as exc:
        print(f"urdf: {exc}", file=sys.stderr)
        raise SystemExit(2) from None
    if args.out is None:
        sys.stdout.write(text)
        return
    try:
        Path(args.out).write_text(text)
    except OSError as exc:
        print(f"urdf: cannot write {args.out}: {exc.strerror or exc}", file=sys.stderr)
        raise SystemExit(2) from None


if __name__ == "__main__":
    main()
