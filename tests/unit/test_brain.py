"""Unit tests for the CPG brain format (tol_controller.brain).
"""

import json

import numpy as np
import pytest
import yaml

from tol_controller.body import load_body, parse_body, robots_dir
from tol_controller.brain import Brain, BrainError, load_brain, parse_brain


def hinge(**children):
    return {"type": "hinge", "children": children}


def brick(**children):
    return {"type": "brick", "children": children}


# Joints: 0 joint_front (0,1,0), 1 joint_left (-1,0,0), 2 joint_front_front_front (0,3,0).
# Distances: 0-1 2, 0-2 2, 1-2 4 -> pairs (0,1), (0,2). Size 3 + 2 = 5.
THREE = parse_body({"type": "core", "children": {
    "front": hinge(front=brick(front=hinge())), "left": hinge()}}, name="three")
NAMES = ("joint_front", "joint_left", "joint_front_front_front")
W = [0.1, 0.2, 0.3, -0.4, -0.5]

# Spider: 4 joints, all 6 pairs (every hinge 2 cells from every other). Size 10.
SPIDER = parse_body({"type": "core", "children": {
    face: hinge(front=brick()) for face in ("front", "back", "left", "right")}}, name="spider")


def good_dict():
    return {"body": "three", "joints": list(NAMES),
            "pairs": [["joint_front", "joint_left"], ["joint_front", "joint_front_front_front"]],
            "internal": [0.1, 0.2, 0.3], "coupling": [-0.4, -0.5]}


def same(a: Brain, b: Brain) -> bool:
    return (a.joints == b.joints and tuple(a.pairs) == tuple(b.pairs)
            and np.array_equal(a.internal, b.internal) and np.array_equal(a.coupling, b.coupling)
            and a.body_name == b.body_name)


def fit_error(brain: Brain, body=THREE) -> str:
    with pytest.raises(BrainError) as info:
        brain.check_fits(body)
    return str(info.value)


def parse_error(data) -> str:
    with pytest.raises(BrainError) as info:
        parse_brain(data)
    return str(info.value)


# --- sizes and weights ---------------------------------------------------------------------

def test_the_body_fixtures_have_the_hand_counted_joints_and_pairs():
    assert THREE.joint_names == list(NAMES) and THREE.pairs == ((0, 1), (0, 2))
    assert SPIDER.pairs == ((0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3))


def test_size_for_is_joints_plus_pairs():
    assert Brain.size_for(THREE) == 3 + 2
    assert Brain.size_for(SPIDER) == 4 + 6
    assert Brain.size_for(parse_body({"type": "core"})) == 0


@pytest.mark.parametrize(("name", "size"), [("spider", 4 + 6), ("snake", 7 + 11),
                                            ("gecko", 4 + 4)])
def test_size_for_shipped_robots(name, size):
    body = load_body(robots_dir() / f"{name}.json")
    assert Brain.size_for(body) == len(body.joints) + len(body.pairs) == size


def test_from_weights_splits_internal_then_coupling():
    brain = Brain.from_weights(THREE, W)
    assert brain.joints == NAMES
    assert brain.pairs == ((0, 1), (0, 2))
    np.testing.assert_array_equal(brain.internal, [0.1, 0.2, 0.3])
    np.testing.assert_array_equal(brain.coupling, [-0.4, -0.5])
    np.testing.assert_array_equal(brain.weights, W)
    assert brain.body_name == "three"


def test_weights_round_trip_through_from_weights():
    w = np.linspace(-1, 1, Brain.size_for(SPIDER))
    brain = Brain.from_weights(SPIDER, w)
    np.testing.assert_array_equal(brain.weights, w)
    assert same(Brain.from_weights(SPIDER, brain.weights), brain)


def test_from_weights_accepts_any_array_shape_with_the_right_size():
    brain = Brain.from_weights(THREE, np.array(W).reshape(5, 1))
    np.testing.assert_array_equal(brain.weights, W)
    assert brain.internal.dtype == float and brain.internal.shape == (3,)


@pytest.mark.parametrize("count", [0, 4, 6])
def test_from_weights_rejects_wrong_count(count):
    with pytest.raises(BrainError, match=rf"{count} weights for body 'three', which needs 5 "
                                         r"\(3 joints \+ 2 pairs\)"):
        Brain.from_weights(THREE, np.zeros(count))


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_from_weights_rejects_non_finite_weights(bad):
    with pytest.raises(BrainError, match=r"internal\[1\].*finite"):
        Brain.from_weights(THREE, [0.0, bad, 0.0, 0.0, 0.0])
    with pytest.raises(BrainError, match=r"coupling\[0\].*finite"):
        Brain.from_weights(THREE, [0.0, 0.0, 0.0, bad, 0.0])


@pytest.mark.parametrize("pairs", [((1, 0),), ((0, 0),), ((0, 3),), ((-1, 2),)])
def test_brain_rejects_pairs_that_are_not_two_ascending_joint_indices(pairs):
    with pytest.raises(BrainError, match="first < second"):
        Brain(NAMES, pairs, np.zeros(3), np.zeros(1))


# --- dict and file round trips -------------------------------------------------------------

def test_to_dict_writes_names_not_indices():
    assert Brain.from_weights(THREE, W).to_dict() == good_dict()


def test_to_dict_round_trips_through_parse_brain_and_json_text():
    brain = Brain.from_weights(SPIDER, np.linspace(-1, 1, 10))
    assert same(parse_brain(brain.to_dict()), brain)
    assert same(parse_brain(json.loads(json.dumps(brain.to_dict()))), brain)


def test_save_and_load_brain_round_trip(tmp_path):
    path = tmp_path / "spider.brain.json"
    brain = Brain.from_weights(SPIDER, np.linspace(-1, 1, 10))
    brain.save(path, generation=3)
    data = json.loads(path.read_text())
    assert data["generation"] == 3 and data["body"] == "spider"
    loaded = load_brain(path)
    assert same(loaded, brain)
    loaded.check_fits(SPIDER)
    assert same(load_brain(str(path)), brain)


def test_load_brain_reads_yaml(tmp_path):
    path = tmp_path / "three.brain.yaml"
    path.write_text(yaml.safe_dump(good_dict()))
    assert same(load_brain(path), Brain.from_weights(THREE, W))


def test_integer_weights_and_missing_body_name_are_accepted():
    data = good_dict()
    del data["body"]
    data["internal"] = [1, 0, -1]
    brain = parse_brain(data)
    assert brain.body_name == ""
    np.testing.assert_array_equal(brain.internal, [1.0, 0.0, -1.0])
    assert brain.internal.dtype == float


def test_non_string_body_name_is_dropped():
    assert parse_brain({**good_dict(), "body": 7}).body_name == ""


def test_brain_without_joints_is_valid():
    brain = parse_brain({"joints": [], "pairs": [], "internal": [], "coupling": []})
    assert brain.weights.size == 0
    brain.check_fits(parse_body({"type": "core"}))


# --- check_fits ----------------------------------------------------------------------------

def test_check_fits_accepts_the_matching_body():
    Brain.from_weights(THREE, W).check_fits(THREE)
    parse_brain(good_dict()).check_fits(THREE)
    # The body name recorded in the brain is informational, not checked.
    Brain.from_weights(THREE, W).check_fits(parse_body(THREE.to_tree(), name="renamed"))


def test_check_fits_rejects_missing_joints():
    brain = Brain(("joint_front", "joint_left"), ((0, 1),), np.zeros(2), np.zeros(1))
    message = fit_error(brain)
    assert "body 'three'" in message
    assert "joints missing joint_front_front_front" in message


def test_check_fits_rejects_extra_joints():
    brain = Brain(NAMES + ("joint_right",), ((0, 1), (0, 2)), np.zeros(4), np.zeros(2))
    assert "joints not in the body joint_right" in fit_error(brain)


def test_check_fits_names_missing_and_extra_joints_together():
    brain = Brain(("joint_front", "joint_left", "joint_back"), ((0, 1), (0, 2)), np.zeros(3),
                  np.zeros(2))
    assert "missing joint_front_front_front; not in the body joint_back" in fit_error(brain)


def test_check_fits_rejects_different_joint_order():
    brain = Brain(("joint_left", "joint_front", "joint_front_front_front"), ((0, 1), (1, 2)),
                  np.zeros(3), np.zeros(2))
    assert ("order differs (body: joint_front, joint_left, joint_front_front_front)"
            in fit_error(brain))


def test_check_fits_rejects_a_missing_pair():
    brain = Brain(NAMES, ((0, 1),), np.zeros(3), np.zeros(1))
    assert "neighbour pairs missing joint_front-joint_front_front_front" in fit_error(brain)


def test_check_fits_rejects_a_pair_that_is_not_neighbours():
    # joint_left (-1,0,0) and joint_front_front_front (0,3,0) are 4 apart.
    brain = Brain(NAMES, ((0, 1), (0, 2), (1, 2)), np.zeros(3), np.zeros(3))
    assert ("not neighbours in the body joint_left-joint_front_front_front"
            in fit_error(brain))


def test_check_fits_rejects_swapped_pairs():
    brain = Brain(NAMES, ((0, 1), (1, 2)), np.zeros(3), np.zeros(2))
    message = fit_error(brain)
    assert "missing joint_front-joint_front_front_front" in message
    assert "not neighbours in the body joint_left-joint_front_front_front" in message


def test_check_fits_rejects_pairs_in_a_different_order():
    brain = Brain(NAMES, ((0, 2), (0, 1)), np.zeros(3), np.zeros(2))
    assert "neighbour pairs order differs from the body's" in fit_error(brain)


def test_check_fits_rejects_a_brain_for_another_body():
    assert "joints missing joint_back, joint_right" in fit_error(Brain.from_weights(THREE, W),
                                                                  SPIDER)


# --- parse_brain errors --------------------------------------------------------------------

@pytest.mark.parametrize("data", [[], None, "brain", 3])
def test_parse_brain_rejects_non_mapping(data):
    assert "expected a mapping" in parse_error(data)


@pytest.mark.parametrize("key", ["joints", "pairs", "internal", "coupling"])
def test_parse_brain_rejects_missing_key(key):
    data = good_dict()
    del data[key]
    assert f"missing key '{key}'" in parse_error(data)


@pytest.mark.parametrize("joints", ["joint_front", [1, 2, 3], {"joint_front": 0}, None])
def test_parse_brain_rejects_joints_that_are_not_a_list_of_names(joints):
    assert "joints must be a list of joint names" in parse_error({**good_dict(), "joints": joints})


def test_parse_brain_rejects_duplicate_joint_names():
    data = {**good_dict(), "joints": ["joint_front", "joint_left", "joint_front"]}
    assert "duplicate" in parse_error(data)


def test_parse_brain_rejects_pairs_naming_unknown_joints():
    data = good_dict()
    data["pairs"][1] = ["joint_front", "joint_top"]
    assert "pairs[1] names unknown joint 'joint_top'" in parse_error(data)


@pytest.mark.parametrize("pair", [["joint_front"], ["joint_front", "joint_left", "joint_left"],
                                  "joint_front", {"joint_front": "joint_left"}, None])
def test_parse_brain_rejects_pairs_that_are_not_two_names(pair):
    data = good_dict()
    data["pairs"][0] = pair
    assert "pairs[0] must be [joint, joint]" in parse_error(data)


def test_parse_brain_rejects_pairs_that_are_not_a_list():
    assert "pairs must be a list" in parse_error({**good_dict(), "pairs": "none"})


@pytest.mark.parametrize("pair", [["joint_left", "joint_front"], ["joint_left", "joint_left"]])
def test_parse_brain_rejects_reversed_or_self_pairs(pair):
    data = good_dict()
    data["pairs"][0] = pair
    assert "first < second" in parse_error(data)


@pytest.mark.parametrize(("key", "text", "shown"), [
    ("internal", "NaN", "nan"), ("internal", "Infinity", "inf"),
    ("coupling", "-Infinity", "-inf")])
def test_load_brain_rejects_non_finite_weights_in_json(tmp_path, key, text, shown):
    # Python's json reads NaN/Infinity literals as floats; the brain must refuse them.
    data = good_dict()
    data[key][1] = "@@"
    path = tmp_path / "bad.brain.json"
    path.write_text(json.dumps(data).replace('"@@"', text))
    with pytest.raises(BrainError) as info:
        load_brain(path)
    assert f"{key}[1] is {shown} (weights must be finite)" in str(info.value)
    assert str(path) in str(info.value)


def test_load_brain_rejects_non_finite_weights_in_yaml(tmp_path):
    path = tmp_path / "bad.brain.yaml"
    path.write_text(yaml.safe_dump(good_dict()).replace("- 0.2", "- .nan"))
    with pytest.raises(BrainError, match=r"internal\[1\] is nan"):
        load_brain(path)


@pytest.mark.parametrize("key", ["internal", "coupling"])
@pytest.mark.parametrize("value", ["0.5", None, True, [0.5], {"w": 0.5}])
def test_parse_brain_rejects_non_numeric_weights(key, value):
    data = good_dict()
    data[key][0] = value
    assert f"{key} must be a list of numbers" in parse_error(data)


@pytest.mark.parametrize("key", ["internal", "coupling"])
def test_parse_brain_rejects_weights_that_are_not_a_list(key):
    assert f"{key} must be a list of numbers" in parse_error({**good_dict(), key: 0.5})


def test_parse_brain_rejects_internal_count_not_matching_joints():
    assert "2 internal weights for 3 joints" in parse_error({**good_dict(), "internal": [0, 0]})
    assert "4 internal weights for 3 joints" in parse_error(
        {**good_dict(), "internal": [0, 0, 0, 0]})


def test_parse_brain_rejects_coupling_count_not_matching_pairs():
    assert "1 coupling weights for 2 neighbour pairs" in parse_error(
        {**good_dict(), "coupling": [0.0]})


def test_load_brain_error_names_the_file(tmp_path):
    path = tmp_path / "short.brain.json"
    path.write_text(json.dumps({**good_dict(), "coupling": []}))
    with pytest.raises(BrainError) as info:
        load_brain(path)
    assert str(info.value).endswith(f"(in {path})")


# --- edge cases found in review -------------------------------------------------------------

@pytest.mark.parametrize("name", [["joint_front"], {"j": 1}])
def test_unhashable_pair_entry_is_a_brain_error(name):
    """Regression: pair entries are looked up with `name not in index`
    without checking they are strings, so a list or mapping inside a pair (easy in YAML)
    raises TypeError: unhashable type, not a BrainError."""
    data = good_dict()
    data["pairs"][0] = [name, "joint_left"]
    with pytest.raises(BrainError):
        parse_brain(data)


def test_huge_integer_weight_is_a_brain_error():
    """Regression: math.isfinite(int) converts to float, so a JSON integer
    literal beyond float range (e.g. 1 followed by 400 zeros) raises OverflowError, not a
    BrainError. (1e400 is fine: json reads it as inf, which is reported.)"""
    data = json.loads(json.dumps(good_dict()).replace("0.2", "1" + "0" * 400))
    assert isinstance(data["internal"][1], int)
    with pytest.raises(BrainError):
        parse_brain(data)
