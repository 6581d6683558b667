"""Unit tests for the body/brain <-> tol_msgs conversions (tol_controller.messages)."""

import numpy as np
import pytest
from builtin_interfaces.msg import Time as TimeMsg
from support import random_brain
from tol_msgs.msg import Body as BodyMsg
from tol_msgs.msg import Brain as BrainMsg
from tol_msgs.msg import Module as ModuleMsg

from tol_controller.body import BodyError, load_body, parse_body, robots_dir
from tol_controller.brain import BrainError
from tol_controller.messages import (
    body_from_msg,
    body_to_msg,
    brain_from_msg,
    brain_to_msg,
    stamp,
    stamp_seconds,
)

ROBOTS = ("spider", "snake", "gecko")
BODIES = {name: load_body(robots_dir() / f"{name}.json") for name in ROBOTS}


def module(parent, face, mtype, rotation=0):
    return ModuleMsg(parent=parent, face=face, type=mtype, rotation=rotation)


def good_modules():
    """core -> front hinge -> front brick, and a left hinge on the core (breadth-first)."""
    return [module(-1, "", "core"), module(0, "front", "hinge", 90),
            module(0, "left", "hinge"), module(1, "front", "brick")]


def body_error(modules, name="test") -> BodyError:
    with pytest.raises(BodyError) as info:
        body_from_msg(BodyMsg(name=name, modules=modules))
    return info.value


# -- bodies -------------------------------------------------------------------------------


@pytest.mark.parametrize("robot", ROBOTS)
def test_body_round_trips_through_its_message(robot):
    body = BODIES[robot]
    msg = body_to_msg(body)
    assert msg.name == robot
    assert len(msg.modules) == len(body.modules)
    assert (msg.modules[0].parent, msg.modules[0].type) == (-1, "core")
    back = body_from_msg(msg)
    assert back == body
    assert back.name == body.name
    assert back.joint_names == body.joint_names
    assert back.pairs == body.pairs
    assert list(back.sides) == list(body.sides)


def test_a_hand_written_message_gives_the_body_of_the_same_tree():
    tree = {"type": "core", "children": {
        "front": {"type": "hinge", "rotation": 90,
                  "children": {"front": {"type": "brick", "rotation": 0, "children": {}}}},
        "left": {"type": "hinge", "rotation": 0, "children": {}}}}
    body = body_from_msg(BodyMsg(name="hand", modules=good_modules()))
    assert body == parse_body(tree)
    assert body.name == "hand"
    assert body.joint_names == ["joint_front", "joint_left"]


def test_an_empty_message_is_refused():
    assert body_error([]).path == "modules"


@pytest.mark.parametrize("parent", [4, 3, -1, -2])
def test_a_bad_parent_index_is_refused_naming_the_module(parent):
    # modules[3] may only name modules[0..2] as its parent (3 = itself, 4 = later).
    modules = good_modules()
    modules[3] = module(parent, "front", "brick")
    err = body_error(modules)
    assert err.path == "modules[3].parent"
    assert "0..2" in str(err)


def test_a_face_used_twice_is_refused_naming_the_module():
    modules = [*good_modules(), module(0, "left", "brick")]  # core's left face is taken
    err = body_error(modules)
    assert err.path == "modules[4].face"
    assert "'left'" in str(err) and "used twice" in str(err)


@pytest.mark.parametrize("first", [module(-1, "", "brick"), module(0, "", "core"),
                                   module(-1, "", "hinge")])
def test_modules_0_must_be_the_core(first):
    modules = good_modules()
    modules[0] = first
    assert body_error(modules).path == "modules[0]"


def test_an_unknown_module_type_is_refused_naming_where():
    modules = good_modules()
    modules[2] = module(0, "left", "wheel")
    err = body_error(modules)
    # Found by parse_body on the rebuilt tree: modules[2] is the core's left child.
    assert err.path in ("modules[2]", "modules[2].type", "children.left.type")
    assert "wheel" in str(err)


def test_a_second_core_is_refused():
    modules = good_modules()
    modules[3] = module(1, "front", "core")
    assert "one core" in str(body_error(modules))


@pytest.mark.parametrize(("face", "parent"), [("back", 1), ("sideways", 0)])
def test_a_face_the_parent_does_not_have_is_refused(face, parent):
    # A hinge (modules[1]) has only a front face; no module has a 'sideways' face.
    modules = good_modules()
    modules[3] = module(parent, face, "brick")
    err = body_error(modules)
    assert f"no face {face!r}" in str(err)


def test_a_bad_rotation_is_refused():
    modules = good_modules()
    modules[1] = module(0, "front", "hinge", 45)
    assert "rotation" in str(body_error(modules))


# -- brains -------------------------------------------------------------------------------


@pytest.mark.parametrize("robot", ROBOTS)
def test_brain_round_trips_through_its_message(robot):
    body = BODIES[robot]
    brain = random_brain(body, 11)
    msg = brain_to_msg(brain)
    assert list(msg.joints) == body.joint_names
    assert len(msg.pair_first) == len(msg.pair_second) == len(body.pairs)
    back = brain_from_msg(msg)
    assert back.joints == brain.joints
    assert tuple(back.pairs) == tuple(brain.pairs)
    np.testing.assert_array_equal(back.internal, brain.internal)   # float64 both ways: exact
    np.testing.assert_array_equal(back.coupling, brain.coupling)
    back.check_fits(body)


def test_mismatched_pair_arrays_are_a_brain_error():
    msg = brain_to_msg(random_brain(BODIES["spider"], 0))
    msg.pair_second = list(msg.pair_second)[:-1]
    with pytest.raises(BrainError, match="pair_first"):
        brain_from_msg(msg)


def test_a_coupling_count_that_does_not_match_the_pairs_is_a_brain_error():
    msg = brain_to_msg(random_brain(BODIES["spider"], 0))
    msg.coupling = list(msg.coupling)[:-1]
    with pytest.raises(BrainError, match="coupling"):
        brain_from_msg(msg)


def test_an_internal_count_that_does_not_match_the_joints_is_a_brain_error():
    msg = brain_to_msg(random_brain(BODIES["spider"], 0))
    msg.internal = [*msg.internal, 0.5]
    with pytest.raises(BrainError, match="internal"):
        brain_from_msg(msg)


@pytest.mark.parametrize(("first", "second"), [(1, 0), (2, 2), (0, 9)])
def test_a_pair_that_is_not_two_joints_in_order_is_a_brain_error(first, second):
    msg = BrainMsg(joints=["a", "b", "c"], internal=[0.1, 0.2, 0.3], pair_first=[first],
                   pair_second=[second], coupling=[0.5])
    with pytest.raises(BrainError, match="pair 0"):
        brain_from_msg(msg)


def test_a_non_finite_weight_is_a_brain_error():
    msg = brain_to_msg(random_brain(BODIES["spider"], 0))
    msg.internal = [float("nan"), *list(msg.internal)[1:]]
    with pytest.raises(BrainError, match="finite"):
        brain_from_msg(msg)


# -- time stamps --------------------------------------------------------------------------


def test_stamp_splits_seconds_and_nanoseconds():
    # 1.375 s = 1 s + 375,000,000 ns; -0.125 s = -1 s + 875,000,000 ns (nanosec >= 0).
    assert stamp(1.375) == TimeMsg(sec=1, nanosec=375_000_000)
    assert stamp(0.0) == TimeMsg(sec=0, nanosec=0)
    assert stamp(-0.125) == TimeMsg(sec=-1, nanosec=875_000_000)


def test_stamp_round_trips_exactly_for_whole_control_steps():
    # 0.125 s control steps are exact in binary and in nanoseconds (125,000,000 ns).
    steps = [*range(-1000, 20_001), 10**6 - 1, 10**8 + 7, 8 * 86_400 * 365 * 10]
    wrong = [k for k in steps if stamp_seconds(stamp(0.125 * k)) != 0.125 * k]
    assert wrong == []
