"""What a trial gives back, without the simulator: the path, the status and their codes.

A trial's path is an array of samples, one row per sample: t (s), x, y (m) and heading (rad),
the first at t = 0, then every ``sample_period``. The status says how the trial ended:

    ok        the robot ran the whole duration
    unstable  the physics blew up; the path up to that point is kept
    invalid   the request could not be run (a brain that does not fit, a bad duration, ...)

``tol_msgs/TrialResult`` and the bags carry the status as a small integer; STATUS_CODES is the
one mapping between the two (the message constants STATUS_OK/UNSTABLE/INVALID equal it, which
tests check). No pybullet and no rclpy here: the evolution and analysis layers import this.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np

STATUS_OK, STATUS_UNSTABLE, STATUS_INVALID = "ok", "unstable", "invalid"
STATUS_CODES: dict[str, int] = {STATUS_OK: 0, STATUS_UNSTABLE: 1, STATUS_INVALID: 2}
STATUS_NAMES: dict[int, str] = {code: name for name, code in STATUS_CODES.items()}
SAMPLE_PERIOD = 0.2
# The longest trial a runner accepts by default: 1 h simulated (the paper's trials last 50 s;
# a day-long request would hold a worker for hours and answer nothing else).
MAX_DURATION = 3600.0
# What one run_trials request may ask of a sim_node by default (its parameters of these names):
# a request beyond them is refused up front as beyond the worker's limits.
WORKER_LIMITS: dict[str, float] = {
    "max_duration": MAX_DURATION,        # s simulated per trial
    "max_brains": 1000,                  # brains per request
    "max_targets": 100,                  # targets per request
    "max_request_seconds": 36000.0,      # brains x targets x duration
}
# Column layout of a path array, as in tol_msgs/PathSample.
SAMPLE_COLUMNS: tuple[str, str, str, str] = ("t", "x", "y", "heading")


def status_code(name: str) -> int:
    """The integer of a status name ('ok' -> 0); ValueError naming the known ones."""
    try:
        return STATUS_CODES[name]
    except KeyError:
        raise ValueError(f"unknown trial status {name!r}; known: "
                         f"{', '.join(STATUS_CODES)}") from None


def status_name(code: int) -> str:
    """The status name of an integer code (0 -> 'ok'); an unknown code reads as 'invalid'
    (a worker from a newer version must not be taken for a good trial)."""
    return STATUS_NAMES.get(int(code), STATUS_INVALID)


def path_array(samples: Iterable[object]) -> np.ndarray:
    """An (n, 4) float array of PathSample-like objects (attributes t, x, y, heading)."""
    return np.array([(p.t, p.x, p.y, p.heading) for p in samples],
                    dtype=float).reshape(-1, 4)


def path_samples(path: np.ndarray) -> list[dict[str, float]]:
    """The rows of a path array as PathSample fields, for a message or a bag record."""
    return [dict(zip(SAMPLE_COLUMNS, (float(v) for v in row))) for row in path]


def path_length(xy: np.ndarray | Sequence[Sequence[float]]) -> float:
    """Length of a planar polyline (rows x, y): the sum of its segment lengths."""
    xy = np.asarray(xy, dtype=float).reshape(-1, 2)
    if len(xy) < 2:
        return 0.0
    return float(np.hypot(*np.diff(xy, axis=0).T).sum())


@dataclass
class TrialOutcome:
    """A trial's path (rows t, x, y, heading) and how it ended."""

    path: np.ndarray
    target: tuple[float, float]
    status: str = STATUS_OK
    error: str = ""
    sample_period: float = SAMPLE_PERIOD
    sim_time: float = 0.0
    wall_time: float = 0.0
    extras: dict = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return self.status == STATUS_OK

    @property
    def path_length(self) -> float:
        return path_length(self.path[:, 1:3]) if len(self.path) else 0.0


def result_fields(out: TrialOutcome, request_id: str, brain_index: int,
                  worker: str) -> dict[str, object]:
    """The scalar fields of a tol_msgs/TrialResult for an outcome (target and path apart:
    ``target`` is a geometry_msgs/Point and ``path`` the rows of ``path_samples``)."""
    return {"id": request_id, "brain_index": int(brain_index),
            "status": status_code(out.status), "error": out.error,
            "sample_period": float(out.sample_period), "path_length": out.path_length,
            "sim_time": float(out.sim_time), "wall_time": float(out.wall_time),
            "worker": worker}


def outcome_from_result(result: object) -> TrialOutcome:
    """The outcome a tol_msgs/TrialResult carries -- a message from a worker or a record read
    back from a bag: the whole outcome, status and error included (a replayed body that could
    not be simulated must stop learning exactly where the original run did)."""
    r = result
    return TrialOutcome(path_array(r.path), (float(r.target.x), float(r.target.y)),
                        status_name(r.status), r.error, r.sample_period, r.sim_time,
                        r.wall_time, {"worker": r.worker})
