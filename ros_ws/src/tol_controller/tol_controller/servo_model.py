"""The servo model the brains are learned on, for the simulator and the physical driver alike.

The authors' motor as a first-order servo: its position r moves toward the command u as
dr/dt = k (u - r), k = ``gain`` (1/s), solved exactly over one period T = 1 / ``rate`` and
capped at ``max_velocity`` (rad/s); commands are clamped to +-``joint_limit`` (rad, a value
that is not a number counts as 0). Between two updates r moves along a straight ramp from its
value at the period's start (``start``) by ``deltas``: ``ramp(fraction)`` is that ramp.

One implementation, imported by both sides: tol_sim.world.World drives PyBullet's motors with
it (one ``step`` every servo period of physics steps), and tol_hardware.servo steps it on the
driver's clock before the pulses, so the physical servo follows the trajectory the brain was
learned on (docs/physics.md, docs/hardware.md). The state is plain Python floats, one per
joint in the caller's joint order: ``step`` runs in the trial loop's hot path on a handful of
joints, where numpy's per-call overhead would cost more than the arithmetic; float arithmetic
gives the same IEEE results. No imports beyond numpy and tol_controller's plain modules.
"""

from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np

from tol_controller.checks import require_int, require_number
from tol_controller.limits import JOINT_LIMIT, SERVO_MAX_VELOCITY

# Servo stiffness (1/s): commanded joint velocity per radian of position error. 0.9 / 0.125 s is
# the authors' clamp(0.9 error, +-1) / 0.125 s (its 8 rad/s clamp lies above max_velocity).
SERVO_GAIN = 0.9 / 0.125
# Hz: updates of the servo model (the simulator's default; whole physics steps there).
SERVO_RATE = 120.0


class FirstOrderServo:
    """``joints`` first-order servos (see the module docstring), all at 0 rad, commanded to 0.

    ``command(positions)`` sets the commands, ``step()`` moves every servo over one period and
    returns the moves; ``positions`` are the servos' positions now, ``start`` and ``deltas``
    the last period's ramp. The parameters are validated (ValueError naming the parameter)."""

    def __init__(self, joints: int, gain: float = SERVO_GAIN, rate: float = SERVO_RATE,
                 max_velocity: float = SERVO_MAX_VELOCITY,
                 joint_limit: float = JOINT_LIMIT) -> None:
        self.joints = require_int("joints", joints, 0)
        self.gain = require_number("servo_gain", gain, 0, strict=True)
        self.rate = require_number("servo_rate", rate, 0, strict=True)
        self.max_velocity = require_number("max_velocity", max_velocity, 0, strict=True)
        self.joint_limit = require_number("joint_limit", joint_limit, 0, strict=True)
        self.period = 1.0 / self.rate
        # The exact solution's share of the error closed in one period, and the speed cap as a
        # move per period.
        self.decay = 1.0 - math.exp(-self.gain / self.rate)
        self.cap = self.max_velocity * self.period
        self.reset()

    def reset(self, positions: Iterable[float] | None = None) -> None:
        """Servos at ``positions`` (rad; default 0), at rest, commanded to stay there."""
        n = self.joints
        values = [0.0] * n if positions is None else [float(v) for v in positions]
        if len(values) != n:
            raise ValueError(f"positions: {n} values expected, got {len(values)}")
        self.positions = values
        self.start = list(values)
        self.deltas = [0.0] * n
        self.commands = list(values)

    def command(self, positions: Iterable[float] | np.ndarray) -> None:
        """Commands (rad) for the servos, clamped to +-joint_limit (not a number: 0); they
        move toward them from the next ``step`` on."""
        limit, low = self.joint_limit, -self.joint_limit
        values = positions.tolist() if isinstance(positions, np.ndarray) else positions
        commands = []
        # In plain floats, as np.clip(np.nan_to_num(...)) gives them, at a fifth of its cost
        # (the trial loop commands every control tick).
        for v in values:
            v = float(v)
            if v != v:
                v = 0.0
            elif v > limit:
                v = limit
            elif v < low:
                v = low
            commands.append(v)
        self.commands = commands

    def step(self) -> list[float]:
        """Move every servo over one period; returns the moves (rad), ``deltas``."""
        self.step_ramp()
        return self.deltas

    def step_ramp(self) -> tuple[list[float], list[float]]:
        """Move every servo over one period (``start``, ``deltas``, ``positions``); returns the
        period's ramp: each servo's midpoint (rad) and slope (rad/s), what the simulator's
        motors track. One pass, in plain floats: comparisons instead of min/max calls (the
        commands are never NaN), the trial loop's hot path."""
        cap, low, decay, period = self.cap, -self.cap, self.decay, self.period
        start = self.positions
        deltas, positions, middle, slope = [], [], [], []
        for u, r in zip(self.commands, start):
            d = (u - r) * decay
            if d > cap:
                d = cap
            elif d < low:
                d = low
            deltas.append(d)
            positions.append(r + d)
            middle.append(r + d / 2)
            slope.append(d / period)
        self.start, self.deltas, self.positions = start, deltas, positions
        return middle, slope

    def ramp(self, fraction: float) -> list[float]:
        """The servos' positions ``fraction`` (0..1, clamped) of the way through the last
        period: ``start`` at 0, ``positions`` at 1."""
        f = min(1.0, max(0.0, float(fraction)))
        if f == 1.0:
            return list(self.positions)
        return [r + d * f for r, d in zip(self.start, self.deltas)]
