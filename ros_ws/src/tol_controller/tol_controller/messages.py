"""Conversions between bodies/brains and their tol_msgs messages (no rclpy needed).

A body message is the tree flattened breadth-first; converting back rebuilds the tree and
parses it with body.parse_body, so a message is validated exactly like a file.
"""

from __future__ import annotations

from builtin_interfaces.msg import Time as TimeMsg
from tol_msgs.msg import Body as BodyMsg
from tol_msgs.msg import Brain as BrainMsg
from tol_msgs.msg import Module as ModuleMsg

from tol_controller.body import Body, parse_body, tree_from_modules
from tol_controller.brain import Brain, brain_from_fields


def stamp(seconds: float) -> TimeMsg:
    """builtin_interfaces/Time of a time in seconds (exact to the nanosecond)."""
    ns = int(round(seconds * 1e9))
    return TimeMsg(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def stamp_seconds(t: TimeMsg) -> float:
    return t.sec + t.nanosec * 1e-9


def body_to_msg(body: Body) -> BodyMsg:
    msg = BodyMsg(name=body.name)
    msg.modules = [ModuleMsg(parent=m.parent, face=m.face, type=m.type, rotation=m.rotation)
                   for m in body.modules]
    return msg


def body_from_msg(msg: BodyMsg) -> Body:
    """Rebuild and validate a body; BodyError names the offending module (modules[k])."""
    return parse_body(tree_from_modules(msg.modules), name=msg.name)


def brain_to_msg(brain: Brain) -> BrainMsg:
    return BrainMsg(
        joints=list(brain.joints),
        internal=[float(v) for v in brain.internal],
        pair_first=[int(i) for i, _ in brain.pairs],
        pair_second=[int(j) for _, j in brain.pairs],
        coupling=[float(v) for v in brain.coupling],
    )


def brain_from_msg(msg: BrainMsg) -> Brain:
    """Rebuild and validate a brain (tol_controller.brain.brain_from_fields)."""
    return brain_from_fields(msg.joints, msg.internal, msg.pair_first, msg.pair_second,
                             msg.coupling)
