"""`analyze RUN_DIRS_OR_BAGS...`: the paper's figures and a report answering its questions.

    ros2 run tol_evolution analyze runs/2026-12-13T01-00          # every run below it
    ros2 run tol_evolution analyze runs/a runs/b --out results --no-robots

Finds every run directory (holding ``bag/bag_0.mcap``) at or below the paths, groups the runs
by method (Evolution Only, Evolution + Learning), draws the figures (PNG and SVG) and writes a
markdown report (``report.md``, with ``report.json`` beside it) whose statistics answer RQ1-RQ3.
Runs that stopped early are analysed as far as they go, and the report says so. The output
depends only on the runs: analysing the same runs again gives the same report.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from tol_analysis.runs import AnalysisError, group_by_mode, load_runs
from tol_evolution.cli.terminal import command


def analyze(paths: list[str], out: Path | None = None, render_robots: bool = True,
            videos: bool = True) -> Path:
    """Analyse the runs below ``paths`` into ``out`` (default: ``<first path>/analysis``);
    returns the report's path."""
    import matplotlib

    matplotlib.use("Agg")
    from tol_analysis.figures import make_figures
    from tol_analysis.report import write_report
    from tol_analysis.stats import research_questions

    out = Path(out) if out is not None else Path(paths[0]) / "analysis"
    if out.exists() and not out.is_dir():
        raise AnalysisError(f"--out {out} is a file, not a folder for the report")
    runs = load_runs(paths)
    groups = group_by_mode(runs)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise AnalysisError(f"--out {out}: cannot make the folder ({exc.strerror})") from None
    figures = make_figures(groups, out, render_robots=render_robots, videos=videos)
    stats = research_questions(groups)
    return write_report(groups, figures, stats, out)


@command
def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(prog="analyze", description=__doc__.split("\n")[0])
    ap.add_argument("paths", nargs="+", help="run directories, bags, or folders holding runs")
    ap.add_argument("--out", type=Path, default=None,
                    help="where the figures and report go (default: FIRST_PATH/analysis)")
    ap.add_argument("--no-robots", action="store_true",
                    help="skip the rendered pictures and videos of the best robots (no "
                         "pybullet needed)")
    ap.add_argument("--no-videos", action="store_true",
                    help="skip the videos of the best robots (a few seconds per target)")
    args = ap.parse_args(argv)
    try:
        report = analyze(args.paths, args.out, render_robots=not args.no_robots,
                         videos=not args.no_videos)
    except AnalysisError as exc:
        print(f"analyze: {exc}", file=sys.stderr)
        raise SystemExit(2) from None
    print(report)


if __name__ == "__main__":
    main()
