"""`bench versions`' worker runs the trials of the tree it is given: the same trial in the
worker of the working tree gives the path of an in-process TrialRunner bit for bit, and the
worker of another tree imports that tree's packages, not the installed ones."""

from __future__ import annotations

import hashlib
import importlib
import shutil
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
if str(ROOT) not in sys.path:  # benchmarks/ is a top-level package of the checkout
    sys.path.insert(0, str(ROOT))
versions = importlib.import_module("benchmarks.versions")
bodies = importlib.import_module("benchmarks.bodies")

from tol_sim.trial import TrialRunner  # noqa: E402


def test_the_worker_gives_the_in_process_trial_bit_for_bit():
    robot = bodies.examples(["spider"])[0]
    job = versions.jobs_for(robot, 1, None)[0]
    job["duration"] = 2.0
    worker = versions.Worker("after", versions.tree_of("", Path()))
    try:
        answer = worker.trial(job)
    finally:
        worker.close()
    runner = TrialRunner()
    out = runner.run(robot.body, robot.brain, tuple(job["target"]), 2.0)
    runner.close()
    assert answer["status"] == out.status and answer["samples"] == len(out.path)
    assert answer["path"] == hashlib.sha256(out.path.astype("<f8").tobytes()).hexdigest()


def test_the_worker_imports_the_tree_it_is_given(tmp_path):
    src = tmp_path / "ros_ws" / "src"
    for package in versions.PACKAGES:
        shutil.copytree(ROOT / package, tmp_path / package)
    worker = versions.Worker("before", src)
    try:
        assert Path(worker.where) == src / "tol_sim" / "tol_sim"
    finally:
        worker.close()
