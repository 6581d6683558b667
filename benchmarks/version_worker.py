"""The worker of `bench versions`: trials under one version of the code, on request.

Run as ``python version_worker.py SRC`` where SRC is a tree's ``ros_ws/src``: its tol_controller
and tol_sim are imported ahead of the installed ones. Reads JSON lines from stdin, each
``{"body": <robot file tree>, "name": str, "brain": <brain file mapping>, "target": [x, y],
"duration": s, "physics": {field: value} or null}`` (null: the version's own defaults), and
answers each with one line ``{"cpu": s, "path": sha256 of the path's float64 bytes, "final":
[x, y], "samples": n, "status": str}``; ``cpu`` is time.process_time around TrialRunner.run.
A line that fails answers ``{"error": "..."}``. Deliberately self-contained (no imports from
benchmarks/): an old tree has only its own packages.
"""

from __future__ import annotations

import hashlib
import json
import sys
import time
from pathlib import Path


def main() -> None:
    src = Path(sys.argv[1])
    for package in ("tol_sim", "tol_controller"):
        sys.path.insert(0, str(src / package))
    from tol_controller.body import parse_body
    from tol_controller.brain import parse_brain
    from tol_sim.trial import TrialRunner
    from tol_sim.world import PhysicsSettings

    runners: dict[str, TrialRunner] = {}
    print(json.dumps({"ready": str(Path(sys.modules["tol_sim.trial"].__file__).parent)}),
          flush=True)
    for line in sys.stdin:
        try:
            job = json.loads(line)
            key = json.dumps(job.get("physics"), sort_keys=True)
            if key not in runners:
                physics = job.get("physics")
                runners[key] = TrialRunner(PhysicsSettings(**physics) if physics else None)
            body = parse_body(job["body"], name=job["name"])
            brain = parse_brain(job["brain"])
            t0 = time.process_time()
            out = runners[key].run(body, brain, tuple(job["target"]), job["duration"])
            cpu = time.process_time() - t0
            answer = {"cpu": cpu, "status": out.status, "samples": len(out.path),
                      "path": hashlib.sha256(out.path.astype("<f8").tobytes()).hexdigest(),
                      "final": out.path[-1, 1:3].tolist() if len(out.path) else None}
        except Exception as exc:  # noqa: BLE001 - one bad job is reported, the worker goes on
            answer = {"error": f"{type(exc).__name__}: {exc}"}
        print(json.dumps(answer), flush=True)


if __name__ == "__main__":
    main()
