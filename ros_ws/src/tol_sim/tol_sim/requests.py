"""What a run_trials request may ask of a worker, checked before any trial runs.

``RequestLimits`` are a worker's limits, the sim_node parameters of the same names (defaults
tol_sim.outcome.WORKER_LIMITS): ``max_duration`` (s simulated per trial), ``max_brains`` and
``max_targets`` (per request) and ``max_request_seconds`` (brains x targets x duration).

``checked_request(modules, body_name, brains, targets, duration, limits)`` takes a request's
fields as plain values -- the body's flattened modules (tol_msgs/Module-like objects or
mappings: parent, face, type, rotation), its name, the brains (objects with tol_msgs/Brain's
fields: joints, internal, pair_first, pair_second, coupling), the targets as (x, y) pairs and
the duration -- and gives back the body and the brains, or refuses the request:

- ``LimitError`` when it is well formed but beyond the limits: the sim node answers
  REFUSED_LIMIT, which another worker with higher limits may serve;
- ``ValueError`` for no brains, no targets, a duration that is not a finite number > 0, a
  target that is not finite;
- ``BodyError`` for the body (the path names the module: ``modules[2].parent``), and
  ``BrainError`` for a brain that is malformed or does not fit the body (``brains[1]: ...``);
  both are RobotFileErrors, ValueErrors too.

The cheap checks come first, so a request of a million brains is refused before any of them is
built. No rclpy, no simulator, no message package.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from tol_controller.body import Body, parse_body, tree_from_modules
from tol_controller.brain import Brain, BrainError, brain_from_fields
from tol_controller.checks import require_int, require_number
from tol_sim.outcome import WORKER_LIMITS


class LimitError(ValueError):
    """A well-formed request beyond this worker's limits (max_duration, max_brains,
    max_targets, max_request_seconds): refused as REFUSED_LIMIT, which another worker with
    higher limits may serve, not as a request that cannot be simulated."""


@dataclass(frozen=True)
class RequestLimits:
    """What one request may ask for; counts are integers >= 1, durations seconds > 0."""

    max_duration: float = WORKER_LIMITS["max_duration"]
    max_brains: int = int(WORKER_LIMITS["max_brains"])
    max_targets: int = int(WORKER_LIMITS["max_targets"])
    max_request_seconds: float = WORKER_LIMITS["max_request_seconds"]

    def __post_init__(self) -> None:
        """Validate every field; the ValueError starts with the field's name."""
        require_number("max_duration", self.max_duration, 0, strict=True)
        require_int("max_brains", self.max_brains, 1)
        require_int("max_targets", self.max_targets, 1)
        require_number("max_request_seconds", self.max_request_seconds, 0, strict=True)

    def check(self, brains: int, targets: int, duration: float) -> None:
        """Raise LimitError naming the first limit that ``brains`` brains toward ``targets``
        targets for ``duration`` s each would cross."""
        if brains > self.max_brains:
            raise LimitError(f"{brains} brains: more than max_brains ({self.max_brains})")
        if targets > self.max_targets:
            raise LimitError(f"{targets} targets: more than max_targets ({self.max_targets})")
        if duration > self.max_duration:
            raise LimitError(f"duration: {duration:g} s, more than max_duration "
                             f"({self.max_duration:g} s)")
        total = brains * targets * duration
        if total > self.max_request_seconds:
            raise LimitError(f"{brains} brains x {targets} targets x {duration:g} s = "
                             f"{total:g} simulated seconds: more than max_request_seconds "
                             f"({self.max_request_seconds:g}); split the request")


def checked_request(modules: Sequence[Any], body_name: str, brains: Sequence[Any],
                    targets: Sequence[tuple[float, float]], duration: float,
                    limits: RequestLimits) -> tuple[Body, list[Brain]]:
    """The body and brains of a request, everything checked against ``limits`` before any
    trial runs (see the module docstring for what is refused how)."""
    if not brains:
        raise ValueError("no brains")
    if not targets:
        raise ValueError("no targets")
    require_number("duration", duration, 0, strict=True)
    limits.check(len(brains), len(targets), duration)
    for k, (x, y) in enumerate(targets):
        if not (math.isfinite(x) and math.isfinite(y)):
            raise ValueError(f"targets[{k}]: must be finite, got ({x}, {y})")
    body = parse_body(tree_from_modules(modules), name=body_name)
    checked = []
    for k, msg in enumerate(brains):
        try:
            brain = brain_from_fields(msg.joints, msg.internal, msg.pair_first,
                                      msg.pair_second, msg.coupling)
            brain.check_fits(body)
        except BrainError as exc:
            raise BrainError(f"brains[{k}]: {exc}") from None
        checked.append(brain)
    return body, checked
