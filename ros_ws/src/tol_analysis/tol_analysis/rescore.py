"""Recorded runs re-scored under another fitness aggregate, without simulating again.

    runs = rescore_runs(load_runs(["runs/x"]), "min")     # every fitness under min
    scoring(runs)         # {"selected_by": [...], "scored_by": "min", "rescored": True, ...}

Every /trials record keeps its per-target terms (F, beta, theta, alpha and the path length:
run.fitness.TARGET_TERMS), so a robot's fitness under any aggregate (run/fitness.py,
``aggregate_fitness``, the function learning and selection use) is recomputed from them
exactly: its inherited fitness from its inherited brain's trials, its learned fitness from
the trials of the brain whose fitness counts (Individual.best_weights), the learning delta as
their difference, and each generation's mean and max from its population's re-scored fitness,
as the run computed them. Under the run's own aggregate that gives back the recorded values
bit for bit (tests/unit/test_aggregate_runs.py).

What re-scoring does not change is what the run's own aggregate chose: which robots survived
and which brain learning kept. It answers "how do the robots this run selected score under that
aggregate", not "what would that aggregate have selected" (that takes a run with it:
``main_job ablation``). So under another aggregate a learned brain can score below the
inherited one: a negative learning delta.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence

import numpy as np

from tol_analysis.runs import AnalysisError, Generation, Robot, RunData
from tol_evolution.run.fitness import AGGREGATES, PAPER_AGGREGATE, FitnessParams, aggregate_fitness

# What each aggregate is, in the report's words.
AGGREGATE_WORDS: Mapping[str, str] = {
    "mean": "the mean over the targets, 0 for a target missed (the paper's)",
    "min": "the worst target's fitness",
    "signed": "the mean over the targets, progress away from a target counted against it",
}


def fitness_params(run: RunData, aggregate: str) -> FitnessParams:
    """The run's equation-8 constants with ``aggregate`` (a ValueError names a bad one)."""
    return FitnessParams(**{**run.config.get("fitness", {}), "aggregate": aggregate})


def robot_fitness(terms: Mapping[str, Sequence[float]], params: FitnessParams) -> float:
    """One brain's fitness from its per-target terms: aggregate_fitness on a one-brain batch,
    as the assessment computes it (run/assessment.py, brain_fitness)."""
    return float(aggregate_fitness({k: np.asarray(v, dtype=float)[np.newaxis, :]
                                    for k, v in terms.items()}, params)[0])


def _robot(run: RunData, rb: Robot, params: FitnessParams) -> Robot:
    if rb.inherited_terms is None or rb.best_terms is None:
        raise AnalysisError(f"{run.path}: robot {rb.id}'s trials toward every target are not "
                            f"all recorded, so its fitness cannot be re-scored")
    inherited = robot_fitness(rb.inherited_terms, params)
    learned = robot_fitness(rb.best_terms, params)
    return dataclasses.replace(rb, inherited_fitness=inherited, learned_fitness=learned,
                               learning_delta=learned - inherited)


def _generation(g: Generation, robots: dict[int, Robot]) -> Generation:
    fit = np.array([robots[i].fitness for i in g.population if i in robots])
    if not len(fit):
        return g
    return dataclasses.replace(g, mean_fitness=float(fit.mean()), max_fitness=float(fit.max()))


def rescore_run(run: RunData, aggregate: str) -> RunData:
    """``run`` with every robot's and generation's fitness re-scored under ``aggregate``."""
    if aggregate not in AGGREGATES:
        raise AnalysisError(f"--rescore: must be one of {', '.join(AGGREGATES)}, got "
                            f"{aggregate!r}")
    params = fitness_params(run, aggregate)
    robots = {i: _robot(run, rb, params) for i, rb in run.robots.items()}
    return dataclasses.replace(run, robots=robots, rescored=aggregate,
                               generations=[_generation(g, robots) for g in run.generations])


def rescore_runs(runs: list[RunData], aggregate: str | None) -> list[RunData]:
    """Every run re-scored under ``aggregate``; None leaves them as recorded."""
    return list(runs) if aggregate is None else [rescore_run(r, aggregate) for r in runs]


def scores_under(run: RunData, rb: Robot) -> dict[str, float]:
    """A robot's learned (best brain's) fitness under every aggregate."""
    if rb.best_terms is None:
        return {}
    return {a: robot_fitness(rb.best_terms, fitness_params(run, a)) for a in AGGREGATES}


def scoring(runs: list[RunData]) -> dict:
    """How the fitness numbers of ``runs`` were made: the aggregates the runs selected with,
    the ones the numbers are under, whether they were re-scored, and ``paper``: True when
    both are the paper's mean alone."""
    selected = sorted({r.aggregate for r in runs})
    scored = sorted({r.scored_by for r in runs})
    return {"selected_by": selected, "scored_by": scored,
            "rescored": any(r.rescored for r in runs),
            "paper": selected == scored == [PAPER_AGGREGATE]}


def _named(aggregates: Sequence[str]) -> str:
    return "; ".join(f"`{a}`: {AGGREGATE_WORDS.get(a, a)}" for a in aggregates)


def scoring_note(s: Mapping) -> str:
    """The report's sentence on how its fitness was made; '' for the paper's, as recorded."""
    if s["paper"] and not s["rescored"]:
        return ""
    if s["rescored"]:
        return (f"**Fitness re-scored** under {_named(s['scored_by'])}. Every fitness in this "
                f"report -- figures, tables, statistics -- is recomputed from the per-target "
                f"values the runs recorded, not the fitness they recorded. The robots and "
                f"learned brains are those the runs' own aggregate ({_named(s['selected_by'])})"
                f" selected; under another aggregate a learned brain can score below the "
                f"inherited one.")
    return (f"**Fitness aggregate not the paper's mean**: {_named(s['selected_by'])}. These "
            f"runs learned and selected with it, and every fitness in this report is under "
            f"it.")
