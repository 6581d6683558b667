"""Unit tests for tol_analysis.report: report.md and report.json from stats and figures.

The runs are synthetic (tests/unit/test_stats.make_run) and the figures are small stand-ins
with the fields of figures.Figure, so these tests depend on neither bags nor matplotlib.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest
from test_stats import EL, EO, learning_runs, make_run, rising, sized, straight_path

from tol_analysis import report, stats
from tol_analysis.runs import DESCRIPTORS


@dataclass
class Fig:
    key: str
    paper_label: str
    title: str
    caption: str
    files: list[Path] = field(default_factory=list)
    numbers: dict[str, Any] = field(default_factory=dict)


def groups_clear() -> dict:
    """Two runs a method: E+L faster, smaller bodies, learning delta +0.01 per generation."""
    return {EO: [make_run(EO, s, max_fit=[0.0, 0.1, 0.2, 0.3 + 0.01 * s], desc=sized(10.0))
                 for s in (1, 2)],
            EL: [make_run(EL, s, max_fit=[0.3, 0.5, 0.6, 0.8 + 0.01 * s], desc=sized(4.0),
                          delta=rising(0.01, 0.001 * s)) for s in (1, 2)]}


def figures(out: Path) -> list[Fig]:
    gens = [0, 1, 2, 3]
    return [
        Fig("fitness", "Fig. 1", "Mean and max fitness", "Mean and max fitness [averaged].",
            [out / "fitness.png", out / "fitness.svg"],
            {EO: {"generation": gens, "max": [0.0, 0.1, 0.2, 0.123456]},
             EL: {"generation": gens, "max": [0.3, 0.5, 0.6, 0.8]}}),
        Fig("learning_delta", "Fig. 9", "Learning delta", "The learning delta grows.",
            [out / "learning_delta.png"],
            {EL: {"generation": gens, "mean_delta": [0.0, 0.01, 0.02, 0.03]}}),
        Fig("descriptors", "Fig. 5", "Morphological descriptors", "Six traits.",
            [out / "descriptors.png"], {"final_size": {EO: 10.0, EL: 4.0}}),
        Fig("extra", "Extra", "Something else", "Not from the paper.", [],
            {"x": list(range(100)), "y": [0.5 * i for i in range(100)],
             "best": [{"id": 3, "fitness": 0.8}, {"id": 7, "fitness": 0.75}]}),
    ]


def write(groups: dict, out: Path, figs: list | None = None, **kw) -> str:
    figs = figures(out) if figs is None else figs
    path = report.write_report(groups, figs, stats.research_questions(groups), out, **kw)
    return path.read_text()


def section(md: str, heading: str) -> str:
    """The text of a '## heading' section up to the next '## '."""
    start = md.index(f"## {heading}")
    end = md.find("\n## ", start + 3)
    return md[start:end if end >= 0 else None]


def row(md: str, first_cell: str) -> list[str]:
    line = next(ln for ln in md.splitlines() if ln.startswith(f"| {first_cell} |"))
    return [c.strip() for c in line.strip("|").split("|")]


def test_writes_report_md_and_json(tmp_path: Path):
    groups = groups_clear()
    path = report.write_report(groups, figures(tmp_path), stats.research_questions(groups),
                               tmp_path)
    assert path == tmp_path / "report.md" and "report" in path.name
    doc = json.loads((tmp_path / "report.json").read_text())
    assert doc["stats"] == stats.research_questions(groups)
    assert [f["key"] for f in doc["figures"]] == ["fitness", "learning_delta", "descriptors",
                                                  "extra"]
    assert doc["figures"][0]["files"] == ["fitness.png", "fitness.svg"]
    assert doc["figures"][0]["numbers"][EO]["max"][3] == 0.123456
    assert doc["figures"][1]["question"] == "rq3"


def test_numbers_in_the_markdown_match_the_stats(tmp_path: Path):
    groups = groups_clear()
    md = write(groups, tmp_path)
    s = stats.research_questions(groups)
    levels = section(md, "RQ1")
    half = row(levels, "50 %")
    lv = next(r for r in s["rq1"]["levels"]["rows"] if r["fraction"] == 0.5)
    assert float(half[1]) == pytest.approx(lv["level"], rel=1e-3)
    assert float(half[3]) == lv[EO]["mean_robots_built"] == 8
    assert float(half[6]) == lv[EL]["mean_robots_built"] == 4
    assert half[-1] == "2x" and lv["savings"] == 2
    eq = row(levels, "max fitness at 10 robots built")
    c = s["rq1"]["equal_robots"]["max_fitness"]
    assert float(eq[3]) == pytest.approx(c["p_value"], rel=1e-3)
    assert float(eq[4]) == c["effect_size"] == 1
    size = row(section(md, "RQ2"), "size")
    t = s["rq2"]["pooled"]["descriptors"]["size"]
    assert float(size[2]) == t["statistic"]
    assert float(size[3]) == pytest.approx(t["p_value"], rel=1e-3)
    assert float(size[4]) == pytest.approx(t["p_holm"], rel=1e-3)
    assert (size[6], size[7], size[8]) == ("8 / 8", "10", "4")
    slope = re.search(r"slope (\S+) per generation", section(md, "RQ3")).group(1)
    assert float(slope) == pytest.approx(s["rq3"]["linregress"]["slope"], rel=1e-3)
    for q in ("rq1", "rq2", "rq3"):
        assert f"**Verdict:** {s[q]['verdict']}" in md


def test_verdicts_follow_the_data(tmp_path: Path):
    clear = write(groups_clear(), tmp_path / "a")
    fit = [0.1 * g for g in range(6)]
    same = {m: [make_run(m, s, max_fit=fit, new=4, desc=sized(7.0),
                         delta=lambda g, j: 0.02 * (g % 2)) for s in (1, 2)] for m in (EO, EL)}
    other = write(same, tmp_path / "b")
    verdicts = [[ln for ln in md.splitlines() if ln.startswith("**Verdict:**")]
                for md in (clear, other)]
    assert len(verdicts[0]) == len(verdicts[1]) == 5
    assert all(a != b for a, b in zip(*verdicts))
    assert "size lower with learning" in section(clear, "RQ2")
    assert "No descriptor differs significantly" in section(other, "RQ2")
    assert "The learning delta grows" in section(clear, "RQ3")
    assert "No significant trend" in section(other, "RQ3")


def test_one_method_and_no_learning_runs_are_stated(tmp_path: Path):
    md = write({EO: [make_run(EO)]}, tmp_path, figs=[])
    assert section(md, "RQ1").count("needs both methods") == 1
    assert "RQ2 needs both methods (Evolution Only and Evolution + Learning); only Evolution " \
           "Only runs were found." in section(md, "RQ2")
    assert "No learning runs (Evolution + Learning)" in section(md, "RQ3")
    assert "No figures." in md
    md = write({EL: learning_runs({1: rising(0.01)})}, tmp_path / "el", figs=[])
    assert "only Evolution + Learning runs were found" in section(md, "RQ1")
    assert "The learning delta grows" in section(md, "RQ3")


def test_data_section_lists_runs_and_flags_partial_ones(tmp_path: Path):
    groups = groups_clear()
    groups[EO].append(make_run(EO, 3, max_fit=[0.0, 0.1], planned=3, partial=True))
    data = section(write(groups, tmp_path), "Data")
    assert row(data, "Evolution Only")[:9] == ["Evolution Only", "1", "`evolution_only-1`",
                                                 "3 of 3", "yes", "no", "10", "10", "30"]
    lines = data.splitlines()
    assert "| Evolution Only | 3 | `evolution_only-3` | 1 of 3 | no | yes | 6 | 6 | 18 |" in lines
    assert "Partial or incomplete runs (analysed as far as they go):" in data
    assert "- Evolution Only seed 3 (`evolution_only-3`): bag cut short, stopped at " \
           "generation 1 of 3" in lines
    assert "All runs are complete." in section(write(groups_clear(), tmp_path / "c"), "Data")


def test_figures_are_embedded_with_their_numbers(tmp_path: Path):
    md = write(groups_clear(), tmp_path)
    rq1, rq2, rq3 = (section(md, q) for q in ("RQ1", "RQ2", "RQ3"))
    assert "![Mean and max fitness (averaged).](fitness.png)" in rq1
    assert "Also: [fitness.svg](fitness.svg)." in rq1
    assert row(rq1, "generation") == ["generation", "EO.max", "E+L.max"]
    assert row(rq1, "3") == ["3", "0.1235", "0.8"]              # 4 significant digits
    assert "![The learning delta grows.](learning_delta.png)" in rq3
    assert "![Six traits.](descriptors.png)" in rq2
    assert row(rq2, "final_size.EO") == ["final_size.EO", "10"]
    other = section(md, "Other figures")
    assert "31 of 100 rows shown, evenly spaced." in other
    assert row(other, "99") == ["99", "99", "49.5"]
    assert "| id | fitness |" in other
    listing = section(md, "Figures")
    for label, key in (("Fig. 1", "fitness"), ("Fig. 9", "learning_delta"),
                       ("Fig. 5", "descriptors"), ("Extra", "extra")):
        assert f"- **{label}**" in listing and f"(`{key}`;" in listing


def test_figure_question_attribute_and_keywords():
    assert report.question_of(Fig("velocity", "Fig. 10", "Displacement velocity", "")) == "rq1"
    assert report.question_of(Fig("landscape_eo", "Fig. 6", "Fitness landscape", "")) == "rq2"
    assert report.question_of(Fig("best_robots", "Fig. 8", "Five best robots", "")) == "rq2"
    assert report.question_of(Fig("trajectories", "Fig. 11", "Best robots' paths", "")) == "rq1"
    tagged = Fig("x", "X", "x", "")
    tagged.question = "rq3"
    assert report.question_of(tagged) == "rq3"


def test_report_is_byte_identical_for_the_same_inputs(tmp_path: Path):
    groups = groups_clear()
    first = write(groups, tmp_path / "one")
    first_json = (tmp_path / "one" / "report.json").read_bytes()
    again = write(groups, tmp_path / "one")
    assert again == first and (tmp_path / "one" / "report.json").read_bytes() == first_json
    assert write(groups_clear(), tmp_path / "two") == first
    assert (tmp_path / "two" / "report.json").read_bytes() == first_json
    assert "Generated" not in first
    stamped = write(groups, tmp_path / "three", generated="2026-12-13")
    assert "Generated 2026-12-13." in stamped
    assert json.loads((tmp_path / "three" / "report.json").read_text())["generated"] == (
        "2026-12-13")


def test_config_section_prints_the_first_runs_settings_and_differences(tmp_path: Path):
    groups = groups_clear()
    groups[EL][1].config = {**groups[EL][1].config, "name": "other"}
    cfg = section(write(groups, tmp_path), "Software and configuration")
    assert "Resolved configuration of Evolution Only seed 1 (`evolution_only-1`):" in cfg
    assert row(cfg, "evolution.generations") == ["evolution.generations", "3"]
    assert row(cfg, "name") == ["name", "synthetic"]
    assert "- Evolution + Learning seed 2 (`evolution_learning-2`): name = other" in cfg
    assert "Software versions: not in the loaded run data" in cfg
    groups[EO][0].config = {**groups[EO][0].config, "versions": {"scipy": "1.17.1"}}
    cfg = section(write(groups, tmp_path / "v"), "Software and configuration")
    assert row(cfg, "scipy") == ["scipy", "1.17.1"]


def test_every_descriptor_has_a_row_in_both_rq2_tables(tmp_path: Path):
    rq2 = section(write(groups_clear(), tmp_path), "RQ2")
    for d in DESCRIPTORS:
        assert sum(ln.startswith(f"| {d} |") for ln in rq2.splitlines()) == 2


def test_series_with_different_index_values_get_one_table_each():
    lines = report.numbers_tables({EO: {"evaluations": [12, 24], "max": [0.1, 0.2]},
                                   EL: {"evaluations": [186, 372], "max": [0.3, 0.4]}})
    assert [ln for ln in lines if ln.startswith("| evaluations")] == [
        "| evaluations | EO.max |", "| evaluations | E+L.max |"]
    assert "| 372 | 0.4 |" in lines
    shared = report.numbers_tables({EO: {"generation": [0, 1], "max": [0.1, 0.2]},
                                    EL: {"generation": [0, 1], "max": [0.3, 0.4]}})
    assert [ln for ln in shared if ln.startswith("| ")][:3] == [
        "| generation | EO.max | E+L.max |", "| 0 | 0.1 | 0.3 |", "| 1 | 0.2 | 0.4 |"]


def test_the_best_robot_table_names_the_fittest_steerer_and_its_rank():
    import math

    run = make_run(EL)
    ranked = sorted(run.robots.values(), key=lambda x: (-x.fitness, x.id))
    for rank, robot in enumerate(ranked):
        robot.best_trials = [(math.radians(d), straight_path(d if rank == 1 else 0.0, 0.5))
                             for d in (0.0, 120.0, 240.0)]
    text = "\n".join(report.claims_section(stats.research_questions({EL: [run]})))
    row = next(line for line in text.splitlines() if line.startswith("| E"))
    assert row.endswith(f"| no | 1 of 3 | 1 of {len(ranked)} | robot {ranked[1].id} (#2, "
                        f"{stats.fmt(ranked[1].fitness)}) |"), row


def test_the_report_says_why_best_robots_do_not_steer_from_their_own_data():
    import math

    run = make_run(EL)
    ranked = sorted(run.robots.values(), key=lambda x: (-x.fitness, x.id))
    for robot in ranked:        # one path whatever the target: it scores toward 0 deg only
        robot.best_trials = [(math.radians(d), straight_path(0.0, 0.5))
                             for d in (0.0, 120.0, 240.0)]
    text = "\n".join(report.claims_section(stats.research_questions({EL: [run]})))
    assert ("0 of 1 best Evolution + Learning robots steer. Of the 1 that do not, 1 has hinges "
            "on at most one side of the forward axis") in text
    assert "and 1 scores on fewer than all targets" in text
    for robot in ranked:        # now the best walks straight to every target: nothing to explain
        robot.best_trials = [(math.radians(d), straight_path(d, 0.5))
                             for d in (0.0, 120.0, 240.0)]
    text = "\n".join(report.claims_section(stats.research_questions({EL: [run]})))
    assert "best Evolution + Learning robots steer" not in text
    assert "| yes | 3 of 3 |" in text
