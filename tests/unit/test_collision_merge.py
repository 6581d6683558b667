"""The merged collision geometry (PhysicsSettings.merge_collision_boxes, tol_sim.world's
merged_boxes): fewer boxes covering exactly the volume of the module boxes they replace, with
the links' masses, inertia and visual shapes unchanged, and off by default.

Bodies: a brick chain and a brick cross (whose bricks merge), the four examples and bodies of
random initial genomes.
"""

import numpy as np
import pybullet as pb
import pytest

from tol_controller.body import load_body, parse_body, robots_dir
from tol_controller.geometry import layout, local_frame
from tol_evolution.genome.decode import decode_body, initial_body_genome
from tol_sim.world import PhysicsSettings, World, merged_boxes


def _brick(children=None, rotation=0):
    return {"type": "brick", "rotation": rotation, "children": children or {}}


CHAIN = parse_body({"type": "core", "children": {
    "front": _brick({"front": _brick({"front": _brick()})}),
    "back": {"type": "hinge", "rotation": 0, "children": {"front": _brick({"front": _brick()})}},
}}, name="chain")
CROSS = parse_body({"type": "core", "children": {
    "left": _brick({"left": _brick(), "right": _brick(), "front": _brick()}),
    "right": _brick({"front": _brick(rotation=90)})}}, name="cross")
EXAMPLES = [load_body(robots_dir() / f"{n}.json") for n in ("spider", "snake", "gecko", "lizard")]
_RNG = np.random.default_rng(11)
RANDOM = [decode_body(initial_body_genome(_RNG)) for _ in range(12)]
BODIES = [CHAIN, CROSS, *EXAMPLES, *RANDOM]
MERGED = PhysicsSettings(merge_collision_boxes=True)


def link_boxes(body):
    """Every link's module boxes in its own frame: (half, centre, rotation)."""
    out = []
    for link in layout(body)[0]:
        out.append([(b.half, *local_frame(link, b.pos, b.rot)) for b in link.boxes])
    return out


def inside(points: np.ndarray, boxes) -> np.ndarray:
    """Which points lie in the union of the boxes (closed, 1e-9 m slack)."""
    hit = np.zeros(len(points), dtype=bool)
    for half, pos, rot in boxes:
        local = (points - pos) @ rot           # rot^T (p - pos), row-wise
        hit |= np.all(np.abs(local) <= np.asarray(half) + 1e-9, axis=1)
    return hit


def volume(boxes) -> float:
    return float(sum(np.prod(2 * np.asarray(h)) for h, _, _ in boxes))


def test_the_option_is_off_by_default_and_a_bool():
    assert PhysicsSettings().merge_collision_boxes is False
    with pytest.raises(ValueError, match=r"^merge_collision_boxes"):
        PhysicsSettings(merge_collision_boxes=1)


@pytest.mark.parametrize("body", BODIES, ids=lambda b: b.name)
def test_merged_boxes_cover_exactly_the_module_boxes(body):
    rng = np.random.default_rng(3)
    for boxes in link_boxes(body):
        merged = merged_boxes(boxes)
        assert len(merged) <= len(boxes)
        # The module boxes do not overlap, so equal volume and each module box inside the
        # merged union mean the same set; random points check it again, near the boxes.
        assert volume(merged) == pytest.approx(volume(boxes), rel=1e-12, abs=1e-15)
        signs = np.array(list(np.ndindex(2, 2, 2))) * 2 - 1
        corners = np.concatenate([pos + (signs * half) @ rot.T for half, pos, rot in boxes])
        assert inside(corners, merged).all()
        lo, hi = corners.min(axis=0) - 0.01, corners.max(axis=0) + 0.01
        points = rng.uniform(lo, hi, (4000, 3))
        assert (inside(points, merged) == inside(points, boxes)).all()


def test_bricks_in_a_row_or_a_cross_merge():
    counts = {b.name: [len(merged_boxes(bx)) for bx in link_boxes(b)] for b in (CHAIN, CROSS)}
    # chain: the core's link (core, 3 bricks in a row, a hinge frame) -> core, one row, the
    # frame; the hinge's link (servo, 2 bricks in a row) -> servo, one row
    assert counts["chain"] == [3, 2]
    assert counts["cross"][0] < len(link_boxes(CROSS)[0])


def test_a_box_that_merges_with_none_is_passed_through_as_given():
    boxes = link_boxes(EXAMPLES[0])[0]
    assert all(any(m is b for b in boxes) for m in merged_boxes(boxes))


def collision_count(world: World) -> int:
    c = world._client
    return sum(len(pb.getCollisionShapeData(world.robot, link, physicsClientId=c))
               for link in range(-1, len(world._links) - 1))


@pytest.mark.parametrize("body", BODIES, ids=lambda b: b.name)
def test_masses_inertia_and_visuals_are_unchanged(body):
    with World(body, visuals=True) as old, World(body, MERGED, visuals=True) as new:
        for link in range(-1, len(old._links) - 1):
            a = pb.getDynamicsInfo(old.robot, link, physicsClientId=old._client)
            b = pb.getDynamicsInfo(new.robot, link, physicsClientId=new._client)
            assert a[0] == b[0]                                       # mass
            np.testing.assert_allclose(b[2], a[2], rtol=1e-12, atol=1e-15)   # inertia diag.
            assert a[3] == b[3] and a[4] == b[4]                      # inertial frame
        assert (pb.getVisualShapeData(old.robot, physicsClientId=old._client)
                == pb.getVisualShapeData(new.robot, physicsClientId=new._client))
        assert collision_count(new) <= collision_count(old)
        assert old.core_pose()[0].tolist() == new.core_pose()[0].tolist()


def test_the_chain_has_fewer_collision_boxes_when_merged():
    with World(CHAIN) as old, World(CHAIN, MERGED) as new:
        assert collision_count(old) == 8 and collision_count(new) == 5
