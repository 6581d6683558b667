"""The architecture holds: each layer imports only what it says it does.

Every module is imported in a fresh interpreter and ``sys.modules`` is checked afterwards, so a
test fails the moment a pure module (genomes, optimisers, the run, the bag format, the analysis)
pulls in rclpy or pybullet, directly or through another module. The bag reader and the analysis
must not need the tol_msgs Python package either: a bag copied to a laptop reads anywhere.
"""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

NO_ROS_NO_PHYSICS = (
    "tol_controller.body", "tol_controller.brain", "tol_controller.cpg",
    "tol_controller.steering", "tol_controller.controller",
    "tol_sim.outcome",
    "tol_hardware.calibration", "tol_hardware.servo", "tol_hardware.backends",
    "tol_hardware.calibrate",
    "tol_evolution.genome.genes", "tol_evolution.genome.cppn", "tol_evolution.genome.decode",
    "tol_evolution.optim.ea", "tol_evolution.optim.revde",
    "tol_evolution.run.config", "tol_evolution.run.fitness", "tol_evolution.run.descriptors",
    "tol_evolution.run.assessment", "tol_evolution.run.scheduler",
    "tol_evolution.run.evolution",
    "tol_evolution.bag.records", "tol_evolution.bag.recorder", "tol_evolution.bag.reader",
    "tol_evolution.cli.experiment", "tol_evolution.cli.describe",
    "tol_analysis.runs", "tol_analysis.stat_tools", "tol_analysis.stats", "tol_analysis.claims",
    "tol_analysis.figures", "tol_analysis.report", "tol_analysis.analyze",
    "tol_tracking.aruco", "tol_tracking.images", "tol_tracking.marker_image",
)
# Read bags without the generated message package (the schema is in the bag).
NO_MESSAGE_PACKAGE = (
    "tol_sim.outcome", "tol_evolution.run.evolution",
    "tol_evolution.bag.records", "tol_evolution.bag.reader",
    "tol_analysis.runs", "tol_analysis.stat_tools", "tol_analysis.stats", "tol_analysis.claims",
    "tol_analysis.figures", "tol_analysis.report", "tol_analysis.analyze",
)
FORBIDDEN = ("rclpy", "pybullet")


def loaded_after_import(module: str) -> set[str]:
    """Top-level package names in sys.modules after importing ``module`` in a fresh process."""
    code = (f"import importlib, json, sys; importlib.import_module({module!r}); "
            f"print(json.dumps(sorted({{m.split('.')[0] for m in sys.modules}})))")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0, f"importing {module} failed:\n{proc.stderr[-2000:]}"
    return set(json.loads(proc.stdout.strip().splitlines()[-1]))


@pytest.mark.parametrize("module", NO_ROS_NO_PHYSICS)
def test_pure_modules_import_neither_rclpy_nor_pybullet(module):
    loaded = loaded_after_import(module)
    assert not loaded & set(FORBIDDEN), f"{module} pulls in {sorted(loaded & set(FORBIDDEN))}"
    if module in NO_MESSAGE_PACKAGE:
        assert "tol_msgs" not in loaded, f"{module} needs the tol_msgs Python package"


def test_the_check_sees_a_module_that_does_import_them():
    """The check itself can fail: the simulator and the ROS layer do load them."""
    assert "pybullet" in loaded_after_import("tol_sim.world")
    assert "rclpy" in loaded_after_import("tol_evolution.ros.workers")
    assert "tol_msgs" in loaded_after_import("tol_controller.messages")


def test_status_codes_and_event_kinds_are_the_messages_constants():
    from tol_msgs.msg import RunEvent, TrialResult

    from tol_evolution.bag import records
    from tol_sim import outcome

    assert outcome.STATUS_CODES == {"ok": TrialResult.STATUS_OK,
                                    "unstable": TrialResult.STATUS_UNSTABLE,
                                    "invalid": TrialResult.STATUS_INVALID}
    kinds = {v for k, v in vars(RunEvent).items() if k.startswith("KIND_")}
    assert set(records.EVENT_KINDS) == kinds
