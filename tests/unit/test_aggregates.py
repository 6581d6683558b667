"""The fitness aggregates (fitness.aggregate: mean, min, signed; issue 25) without physics.

Each aggregate is checked against an implementation written here from docs/decisions.md's
definition alone (plain Python, one brain and one target at a time), on random per-target
values; then what the definition promises of ``signed`` (continuous, the paper's value above
min_progress, progress away counted against), the config key, the assessment that tells
RevDEknn and selection the configured value, re-scoring hand-made records, and the campaign's
variants (one per aggregate) and the ablation command's defaults.
"""

from __future__ import annotations

import itertools
import math
from pathlib import Path

import numpy as np
import pytest
from test_scheduler import BODY, DIRECTIONS, REVDE, TARGETS, invalid, outcomes_of, weights0

from tol_analysis.rescore import rescore_run, scoring, scoring_note
from tol_analysis.runs import Generation, Robot, RunData
from tol_evolution.optim.revde import RevDEkNN
from tol_evolution.results.scores import TrialScore
from tol_evolution.run.assessment import brain_fitness, learning_batches, score_batch
from tol_evolution.run.config import ConfigError, config_to_dict, load_config, same_config
from tol_evolution.run.fitness import (
    AGGREGATES,
    TARGET_TERMS,
    FitnessParams,
    aggregate_fitness,
    score_path,
)
from tol_sim.outcome import TrialOutcome

M = 0.06  # the quick preset's min_progress


# --- an independent implementation, from docs/decisions.md ----------------------------------

def paper_value(beta: float, theta: float, alpha: float, length: float, omega: float = 0.01,
                eps: float = 1e-10) -> float:
    """Equation 8's expression, without the floor."""
    return abs(beta) / (length + eps) * (beta / (theta + 1.0) - omega * alpha)


def reference(aggregate: str, trials: list[dict], m: float = M) -> float:
    """One brain's fitness from its trials (one dict of terms per target)."""
    f = [t["fitness"] for t in trials]
    if aggregate == "mean":
        return sum(f) / len(f)
    if aggregate == "min":
        return min(f)
    s = [t["fitness"] if t["beta"] >= m else
         paper_value(t["beta"], t["theta"], t["alpha"], t["path_length"]) + t["beta"] - m
         for t in trials]
    return sum(s) / len(s)


def random_trials(rng: np.random.Generator, n_brains: int, n_targets: int) -> list[list[dict]]:
    """Random but consistent per-target terms: |beta| <= L, F the paper's (0 below m); some
    betas exactly at m, some within 1e-9 of it."""
    brains = []
    for _ in range(n_brains):
        trials = []
        for _ in range(n_targets):
            beta = float(rng.choice([rng.uniform(-2, 2), M, M - 1e-9, M + 1e-9, 0.0]))
            theta = float(rng.uniform(0, math.pi))
            alpha = float(rng.uniform(0, 2))
            length = abs(beta) + float(rng.uniform(0, 3))
            f = paper_value(beta, theta, alpha, length) if beta >= M else 0.0
            trials.append({"fitness": f, "beta": beta, "theta": theta, "alpha": alpha,
                           "path_length": length})
        brains.append(trials)
    return brains


def as_terms(brains: list[list[dict]]) -> dict[str, np.ndarray]:
    return {k: np.array([[t[k] for t in trials] for trials in brains]) for k in TARGET_TERMS}


@pytest.mark.parametrize("aggregate", AGGREGATES)
@pytest.mark.parametrize("n_targets", [1, 3, 5])
def test_each_aggregate_equals_an_independent_implementation_on_random_values(aggregate,
                                                                              n_targets):
    rng = np.random.default_rng([25, n_targets, AGGREGATES.index(aggregate)])
    brains = random_trials(rng, 400, n_targets)
    got = aggregate_fitness(as_terms(brains), FitnessParams(min_progress=M,
                                                            aggregate=aggregate))
    want = [reference(aggregate, trials) for trials in brains]
    assert got.shape == (400,)
    assert got.tolist() == pytest.approx(want, rel=1e-12, abs=1e-15)


def test_mean_is_numpys_mean_over_the_targets_bit_for_bit():
    """What the assessment computed before the aggregates existed: f.mean(axis=1)."""
    brains = random_trials(np.random.default_rng(7), 200, 3)
    f = np.array([[t["fitness"] for t in trials] for trials in brains])
    assert aggregate_fitness(as_terms(brains)).tolist() == f.mean(axis=1).tolist()


def test_signed_equals_mean_when_every_target_makes_min_progress():
    brains = [[t | {"beta": abs(t["beta"]) + M, "fitness": paper_value(
        abs(t["beta"]) + M, t["theta"], t["alpha"], t["path_length"] + M)}
        | {"path_length": t["path_length"] + M} for t in trials]
        for trials in random_trials(np.random.default_rng(3), 100, 3)]
    terms = as_terms(brains)
    signed = aggregate_fitness(terms, FitnessParams(min_progress=M, aggregate="signed"))
    mean = aggregate_fitness(terms, FitnessParams(min_progress=M))
    assert signed.tolist() == mean.tolist()


def straight(end_x: float, end_y: float = 0.0) -> np.ndarray:
    return np.array([[0.0, 0.0], [end_x / 2, end_y / 2 + 0.01], [end_x, end_y]])


def signed_of(path: np.ndarray, direction: float = 0.0) -> tuple[float, float]:
    """(beta, signed value) of one trial toward ``direction``."""
    s = score_path(path, direction, FitnessParams(min_progress=M))
    terms = {k: np.array([[getattr(s, k)]]) for k in TARGET_TERMS}
    return s.beta, float(aggregate_fitness(terms, FitnessParams(min_progress=M,
                                                                aggregate="signed"))[0])


def test_signed_is_continuous_across_min_progress_where_the_papers_value_jumps():
    below, above = signed_of(straight(M - 1e-9)), signed_of(straight(M + 1e-9))
    assert below[0] < M <= above[0]
    assert above[1] == pytest.approx(below[1], abs=1e-8)
    paper = score_path(straight(M + 1e-9), 0.0, FitnessParams(min_progress=M)).fitness
    assert above[1] == paper > 0.01                  # the paper's jumps from 0 to this
    assert score_path(straight(M - 1e-9), 0.0, FitnessParams(min_progress=M)).fitness == 0
    # Along a sweep of end points the value changes by little between close ones.
    xs = np.linspace(-1.0, 1.0, 4001)
    values = [signed_of(straight(x, 0.3 * x))[1] for x in xs]
    assert max(abs(a - b) for a, b in itertools.pairwise(values)) < 0.01


def test_signed_counts_progress_away_from_a_target_against_the_robot():
    for end in (-0.01, -0.5, -2.2):
        beta, value = signed_of(straight(end))
        assert beta < 0 and value <= beta - M
    beta, still = signed_of(np.zeros((5, 2)))
    assert (beta, still) == (0.0, -M)
    # The one-way walker of docs/decisions.md loses to the steerer under min and signed.
    one_way = [score_path(straight(2.2), d, FitnessParams(min_progress=M)) for d in DIRECTIONS]
    steerer = [score_path(straight(0.3 * math.cos(d), 0.3 * math.sin(d)), d,
                          FitnessParams(min_progress=M)) for d in DIRECTIONS]
    for aggregate, walker_wins in (("mean", True), ("min", False), ("signed", False)):
        params = FitnessParams(min_progress=M, aggregate=aggregate)
        a, b = (float(aggregate_fitness({k: np.array([[getattr(s, k) for s in scores]])
                                         for k in TARGET_TERMS}, params)[0])
                for scores in (one_way, steerer))
        assert (a > b) == walker_wins, aggregate


# --- the config key --------------------------------------------------------------------------

@pytest.mark.parametrize("bad, says", [("avg", "must be one of mean, min, signed, got 'avg'"),
                                       ("Mean", "must be one of mean, min, signed"),
                                       (3, "must be a string, got 3")])
def test_the_config_refuses_an_aggregate_it_does_not_know_naming_the_key_and_the_choices(
        bad, says):
    with pytest.raises(ConfigError) as err:
        load_config("quick", {"fitness": {"aggregate": bad}})
    assert str(err.value).startswith("fitness.aggregate: ") and says in str(err.value)


def test_the_papers_mean_is_the_default_everywhere_and_the_resolved_config_records_it():
    for preset in ("paper", "quick", "steer"):
        cfg = load_config(preset)
        assert cfg.fitness_params().aggregate == "mean"
        assert config_to_dict(cfg)["fitness"]["aggregate"] == "mean"
    assert FitnessParams().aggregate == "mean"
    cfg = load_config("quick", {"fitness": {"aggregate": "signed"}})
    assert cfg.fitness_params() == FitnessParams(min_progress=0.06, aggregate="signed")
    assert load_config(config_to_dict(cfg)).fitness_params().aggregate == "signed"


def test_a_config_recorded_before_the_aggregate_existed_reads_as_the_papers_mean():
    cfg = load_config("quick")
    old = config_to_dict(cfg)
    del old["fitness"]["aggregate"]
    assert same_config(old, cfg)
    assert not same_config(old, load_config("quick", {"fitness": {"aggregate": "min"}}))


# --- the assessment: what RevDEknn and selection are told ------------------------------------

def score(f: float, beta: float) -> TrialScore:
    return TrialScore(0, 0, "learning", 0, 0, 0, 0.0, np.zeros(0), TrialOutcome(
        np.zeros((0, 4)), (0.0, 0.0)), beta=beta, theta=0.5, alpha=0.2, fitness=f,
        path_length=abs(beta) + 1.0)


def test_brain_fitness_combines_each_brains_targets_by_the_configured_aggregate():
    rows = [[(0.9, 1.2), (0.0, -0.4), (0.3, 0.5)], [(0.2, 0.3), (0.25, 0.4), (0.1, 0.2)]]
    scores = [score(f, b) for row in rows for f, b in row]
    for aggregate in AGGREGATES:
        got = brain_fitness(scores, 2, 3, FitnessParams(min_progress=M, aggregate=aggregate))
        want = [reference(aggregate, [{"fitness": f, "beta": b, "theta": 0.5, "alpha": 0.2,
                                       "path_length": abs(b) + 1.0} for f, b in row])
                for row in rows]
        assert got.tolist() == pytest.approx(want, rel=1e-12), aggregate
    assert brain_fitness(scores, 2, 3).tolist() == brain_fitness(
        scores, 2, 3, FitnessParams(aggregate="mean")).tolist()


def drive(task, params: FitnessParams, answer=outcomes_of):
    """Run one robot's assessment by hand, its batches scored with ``params``."""
    batches = [next(task)]
    try:
        while True:
            batches.append(task.send(score_batch(batches[-1], answer(batches[-1]), params)))
    except StopIteration as stop:
        return batches, stop.value


@pytest.mark.parametrize("aggregate", AGGREGATES)
def test_learning_is_told_the_configured_aggregate_and_keeps_its_best_brain(aggregate):
    params = FitnessParams(min_progress=0.0, aggregate=aggregate)
    told: list[float] = []

    class Recording(RevDEkNN):
        def tell(self, fitness):
            told.extend(float(v) for v in fitness)
            super().tell(fitness)

    factory = lambda x0: Recording(x0, np.random.default_rng(2), REVDE)  # noqa: E731
    batches, result = drive(learning_batches(3, 0, BODY, weights0(3), True, factory, TARGETS,
                                             DIRECTIONS, 2.0, params), params)
    want = []
    for b in batches:
        for k in range(len(b.brains)):
            trials = score_batch(b, outcomes_of(b), params)[3 * k:3 * k + 3]
            want.append(reference(aggregate, [{n: getattr(t, n) for n in TARGET_TERMS}
                                              for t in trials], m=0.0))
    assert told == pytest.approx(want, rel=1e-12)
    assert result.inherited_fitness == told[0]
    assert result.learned_fitness == max(told)


def test_a_body_that_cannot_be_simulated_scores_what_its_aggregate_gives_a_still_robot():
    for aggregate, expected in (("mean", 0.0), ("min", 0.0), ("signed", -M)):
        params = FitnessParams(min_progress=M, aggregate=aggregate)
        factory = lambda x0: RevDEkNN(x0, np.random.default_rng(1), REVDE)  # noqa: E731
        _, result = drive(learning_batches(6, 0, BODY, weights0(6), True, factory, TARGETS,
                                           DIRECTIONS, 2.0, params), params,
                          answer=lambda b: outcomes_of(b, invalid))
        assert (result.inherited_fitness, result.learned_fitness) == (expected, expected)
        assert result.failure


# --- re-scoring hand-made records ------------------------------------------------------------

def terms_of(trials: list[dict]) -> dict[str, list[float]]:
    return {k: [t[k] for t in trials] for k in TARGET_TERMS}


def handmade_run() -> RunData:
    """Two robots, one generation; each with recorded terms and the fitness of the mean."""
    brains = random_trials(np.random.default_rng(11), 4, 3)
    robots = {}
    for rid in (0, 1):
        inherited, best = brains[2 * rid], brains[2 * rid + 1]
        fi, fb = reference("mean", inherited), reference("mean", best)
        robots[rid] = Robot(rid, 0, (), fi, fb, fb - fi, 2, {}, {"name": "r", "modules": []},
                            inherited_terms=terms_of(inherited), best_terms=terms_of(best))
    fit = [robots[0].fitness, robots[1].fitness]
    gen = Generation(0, [0, 1], float(np.mean(fit)), max(fit), 2, 4, 12)
    config = {"fitness": {"omega": 0.01, "epsilon": 1e-10, "min_progress": M}}
    return RunData(Path("/runs/x"), "evolution_learning", 1, config, robots, [gen], False, [])


@pytest.mark.parametrize("aggregate", AGGREGATES)
def test_rescoring_recomputes_every_robot_and_generation_from_the_recorded_terms(aggregate):
    run = handmade_run()
    again = rescore_run(run, aggregate)
    assert again.rescored == aggregate == again.scored_by and run.scored_by == "mean"
    for rid, rb in run.robots.items():
        inherited = [dict(zip(TARGET_TERMS, v)) for v in zip(*rb.inherited_terms.values())]
        best = [dict(zip(TARGET_TERMS, v)) for v in zip(*rb.best_terms.values())]
        got = again.robots[rid]
        assert got.inherited_fitness == pytest.approx(reference(aggregate, inherited))
        assert got.learned_fitness == pytest.approx(reference(aggregate, best))
        assert got.learning_delta == got.learned_fitness - got.inherited_fitness
    fit = [again.robots[i].fitness for i in (0, 1)]
    assert again.generations[0].max_fitness == max(fit)
    assert again.generations[0].mean_fitness == pytest.approx(sum(fit) / 2)
    note = scoring_note(scoring([again]))
    assert note.startswith("**Fitness re-scored** under `" + aggregate + "`")
    if aggregate == "mean":     # the recorded values, exactly
        assert [r.fitness for r in again.robots.values()] == [
            r.fitness for r in run.robots.values()]


def test_a_report_of_the_papers_fitness_as_recorded_carries_no_note():
    assert scoring_note(scoring([handmade_run()])) == ""


# --- the campaign's variants and the ablation command ----------------------------------------

def test_a_campaign_runs_each_variant_in_its_own_directory_on_one_world(tmp_path):
    from tol_evolution.run.campaign import Campaign, aggregate_variants
    from tol_evolution.run.evolution import RunError

    cfg = load_config("quick")
    variants = aggregate_variants(cfg, list(AGGREGATES))
    c = Campaign(cfg, ["evolution_learning"], 2, tmp_path, None, variants=variants)
    assert [r.out.name for r in c.runs] == [f"{a}-evolution_learning-seed{s}"
                                           for s in (1, 2) for a in AGGREGATES]
    assert [r.cfg.fitness_params().aggregate for r in c.runs] == list(AGGREGATES) * 2
    assert c.info["variants"]["min"]["fitness"]["aggregate"] == "min"
    assert aggregate_variants(cfg, None) == {}
    other = load_config("quick", {"trial": {"duration": 20.0}})
    with pytest.raises(RunError, match=r"variant slow: trial differ"):
        Campaign(cfg, ["evolution_learning"], 1, tmp_path, None, variants={"slow": other})


def test_the_ablation_is_the_campaign_with_learning_once_per_aggregate():
    from tol_evolution.cli import campaign
    from tol_evolution.cli.main_job import ABLATION_DEFAULTS

    args = campaign.parser("ablation").parse_args([*ABLATION_DEFAULTS])
    assert (args.methods, args.aggregates, args.preset, args.repetitions) == (
        ["evolution_learning"], list(AGGREGATES), "quick", 5)
    mine = campaign.parser("ablation").parse_args([*ABLATION_DEFAULTS, "--aggregates", "mean",
                                                   "min", "--repetitions", "2"])
    assert (mine.aggregates, mine.repetitions) == (["mean", "min"], 2)
