"""Unit tests for tol_analysis.stats: the numbers and verdicts answering RQ1-RQ3.

Every run here is built by hand (runs.Robot, runs.Generation, runs.RunData) with numbers chosen
so the expected statistics are known: robots built to reach a level, Mann-Whitney tests of
clearly different and identical samples, a learning delta rising by 0.01 per generation.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Sequence
from pathlib import Path

import pytest
from scipy import stats as sps

from tol_analysis import stats
from tol_analysis.runs import DESCRIPTORS, Generation, Robot, RunData

EO, EL = "evolution_only", "evolution_learning"
BASE_DESCRIPTORS: dict[str, float] = {"size": 7.0, "bricks": 2.0, "hinges": 4.0,
                                      "proportion": 0.5, "limbs": 0.5, "symmetry": 0.5,
                                      "branching": 0.25}


def make_run(mode: str, seed: int = 1, max_fit: Sequence[float] = (0.0, 0.1, 0.2, 0.3),
             mean_fit: Sequence[float] | None = None, pop: int = 4, new: int = 2,
             assess: int = 1, delta: Callable[[int, int], float] = lambda g, i: 0.0,
             desc: Callable[[int], dict[str, float]] | None = None,
             planned: int | None = None, partial: bool = False) -> RunData:
    """A run of len(max_fit) generations: `pop` robots first, then `new` per generation; a
    generation's population is the `pop` robots built last. Robot j of the k built in
    generation g has fitness max_fit[g] (j + 1) / k, learning delta delta(g, j), `assess`
    evaluations, and descriptors desc(id) (default BASE_DESCRIPTORS)."""
    mean_fit = mean_fit if mean_fit is not None else [m / 2 for m in max_fit]
    robots: dict[int, Robot] = {}
    gens = []
    built = 0
    for g, top in enumerate(max_fit):
        k = pop if g == 0 else new
        for j in range(k):
            rid = built + j
            fit = top * (j + 1) / k
            robots[rid] = Robot(rid, g, (), fit - delta(g, j), fit, delta(g, j), assess,
                                dict(desc(rid) if desc else BASE_DESCRIPTORS),
                                {"name": f"robot-{rid}", "modules": []})
        built += k
        gens.append(Generation(g, list(range(built - pop, built)), mean_fit[g], top, built,
                               built * assess, built * assess * 3))
    n_planned = planned if planned is not None else len(max_fit) - 1
    config = {"name": "synthetic", "evolution": {"generations": n_planned, "population": pop}}
    return RunData(Path(f"/runs/{mode}-{seed}"), mode, seed, config, robots, gens, partial, [])


def rising(step: float, offset: float = 0.0) -> Callable[[int, int], float]:
    return lambda g, j: step * g + offset


# --- formatting and Holm ---------------------------------------------------------------------

def test_fmt_gives_four_significant_digits_and_plain_integers():
    assert stats.fmt(2.5) == "2.5"
    assert stats.fmt(1 / 0.6) == "1.667"
    assert stats.fmt(0.0517228) == "0.05172"
    assert stats.fmt(13950.0) == "13950"
    assert stats.fmt(0.000137586) == "0.0001376"
    assert stats.fmt(1.4e-12) == "1.4e-12"
    assert stats.fmt(None) == "n/a" and stats.fmt(math.nan) == "n/a"


def test_holm_multiplies_ranked_p_values_and_keeps_them_monotone():
    adjusted = stats.holm({"a": 0.01, "b": 0.04, "c": 0.03, "d": 0.005, "e": None})
    assert adjusted["d"] == pytest.approx(0.02)        # 4 x 0.005
    assert adjusted["a"] == pytest.approx(0.03)        # 3 x 0.01
    assert adjusted["c"] == pytest.approx(0.06)        # 2 x 0.03
    assert adjusted["b"] == pytest.approx(0.06)        # max(1 x 0.04, 0.06)
    assert adjusted["e"] is None
    assert stats.holm({"a": 0.9, "b": 0.8}) == {"a": 1.0, "b": 1.0}


# --- RQ1 -------------------------------------------------------------------------------------

def test_robots_built_to_reach_each_level_and_savings():
    groups = {EO: [make_run(EO, max_fit=[0.0, 0.1, 0.2, 0.3])],
              EL: [make_run(EL, max_fit=[0.3, 0.5, 0.6, 0.8])]}
    levels = stats.research_questions(groups)["rq1"]["levels"]
    assert levels["reference"] == pytest.approx(0.3)
    rows = {r["fraction"]: r for r in levels["rows"]}
    expected = {0.25: (6, 4), 0.5: (8, 4), 0.75: (10, 4), 1.0: (10, 4)}
    for fraction, (eo, el) in expected.items():
        assert rows[fraction]["level"] == pytest.approx(0.3 * fraction)
        assert rows[fraction][EO]["mean_robots_built"] == eo
        assert rows[fraction][EL]["mean_robots_built"] == el
        assert rows[fraction]["savings"] == pytest.approx(eo / el)
    assert rows[1.0][EO]["per_run"][0]["generation"] == 3
    assert rows[1.0][EL]["per_run"][0]["evaluations"] == 4
    assert levels["verdict"].startswith(
        "Evolution + Learning reached 50 % of Evolution Only's best (0.15) after 4 robots "
        "built vs 8 (2x fewer)")
    assert "25/50/75/100 %: 1.5x, 2x, 2.5x, 2.5x" in levels["verdict"]
    assert "n = 1 per method: few runs" in levels["verdict"]


def test_savings_verdict_follows_the_data():
    slow = {EO: [make_run(EO, max_fit=[0.3, 0.3, 0.3, 0.3])],
            EL: [make_run(EL, max_fit=[0.0, 0.1, 0.2, 0.3])]}
    rows = {r["fraction"]: r for r in stats.research_questions(slow)["rq1"]["levels"]["rows"]}
    assert rows[1.0]["savings"] == pytest.approx(0.4)
    assert rows[1.0]["verdict"].endswith("after 10 robots built vs 4 (2.5x more)")
    brief = {EO: [make_run(EO, max_fit=[0.0, 0.1, 0.2, 0.3])],
             EL: [make_run(EL, max_fit=[0.2, 0.5, 0.6, 0.8])]}
    rows = {r["fraction"]: r for r in stats.research_questions(brief)["rq1"]["levels"]["rows"]}
    assert rows[1.0]["savings"] == pytest.approx(10 / 6)
    assert "after 6 robots built vs 10 (1.667x fewer)" in rows[1.0]["verdict"]


def test_runs_that_never_reach_a_level_are_counted_not_dropped():
    groups = {EO: [make_run(EO, 1, max_fit=[0.0, 0.1, 0.2, 0.3]),
                   make_run(EO, 2, max_fit=[0.0, 0.05, 0.1, 0.1])],
              EL: [make_run(EL, 1, max_fit=[0.3, 0.5, 0.6, 0.8]),
                   make_run(EL, 2, max_fit=[0.0, 0.0, 0.0, 0.0])]}
    levels = stats.research_questions(groups)["rq1"]["levels"]
    assert levels["reference"] == pytest.approx(0.2)          # mean of the runs' best 0.3, 0.1
    top = levels["rows"][-1]                                  # 100 %: 0.2
    assert [p["reached"] for p in top[EO]["per_run"]] == [True, False]
    assert top[EO]["not_reached"] == 1 and top[EL]["not_reached"] == 1
    assert top[EO]["mean_robots_built"] == 8 and top[EL]["mean_robots_built"] == 4
    assert "not reached: 1 of 2 Evolution Only runs, 1 of 2 Evolution + Learning runs" in (
        top["verdict"])
    never = {EO: [make_run(EO, max_fit=[0.0, 0.1, 0.2, 0.3])],
             EL: [make_run(EL, max_fit=[0.0, 0.0, 0.0, 0.05])]}
    row = stats.research_questions(never)["rq1"]["levels"]["rows"][1]
    assert row["savings"] is None
    assert row["verdict"] == ("Evolution + Learning never reached 50 % of Evolution Only's best "
                              "(0.15); Evolution Only needed 8 robots built")


def test_fitness_at_equal_robots_with_one_run_per_method_has_no_p_value():
    groups = {EO: [make_run(EO, max_fit=[0.0, 0.1, 0.2, 0.3])],
              EL: [make_run(EL, max_fit=[0.3, 0.5, 0.6, 0.8])]}
    er = stats.research_questions(groups)["rq1"]["equal_robots"]
    assert er["robots_built"] == 10
    c = er["max_fitness"]
    assert c["p_value"] is None and not c["testable"]
    assert c["statistic"] == 0 and c["effect_size"] == 1    # E+L above in the one pair
    assert c["caveat"] == "n = 1 per method: no test"
    assert c["values"] == {EO: [0.3], EL: [0.8]}
    assert er["mean_fitness"]["values"] == {EO: [0.15], EL: [0.4]}
    assert c["verdict"] == ("Max fitness at 10 robots built: Evolution + Learning higher, "
                            "median 0.8 vs 0.3 for Evolution Only (r = 1); n = 1 per method: "
                            "no test.")


def test_fitness_at_equal_robots_mann_whitney_matches_scipy():
    eo_top = [0.30, 0.31, 0.29, 0.33, 0.32]
    el_top = [0.80, 0.70, 0.75, 0.90, 0.85]
    groups = {EO: [make_run(EO, s, max_fit=[0.0, 0.1, 0.2, t]) for s, t in enumerate(eo_top)],
              EL: [make_run(EL, s, max_fit=[0.3, 0.5, 0.6, t]) for s, t in enumerate(el_top)]}
    c = stats.research_questions(groups)["rq1"]["equal_robots"]["max_fitness"]
    ref = sps.mannwhitneyu(eo_top, el_top, alternative="two-sided")
    assert c["statistic"] == ref.statistic == 0
    assert c["p_value"] == pytest.approx(ref.pvalue) and c["p_value"] < 0.05
    assert c["effect_size"] == pytest.approx(1.0) and c["caveat"] == ""
    assert c["verdict"].startswith("Max fitness at 10 robots built: Evolution + Learning higher")
    mixed = {EO: [make_run(EO, s, max_fit=[0.0, 0.1, 0.2, t]) for s, t in enumerate(eo_top)],
             EL: [make_run(EL, s, max_fit=[0.0, 0.1, 0.2, t])
                  for s, t in enumerate([0.31, 0.30, 0.28, 0.34, 0.32])]}
    c = stats.research_questions(mixed)["rq1"]["equal_robots"]["max_fitness"]
    assert c["p_value"] > 0.05
    assert "no significant difference" in c["verdict"]
    assert f"p = {stats.fmt(c['p_value'])}, r = {stats.fmt(c['effect_size'])}" in c["verdict"]


def test_equal_robots_budget_is_the_shortest_run():
    groups = {EO: [make_run(EO, max_fit=[0.0, 0.1, 0.2, 0.3])],
              EL: [make_run(EL, max_fit=[0.3, 0.5], planned=3, partial=True)]}
    er = stats.research_questions(groups)["rq1"]["equal_robots"]
    assert er["robots_built"] == 6
    assert er["per_run"][EO][0]["generation"] == 1
    assert er["max_fitness"]["values"] == {EO: [0.1], EL: [0.5]}


def test_fitness_at_equal_evaluations_uses_the_common_budget():
    groups = {EO: [make_run(EO, max_fit=[0.0, 0.1, 0.2, 0.3], assess=1)],
              EL: [make_run(EL, max_fit=[0.3, 0.5, 0.6, 0.8], assess=5)]}
    ee = stats.research_questions(groups)["rq1"]["equal_evaluations"]
    assert ee["evaluations"] == 10                   # EO's total; E+L has 50
    # Within 10 evaluations E+L built robots 0 and 1 (fitness 0.075, 0.15); EO all ten.
    assert ee["robots_within_budget"] == {EO: 10, EL: 2}
    assert ee["max_fitness"]["values"] == {EO: [0.3], EL: [0.15]}
    assert ee["max_fitness"]["effect_size"] == -1
    assert ee["verdict"] == (
        "Max fitness at 10 evaluations: Evolution + Learning lower, median 0.15 vs 0.3 for "
        "Evolution Only (r = -1); n = 1 per method: no test. Within that budget Evolution Only "
        "built 10 robots and Evolution + Learning 2 (means per run).")


# --- RQ2 -------------------------------------------------------------------------------------

def sized(size: float) -> Callable[[int], dict[str, float]]:
    """Descriptors with the given size and a symmetry spread the same in both methods."""
    return lambda rid: {**BASE_DESCRIPTORS, "size": size, "symmetry": 0.2 * (rid % 4 + 1)}


def test_descriptor_that_clearly_differs_is_significant_after_holm():
    groups = {EO: [make_run(EO, s, desc=sized(10.0)) for s in (1, 2)],
              EL: [make_run(EL, s, desc=sized(4.0)) for s in (1, 2)]}
    rq2 = stats.research_questions(groups)["rq2"]
    tests = rq2["pooled"]["descriptors"]
    size = tests["size"]
    assert size["n"] == {EO: 8, EL: 8}
    ref = sps.mannwhitneyu([10.0] * 8, [4.0] * 8, alternative="two-sided")
    assert size["statistic"] == 64 and size["p_value"] == pytest.approx(ref.pvalue)
    assert size["p_value"] < 0.01
    assert size["p_holm"] == pytest.approx(7 * size["p_value"])   # smallest of 7 p-values
    assert size["effect_size"] == -1 and size["median"] == {EO: 10.0, EL: 4.0}
    assert tests["symmetry"]["p_value"] == pytest.approx(1.0)
    assert tests["symmetry"]["p_holm"] == pytest.approx(1.0)
    assert set(tests) == set(DESCRIPTORS)
    assert rq2["verdict"].startswith(
        "The final populations (pooled robots) differ in 1 of 7 descriptors (Holm-corrected "
        f"p < 0.05): size lower with learning (median 4 vs 10, Holm p = "
        f"{stats.fmt(size['p_holm'])}, r = -1); no significant difference in bricks, hinges, "
        "proportion, limbs, symmetry, branching.")
    assert "Caveat: pooled robots of few runs (n = 2 per method)" in rq2["verdict"]
    per_run = rq2["per_run"]["descriptors"]["size"]
    assert per_run["values"] == {EO: [10.0, 10.0], EL: [4.0, 4.0]}
    assert per_run["caveat"] == "n = 2 per method: little power"


def test_identical_morphologies_give_no_significant_descriptor():
    groups = {EO: [make_run(EO, s, desc=sized(7.0)) for s in (1, 2)],
              EL: [make_run(EL, s, desc=sized(7.0)) for s in (1, 2)]}
    rq2 = stats.research_questions(groups)["rq2"]
    assert all(t["p_holm"] == pytest.approx(1.0) for t in rq2["pooled"]["descriptors"].values())
    assert rq2["pooled"]["verdict"] == (
        "No descriptor differs significantly between the final populations (pooled robots) "
        "(smallest Holm-corrected p = 1, for size).")


def test_missing_descriptor_values_are_left_out():
    def holes(rid: int) -> dict[str, float]:
        return {**BASE_DESCRIPTORS, "size": math.nan if rid % 2 else 5.0}
    groups = {EO: [make_run(EO, desc=holes)], EL: [make_run(EL, desc=holes)]}
    size = stats.research_questions(groups)["rq2"]["pooled"]["descriptors"]["size"]
    assert size["n"] == {EO: 2, EL: 2}


# --- RQ3 -------------------------------------------------------------------------------------

def learning_runs(delta_of_seed: dict[int, Callable[[int, int], float]], gens: int = 6):
    return [make_run(EL, s, max_fit=[0.1 * g for g in range(gens)], new=4, delta=d)
            for s, d in delta_of_seed.items()]


def test_learning_delta_rising_by_a_hundredth_per_generation():
    groups = {EL: learning_runs({1: rising(0.01, 0.002), 2: rising(0.01, -0.002)})}
    rq3 = stats.research_questions(groups)["rq3"]
    fit = rq3["linregress"]
    assert fit["slope"] == pytest.approx(0.01) and fit["p_value"] < 0.05
    assert fit["n"] == 12 and rq3["n_runs"] == 2
    assert rq3["spearman"]["rho"] > 0.9 and rq3["spearman"]["p_value"] < 0.05
    assert rq3["first"] == {"generation": 0, "mean_delta": pytest.approx(0.0)}
    assert rq3["last"] == {"generation": 5, "mean_delta": pytest.approx(0.05)}
    assert [p["slope"] for p in rq3["per_run"]] == [pytest.approx(0.01)] * 2
    assert rq3["verdict"].startswith(
        f"The learning delta grows (slope 0.01 per generation, p = {stats.fmt(fit['p_value'])}"
        f", r = {stats.fmt(fit['r'])}; Spearman rho = ")
    assert "mean delta 0 in generation 0 -> 0.05 in generation 5." in rq3["verdict"]
    assert "Caveat: 2 runs" in rq3["verdict"]


def test_learning_delta_verdict_follows_the_data():
    zigzag = {EL: learning_runs({1: lambda g, j: 0.02 * (g % 2)})}
    rq3 = stats.research_questions(zigzag)["rq3"]
    assert rq3["linregress"]["p_value"] > 0.05
    assert rq3["verdict"].startswith(
        f"No significant trend (slope {stats.fmt(rq3['linregress']['slope'])} per generation, "
        f"p = {stats.fmt(rq3['linregress']['p_value'])}")
    falling = stats.research_questions({EL: learning_runs({1: rising(-0.01, 0.1)})})["rq3"]
    assert falling["verdict"].startswith("The learning delta shrinks (slope -0.01 per generation")
    flat = stats.research_questions({EL: learning_runs({1: lambda g, j: 0.03})})["rq3"]
    assert flat["verdict"].startswith("No trend: the population-mean learning delta is constant")
    short = stats.research_questions({EL: learning_runs({1: rising(0.01)}, gens=2)})["rq3"]
    assert short["verdict"].startswith("Too few points (2 (run, generation) means)")


# --- missing pieces and data summary ---------------------------------------------------------

def test_one_method_only_says_both_are_needed():
    only_eo = stats.research_questions({EO: [make_run(EO)]})
    for q in ("rq1", "rq2"):
        assert not only_eo[q]["available"]
        assert only_eo[q]["verdict"] == (
            f"{q.upper()} needs both methods (Evolution Only and Evolution + Learning); only "
            f"Evolution Only runs were found.")
    assert not only_eo["rq3"]["available"]
    assert only_eo["rq3"]["verdict"] == ("No learning runs (Evolution + Learning): the "
                                         "learning delta cannot be analysed.")
    only_el = stats.research_questions({EL: learning_runs({1: rising(0.01)})})
    assert "only Evolution + Learning runs were found" in only_el["rq1"]["verdict"]
    assert only_el["rq3"]["available"]
    empty = stats.research_questions({})
    assert "no runs of either were found" in empty["rq2"]["verdict"]
    assert empty["data"]["verdict"] == "No runs."


def test_data_summary_lists_partial_and_short_runs():
    groups = {EO: [make_run(EO, 2), make_run(EO, 1, max_fit=[0.0, 0.1], planned=3, partial=True)],
              EL: [make_run(EL, 1, max_fit=[0.3, 0.5, 0.6], planned=3)]}
    data = stats.research_questions(groups)["data"]
    eo = data["methods"][EO]
    assert eo["n_runs"] == 2 and eo["seeds"] == [1, 2]
    assert [r["complete"] for r in eo["runs"]] == [False, True]
    assert eo["runs"][0] | {"events": None} == eo["runs"][0] | {
        "last_generation": 1, "planned_generations": 3, "partial": True, "robots_built": 6,
        "evaluations": 6, "trials": 18, "events": None}
    assert data["incomplete"] == [
        {"mode": EO, "seed": 1, "run": "evolution_only-1",
         "reason": "bag cut short, stopped at generation 1 of 3"},
        {"mode": EL, "seed": 1, "run": "evolution_learning-1",
         "reason": "stopped at generation 2 of 3"}]
    assert data["verdict"] == (
        "3 runs: Evolution Only 2 (seeds 1, 2); Evolution + Learning 1 (seed 1); 2 incomplete, "
        "analysed as far as they go: Evolution Only seed 1 (bag cut short, stopped at "
        "generation 1 of 3), Evolution + Learning seed 1 (stopped at generation 2 of 3).")


def test_result_is_plain_json():
    groups = {EO: [make_run(EO, s, desc=sized(10.0)) for s in (1, 2)],
              EL: [make_run(EL, s, desc=sized(4.0), delta=rising(0.01)) for s in (1, 2)]}
    result = stats.research_questions(groups)
    text = json.dumps(result, allow_nan=False, sort_keys=True)
    assert json.loads(text) == result
    assert set(result) == {"alpha", "test", "effect_size", "methods", "data", "rq1", "rq2",
                           "rq3", "best_robots", "steerable_bodies", "claims"}


@pytest.mark.parametrize(("name", "left", "right"), [("lizard", 3, 3), ("snake", 0, 0)])
def test_lateral_hinges_are_the_joints_the_policy_slows(name, left, right):
    from tol_analysis.claims import lateral_hinges, steerable_bodies
    from tol_controller.body import load_body, resolve_robot_file
    from tol_evolution.bag.records import body_record

    body = load_body(resolve_robot_file(name))
    robot = Robot(7, 0, (), 0.1, 0.1, 0.0, 1, {}, body_record(body))
    assert lateral_hinges(robot) == (left, right)
    run = make_run(EL, 1)
    run.robots = {7: robot}
    assert steerable_bodies({EL: [run]}) == {
        EL: {"robots": 1, "hinges_on_both_sides": int(min(left, right) >= 1)}}


# --- the best robots and the paper's claims ------------------------------------------------

def straight_path(heading_deg: float, distance: float, duration: float = 50.0):
    """A path walking ``distance`` m straight along ``heading_deg``, sampled every 0.2 s."""
    import numpy as np

    t = np.linspace(0.0, duration, int(round(duration / 0.2)) + 1)
    s = distance * t / duration
    h = math.radians(heading_deg)
    return np.column_stack([t, s * math.cos(h), s * math.sin(h), np.full_like(t, h)])


def with_best_trials(run: RunData, paths: dict[float, object]) -> RunData:
    """Give the run's best final robot these trials (target direction deg -> path)."""
    best = run.best(1)[0]
    best.best_trials = [(math.radians(d), p) for d, p in paths.items()]
    return run


def test_best_robots_report_speed_and_progress_toward_each_target():
    # One robot walks 1 m toward 0 deg (whatever the target): beta +1, cos 120 = -0.5 twice.
    straight = {d: straight_path(0.0, 1.0) for d in (0.0, 120.0, 240.0)}
    # Another reaches each target's direction, 0.5 m every time.
    steering = {d: straight_path(d, 0.5) for d in (0.0, 120.0, 240.0)}
    groups = {EO: [with_best_trials(make_run(EO), straight)],
              EL: [with_best_trials(make_run(EL), steering)]}
    rows = {b["mode"]: b for b in stats.best_robots(groups)}
    assert rows[EO]["beta"] == pytest.approx([1.0, -0.5, -0.5])
    assert rows[EO]["speed_cm_s"] == pytest.approx(2.0)  # 1 m in 50 s
    assert rows[EO]["steers"] is False
    assert rows[EL]["beta"] == pytest.approx([0.5, 0.5, 0.5])
    assert rows[EL]["steers"] is True
    assert rows[EL]["directions_deg"] == pytest.approx([0.0, 120.0, 240.0])


def test_beside_the_best_robot_the_fittest_steerer_of_the_run_and_its_rank():
    run = make_run(EL)  # 4 + 3 x 2 robots; the best final robot is the fittest of all
    ranked = sorted(run.robots.values(), key=lambda x: (-x.fitness, x.id))
    one_way = {d: straight_path(0.0, 1.0) for d in (0.0, 120.0, 240.0)}
    steering = {d: straight_path(d, 0.5) for d in (0.0, 120.0, 240.0)}
    for rank, robot in enumerate(ranked):
        robot.best_trials = [(math.radians(d), p) for d, p in
                             (steering if rank in (2, 5) else one_way).items()]
    [row] = stats.best_robots({EL: [run]})
    assert row["robot"] == ranked[0].id and row["steers"] is False
    assert (row["robots"], row["robots_steering"]) == (len(ranked), 2)
    assert row["best_steerer"] == {"robot": ranked[2].id, "fitness": ranked[2].fitness,
                                   "rank": 3}
    for robot in ranked:
        robot.best_trials = [(math.radians(d), p) for d, p in one_way.items()]
    [row] = stats.best_robots({EL: [run]})
    assert row["robots_steering"] == 0 and row["best_steerer"] is None


def test_the_trajectory_claim_holds_when_eo_travels_far_and_el_efficiently():
    straight = {d: straight_path(0.0, 1.0) for d in (0.0, 120.0, 240.0)}
    steering = {d: straight_path(d, 0.5) for d in (0.0, 120.0, 240.0)}
    groups = {EO: [with_best_trials(make_run(EO, seed=s), straight) for s in (1, 2)],
              EL: [with_best_trials(make_run(EL, seed=s, max_fit=(0.3, 0.5, 0.7, 0.9)),
                                    steering) for s in (1, 2)]}
    claims = stats.research_questions(groups)["claims"]
    trajectory = next(r for r in claims["rows"] if r["claim"].startswith("Trajectories"))
    assert trajectory["holds"] == "yes"
    assert "EO 0 of 2, E+L 2 of 2" in trajectory["this_run"]
    first = next(r for r in claims["rows"] if "first generation" in r["claim"])
    # E+L generation 0 mean fitness 0.15 vs EO's last generation 0.15: at least as high.
    assert first["holds"] == "yes"
    assert len(claims["rows"]) == 6 and "mu = 4" in claims["scale"]
    # Swapped: the straight walker learned, the steerer did not: the claim fails.
    swapped = {EO: [with_best_trials(make_run(EO), steering)],
               EL: [with_best_trials(make_run(EL), straight)]}
    trajectory = next(r for r in stats.research_questions(swapped)["claims"]["rows"]
                      if r["claim"].startswith("Trajectories"))
    assert trajectory["holds"] == "no"


def test_the_rq3_claim_follows_the_trend_test():
    grows = {EO: [make_run(EO, seed=s) for s in (1, 2, 3)],
             EL: [make_run(EL, seed=s, max_fit=[0.1] * 8, delta=rising(0.01, offset=0.001 * s))
                  for s in (1, 2, 3)]}
    row = next(r for r in stats.research_questions(grows)["claims"]["rows"]
               if r["claim"].startswith("RQ3"))
    assert row["holds"] == "yes"
    flat = {EO: grows[EO], EL: [make_run(EL, seed=s, max_fit=[0.1] * 8,
                                         delta=lambda g, j, s=s: 0.01 * ((g * 7 + s) % 3))
                                for s in (1, 2, 3)]}
    row = next(r for r in stats.research_questions(flat)["claims"]["rows"]
               if r["claim"].startswith("RQ3"))
    assert row["holds"] == "no"
