"""The project's main job (`./scripts/run`): both methods, several repetitions, the analysis.

    ./scripts/run                                  # quick preset, 5 repetitions, all cores
    ./scripts/run --preset paper --repetitions 10 --out runs/paper
    ./scripts/run --out runs/2026-12-13T01-00      # continue an interrupted main job

It is the campaign (tol_evolution.cli.campaign) with the main job's defaults: every run of
Evolution Only and Evolution + Learning at once over one pool of sim_node workers (one per
core), then tol_analysis's `analyze`; it prints where the report is. Given the same --out, an
interrupted main job continues where it stopped.
"""

from __future__ import annotations

from tol_evolution.cli import campaign
from tol_evolution.cli.terminal import command


@command
def main(argv: list[str] | None = None) -> None:
    campaign.main(argv, prog="main_job")


if __name__ == "__main__":
    main()
