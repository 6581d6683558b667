"""Unit tests for tol_evolution.optim.ea: (mu + lambda) ask/tell on a toy float-vector genome."""

from collections import Counter

import numpy as np
import pytest

from tol_evolution.optim.ea import Candidate, EAParams, MuPlusLambda

DIM = 4


def init(rng: np.random.Generator) -> np.ndarray:
    return rng.normal(0.0, 1.0, DIM)


def crossover(a: np.ndarray, b: np.ndarray, rng: np.random.Generator,
              a_is_fitter: bool) -> np.ndarray:
    return np.where(rng.random(DIM) < 0.5, a, b)


def mutate(x: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    return x + rng.normal(0.0, 0.1, DIM)


def sphere(candidates: list[Candidate]) -> dict[int, float]:
    return {c.id: -float(np.sum(c.genome ** 2)) for c in candidates}


def make(params: EAParams | None = None, seed: int = 1, **ops) -> MuPlusLambda:
    ops = {"init": init, "crossover": crossover, "mutate": mutate, **ops}
    return MuPlusLambda(params or EAParams(), seed, ops["init"], ops["crossover"], ops["mutate"])


def run(ea: MuPlusLambda, rounds: int, fitness=sphere) -> list[list[Candidate]]:
    asks = []
    for _ in range(rounds):
        batch = ea.ask()
        asks.append(batch)
        ea.tell(fitness(batch))
    return asks


def same_asks(first: list[list[Candidate]], second: list[list[Candidate]]) -> bool:
    return all(
        (a.id, a.generation, a.parents) == (b.id, b.generation, b.parents)
        and np.array_equal(a.genome, b.genome)
        for batch_a, batch_b in zip(first, second, strict=True)
        for a, b in zip(batch_a, batch_b, strict=True))


def test_defaults_are_the_papers_table_2():
    p = EAParams()
    assert (p.population, p.offspring, p.generations, p.tournament) == (100, 50, 30, 2)
    assert (p.crossover_prob, p.mutation_prob, p.survivors) == (0.8, 0.8, "paper")
    assert p.robots_per_run == 100 + 30 * 50 == 1600


def test_first_ask_is_the_random_initial_population():
    ea = make()
    batch = ea.ask()
    assert [c.id for c in batch] == list(range(100))
    assert all(c.generation == 0 and c.parents == () for c in batch)
    assert ea.robots_built == 100
    assert ea.generation == -1 and ea.population == []
    assert len({c.genome.tobytes() for c in batch}) == 100


def test_later_asks_give_offspring_children_of_the_current_population():
    ea = make()
    run(ea, 1)
    assert ea.generation == 0
    for generation in (1, 2):
        members = {c.id for c, _ in ea.population}
        batch = ea.ask()
        first_id = 100 + 50 * (generation - 1)
        assert [c.id for c in batch] == list(range(first_id, first_id + 50))
        assert all(c.generation == generation for c in batch)
        for c in batch:
            assert len(c.parents) == 2 and c.parents[0] != c.parents[1]
            assert set(c.parents) <= members
        ea.tell(sphere(batch))
        assert ea.generation == generation
        assert len(ea.population) == 100
    assert ea.robots_built == 200


def test_asking_twice_before_tell_returns_the_same_candidates():
    ea = make(EAParams(population=6, offspring=3))
    assert ea.ask() == ea.ask()
    run(ea, 1)
    assert ea.ask() == ea.ask()
    assert ea.robots_built == 9


def test_paper_survivors_are_the_best_parents_plus_all_offspring():
    # mu = 4, lambda = 2: the best 4 - 2 = 2 parents (ids 1 and 2) survive with both children,
    # even though child 4 is worse than every parent.
    ea = make(EAParams(population=4, offspring=2, survivors="paper"))
    ea.ask()
    ea.tell({0: 1.0, 1: 4.0, 2: 3.0, 3: 2.0})
    children = ea.ask()
    assert [c.id for c in children] == [4, 5]
    ea.tell({4: -10.0, 5: 0.5})
    assert [(c.id, f) for c, f in ea.population] == [(1, 4.0), (2, 3.0), (4, -10.0), (5, 0.5)]


def test_paper_survivors_break_fitness_ties_by_the_lower_id():
    ea = make(EAParams(population=4, offspring=2))
    ea.ask()
    ea.tell({0: 1.0, 1: 2.0, 2: 2.0, 3: 2.0})
    ea.ask()
    ea.tell({4: 0.0, 5: 0.0})
    assert [c.id for c, _ in ea.population] == [1, 2, 4, 5]


def test_tournament_survivors_are_mu_distinct_members_favouring_the_fitter():
    kept = Counter()
    for seed in range(200):
        ea = make(EAParams(population=4, offspring=2, survivors="tournament"), seed=seed)
        ea.ask()
        ea.tell({0: 0.0, 1: 1.0, 2: 2.0, 3: 3.0})
        ea.ask()
        ea.tell({4: 4.0, 5: 5.0})
        ids = [c.id for c, _ in ea.population]
        assert len(ids) == 4 == len(set(ids)) and set(ids) <= set(range(6))
        kept.update(ids)
    # 4 of 6 survive: fitter members more often (about 190, 155, 95, 45 of 200 here).
    assert kept[0] < kept[1] < kept[3] < kept[5]
    assert kept[0] > 0                     # but the worst can survive (not truncation)


def test_tournament_survivors_allow_more_offspring_than_population():
    ea = make(EAParams(population=4, offspring=6, survivors="tournament"))
    run(ea, 3)
    assert len({c.id for c, _ in ea.population}) == 4


def test_best_fitness_never_decreases_with_paper_survivors():
    ea = make(EAParams(population=20, offspring=10, generations=15))
    ea.tell(sphere(ea.ask()))
    initial = best = ea.best[1]
    while not ea.done:
        ea.tell(sphere(ea.ask()))
        assert ea.best[1] >= best
        best = ea.best[1]
    assert best > initial


def test_binary_tournament_picks_the_fitter_parent():
    # Fitness = id: the winner of 2 uniform draws from 0..99 has mean id ~66 (33 if random).
    ids = []
    for seed in range(5):
        ea = make(EAParams(population=100, offspring=100), seed=seed)
        ea.tell({c.id: float(c.id) for c in ea.ask()})
        ids += [p for c in ea.ask() for p in c.parents]
    assert 60 < np.mean(ids) < 72


def test_binary_tournament_ties_go_to_the_lower_id():
    ids = []
    for seed in range(5):
        ea = make(EAParams(population=100, offspring=100), seed=seed)
        ea.tell({c.id: 0.0 for c in ea.ask()})
        ids += [c.parents[0] for c in ea.ask()]
    assert 28 < np.mean(ids) < 38


def test_crossover_and_mutation_happen_with_their_probabilities():
    calls = Counter()

    def counting_crossover(a, b, rng, a_is_fitter):
        calls["crossover"] += 1
        return crossover(a, b, rng, a_is_fitter)

    def counting_mutate(x, rng):
        calls["mutate"] += 1
        return mutate(x, rng)

    ea = make(EAParams(population=100, offspring=100, generations=4, crossover_prob=0.8,
                       mutation_prob=0.3), crossover=counting_crossover, mutate=counting_mutate)
    run(ea, 5)
    # 400 children: expected 320 crossovers (sd 8) and 120 mutations (sd 9).
    assert 280 < calls["crossover"] < 360
    assert 85 < calls["mutate"] < 155


@pytest.mark.parametrize(("cross", "mut"), [(0.0, 0.0), (1.0, 1.0), (0.0, 1.0)])
def test_probabilities_zero_and_one_are_exact(cross: float, mut: float):
    calls = Counter()

    def counting_crossover(a, b, rng, a_is_fitter):
        calls["crossover"] += 1
        return a

    def counting_mutate(x, rng):
        calls["mutate"] += 1
        return x

    ea = make(EAParams(population=10, offspring=5, crossover_prob=cross, mutation_prob=mut),
              crossover=counting_crossover, mutate=counting_mutate)
    run(ea, 3)
    assert calls["crossover"] == 10 * cross
    assert calls["mutate"] == 10 * mut


def test_without_crossover_the_child_is_a_copy_of_the_fitter_parent():
    ea = make(EAParams(population=10, offspring=10, crossover_prob=0.0, mutation_prob=0.0))
    ea.tell(sphere(ea.ask()))
    by_id = {c.id: (c, f) for c, f in ea.population}
    for child in ea.ask():
        a, b = (by_id[p] for p in child.parents)
        fitter = a if (a[1], -a[0].id) > (b[1], -b[0].id) else b
        assert np.array_equal(child.genome, fitter[0].genome)
        assert child.genome is not fitter[0].genome


def test_crossover_is_told_which_parent_is_fitter():
    seen = []

    def recording_crossover(a, b, rng, a_is_fitter):
        seen.append((a, b, a_is_fitter))
        return a

    ea = make(EAParams(population=10, offspring=10, crossover_prob=1.0),
              crossover=recording_crossover)
    ea.tell(sphere(ea.ask()))
    fitness = {c.genome.tobytes(): f for c, f in ea.population}
    ea.ask()
    assert len(seen) == 10
    for a, b, a_is_fitter in seen:
        assert a_is_fitter == (fitness[a.tobytes()] > fitness[b.tobytes()])


def test_same_seed_and_tells_give_the_same_run():
    params = EAParams(population=10, offspring=5, generations=5)
    assert same_asks(run(make(params, seed=7), 6), run(make(params, seed=7), 6))
    assert not same_asks(run(make(params, seed=7), 1), run(make(params, seed=8), 1))


def test_the_order_of_the_fitness_mapping_does_not_matter():
    params = EAParams(population=10, offspring=5, generations=5)

    def reversed_sphere(batch):
        return dict(reversed(sphere(batch).items()))

    assert same_asks(run(make(params), 6), run(make(params), 6, reversed_sphere))


def test_the_run_is_done_after_generations_offspring_rounds():
    ea = make(EAParams(population=6, offspring=3, generations=3))
    asks = 0
    while not ea.done:
        ea.tell(sphere(ea.ask()))
        asks += 1
    assert asks == 1 + 3 and ea.generation == 3
    assert ea.robots_built == 6 + 3 * 3 == ea.params.robots_per_run
    with pytest.raises(RuntimeError, match="done"):
        ea.ask()


def test_zero_generations_stops_after_the_initial_population():
    ea = make(EAParams(population=6, offspring=3, generations=0))
    ea.tell(sphere(ea.ask()))
    assert ea.done


@pytest.mark.parametrize(("field", "value"), [
    ("population", 1), ("population", 10.0), ("offspring", 0), ("generations", -1),
    ("tournament", 0), ("crossover_prob", 1.5), ("mutation_prob", -0.1),
    ("mutation_prob", True), ("survivors", "best"), ("offspring", 101)])
def test_bad_params_are_refused_naming_the_field(field: str, value):
    with pytest.raises(ValueError, match=f"^{field}: "):
        EAParams(**{field: value})


def test_offspring_may_exceed_population_with_tournament_survivors():
    assert EAParams(population=4, offspring=10, survivors="tournament").offspring == 10


def test_bad_tells_are_refused_naming_the_id():
    ea = make(EAParams(population=4, offspring=2))
    with pytest.raises(RuntimeError, match="without a pending ask"):
        ea.tell({})
    ea.ask()
    with pytest.raises(ValueError, match="candidate 3 is missing"):
        ea.tell({0: 1.0, 1: 1.0, 2: 1.0})
    with pytest.raises(ValueError, match="candidate 2: must be a finite number, got nan"):
        ea.tell({0: 1.0, 1: 1.0, 2: float("nan"), 3: 1.0})
    with pytest.raises(ValueError, match="candidate 1: must be a finite number, got 'fast'"):
        ea.tell({0: 1.0, 1: "fast", 2: 1.0, 3: 1.0})
    with pytest.raises(ValueError, match="id 9"):
        ea.tell({0: 1.0, 1: 1.0, 2: 1.0, 3: 1.0, 9: 1.0})
    ea.tell({0: 1.0, 1: 1.0, 2: 1.0, 3: np.float32(1.0)})
    assert ea.generation == 0


def test_a_negative_seed_is_refused():
    with pytest.raises(ValueError, match="rng_seed"):
        make(seed=-1)
