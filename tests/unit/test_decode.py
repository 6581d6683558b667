"""Unit tests for the genotype -> phenotype decoders (tol_evolution.genome.decode).

Body CPPN outputs (ids 5..9): brick, hinge, empty, rotation 0, rotation 90. A genome with only
bias -> output connections has constant outputs tanh(w), so the body it grows is known: the
expected bodies below are drawn by hand from the breadth-first rule (core faces front, back,
left, right; brick faces front, left, right; hinge face front).
"""

import math

import numpy as np
import pytest

from tol_controller.body import BRICK, HINGE, parse_body
from tol_evolution.genome.cppn import ConnectionGene, Genome, NeatParams, NodeGene
from tol_evolution.genome.decode import (
    BODY_INPUTS,
    BODY_OUTPUTS,
    BRAIN_INPUTS,
    BRAIN_OUTPUTS,
    GaitScale,
    decode_body,
    decode_brain,
    initial_body_genome,
    initial_brain_genome,
)


def rng(seed=0):
    return np.random.default_rng(seed)


def constant_body(brick, hinge, empty, rot0, rot90):
    """A body genome whose outputs are tanh of these numbers wherever it is queried."""
    nodes = [NodeGene(0, "bias", "linear")]
    nodes += [NodeGene(i, "input", "linear") for i in range(1, BODY_INPUTS + 1)]
    nodes += [NodeGene(o, "output", "tanh") for o in range(5, 10)]
    weights = (brick, hinge, empty, rot0, rot90)
    return Genome(BODY_INPUTS, BODY_OUTPUTS, nodes,
                  [ConnectionGene(0, 5 + k, float(w)) for k, w in enumerate(weights)])


ALWAYS_BRICK = constant_body(0.9, 0.2, -0.5, 0.3, -0.3)
ALWAYS_EMPTY = constant_body(-0.5, 0.2, 0.9, 0.3, -0.3)
ALWAYS_HINGE_90 = constant_body(0.2, 0.9, -0.5, -0.3, 0.3)


def linear_brain(coefficients, bias=0.0):
    """A brain genome: out = tanh(bias + sum(c_k * input_k)) over x1, y1, z1, x2, y2, z2."""
    nodes = [NodeGene(0, "bias", "linear")]
    nodes += [NodeGene(i, "input", "linear") for i in range(1, BRAIN_INPUTS + 1)]
    nodes += [NodeGene(7, "output", "tanh")]
    connections = [ConnectionGene(0, 7, float(bias))]
    connections += [ConnectionGene(k + 1, 7, float(c)) for k, c in enumerate(coefficients)]
    return Genome(BRAIN_INPUTS, BRAIN_OUTPUTS, nodes, connections)


ASYMMETRIC = linear_brain([0.1, 0.2, 0.3, -0.05, 0.07, -0.11], bias=0.05)


def brain_output(genome, a, b):
    return float(genome.activate([*a, *b])[0])


def cells(body):
    return [m.cell for m in body.modules]


# --- bodies --------------------------------------------------------------------------------

def test_always_brick_grows_the_hand_drawn_ten_module_body():
    body = decode_body(ALWAYS_BRICK)
    assert len(body.modules) == 10
    assert cells(body) == [
        (0, 0, 0),
        (0, 1, 0), (0, -1, 0), (-1, 0, 0), (1, 0, 0),     # core: front, back, left, right
        (0, 2, 0), (-1, 1, 0), (1, 1, 0),                 # front brick: front, left, right
        (0, -2, 0), (1, -1, 0),                           # back brick: front, left (then full)
    ]
    assert [m.path for m in body.modules[1:5]] == ["front", "back", "left", "right"]
    assert all(m.type == BRICK and m.rotation == 0 for m in body.modules[1:])
    assert body.joints == ()


def test_always_empty_grows_a_lone_core():
    body = decode_body(ALWAYS_EMPTY)
    assert len(body.modules) == 1 and body.modules[0].type == "core"


def test_always_hinge_at_90_grows_four_straight_limbs_of_alternating_axes():
    body = decode_body(ALWAYS_HINGE_90)
    assert cells(body) == [
        (0, 0, 0), (0, 1, 0), (0, -1, 0), (-1, 0, 0), (1, 0, 0),
        (0, 2, 0), (0, -2, 0), (-2, 0, 0), (2, 0, 0), (0, 3, 0)]
    assert all(m.type == HINGE and m.rotation == 90 for m in body.modules[1:])
    # Rolls add up: depth 1 at 90 (vertical axis), depth 2 at 180 (horizontal), depth 3 at 270.
    assert [j.vertical_axis for j in body.joints] == [True] * 4 + [False] * 4 + [True]
    assert len(body.joints) == 9


def test_choose_lowest_takes_the_lowest_scores_as_the_authors_code_did():
    # Always-brick's scores: brick 0.9, hinge 0.2, empty -0.5; rot0 0.3, rot90 -0.3.
    assert decode_body(ALWAYS_BRICK, choose="lowest") == decode_body(ALWAYS_EMPTY)
    # And hinge lowest, rotation 90 lowest: the always-hinge-90 body.
    flipped = constant_body(0.9, -0.5, 0.2, 0.3, -0.3)
    assert decode_body(flipped, choose="lowest") == decode_body(ALWAYS_HINGE_90)
    with pytest.raises(ValueError, match="choose"):
        decode_body(ALWAYS_BRICK, choose="random")


def test_ties_go_to_the_first_listed_type_and_rotation():
    body = decode_body(constant_body(0, 0, 0, 0, 0))
    assert body.modules[1].type == BRICK and body.modules[1].rotation == 0


def test_a_module_whose_cell_is_taken_is_not_placed_and_its_branch_ends():
    # Breadth-first, always brick: the left brick (-1, 0, 0) would put bricks at (-1, -1, 0)
    # (taken by the back brick's right child) and (-1, 1, 0) (the front brick's left child);
    # likewise the right brick. So both side bricks keep only their front child, and module 14
    # is the next in the queue, on the front face of the front brick's front child.
    body = decode_body(ALWAYS_BRICK, max_modules=14)
    by_path = {m.path: m for m in body.modules}
    assert len(body.modules) == 14
    assert [c.face for c in body.children(by_path["left"].index)] == ["front"]
    assert [c.face for c in body.children(by_path["right"].index)] == ["front"]
    assert by_path["back/right"].cell == (-1, -1, 0)
    assert by_path["front/left"].cell == (-1, 1, 0)
    assert body.modules[-1].path == "front/front/front"
    assert body.modules[-1].cell == (0, 3, 0)
    assert len(set(cells(body))) == 14


def test_past_the_simulators_hinge_limit_the_better_of_brick_and_empty_is_placed():
    """Hinges score highest everywhere: 127 of them (PyBullet's 128 links), then bricks, or
    nothing where empty scores above brick; either way a body the simulator can build."""
    from tol_controller.body import MAX_HINGES, MAX_MODULES

    then_brick = decode_body(constant_body(0.1, 0.9, -0.5, -0.3, 0.3), max_modules=MAX_MODULES)
    assert len(then_brick.joints) == MAX_HINGES and len(then_brick.modules) == MAX_MODULES
    kinds = [m.type for m in then_brick.modules[1:]]
    assert kinds == [HINGE] * MAX_HINGES + [BRICK] * (MAX_MODULES - 1 - MAX_HINGES)
    then_empty = decode_body(constant_body(-0.5, 0.9, 0.1, -0.3, 0.3), max_modules=MAX_MODULES)
    assert [m.type for m in then_empty.modules[1:]] == [HINGE] * MAX_HINGES
    with pytest.raises(ValueError, match=f"max_modules: must be an integer >= 1 and <= "
                                         f"{MAX_MODULES}"):
        decode_body(ALWAYS_BRICK, max_modules=MAX_MODULES + 1)


def test_max_modules_counts_the_core():
    assert len(decode_body(ALWAYS_BRICK, max_modules=1).modules) == 1
    assert cells(decode_body(ALWAYS_BRICK, max_modules=3)) == [(0, 0, 0), (0, 1, 0), (0, -1, 0)]
    assert len(decode_body(ALWAYS_BRICK, max_modules=40).modules) == 40
    with pytest.raises(ValueError, match="max_modules"):
        decode_body(ALWAYS_BRICK, max_modules=0)


def test_the_cppn_is_queried_at_the_candidate_cell_and_depth():
    nodes = [NodeGene(0, "bias", "linear")]
    nodes += [NodeGene(i, "input", "linear") for i in range(1, 5)]
    nodes += [NodeGene(o, "output", "tanh") for o in range(5, 10)]
    # Scores: brick tanh(x + y + z - depth), hinge 0, empty tanh(-5); rotation 0 wins. So a
    # brick where x + y + z >= depth (a tie goes to brick), a hinge elsewhere.
    connections = [ConnectionGene(1, 5, 1.0), ConnectionGene(2, 5, 1.0),
                   ConnectionGene(3, 5, 1.0), ConnectionGene(4, 5, -1.0),
                   ConnectionGene(0, 7, -5.0), ConnectionGene(0, 8, 1.0)]
    genome = Genome(4, 5, nodes, connections)
    body = decode_body(genome)
    for m in body.modules[1:]:
        score = sum(m.cell) - m.depth
        assert m.type == (BRICK if score >= 0 else HINGE), (m.path, m.cell, m.depth)
        assert m.depth == len(m.faces)


def test_random_genomes_always_decode_to_a_valid_body_of_at_most_ten_modules():
    sizes = set()
    for seed in range(200):
        genome = initial_body_genome(rng(seed))
        body = decode_body(genome, name=f"robot{seed}")
        assert 1 <= len(body.modules) <= 10
        assert len(set(cells(body))) == len(body.modules)
        assert parse_body(body.to_tree()) == body
        assert body.name == f"robot{seed}"
        sizes.add(len(body.modules))
    assert {1, 10} <= sizes


def test_evolved_genomes_decode_to_valid_bodies():
    params = NeatParams(add_connection=0.3, add_node=0.1, weight_mutation=0.5,
                        activation_mutation=0.1)
    for seed in range(20):
        r = rng(seed)
        genome = initial_body_genome(r, params)
        for _ in range(100):
            genome = genome.mutate(r, params)
        body = decode_body(genome)
        assert len(body.modules) <= 10 and parse_body(body.to_tree()) == body


def test_decoding_is_deterministic_and_survives_a_json_round_trip(spider):
    r = rng(42)
    body_genome = initial_body_genome(r)
    brain_genome = initial_brain_genome(r)
    for _ in range(200):
        body_genome, brain_genome = body_genome.mutate(r), brain_genome.mutate(r)
    body_copy = Genome.from_json(body_genome.to_json())
    brain_copy = Genome.from_json(brain_genome.to_json())
    body = decode_body(body_genome)
    assert decode_body(body_genome) == body
    assert decode_body(body_copy) == body
    for target in (body, spider):
        a = decode_brain(brain_genome, target)
        b = decode_brain(brain_copy, target)
        assert np.array_equal(a.weights, b.weights)
        assert np.array_equal(a.weights, decode_brain(brain_genome, target).weights)


def test_a_genome_of_the_wrong_shape_is_refused(spider):
    with pytest.raises(ValueError, match="body genome must have 4 inputs and 5 outputs"):
        decode_body(initial_brain_genome(rng()))
    with pytest.raises(ValueError, match="brain genome must have 6 inputs and 1 outputs"):
        decode_brain(initial_body_genome(rng()), spider)


# --- brains --------------------------------------------------------------------------------

def test_a_decoded_brain_fits_its_body(example_body):
    brain = decode_brain(initial_brain_genome(rng(3)), example_body)
    brain.check_fits(example_body)
    assert brain.body_name == example_body.name
    # The authors' gait scale, the default: w = 2o - 1 in [-3, 1].
    assert np.all((brain.weights >= -3.0) & (brain.weights <= 1.0))


def test_internal_weights_query_the_joint_cell_twice(spider):
    brain = decode_brain(ASYMMETRIC, spider, gait_scale="unit")
    for joint, weight in zip(spider.joints, brain.internal):
        assert weight == brain_output(ASYMMETRIC, joint.cell, joint.cell)


def test_pair_weights_query_the_lower_index_joint_first(spider):
    brain = decode_brain(ASYMMETRIC, spider, gait_scale="unit")
    assert len(spider.pairs) == 6
    for (i, j), weight in zip(spider.pairs, brain.coupling):
        a, b = spider.joints[i].cell, spider.joints[j].cell
        assert i < j
        assert weight == brain_output(ASYMMETRIC, a, b)
        assert weight != brain_output(ASYMMETRIC, b, a)


def test_gait_scales_map_the_output_linearly(spider):
    plain = decode_brain(ASYMMETRIC, spider, gait_scale="unit")
    o = plain.weights  # the raw CPPN outputs, in [-1, 1]
    authors = decode_brain(ASYMMETRIC, spider)  # the default
    assert np.array_equal(authors.weights, 2 * o - 1)
    assert np.array_equal(decode_brain(ASYMMETRIC, spider, gait_scale="authors").weights,
                          authors.weights)
    np.testing.assert_allclose(decode_brain(ASYMMETRIC, spider, gait_scale="symmetric").weights,
                               3 * o, rtol=0, atol=1e-15)
    shifted = decode_brain(ASYMMETRIC, spider, gait_scale=(0.0, 2.0))
    np.testing.assert_allclose(shifted.weights, o + 1, rtol=0, atol=1e-15)
    with pytest.raises(ValueError, match="low < high"):
        decode_brain(ASYMMETRIC, spider, gait_scale=(1.0, -1.0))
    with pytest.raises(ValueError, match="low < high"):
        decode_brain(ASYMMETRIC, spider, gait_scale=(-math.inf, 1.0))
    with pytest.raises(ValueError, match="unknown gait scale 'fast'"):
        decode_brain(ASYMMETRIC, spider, gait_scale="fast")


@pytest.mark.parametrize(("name", "low", "high", "slope"), [
    ("authors", -3.0, 1.0, 2.0), ("symmetric", -3.0, 3.0, 3.0), ("unit", -1.0, 1.0, 1.0)])
def test_named_gait_scales(name, low, high, slope):
    scale = GaitScale.of(name)
    assert (scale.low, scale.high, scale.slope) == (low, high, slope)
    assert scale.weight(-1.0) == low and scale.weight(1.0) == high
    assert scale.weight(5.0) == high  # outputs are clipped into [-1, 1] first
    assert scale.sigma(1.0) == slope


def test_a_linear_output_is_clipped_into_the_weight_range(spider):
    nodes = [NodeGene(0, "bias", "linear")]
    nodes += [NodeGene(i, "input", "linear") for i in range(1, 7)]
    nodes += [NodeGene(7, "output", "linear")]
    genome = Genome(6, 1, nodes, [ConnectionGene(0, 7, 5.0)])
    assert np.all(decode_brain(genome, spider, gait_scale="unit").weights == 1.0)
    assert np.all(decode_brain(genome, spider).weights == 1.0)  # 2 * 1 - 1


def test_a_body_without_joints_gets_an_empty_brain():
    body = decode_body(ALWAYS_BRICK)
    brain = decode_brain(ASYMMETRIC, body)
    assert brain.weights.size == 0 and brain.joints == ()
    brain.check_fits(body)


def test_a_decoded_body_and_brain_go_together():
    body = decode_body(ALWAYS_HINGE_90)
    brain = decode_brain(ASYMMETRIC, body)
    brain.check_fits(body)
    assert brain.internal.size == 9 and brain.coupling.size == len(body.pairs) > 0
