"""Unit tests for tol_evolution.optim.revde: the reversible mutation, crossover and the RevDEknn
ask/tell schedule (counts, bounds, elitism, surrogate, determinism, errors)."""

import math

import numpy as np
import pytest

from tol_evolution.optim.revde import (
    RevDEkNN,
    RevDEParams,
    reversible_matrix,
    reversible_mutation,
    uniform_crossover,
)

CENTRE = np.array([0.5, -0.3, 0.2, 0.7, -0.6, 0.1])


def sphere(x: np.ndarray) -> float:
    """-|x - c|^2 with c = CENTRE (repeated to x's length), inside the default bounds."""
    return -float(np.sum((x - np.resize(CENTRE, x.size)) ** 2))


def run(learner: RevDEkNN, fitness=sphere) -> list[np.ndarray]:
    """Drive a learner to the end; return every ask."""
    asks = []
    while not learner.done:
        batch = learner.ask()
        asks.append(batch)
        learner.tell([fitness(x) for x in batch])
    return asks


# --- reversible mutation -------------------------------------------------------------------

def test_r_is_the_papers_matrix():
    # F = 0.5: row 2 = (-F, 1 - F^2, F + F^2) = (-0.5, 0.75, 0.75); row 3 = (F + F^2,
    # -F + F^2 + F^3, 1 - 2F^2 - F^3) = (0.75, -0.5 + 0.25 + 0.125, 1 - 0.5 - 0.125).
    expected = [[1.0, 0.5, -0.5], [-0.5, 0.75, 0.75], [0.75, -0.125, 0.375]]
    assert reversible_matrix(0.5) == pytest.approx(np.array(expected), abs=1e-15)


@pytest.mark.parametrize("f", [0.1, 0.5, 0.9, 2.0])
def test_r_matches_the_three_step_definition_per_dimension(f):
    rng = np.random.default_rng(7)
    for _ in range(20):
        triplet = rng.uniform(-1.0, 1.0, size=(3, 6))
        assert reversible_matrix(f) @ triplet == pytest.approx(reversible_mutation(triplet, f),
                                                               abs=1e-12)


def test_three_step_definition_by_hand():
    # x1 = 1, x2 = 2, x3 = 4, F = 0.5: y1 = 1 + 0.5 (2 - 4) = 0; y2 = 2 + 0.5 (4 - 0) = 4;
    # y3 = 4 + 0.5 (0 - 4) = 2.
    y = reversible_mutation(np.array([[1.0], [2.0], [4.0]]), 0.5)
    assert y[:, 0] == pytest.approx([0.0, 4.0, 2.0])


@pytest.mark.parametrize("f", [0.1, 0.5, 1.0, 3.0])
def test_r_is_invertible_and_the_inverse_recovers_the_triplet(f):
    # Each step of de3 is a shear, so det R = 1 whatever F.
    r = reversible_matrix(f)
    assert np.linalg.det(r) == pytest.approx(1.0)
    triplet = np.random.default_rng(3).normal(size=(3, 5))
    assert np.linalg.solve(r, r @ triplet) == pytest.approx(triplet, abs=1e-9)


def test_reversible_mutation_rejects_a_non_triplet():
    with pytest.raises(ValueError, match="shape"):
        reversible_mutation(np.zeros((2, 4)), 0.5)


# --- uniform crossover ---------------------------------------------------------------------

@pytest.mark.parametrize("p", [0.9, 0.3])
def test_uniform_crossover_takes_each_dimension_from_the_mutant_with_probability_p(p):
    # 100 000 Bernoulli(p) draws: the standard error is at most 0.0016, the bound 0.01 is > 6 SE.
    y, x = np.ones((2000, 50)), np.zeros((2000, 50))
    v = uniform_crossover(y, x, p, np.random.default_rng(11))
    assert set(np.unique(v)) <= {0.0, 1.0}
    assert abs(v.mean() - p) < 0.01


def test_uniform_crossover_with_p_one_is_the_mutant():
    y = np.arange(12.0).reshape(3, 4)
    assert np.array_equal(uniform_crossover(y, -y, 1.0, np.random.default_rng(0)), y)


# --- schedule ------------------------------------------------------------------------------

def test_first_ask_holds_x0_exactly_then_unclipped_perturbations():
    # The authors' schedule: x0 + N(0, sigma^2), sigma = 2 weight units (N(0, 1) in
    # CPPN-output units under w = 2o - 1), not clipped into [-3, 1].
    x0 = np.array([0.3, -0.2, 0.95, -0.99])
    first = RevDEkNN(x0, np.random.default_rng(0)).ask()
    assert first.shape == (10, 4)
    assert np.array_equal(first[0], x0)
    noise = np.random.default_rng(0).normal(0.0, 2.0, size=(9, 4))
    np.testing.assert_array_equal(first[1:], x0 + noise)
    assert first[1:].max() > 1.0  # some leave the box: nothing clipped them


def test_clip_initial_clips_the_first_perturbations():
    x0 = np.array([0.3, -0.2, 0.95, -0.99])
    params = RevDEParams(clip_initial=True)
    first = RevDEkNN(x0, np.random.default_rng(0), params).ask()
    assert np.array_equal(first[0], x0)
    noise = np.random.default_rng(0).normal(0.0, 2.0, size=(9, 4))
    np.testing.assert_array_equal(first[1:], np.clip(x0 + noise, -3.0, 1.0))
    assert first[1:].min() >= -3.0 and first[1:].max() <= 1.0


def test_x0_outside_the_bounds_is_assessed_as_given():
    # The learning delta compares against the inherited brain itself, even out of range.
    x0 = np.array([10.0, 0.0])
    learner = RevDEkNN(x0, np.random.default_rng(0), RevDEParams(clip_initial=True))
    first = learner.ask()
    assert np.array_equal(first[0], x0)
    assert first[1:, 0] == pytest.approx(np.ones(9))  # 10 + N(0, 4) < 1 needs a 4.5-sigma draw


def test_every_candidate_respects_the_bounds():
    params = RevDEParams(lower=-0.5, upper=0.25, clip_initial=True)
    learner = RevDEkNN(np.full(6, 0.2), np.random.default_rng(5), params)
    asks = run(learner)
    everything = np.vstack(asks)
    assert everything.min() >= -0.5 and everything.max() <= 0.25
    assert everything.min() == -0.5 and everything.max() == 0.25  # clipping did happen


def test_defaults_assess_110_candidates():
    # X + g X = 10 + 10 * 10.
    learner = RevDEkNN(np.zeros(6), np.random.default_rng(1))
    asks = run(learner)
    assert [len(a) for a in asks] == [10] * 11
    assert learner.evaluations == len(learner.history) == 110
    assert learner.iteration == 10
    assert RevDEParams().assessments == 110


@pytest.mark.parametrize(("population", "iterations", "expected"),
                         [(5, 3, 5 + 15), (3, 0, 3), (4, 2, 4 + 8), (12, 1, 12 + 12)])
def test_assessments_are_counted_exactly(population, iterations, expected):
    params = RevDEParams(population=population, iterations=iterations)
    learner = RevDEkNN(np.zeros(3), np.random.default_rng(2), params)
    told = 0
    while not learner.done:
        assert learner.evaluations == told
        batch = learner.ask()
        learner.tell([sphere(x) for x in batch])
        told += len(batch)
    assert learner.evaluations == told == expected == params.assessments
    assert learner.iteration == iterations


def test_done_only_after_the_last_iterations_tell():
    learner = RevDEkNN(np.zeros(2), np.random.default_rng(4), RevDEParams(iterations=2))
    states = []
    while not learner.done:
        states.append((learner.iteration, learner.done))
        batch = learner.ask()
        learner.tell([-float(np.sum(x**2)) for x in batch])
    assert states == [(0, False), (0, False), (1, False)]
    assert (learner.iteration, learner.done) == (2, True)


def test_asks_never_repeat_an_assessed_point():
    learner = RevDEkNN(np.zeros(4), np.random.default_rng(8))
    run(learner)
    points = np.array([x for x, _ in learner.history])
    assert len(np.unique(points, axis=0)) == len(points) == 110


def test_best_never_decreases_and_the_population_is_the_best_of_everything_assessed():
    learner = RevDEkNN(np.zeros(6), np.random.default_rng(3))
    bests = []
    while not learner.done:
        batch = learner.ask()
        learner.tell([sphere(x) for x in batch])
        bests.append(learner.best_f)
        fitness = sorted((f for _, f in learner.history), reverse=True)
        assert list(learner.population_fitness) == fitness[:10]
        assert learner.best_f == fitness[0] == learner.population_fitness[0]
    assert bests == sorted(bests)
    for x, f in zip(learner.population, learner.population_fitness):
        assert sphere(x) == f


@pytest.mark.parametrize("seed", range(5))
def test_learning_clearly_improves_a_smooth_function(seed):
    # x0 = 0 scores -|c|^2 = -(0.25 + 0.09 + 0.04 + 0.49 + 0.36 + 0.01) = -1.24.
    learner = RevDEkNN(np.zeros(6), np.random.default_rng(seed))
    batch = learner.ask()
    learner.tell([sphere(x) for x in batch])
    initial_best = learner.best_f
    assert learner.inherited_f == pytest.approx(-1.24)
    run(learner)
    assert learner.best_f > initial_best + 0.25
    assert np.linalg.norm(learner.best_x - CENTRE) < math.sqrt(1.24) - 0.1
    assert learner.best_f == sphere(learner.best_x)


def test_inherited_fitness_is_the_fitness_of_x0_itself():
    x0 = np.array([0.1, 0.2, -0.3])
    learner = RevDEkNN(x0, np.random.default_rng(0))
    run(learner, lambda x: -float(np.sum((x - 0.5) ** 2)))
    # -(0.16 + 0.09 + 0.64) = -0.89
    assert learner.inherited_f == pytest.approx(-0.89)
    assert np.array_equal(learner.history[0][0], x0)
    assert learner.best_f - learner.inherited_f >= 0.0


def test_surrogate_is_trained_on_every_assessed_point():
    # With K = 1 the KNN reproduces the fitness of every point it was fitted on exactly.
    learner = RevDEkNN(np.zeros(5), np.random.default_rng(6), RevDEParams(neighbours=1))
    assert learner.surrogate is None
    while not learner.done:
        batch = learner.ask()
        learner.tell([sphere(x) for x in batch])
        if learner.done:
            break
        assert learner.surrogate.n_samples_fit_ == learner.evaluations
        xs = np.array([x for x, _ in learner.history])
        fs = np.array([f for _, f in learner.history])
        assert np.array_equal(learner.surrogate.predict(xs), fs)


def test_neighbours_are_capped_by_the_points_assessed():
    # K = 50 > 10 assessed points after the first tell: the surrogate averages all 10.
    learner = RevDEkNN(np.zeros(3), np.random.default_rng(0), RevDEParams(neighbours=50))
    batch = learner.ask()
    learner.tell([sphere(x) for x in batch])
    assert learner.surrogate.n_neighbors == 10


def test_the_same_seed_gives_the_same_asks():
    a = run(RevDEkNN(np.zeros(4), np.random.default_rng(42)))
    b = run(RevDEkNN(np.zeros(4), np.random.default_rng(42)))
    c = run(RevDEkNN(np.zeros(4), np.random.default_rng(43)))
    assert len(a) == len(b)
    assert all(np.array_equal(p, q) for p, q in zip(a, b))
    assert not np.array_equal(a[1], c[1])


def test_crossover_that_keeps_the_parents_proposes_nothing_new():
    # p ~ 0: every candidate is the triplet member it was crossed with, a population member
    # already assessed, so each iteration passes without an assessment: X in total.
    params = RevDEParams(crossover=1e-12, population=4, iterations=3, clip_initial=True)
    learner = RevDEkNN(np.zeros(3), np.random.default_rng(0), params)
    asks = run(learner)
    assert [len(a) for a in asks] == [4]
    assert learner.done and learner.evaluations == 4 and learner.iteration == 3


def test_a_body_without_joints_needs_one_assessment():
    # D = 0: the only brain is the empty vector; the population is X copies of it.
    learner = RevDEkNN(np.zeros(0), np.random.default_rng(0))
    batch = learner.ask()
    assert batch.shape == (1, 0)
    learner.tell([0.25])
    assert learner.done and learner.evaluations == 1
    assert learner.population.shape == (10, 0)
    assert learner.best_f == learner.inherited_f == 0.25
    assert learner.best_x.shape == (0,)
    with pytest.raises(RuntimeError, match="done"):
        learner.ask()


# --- API errors ----------------------------------------------------------------------------

def test_ask_twice_without_tell_is_an_error():
    learner = RevDEkNN(np.zeros(2), np.random.default_rng(0))
    learner.ask()
    with pytest.raises(RuntimeError, match="twice"):
        learner.ask()


def test_tell_without_ask_is_an_error():
    with pytest.raises(RuntimeError, match="ask"):
        RevDEkNN(np.zeros(2), np.random.default_rng(0)).tell([0.0] * 10)


def test_results_before_any_tell_are_an_error():
    learner = RevDEkNN(np.zeros(2), np.random.default_rng(0))
    for name in ("best_x", "best_f", "inherited_f", "population", "population_fitness"):
        with pytest.raises(RuntimeError, match="nothing assessed"):
            getattr(learner, name)


@pytest.mark.parametrize("fitness", [[0.0] * 9, [0.0] * 11, [[0.0] * 10]])
def test_tell_with_the_wrong_number_of_values_is_an_error(fitness):
    learner = RevDEkNN(np.zeros(2), np.random.default_rng(0))
    learner.ask()
    with pytest.raises(ValueError, match="10 fitness values"):
        learner.tell(fitness)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_fitness_is_an_error_and_changes_nothing(bad):
    learner = RevDEkNN(np.zeros(2), np.random.default_rng(0))
    learner.ask()
    with pytest.raises(ValueError, match=r"fitness\[3\]"):
        learner.tell([0.0, 0.0, 0.0, bad] + [0.0] * 6)
    assert learner.evaluations == 0 and learner.history == []
    learner.tell([0.0] * 10)
    assert learner.evaluations == 10


@pytest.mark.parametrize("x0", [np.zeros((2, 2)), np.array([0.0, math.nan])])
def test_a_malformed_x0_is_an_error(x0):
    with pytest.raises(ValueError, match="x0"):
        RevDEkNN(x0, np.random.default_rng(0))


@pytest.mark.parametrize(("field", "value"), [
    ("population", 2), ("population", 3.0), ("population", True),
    ("scaling", 0.0), ("scaling", -0.5), ("scaling", math.nan),
    ("crossover", 0.0), ("crossover", 1.5),
    ("neighbours", 0),
    ("iterations", -1),
    ("init_sigma", 0.0), ("init_sigma", math.inf),
    ("lower", 1.0), ("upper", -3.0), ("upper", math.nan), ("clip_initial", 1),
])
def test_params_reject_invalid_values_naming_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        RevDEParams(**{field: value})


def test_params_accept_numpy_integers_and_the_paper_defaults():
    params = RevDEParams(population=np.int64(5))
    assert params.population == 5 and type(params.population) is int
    defaults = RevDEParams()
    assert (defaults.population, defaults.scaling, defaults.crossover, defaults.neighbours,
            defaults.iterations) == (10, 0.5, 0.9, 3, 10)
