"""A digest of what a run's bag records, for "the same run, bit for bit" across code versions.

Everything a run decides and measures goes in -- every trial (key, brain, eq. 8 terms, fitness,
status, the whole path, path length, simulated time), every individual (genomes, body, brains,
fitness, descriptors), every generation summary -- and nothing that differs between two
identical runs: the trials' wall-clock times, the worker that ran them, the software versions.
Floats enter by ``repr``, which round-trips exactly, so one bit of difference changes the digest.

``python tests/unit/run_digest.py OUT`` records the tiny run of test_aggregate_runs.py in both
modes below OUT and prints their digests (how the known values of that test were taken, from
the commit before the aggregates existed).
"""

from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path
from typing import Any

# The tiny run of the digest (about 50 trials of 1 s): 2 + 1 robots, 3 + 3 brains each, under
# the physics its known digests were recorded with (240 Hz, 10 solver iterations, the servo
# model at 120 Hz: the defaults until issue 24), so the digests keep testing the code, whatever
# the defaults become.
TINY = {"evolution": {"population": 2, "offspring": 1, "generations": 1},
        "learning": {"population": 3, "iterations": 1},
        "trial": {"duration": 1.0}, "fitness": {"min_progress": 0.002},
        "physics": {"physics_rate": 240.0, "solver_iterations": 10, "solver_residual": 1e-7,
                    "servo_rate": 120.0}}


def _trial(t: Any) -> tuple:
    r = t.result
    return (int(t.robot_id), int(t.generation), str(t.phase), int(t.iteration),
            int(t.candidate), int(t.target_index), tuple(t.weights), t.target_direction,
            t.beta, t.alpha, t.theta, t.gamma, t.fitness, r.id, int(r.brain_index),
            r.target.x, r.target.y, int(r.status), r.error, r.sample_period, r.path_length,
            r.sim_time, tuple((p.t, p.x, p.y, p.heading) for p in r.path))


def _individual(i: Any) -> tuple:
    body = (i.body.name, tuple((m.parent, m.face, m.type, m.rotation) for m in i.body.modules))
    return (int(i.id), tuple(i.parents), int(i.generation), i.body_genome, i.brain_genome, body,
            tuple(i.inherited_weights), tuple(i.best_weights), i.inherited_fitness,
            i.learned_fitness, i.learning_delta, int(i.assessments), int(i.trials), i.failure,
            tuple(i.descriptor_names), tuple(i.descriptor_values))


def _generation(g: Any) -> tuple:
    return (int(g.generation), tuple(g.population), g.mean_fitness, g.max_fitness,
            int(g.robots_built), int(g.evaluations), int(g.trials))


def _sha(items: list) -> str:
    h = hashlib.sha256()
    for item in items:
        h.update(repr(item).encode())
        h.update(b"\n")
    return h.hexdigest()


def records_digest(run: Any) -> str:
    """One digest of a read_run's trials, individuals and generations (see the module doc)."""
    trials = sorted((_trial(t) for t in run.trials), key=lambda x: x[:6])
    people = sorted((_individual(i) for i in run.individuals), key=lambda x: x[0])
    gens = sorted(_generation(g) for g in run.generations)
    return _sha([("trials", len(trials)), *trials, ("individuals", len(people)), *people,
                 ("generations", len(gens)), *gens])


def config_digest(run: Any) -> str:
    """Digest of the recorded /config (mode, seed, resolved config), versions left out."""
    return _sha([json.dumps({k: v for k, v in run.config.items() if k != "versions"},
                            sort_keys=True)])


def tiny_runner() -> Any:
    """A TrialRunner under the tiny run's physics and controller settings."""
    from tol_evolution.run.config import load_config
    from tol_sim.trial import TrialRunner

    cfg = load_config("quick", TINY)
    return TrialRunner(cfg.physics_settings(), cfg.controller_settings())


def tiny_run(out: Path, overrides: dict | None = None, mode: str = "evolution_learning",
             backend: Any = None, resume: bool = False):
    """Record the digest's tiny run (quick preset + TINY + ``overrides``) into ``out``, in
    process (or over ``backend``); returns read_run of it."""
    from tol_evolution.bag.reader import read_run
    from tol_evolution.run.config import load_config
    from tol_evolution.run.evolution import EvolutionRun
    from tol_evolution.run.scheduler import InProcessBackend
    from tol_sim.trial import TrialRunner

    tree = json.loads(json.dumps(TINY))
    for section, values in (overrides or {}).items():
        tree.setdefault(section, {}).update(values)
    cfg = load_config("quick", tree)
    backend = backend or InProcessBackend(TrialRunner(cfg.physics_settings(),
                                                      cfg.controller_settings()))
    EvolutionRun(cfg, mode, 1, out, backend, resume=resume, log=lambda _: None).run()
    return read_run(out)


def main(out: Path) -> None:
    """Record the tiny run of both modes below ``out`` and print their digests as JSON."""
    import tol_evolution

    found = {"tol_evolution": str(Path(tol_evolution.__file__).parent)}
    for mode in ("evolution_learning", "evolution_only"):
        recorded = tiny_run(out / mode, mode=mode)
        found[mode] = {"records": records_digest(recorded), "config": config_digest(recorded),
                       "trials": len(recorded.trials),
                       "learned_fitness": [i.learned_fitness for i in recorded.individuals],
                       "versions": recorded.config.get("versions", {})}
    print(json.dumps(found, indent=1))


if __name__ == "__main__":
    main(Path(sys.argv[1]))
