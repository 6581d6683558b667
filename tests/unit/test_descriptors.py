"""Unit tests for tol_evolution.run.descriptors on hand-drawn bodies.

Grid (tol_controller.body): the core at (0, 0), its front face at (0, 1), back (0, -1), left
(-1, 0), right (1, 0); a child continues in the direction it faces. Drawings: y up (front),
x right; C = core, B = brick, H = hinge. m = modules including the core, l_max = m - 1 for
m < 6, else 2 floor((m - 6)/3) + (m - 6) mod 3 + 4; branching limit floor((m - 2)/3).
"""

import json

import pytest
from support import brick, core, hinge

from tol_controller.body import load_body, parse_body, resolve_robot_file
from tol_evolution.cli.describe import main
from tol_evolution.run.descriptors import (
    NO_OFF_AXIS_SYMMETRY,
    branching_limit,
    describe,
    limb_limit,
    mirror_symmetry,
)

KEYS = ("size", "bricks", "hinges", "proportion", "limbs", "symmetry", "branching")


def chain(n: int, kind=brick):
    """n modules in a row, each on the front face of the one before."""
    return kind() if n == 1 else kind(front=chain(n - 1, kind))


def snake(m: int):
    """Core + a straight front chain: m modules along the y axis, one leaf."""
    return core() if m == 1 else core(front=chain(m - 1))


def summary(tree) -> dict:
    d = describe(parse_body(tree))
    return {k: d[k] for k in KEYS}


def cells(tree) -> set:
    return {m.cell for m in parse_body(tree).modules}


def approx(**values):
    return pytest.approx(values)


# --- hand-drawn bodies ---------------------------------------------------------------------

def test_lone_core():
    # One cell: 1 x 1, no leaves and l_max = 0 -> limbs 0; no module off either mirror axis
    # -> symmetry = NO_OFF_AXIS_SYMMETRY = 0 (the authors); m < 5 -> branching 0.
    d = describe(parse_body(core()))
    assert {k: d[k] for k in KEYS} == approx(size=1, bricks=0, hinges=0, proportion=1.0,
                                             limbs=0.0, symmetry=0.0, branching=0.0)
    assert (d["width"], d["length"], d["height"], d["leaves"]) == (1, 1, 1, 0)


def test_core_with_one_brick():
    #   B      cells (0,0), (0,1): 1 x 2 -> proportion 0.5; one leaf, l_max(2) = 1 -> 1.0;
    #   C      mirror x -> -x: no off-axis module (0); y -> -y: (0,1) -> (0,-1) empty (0).
    assert summary(core(front=brick())) == approx(size=2, bricks=1, hinges=0, proportion=0.5,
                                                  limbs=1.0, symmetry=0.0, branching=0.0)


def test_straight_snake_of_8():
    # Cells (0,0)..(0,7): 1 x 8 -> 0.125; one leaf, l_max(8) = 2*0 + 2 + 4 = 6 -> 1/6;
    # branching limit floor(6/3) = 2, no full module -> 0. Hinges and bricks alternate:
    # H B H B H B H -> 4 hinges, 3 bricks.
    tree = core(front=hinge(front=brick(front=hinge(front=brick(front=hinge(front=brick(
        front=hinge())))))))
    assert summary(tree) == approx(size=8, bricks=3, hinges=4, proportion=0.125,
                                   limbs=1 / 6, symmetry=0.0, branching=0.0)


def test_snake_symmetry_counts_a_mirror_without_off_axis_modules_as_chosen():
    # Along y every module has x = 0: mirror x -> -x has nothing to compare. By default (the
    # authors) that mirror scores 0, and y -> -y scores 0 of 7; with 1.0 the snake is perfect.
    body = parse_body(snake(8))
    assert NO_OFF_AXIS_SYMMETRY == 0.0
    assert describe(body)["symmetry"] == 0.0
    assert describe(body, no_off_axis_symmetry=1.0)["symmetry"] == 1.0
    assert describe(body, no_off_axis_symmetry=1.0)["mirror_y"] == 0.0


def test_plus_of_9_like_a_spider():
    #     B          core + 4 arms of 2 bricks: 5 x 5 -> 1.0; 4 leaves, l_max(9) = 2*1 + 0 + 4
    #     B          = 6 -> 4/6; every off-axis module is mirrored both ways -> 1.0; the core
    # B B C B B      uses all 4 faces: 1 / floor(7/3) = 1/2.
    #     B
    #     B
    arm = chain(2)
    tree = core(front=arm, back=arm, left=arm, right=arm)
    assert summary(tree) == approx(size=9, bricks=8, hinges=0, proportion=1.0, limbs=4 / 6,
                                   symmetry=1.0, branching=0.5)


def test_l_shape():
    #   B B      cells (0,1), (0,2), (0,3), (1,3): x 0..1, y 0..3 -> 2/4 = 0.5; one leaf (1,3),
    #   B        l_max(5) = 4 -> 0.25. Mirror x: off-axis (1,3) -> (-1,3) empty: 0/1.
    #   B        Mirror y: (0,1), (0,2), (0,3), (1,3), none mirrored: 0/4. Branching limit 1,
    #   C        no full module -> 0.
    tree = core(front=brick(front=brick(front=brick(right=brick()))))
    assert cells(tree) == {(0, 0, 0), (0, 1, 0), (0, 2, 0), (0, 3, 0), (1, 3, 0)}
    assert summary(tree) == approx(size=5, bricks=4, hinges=0, proportion=0.5, limbs=0.25,
                                   symmetry=0.0, branching=0.0)


def test_asymmetric_body():
    #     B          cells (-1,0), (1,0), (2,0), (0,1): x -1..2, y 0..1 -> 2/4 = 0.5;
    #   B C B B      leaves (-1,0), (2,0), (0,1): 3 / l_max(5) = 4 -> 0.75.
    #                Mirror x: off-axis (-1,0), (1,0), (2,0); (2,0) -> (-2,0) empty: 2/3.
    #                Mirror y: (0,1) -> (0,-1) empty: 0. The core uses 3 faces: branching 0.
    tree = core(left=brick(), right=brick(front=brick()), front=brick())
    d = describe(parse_body(tree))
    assert {k: d[k] for k in KEYS} == approx(size=5, bricks=4, hinges=0, proportion=0.5,
                                             limbs=0.75, symmetry=2 / 3, branching=0.0)
    assert (d["mirror_x"], d["mirror_y"]) == pytest.approx((2 / 3, 0.0))


def test_ten_modules_with_a_fully_branched_brick_and_a_partial_core():
    #     B          A = (0,1) uses front, left and right: fully branched. The core uses front
    #     B          and back only. m = 10: branching 1 / floor(8/3) = 1/2.
    # B B A B B      Leaves (0,4), (-2,1), (2,1), (0,-1): 4 / l_max(10) = 2*1 + 1 + 4 = 7.
    #     C          x -2..2, y -1..4 -> 5/6. Mirror x: all 4 off-axis modules mirrored -> 1.
    #     B
    tree = core(front=brick(front=brick(front=brick(front=brick())), left=brick(front=brick()),
                            right=brick(front=brick())),
                back=brick())
    d = describe(parse_body(tree))
    assert {k: d[k] for k in KEYS} == approx(size=10, bricks=9, hinges=0, proportion=5 / 6,
                                             limbs=4 / 7, symmetry=1.0, branching=0.5)
    assert d["branching_modules"] == 1


def test_ten_modules_with_a_fully_branched_brick_and_a_full_core():
    #     B          A = (0,1) and the core both use every face: 2 / floor(8/3) = 1.0.
    #     B          Leaves (-1,1), (1,1), (-1,0), (1,0), (0,3), (0,-2): 6/7.
    #   B A B        x -1..1, y -2..3 -> 3/6. Mirror x: 4 of 4 -> 1. Mirror y: (0,1)~(0,-1),
    #   B C B        (0,2)~(0,-2) mirrored; (0,3), (-1,1), (1,1) not -> 4/7. Max: 1.
    #     B
    #     B
    tree = core(front=brick(front=brick(front=brick()), left=brick(), right=brick()),
                back=brick(front=brick()), left=brick(), right=brick())
    d = describe(parse_body(tree))
    assert {k: d[k] for k in KEYS} == approx(size=10, bricks=9, hinges=0, proportion=0.5,
                                             limbs=6 / 7, symmetry=1.0, branching=1.0)
    assert (d["mirror_x"], d["mirror_y"], d["branching_modules"]) == pytest.approx((1, 4 / 7, 2))


def test_front_back_body_is_symmetric_about_the_other_mirror():
    #   B      Mirror y -> -y: (0,1) and (0,-1) map onto each other -> 1 (mirror x has no
    #   C      off-axis module). 1 x 3 -> 1/3; 2 leaves / l_max(3) = 2 -> 1.
    #   B
    d = describe(parse_body(core(front=brick(), back=brick())))
    assert (d["symmetry"], d["mirror_y"], d["proportion"], d["limbs"]) == pytest.approx(
        (1.0, 1.0, 1 / 3, 1.0))


# --- limbs: both branches of l_max and every residue of (m - 6) mod 3 ----------------------

@pytest.mark.parametrize(("m", "expected"), [
    (1, 0), (2, 1), (3, 2), (4, 3), (5, 4),  # m - 1
    (6, 4), (7, 5), (8, 6),  # 2*0 + (0, 1, 2) + 4
    (9, 6), (10, 7), (11, 8),  # 2*1 + (0, 1, 2) + 4
    (12, 8), (13, 9),  # 2*2 + (0, 1) + 4
])
def test_limb_limit_follows_the_authors_formula(m, expected):
    assert limb_limit(m) == expected


@pytest.mark.parametrize(("m", "l_max"), [(2, 1), (3, 2), (4, 3), (5, 4), (6, 4), (7, 5),
                                          (8, 6)])
def test_a_snake_has_one_limb_of_l_max(m, l_max):
    assert describe(parse_body(snake(m)))["limbs"] == pytest.approx(1 / l_max)


# The densest bodies reach l_max exactly, one per residue of (m - 6) mod 3:
#   m = 6: core + 4 bricks, the front one extended: leaves back, left, right, (0,2) = 4.
#   m = 7: the front brick carries left and right: leaves 5 (the front brick is inner).
#   m = 8: the front brick carries front, left and right: leaves 6.
DENSE = {
    6: core(front=brick(front=brick()), back=brick(), left=brick(), right=brick()),
    7: core(front=brick(left=brick(), right=brick()), back=brick(), left=brick(), right=brick()),
    8: core(front=brick(front=brick(), left=brick(), right=brick()), back=brick(), left=brick(),
            right=brick()),
}


@pytest.mark.parametrize("m", sorted(DENSE))
def test_the_densest_body_of_each_residue_has_limbs_1(m):
    d = describe(parse_body(DENSE[m]))
    assert d["size"] == m
    assert d["leaves"] == limb_limit(m)
    assert d["limbs"] == 1.0


# --- branching -----------------------------------------------------------------------------

@pytest.mark.parametrize(("m", "expected"), [(1, 0), (4, 0), (5, 1), (7, 1), (8, 2), (10, 2),
                                             (11, 3)])
def test_branching_limit_is_floor_of_m_minus_2_over_3_from_5_modules(m, expected):
    assert branching_limit(m) == expected


def test_a_core_using_all_four_faces_is_fully_branched():
    # m = 5: 1 / floor(3/3) = 1. With hinges instead of bricks the core still counts.
    assert describe(parse_body(core(front=brick(), back=brick(), left=brick(),
                                    right=brick())))["branching"] == 1.0
    assert describe(parse_body(core(front=hinge(), back=hinge(), left=hinge(),
                                    right=hinge())))["branching"] == 1.0


def test_small_bodies_and_hinges_never_branch():
    # m = 4 < 5: 0 even with a full brick; a hinge's one face used is not branching.
    assert describe(parse_body(core(front=brick(front=brick(), left=brick()))))["branching"] == 0
    d = describe(parse_body(core(front=chain(5, hinge))))
    assert (d["hinges"], d["branching"], d["branching_modules"]) == (5, 0.0, 0)


def test_a_brick_with_two_of_three_faces_is_not_fully_branched():
    # m = 6, limit 1: the front brick uses left and right only; the core uses 2 faces -> 0.
    tree = core(front=brick(left=brick(), right=brick()), back=brick(front=brick()))
    assert describe(parse_body(tree))["branching"] == 0.0


# --- symmetry ------------------------------------------------------------------------------

def test_mirror_symmetry_on_cell_sets():
    # {(1,0), (-1,0), (2,0)}: about x -> -x, 2 of 3 mirrored; about y -> -y none off-axis.
    shape = {(0, 0, 0), (1, 0, 0), (-1, 0, 0), (2, 0, 0)}
    assert mirror_symmetry(shape, 0) == pytest.approx(2 / 3)
    assert mirror_symmetry(shape, 1) == 0.0
    assert mirror_symmetry(shape, 1, no_off_axis=1.0) == 1.0
    # z is kept: (1,0,1) mirrors to (-1,0,1), not to (-1,0,0).
    assert mirror_symmetry({(1, 0, 1), (-1, 0, 0)}, 0) == 0.0


def swap_sides(tree):
    """The tree with left and right exchanged on this module and every module below it."""
    kids = tree["children"]
    swapped = {{"left": "right", "right": "left"}.get(f, f): swap_sides(c)
               for f, c in kids.items()}
    return {**tree, "children": swapped}


def mirror_x(tree):
    """The body mirrored x -> -x: left and right exchanged everywhere."""
    kids = swap_sides(tree)["children"]
    return core(**kids)


def mirror_y(tree):
    """The body mirrored y -> -y: the core's front and back exchanged, left and right below."""
    faces = {"front": "back", "back": "front"}
    return core(**{faces.get(f, f): swap_sides(c) for f, c in tree["children"].items()})


ASYMMETRIC = core(left=brick(front=brick(left=brick())), right=brick(front=brick()),
                  front=hinge(front=brick(right=brick(), front=brick())), back=brick())


def test_mirror_images_have_the_same_descriptors():
    # Cells with negative coordinates are plain set members: no wrapped indices.
    for mirror, flip in ((mirror_x, lambda c: (-c[0], c[1], c[2])),
                         (mirror_y, lambda c: (c[0], -c[1], c[2]))):
        image = mirror(ASYMMETRIC)
        assert cells(image) == {flip(c) for c in cells(ASYMMETRIC)}
        assert describe(parse_body(image)) == describe(parse_body(ASYMMETRIC))


def test_a_mirrored_pair_scores_more_symmetry_than_its_half():
    half = core(right=brick(front=brick(left=brick())))
    whole = core(right=half["children"]["right"], left=swap_sides(half)["children"]["left"])
    assert describe(parse_body(half))["symmetry"] == 0.0
    assert describe(parse_body(whole))["symmetry"] == 1.0


# --- proportion and extras -----------------------------------------------------------------

def test_proportion_uses_the_x_y_rectangle_and_height_the_z_extent():
    # A brick rolled 90 deg turns its left face up: its child sits at (0, 1, 1). x-y: 1 x 2 ->
    # 0.5; z 0..1 -> height 2.
    tree = core(front=brick(rotation=90, left=brick()))
    assert (0, 1, 1) in cells(tree)
    d = describe(parse_body(tree))
    assert (d["width"], d["length"], d["height"], d["proportion"]) == (1, 2, 2, 0.5)


# --- shipped examples ----------------------------------------------------------------------

def test_spider():
    # Core + 4 legs hinge-brick (left/right hinges at 90 deg: vertical axes): the plus of 9.
    d = describe(load_body(resolve_robot_file("spider")))
    assert d == approx(size=9, bricks=4, hinges=4, proportion=1.0, limbs=4 / 6, symmetry=1.0,
                       branching=0.5, width=5, length=5, height=1, leaves=4,
                       branching_modules=1, joints_vertical=2, mirror_x=1.0, mirror_y=1.0)


def test_snake():
    # Core + 7 hinges + a brick along y: 1 x 9; 1/6 limbs; no mirror scores (default 0).
    # Rolls add up: 0, 90, 180, 270, 360, 450, 540 deg -> vertical axes at 90, 270, 450.
    d = describe(load_body(resolve_robot_file("snake")))
    assert d == approx(size=9, bricks=1, hinges=7, proportion=1 / 9, limbs=1 / 6, symmetry=0.0,
                       branching=0.0, width=1, length=9, height=1, leaves=1,
                       branching_modules=0, joints_vertical=3, mirror_x=0.0, mirror_y=0.0)


def test_gecko():
    # B H C H B      The core's left and right legs; its back brick carries two more legs
    # B H B H B      (the back brick faces -y, so its left face points to +x).
    # x -2..2, y -1..0 -> 2/5; 4 brick leaves / l_max(10) = 7; mirror x: 8 of 8 -> 1;
    # mirror y: the 5 modules at y = -1 have nothing at y = 1 -> 0; the core (3 faces) and
    # the back brick (2 faces) are not full -> branching 0.
    d = describe(load_body(resolve_robot_file("gecko")))
    assert d == approx(size=10, bricks=5, hinges=4, proportion=0.4, limbs=4 / 7, symmetry=1.0,
                       branching=0.0, width=5, length=2, height=1, leaves=4,
                       branching_modules=0, joints_vertical=2, mirror_x=1.0, mirror_y=0.0)


# --- purity --------------------------------------------------------------------------------

def test_describe_keeps_no_state_between_calls(example_body):
    first = describe(example_body)
    first["size"] = -1
    assert describe(example_body) == describe(example_body)
    assert describe(example_body)["size"] == len(example_body.modules)


def test_describing_one_body_then_another_gives_the_second_bodys_values():
    plus = parse_body(core(front=chain(2), back=chain(2), left=chain(2), right=chain(2)))
    line = parse_body(snake(8))
    alone = describe(line)
    describe(plus)
    after = describe(line)
    assert after == alone
    assert (after["size"], after["symmetry"], after["branching"]) == (8, 0.0, 0.0)


def test_no_off_axis_symmetry_must_be_a_fraction():
    with pytest.raises(ValueError, match="no_off_axis_symmetry"):
        describe(parse_body(core()), no_off_axis_symmetry=2.0)


# --- describe BODY -------------------------------------------------------------------------

def test_main_prints_the_descriptors_as_json(capsys):
    main(["spider"])
    out = capsys.readouterr().out
    assert json.loads(out) == describe(load_body(resolve_robot_file("spider")))
    assert out.endswith("\n") and out.count("\n") == 1


def test_main_reads_a_file_and_takes_the_symmetry_option(tmp_path, capsys):
    path = tmp_path / "line.yaml"
    path.write_text("type: core\nchildren:\n  front: {type: brick, children: {}}\n")
    main([str(path), "--indent", "2", "--no-off-axis-symmetry", "1"])
    d = json.loads(capsys.readouterr().out)
    assert (d["size"], d["symmetry"]) == (2, 1.0)


@pytest.mark.parametrize(("content", "message"), [
    ("{", "invalid JSON"),
    ('{"type": "wheel"}', "unknown module type"),
    (None, "no robot file"),
])
def test_main_exits_2_on_a_bad_robot_file(tmp_path, capsys, content, message):
    path = tmp_path / "bad.json"
    if content is not None:
        path.write_text(content)
    with pytest.raises(SystemExit) as info:
        main([str(path)])
    assert info.value.code == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err.startswith("describe: ") and message in captured.err
