"""`campaign` over ROS: every run at once over one pool of spawned sim_node workers, killed
with SIGKILL mid-way and run again into the same directory; each run must end holding what
running it alone with `experiment` gives, and the analysis must be written."""

from __future__ import annotations

import signal
import subprocess
from pathlib import Path

import pytest
from rosproc import ROS2, ros_env
from support import summary_of
from test_experiment import TINY, command, essence

pytestmark = [pytest.mark.ros, pytest.mark.slow]
MODES = ("evolution_only", "evolution_learning")


def campaign(domain: int, out: Path, *extra: str,
             killed_after: int = 0) -> subprocess.CompletedProcess:
    """The campaign of both methods, one seed; with ``killed_after`` SIGKILLed right after one
    of its runs recorded that many trials (killed_after.py)."""
    return subprocess.run([*command("campaign", killed_after), "--preset", TINY,
                           "--repetitions", "1", "--workers", "2", "--out", str(out),
                           "--no-robots", *extra],
                          env=ros_env(domain), capture_output=True, text=True, timeout=600)


def test_campaign_killed_and_run_again_ends_with_every_run_as_if_run_alone(ros_domain,
                                                                         tmp_path):
    out = tmp_path / "c"
    killed = campaign(ros_domain, out, killed_after=150)
    assert killed.returncode == -signal.SIGKILL, killed.stderr[-2000:]
    done = campaign(ros_domain, out)
    assert done.returncode == 0, done.stderr[-3000:]
    lines = done.stdout.strip().splitlines()
    summary = summary_of(done.stdout)
    assert [r["name"] for r in summary["runs"]] == [f"{m}-seed1" for m in MODES]
    assert any(r["trials_replayed"] > 0 for r in summary["runs"])
    assert any(line.startswith("campaign: trials ") and "runs done 2/2" in line
               for line in lines)
    assert Path(summary["report"]).is_file() and (out / "analysis" / "report.md").is_file()
    assert sorted(p.name for p in out.iterdir()) == [
        "analysis", "campaign.json", "evolution_learning-seed1", "evolution_only-seed1",
        "summary.json", "workers"]
    for mode in MODES:
        alone = tmp_path / f"alone-{mode}"
        proc = subprocess.run([str(ROS2), "run", "tol_evolution", "experiment", "--preset",
                               TINY, "--mode", mode, "--seed", "1", "--workers", "2",
                               "--out", str(alone)], env=ros_env(ros_domain),
                              capture_output=True, text=True, timeout=600)
        assert proc.returncode == 0, proc.stderr[-2000:]
        assert essence(out / f"{mode}-seed1") == essence(alone), mode
