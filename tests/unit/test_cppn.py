"""Unit tests for the NEAT-style CPPN genome (tol_evolution.genome.cppn).

Node ids: 0 bias, 1..n inputs, then the outputs, then hidden nodes (split_node_id). Innovation
keys are structural: a connection is its (source, destination).
"""

import json
import math
from collections import Counter

import numpy as np
import pytest

from tol_evolution.genome.cppn import Genome
from tol_evolution.genome.genes import (
    ACTIVATIONS,
    HIDDEN_ID_BASE,
    LINEAR_LIMIT,
    ConnectionGene,
    GenomeError,
    NeatParams,
    NodeGene,
    split_node_id,
)

ONLY_ADD_NODE = NeatParams(add_connection=0, add_node=1, weight_mutation=0,
                           activation_mutation=0)
ONLY_ADD_CONNECTION = NeatParams(add_connection=1, add_node=0, weight_mutation=0,
                                 activation_mutation=0)
# More structure than the defaults, to stress the feed-forward invariants.
STRUCTURAL = NeatParams(add_connection=0.3, add_node=0.05, weight_mutation=0.6,
                        activation_mutation=0.05)


def rng(seed=0):
    return np.random.default_rng(seed)


def genome(n_inputs, n_outputs, connections, hidden=(), output_activation="tanh"):
    """A hand-built genome: connections as (source, destination, weight[, enabled]), hidden
    nodes as (id, activation)."""
    nodes = [NodeGene(0, "bias", "linear")]
    nodes += [NodeGene(i, "input", "linear") for i in range(1, n_inputs + 1)]
    nodes += [NodeGene(o, "output", output_activation)
              for o in range(n_inputs + 1, n_inputs + 1 + n_outputs)]
    nodes += [NodeGene(h, "hidden", act) for h, act in hidden]
    return Genome(n_inputs, n_outputs, nodes, [ConnectionGene(*c) for c in connections])


def is_acyclic(g: Genome) -> bool:
    out = {n.id: [] for n in g.nodes}
    for c in g.connections:
        out[c.source].append(c.destination)
    state = {}

    def visit(n):
        if state.get(n) == 1:
            return False
        if state.get(n) == 2:
            return True
        state[n] = 1
        ok = all(visit(d) for d in out[n])
        state[n] = 2
        return ok

    return all(visit(n.id) for n in g.nodes)


# --- activations ---------------------------------------------------------------------------

def test_activation_functions_have_the_documented_values():
    f = ACTIVATIONS
    assert f["tanh"](0.5) == math.tanh(0.5)
    assert f["signed_step"](0.3) == 1.0
    assert f["signed_step"](0.0) == -1.0
    assert f["signed_step"](-2.0) == -1.0
    assert f["signed_gauss"](0.0) == 1.0
    assert f["signed_gauss"](1.0) == pytest.approx(2 * math.exp(-1) - 1)
    assert f["signed_sine"](0.5) == pytest.approx(1.0)
    assert f["signed_sine"](-0.5) == pytest.approx(-1.0)
    assert f["signed_sine"](1.0) == pytest.approx(0.0, abs=1e-15)
    assert f["linear"](3.25) == 3.25
    assert f["linear"](1e9) == LINEAR_LIMIT
    assert f["linear"](-1e9) == -LINEAR_LIMIT


@pytest.mark.parametrize("name", ["tanh", "signed_step", "signed_gauss", "signed_sine"])
def test_bounded_activations_stay_in_minus_one_to_one(name):
    xs = np.linspace(-50, 50, 20001)
    ys = np.array([ACTIVATIONS[name](float(x)) for x in xs])
    assert ys.min() >= -1.0 and ys.max() <= 1.0
    assert ys.min() < -0.9 and ys.max() > 0.9


# --- evaluation ----------------------------------------------------------------------------

def test_activate_computes_the_hand_worked_output():
    # Inputs 1, 2; outputs 3, 4. out3 = tanh(0.5 + 2 x1 - x2 + 0.7 h), h = gauss(1.5 x1).
    g = genome(2, 2, [(0, 3, 0.5), (1, 3, 2.0), (2, 3, -1.0), (1, 100, 1.5),
                          (100, 3, 0.7), (2, 4, 0.25)], hidden=[(100, "signed_gauss")])
    x1, x2 = 0.3, -0.2
    h = 2 * math.exp(-(1.5 * x1) ** 2) - 1
    out = g.activate([x1, x2])
    assert out.shape == (2,)
    assert out[0] == pytest.approx(math.tanh(0.5 + 2 * x1 - x2 + 0.7 * h), abs=1e-15)
    assert out[1] == pytest.approx(math.tanh(0.25 * x2), abs=1e-15)


def test_the_bias_input_is_always_one_and_prepended():
    g = genome(1, 1, [(0, 2, 1.0)])
    assert g.activate([123.0])[0] == pytest.approx(math.tanh(1.0))
    with pytest.raises(ValueError, match="expected 1 inputs"):
        g.activate([1.0, 2.0])


def test_disabled_connections_do_not_contribute():
    g = genome(1, 1, [(0, 2, 1.0), (1, 2, 5.0, False)])
    assert g.activate([1.0])[0] == pytest.approx(math.tanh(1.0))


def test_a_hidden_chain_is_evaluated_in_feed_forward_order_whatever_the_ids():
    # Chain x -> 300 -> 200 -> 100 -> out: ids decrease along the chain, so id order is wrong.
    g = genome(1, 1, [(1, 300, 1.0), (300, 200, 2.0), (200, 100, 3.0), (100, 2, 1.0)],
               hidden=[(100, "linear"), (200, "linear"), (300, "linear")])
    assert g.activate([0.1])[0] == pytest.approx(math.tanh(0.6))


def test_activate_is_bit_for_bit_repeatable():
    g = Genome.initial(4, 5, rng(3), STRUCTURAL)
    for _ in range(50):
        g = g.mutate(rng(4), STRUCTURAL)
    a = g.activate([1.0, -2.0, 0.0, 3.0])
    assert np.array_equal(a, g.activate([1.0, -2.0, 0.0, 3.0]))
    assert np.array_equal(a, Genome.from_json(g.to_json()).activate([1.0, -2.0, 0.0, 3.0]))


# --- initial genomes and mutation ----------------------------------------------------------

def test_initial_genome_connects_every_input_and_the_bias_to_every_output():
    g = Genome.initial(4, 5, rng(), NeatParams(start_mutations=0))
    assert [n.id for n in g.nodes] == list(range(10))
    assert [n.kind for n in g.nodes] == ["bias"] + ["input"] * 4 + ["output"] * 5
    assert all(n.activation == "tanh" for n in g.nodes if n.kind == "output")
    assert {c.key for c in g.connections} == {(s, o) for s in range(5) for o in range(5, 10)}
    assert all(c.enabled and abs(c.weight) <= 1.0 for c in g.connections)


def test_initial_genome_applies_the_start_mutations():
    bare = Genome.initial(4, 5, rng(1), NeatParams(start_mutations=0))
    started = Genome.initial(4, 5, rng(1))
    assert started != bare
    assert len(started.connections) >= len(bare.connections)


@pytest.mark.slow
@pytest.mark.parametrize("params, min_hidden", [(NeatParams(), 5), (STRUCTURAL, 20)],
                         ids=["defaults", "structural"])
def test_a_long_lineage_stays_feed_forward_and_bounded(params, min_hidden):
    g = Genome.initial(4, 5, rng(11), params)
    r = rng(12)
    for _ in range(2000):
        g = g.mutate(r, params)
        assert is_acyclic(g)
        kinds = {n.id: n.kind for n in g.nodes}
        assert all(kinds[c.destination] in ("hidden", "output") for c in g.connections)
        assert all(abs(c.weight) <= params.max_weight for c in g.connections)
    hidden = [n for n in g.nodes if n.kind == "hidden"]
    assert len(hidden) > min_hidden and len(g.connections) > 10 * min_hidden
    assert all(n.id >= HIDDEN_ID_BASE for n in hidden)
    assert {n.activation for n in hidden} <= set(params.activations)
    assert np.all(np.abs(g.activate([1.0, 2.0, 3.0, 4.0])) <= 1.0)


def test_weights_are_clipped_at_max_weight():
    params = NeatParams(add_connection=0, add_node=0, weight_mutation=1, activation_mutation=0,
                        weight_sigma=50.0, weight_replace=0.0, max_weight=2.0)
    g = Genome.initial(2, 1, rng(), NeatParams(start_mutations=0))
    g = g.mutate(rng(5), params)
    assert all(abs(c.weight) <= 2.0 for c in g.connections)
    assert any(abs(c.weight) == 2.0 for c in g.connections)


def test_add_node_splits_a_connection_as_neat_does():
    g = genome(1, 1, [(1, 2, -0.75)])
    child = g.mutate(rng(), ONLY_ADD_NODE)
    h = split_node_id(1, 2)
    assert child.has_node(h) and child.node(h).kind == "hidden"
    assert child.connection(1, 2).enabled is False
    assert child.connection(1, 2).weight == -0.75
    assert child.connection(1, h).weight == 1.0 and child.connection(1, h).enabled
    assert child.connection(h, 2).weight == -0.75 and child.connection(h, 2).enabled
    assert len(child.connections) == 3


def test_two_genomes_splitting_the_same_connection_get_the_same_node_id():
    a = genome(2, 1, [(0, 3, 0.1), (1, 3, 0.2), (2, 3, 0.3)])
    b = genome(2, 1, [(1, 3, -0.9)])
    # b can only split (1, 3); find a seed where a splits it too.
    children = [a.mutate(rng(s), ONLY_ADD_NODE) for s in range(20)]
    a_split = next(c for c in children if not c.connection(1, 3).enabled)
    b_split = b.mutate(rng(99), ONLY_ADD_NODE)
    hidden_a = {n.id for n in a_split.nodes if n.kind == "hidden"}
    hidden_b = {n.id for n in b_split.nodes if n.kind == "hidden"}
    assert hidden_a == hidden_b == {split_node_id(1, 3)}


def test_split_node_ids_are_stable_and_distinct():
    assert split_node_id(1, 5) == split_node_id(1, 5)
    assert split_node_id(1, 5) != split_node_id(5, 1)
    ids = {split_node_id(a, b) for a in range(30) for b in range(30)}
    assert len(ids) == 900
    assert all(HIDDEN_ID_BASE <= i < 1 << 63 for i in ids)


def test_add_node_does_not_split_a_connection_whose_node_exists():
    g = genome(1, 1, [(1, 2, 0.5)]).mutate(rng(), ONLY_ADD_NODE)
    h = split_node_id(1, 2)
    # Re-enable (1, 2): splitting it again would duplicate h, so another connection is split.
    g = Genome(1, 1, g.nodes, [ConnectionGene(c.source, c.destination, c.weight, True)
                               for c in g.connections])
    child = g.mutate(rng(1), ONLY_ADD_NODE)
    new = {n.id for n in child.nodes} - {n.id for n in g.nodes}
    assert len(new) == 1 and h not in new
    assert child.connection(1, 2).enabled


def test_add_node_with_nothing_to_split_leaves_the_genome_unchanged():
    g = genome(1, 1, [(1, 2, 0.5, False)])
    assert g.mutate(rng(), ONLY_ADD_NODE) == g


def test_add_connection_never_closes_a_cycle_or_enters_an_input():
    # h1 -> h2 exists, so h2 -> h1 would close a cycle; every other gap may be filled.
    h1, h2 = 1000, 2000
    g = genome(1, 1, [(1, h1, 1.0), (h1, h2, 1.0), (h2, 2, 1.0)],
               hidden=[(h1, "tanh"), (h2, "tanh")])
    added = set()
    for s in range(200):
        child = g.mutate(rng(s), ONLY_ADD_CONNECTION)
        (key,) = {c.key for c in child.connections} - {c.key for c in g.connections}
        added.add(key)
    assert added == {(0, h1), (0, h2), (0, 2), (1, h2), (1, 2), (h1, 2)}


def test_add_connection_with_a_full_network_leaves_the_genome_unchanged():
    g = genome(1, 1, [(0, 2, 1.0), (1, 2, 1.0)])
    assert g.mutate(rng(), ONLY_ADD_CONNECTION) == g


def test_activation_mutation_changes_one_hidden_node_and_never_an_output():
    params = NeatParams(add_connection=0, add_node=0, weight_mutation=0, activation_mutation=1)
    g = genome(1, 1, [(1, 50, 1.0), (50, 2, 1.0)], hidden=[(50, "tanh")])
    for s in range(20):
        child = g.mutate(rng(s), params)
        assert child.node(50).activation != "tanh"
        assert child.node(2).activation == "tanh"
    no_hidden = genome(1, 1, [(1, 2, 1.0)])
    assert no_hidden.mutate(rng(), params) == no_hidden


def test_one_mutation_per_call_with_the_configured_probabilities():
    params = NeatParams()
    parent = Genome.initial(4, 5, rng(0), NeatParams(start_mutations=0))
    parent = parent.mutate(rng(0), ONLY_ADD_NODE)  # one hidden node: every kind can act
    counts = Counter()
    r = rng(2024)
    n = 4000
    for _ in range(n):
        child = parent.mutate(r, params)
        new_nodes = len(child.nodes) - len(parent.nodes)
        new_connections = len(child.connections) - len(parent.connections)
        activations = [a.activation for a in child.nodes] != [a.activation
                                                               for a in parent.nodes]
        weights = [c.weight for c in child.connections] != [c.weight
                                                            for c in parent.connections]
        changes = [new_nodes == 1, new_nodes == 0 and new_connections == 1,
                   new_nodes == 0 and activations, new_connections == 0 and weights]
        assert sum(changes) == 1, "exactly one mutation per call"
        kind = ("add_node", "add_connection", "activation", "weight")[changes.index(True)]
        counts[kind] += 1
    total = 0.08 + 0.01 + 0.90 + 0.03
    for kind, p in (("add_connection", 0.08), ("add_node", 0.01), ("weight", 0.90),
                    ("activation", 0.03)):
        p /= total
        assert abs(counts[kind] - n * p) < 5 * math.sqrt(n * p * (1 - p)) + 2, counts


def test_same_seed_gives_the_same_genome_and_another_seed_another():
    def lineage(seed):
        r = rng(seed)
        a = Genome.initial(4, 5, r)
        b = Genome.initial(4, 5, r)
        for _ in range(100):
            a, b = a.mutate(r), b.mutate(r)
        return a.crossover(b, r, self_is_fitter=True)

    assert lineage(5) == lineage(5)
    assert lineage(5).to_json() == lineage(5).to_json()
    assert lineage(5) != lineage(6)


# --- crossover -----------------------------------------------------------------------------

def parents():
    """Two relatives: b is a with its weights perturbed and one extra hidden node."""
    a = Genome.initial(4, 5, rng(7), NeatParams(start_mutations=0))
    b = a.mutate(rng(8), NeatParams(add_connection=0, add_node=0, weight_mutation=1,
                                    activation_mutation=0, weight_replace=0))
    b = b.mutate(rng(9), ONLY_ADD_NODE)
    a = a.mutate(rng(10), ONLY_ADD_CONNECTION)
    return a, b


def test_crossover_takes_matching_genes_from_either_parent():
    a, b = parents()
    shared = sorted({c.key for c in a.connections} & {c.key for c in b.connections})
    assert len(shared) >= 20
    from_a = from_b = 0
    r = rng(1)
    for _ in range(20):
        child = a.crossover(b, r, self_is_fitter=True)
        for key in shared:
            w = child.connection(*key).weight
            assert w in (a.connection(*key).weight, b.connection(*key).weight)
            from_a += w == a.connection(*key).weight
            from_b += w == b.connection(*key).weight
    assert from_a > 100 and from_b > 100


@pytest.mark.parametrize("a_is_fitter", [True, False])
def test_crossover_takes_disjoint_and_excess_genes_only_from_the_fitter_parent(a_is_fitter):
    a, b = parents()
    fitter = a if a_is_fitter else b
    for s in range(10):
        child = a.crossover(b, rng(s), self_is_fitter=a_is_fitter)
        assert {c.key for c in child.connections} == {c.key for c in fitter.connections}
        assert {n.id for n in child.nodes} == {n.id for n in fitter.nodes}
    # Also with the arguments swapped.
    child = b.crossover(a, rng(0), self_is_fitter=not a_is_fitter)
    assert {c.key for c in child.connections} == {c.key for c in fitter.connections}


def test_the_child_of_two_identical_genomes_equals_them():
    g = Genome.initial(4, 5, rng(21), NeatParams(start_mutations=0))
    g = g.mutate(rng(22), NeatParams(add_connection=1, add_node=0, weight_mutation=0,
                                     activation_mutation=0))
    assert all(c.enabled for c in g.connections)
    assert g.crossover(g, rng(23), self_is_fitter=True) == g
    assert g.crossover(Genome.from_json(g.to_json()), rng(23), self_is_fitter=False) == g


def test_a_gene_disabled_in_a_parent_stays_disabled_three_times_in_four():
    g = genome(1, 1, [(1, 2, 0.5)]).mutate(rng(), ONLY_ADD_NODE)  # (1, 2) now disabled
    n = 2000
    r = rng(3)
    disabled = sum(not g.crossover(g, r, True).connection(1, 2).enabled for _ in range(n))
    assert abs(disabled / n - 0.75) < 0.04
    child = g.crossover(g, rng(4), True)
    assert [(c.key, c.weight) for c in child.connections] == [(c.key, c.weight)
                                                              for c in g.connections]


def test_crossover_rejects_genomes_of_different_shapes():
    with pytest.raises(ValueError, match="inputs/outputs"):
        Genome.initial(4, 5, rng()).crossover(Genome.initial(6, 1, rng()), rng(), True)


# --- files ---------------------------------------------------------------------------------

def evolved(seed=0, steps=200):
    r = rng(seed)
    g = Genome.initial(4, 5, r, STRUCTURAL)
    for _ in range(steps):
        g = g.mutate(r, STRUCTURAL)
    return g


def test_json_round_trip_is_lossless():
    g = evolved()
    text = g.to_json()
    back = Genome.from_json(text)
    assert back == g
    assert back.to_json() == text
    for c1, c2 in zip(g.connections, back.connections):
        assert c1.weight.hex() == c2.weight.hex()
    assert Genome.from_dict(json.loads(json.dumps(g.to_dict()))) == g


def test_equal_genomes_give_equal_json_whatever_the_gene_order():
    g = evolved(1, 50)
    shuffled = Genome(g.n_inputs, g.n_outputs, reversed(g.nodes), reversed(g.connections))
    assert shuffled == g and shuffled.to_json() == g.to_json()
    assert hash(shuffled) == hash(g)


def test_a_negative_zero_weight_is_stored_as_zero_so_equal_genomes_write_equal_json():
    a = genome(1, 1, [(1, 2, -0.0)])
    b = genome(1, 1, [(1, 2, 0.0)])
    assert a == b and a.to_json() == b.to_json()


def good_dict():
    return genome(1, 1, [(1, 50, 1.0), (50, 2, -2.0), (0, 2, 0.5, False)],
                  hidden=[(50, "signed_sine")]).to_dict()


def from_dict_error(data) -> str:
    with pytest.raises(GenomeError) as info:
        Genome.from_dict(data)
    return str(info.value)


def test_from_dict_accepts_the_written_format():
    data = good_dict()
    assert list(data) == ["version", "n_inputs", "n_outputs", "nodes", "connections"]
    g = Genome.from_dict(data)
    assert g.node(50).activation == "signed_sine"
    assert g.connection(0, 2).enabled is False


def test_from_dict_rejects_an_unknown_activation():
    data = good_dict()
    data["nodes"][-1]["activation"] = "sigmoid"
    assert "unknown activation 'sigmoid'" in from_dict_error(data)


def test_from_dict_rejects_a_dangling_connection():
    data = good_dict()
    data["connections"].append({"source": 77, "destination": 2, "weight": 1.0,
                                "enabled": True})
    assert "dangling source, no node 77" in from_dict_error(data)


def test_from_dict_rejects_a_cycle():
    data = good_dict()
    data["nodes"].append({"id": 60, "kind": "hidden", "activation": "tanh"})
    data["connections"] += [{"source": 50, "destination": 60, "weight": 1.0, "enabled": True},
                            {"source": 60, "destination": 50, "weight": 1.0, "enabled": False}]
    assert "cycle" in from_dict_error(data)


def test_from_dict_rejects_duplicate_ids_and_connections():
    data = good_dict()
    data["nodes"].append(dict(data["nodes"][-1]))
    assert "duplicate node id 50" in from_dict_error(data)
    data = good_dict()
    data["connections"].append(dict(data["connections"][0]))
    assert "duplicate connection" in from_dict_error(data)


@pytest.mark.parametrize("change, message", [
    (lambda d: d["connections"].append({"source": 2, "destination": 50, "weight": 1.0,
                                        "enabled": True}), "leaves an output"),
    (lambda d: d["connections"].append({"source": 50, "destination": 1, "weight": 1.0,
                                        "enabled": True}), "goes into input node"),
    (lambda d: d["nodes"].pop(2), "missing output node 2"),
    (lambda d: d["nodes"][1].update(kind="hidden"), "node 1 must be of kind 'input'"),
    (lambda d: d["nodes"][0].update(activation="tanh"), "bias node 0 must be 'linear'"),
    (lambda d: d["connections"][0].update(weight=float("nan")), "finite number"),
    (lambda d: d["connections"][0].update(weight="1"), "finite number"),
    (lambda d: d["connections"][0].update(enabled=1), "true or false"),
    (lambda d: d["nodes"][3].update(id="x"), "node id 'x'"),
    (lambda d: d.update(version=2), "unsupported version"),
    (lambda d: d.update(extra=1), "unknown key 'extra'"),
    (lambda d: d.pop("connections"), "missing key 'connections'"),
    (lambda d: d["connections"][0].pop("enabled"), "connections[0]: missing key 'enabled'"),
])
def test_from_dict_names_the_problem(change, message):
    data = good_dict()
    change(data)
    assert message in from_dict_error(data)


def test_from_json_rejects_invalid_json():
    with pytest.raises(GenomeError, match="invalid JSON"):
        Genome.from_json("{")


# --- parameters ----------------------------------------------------------------------------

def test_default_params_are_the_authors_multineat_values():
    p = NeatParams()
    assert (p.add_connection, p.add_node, p.weight_mutation, p.activation_mutation) == (
        0.08, 0.01, 0.90, 0.03)
    assert p.max_weight == 8.0 and p.start_mutations == 10
    assert p.activations == ("tanh", "signed_step", "signed_gauss", "signed_sine", "linear")


@pytest.mark.parametrize("kwargs, field", [
    ({"add_node": -0.1}, "add_node"),
    ({"weight_sigma": float("inf")}, "weight_sigma"),
    ({"weight_replace": 1.5}, "weight_replace"),
    ({"keep_disabled": 2}, "keep_disabled"),
    ({"max_weight": 0.0}, "max_weight"),
    ({"initial_weight_range": 9.0}, "initial_weight_range"),
    ({"start_mutations": 2.5}, "start_mutations"),
    ({"activations": ("tanh", "relu")}, "activations"),
    ({"activations": ()}, "activations"),
    ({"activations": ("tanh", ["linear"])}, "activations"),
    ({"output_activation": "relu"}, "output_activation"),
    ({"add_connection": 0, "add_node": 0, "weight_mutation": 0, "activation_mutation": 0},
     "add_connection"),
])
def test_invalid_params_name_the_field(kwargs, field):
    with pytest.raises(ValueError, match=field):
        NeatParams(**kwargs)
