"""Old runs stay valid when a physics default changes (issue 24).

A run records every PhysicsSettings field, resolved, in its bag's /config and its run.json, and
replay and resume read the settings from there, never from today's defaults. The tiny run of
run_digest.py is recorded under the physics of the defaults before issue 24 (240 Hz, 10 solver
iterations): replaying it must give its recorded paths exactly, which today's defaults do not;
resuming it from its own recorded config is accepted, and resuming it with a config of today's
defaults is refused, naming the run's record.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from run_digest import TINY, tiny_run

from tol_evolution.run.config import load_config
from tol_evolution.run.evolution import RUN_FILE, EvolutionRun, RunError
from tol_evolution.run.replay import pick, replay, run_config
from tol_evolution.run.scheduler import InProcessBackend
from tol_sim.trial import TrialRunner
from tol_sim.world import PhysicsSettings

OLD = TINY["physics"]       # the defaults until issue 24


@pytest.fixture(scope="module")
def old_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("old") / "run"
    return out, tiny_run(out)


def test_the_run_records_the_physics_it_ran_with(old_run):
    _, run = old_run
    recorded = run.config["config"]["physics"]
    assert {k: recorded[k] for k in OLD} == OLD
    # Every field, not only the ones the config file set.
    assert set(recorded) == set(PhysicsSettings.__dataclass_fields__)


def test_replay_uses_the_recorded_physics_and_gives_the_recorded_path(old_run):
    _, run = old_run
    trial = pick(run, best=True, target=1)
    physics = run_config(run).physics_settings()
    assert (physics.physics_rate, physics.solver_iterations) == (240.0, 10)
    result = replay(trial)
    assert result.compared > 0 and result.deviation == 0.0
    if (PhysicsSettings().physics_rate, PhysicsSettings().solver_iterations) != (240.0, 10):
        # Today's defaults give another path: the replay above did not use them.
        today = TrialRunner().run(trial.body, trial.brain, trial.target, trial.duration)
        assert not np.array_equal(today.path, result.outcome.path)


def test_resume_from_the_recorded_config_is_accepted_and_a_changed_one_refused(old_run):
    out, run = old_run
    recorded = json.loads((out / RUN_FILE).read_text())["config"]
    cfg = load_config(recorded)
    assert cfg.physics_settings() == run_config(run).physics_settings()
    summary = EvolutionRun(cfg, "evolution_learning", 1, out,
                           InProcessBackend(TrialRunner(cfg.physics_settings(),
                                                        cfg.controller_settings())),
                           resume=True, log=lambda _: None).run()
    assert summary["trials"] == len(run.trials)
    changed = json.loads(json.dumps(recorded))
    changed["physics"]["physics_rate"] = 120.0 if OLD["physics_rate"] != 120.0 else 480.0
    other = load_config(changed)
    with pytest.raises(RunError, match="another mode, seed or config"):
        EvolutionRun(other, "evolution_learning", 1, out,
                     InProcessBackend(TrialRunner(other.physics_settings(),
                                                  other.controller_settings())),
                     resume=True, log=lambda _: None).run()


def test_an_in_process_runner_under_other_physics_than_the_config_is_refused(tmp_path):
    # The bag records the config's physics as the run's: trials simulated under others would
    # make a bag that lies about how it was made.
    cfg = load_config("quick", TINY)
    refused = r"simulates physics\.physics_rate = 480\.0, the run's config says 240\.0"
    with pytest.raises(RunError, match=refused):
        EvolutionRun(cfg, "evolution_learning", 1, tmp_path / "run",
                     InProcessBackend(TrialRunner(PhysicsSettings(physics_rate=480.0))),
                     log=lambda _: None)


def test_a_run_recorded_before_solver_residual_existed_replays_and_resumes_with_pybullets_own(
        old_run):
    """Runs recorded before issue 24's last increment have no physics.solver_residual: they
    stepped with PyBullet's 1e-7, not today's default, and must read back as that."""
    from tol_evolution.run.config import load_recorded_config, same_config

    out, run = old_run
    recorded = json.loads((out / RUN_FILE).read_text())["config"]
    assert recorded["physics"]["solver_residual"] == 1e-7
    del recorded["physics"]["solver_residual"]
    assert PhysicsSettings().solver_residual != 1e-7
    assert load_recorded_config(recorded).physics_settings() == run_config(run).physics_settings()
    assert same_config(recorded, run_config(run))
    # a config of today's (not recorded) is read with today's default
    assert load_config(recorded).physics_settings().solver_residual == \
        PhysicsSettings().solver_residual
