"""Targeted-locomotion fitness, the paper's equation 8, per target and averaged over targets.

A trial yields the core's planar path, sampled every 0.2 s with the first sample at the start.
For a target direction TD the end displacement is measured from the **first sample**, which
plays the role of the paper's start point O: the robot starts near the origin, not exactly on
it, and using the true start keeps the spawn offset out of the score. From it::

    gamma = |end - start|                       straight-line displacement
    delta = atan2(displacement)                 direction actually travelled
    theta = |delta - TD| wrapped into [0, pi]   deviation angle
    alpha = gamma sin(theta)                    distance from the end point to the target line
    beta  = gamma cos(theta)                    signed progress along the target direction
    L     = sum of distances between consecutive samples
    F     = |beta| / (L + eps) * (beta / (theta + 1) - omega * alpha),  0 if beta < min_progress

Two readings of the paper are fixed here. Its equation writes beta = sign * (gamma cos theta)
with sign = -1 when theta >= pi/2; with theta in [0, pi] the cosine is already negative there,
so taken literally beta would be positive when walking away. The text says beta should be
negative in that case, so the plain projection gamma cos(theta) is used. And with no
displacement (gamma = 0) the direction is undefined: theta = beta = alpha = 0 and F = 0.

A robot's fitness combines its trials toward the targets by ``FitnessParams.aggregate``
(config ``fitness.aggregate``; ``aggregate_fitness``), from the per-target terms a trial
records (TARGET_TERMS: F, beta, theta, alpha and the path length L), so a recorded run can be
re-scored under another aggregate without simulating again:

    mean    the mean of F over the targets: the paper's (and the authors' code), the default
    min     the smallest F: the worst target decides
    signed  the mean over the targets of S = F if beta >= min_progress, else
            G + (beta - min_progress), G being equation 8's expression without its floor,
            |beta| / (L + eps) * (beta / (theta + 1) - omega * alpha)

S is continuous (both branches are G at beta = min_progress), equals F whenever beta >=
min_progress (so signed equals mean when every target's beta does), and counts progress away
from a target against the robot: for beta < 0, G <= 0 and S <= beta - min_progress
(docs/decisions.md, "Fitness").
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass

import numpy as np

from tol_controller.checks import require_choice, require_number
from tol_sim.outcome import path_length as polyline_length

TARGET_DIRECTIONS_DEG: tuple[float, float, float] = (0.0, 120.0, 240.0)
TARGET_DIRECTIONS_RAD: tuple[float, ...] = tuple(math.radians(d) for d in TARGET_DIRECTIONS_DEG)
TARGET_DISTANCE: float = 10.0
# Column layout of a path sample array, as in tol_msgs/PathSample: t, x, y, heading.
SAMPLE_COLUMNS: tuple[str, str, str, str] = ("t", "x", "y", "heading")
# How a robot's fitness combines its targets (see the module docstring); "mean" is the paper's.
AGGREGATES: tuple[str, ...] = ("mean", "min", "signed")
PAPER_AGGREGATE = "mean"
# The per-target terms aggregate_fitness reads, named as TrialScore's fields (a /trials
# record holds them too: the path length as result.path_length).
TARGET_TERMS: tuple[str, ...] = ("fitness", "beta", "theta", "alpha", "path_length")


@dataclass(frozen=True)
class FitnessParams:
    """Constants of equation 8.

    omega: penalty per metre of distance alpha from the target line (paper: 0.01).
    epsilon: added to the path length so a motionless robot does not divide by zero (1e-10).
    min_progress: metres along the target direction below which F is 0, so passive robots
        cannot take over the population (paper text: 0.10; the authors' code used 0.01).
    aggregate: how a robot's fitness combines its targets, one of AGGREGATES (paper: mean).
    """

    omega: float = 0.01
    epsilon: float = 1e-10
    min_progress: float = 0.10
    aggregate: str = PAPER_AGGREGATE

    def __post_init__(self) -> None:
        """Validate the fields: all finite, omega >= 0, epsilon > 0, a known aggregate."""
        require_choice("aggregate", self.aggregate, AGGREGATES)
        object.__setattr__(self, "omega", require_number("omega", self.omega, 0))
        object.__setattr__(self, "epsilon", require_number("epsilon", self.epsilon, 0,
                                                           strict=True))
        object.__setattr__(self, "min_progress", require_number("min_progress",
                                                                self.min_progress))


@dataclass(frozen=True)
class TargetScore:
    """Equation 8 and its terms for one trial toward one target (metres and radians)."""

    beta: float
    alpha: float
    theta: float
    gamma: float
    path_length: float
    fitness: float

    def as_dict(self) -> dict[str, float]:
        """Field name to value, for JSON output and bag records."""
        return asdict(self)


def target_point(direction_rad: float, distance: float = TARGET_DISTANCE) -> tuple[float, float]:
    """(x, y) of the target at ``distance`` metres from the origin in ``direction_rad``."""
    angle = require_number("direction_rad", direction_rad)
    # > 0: a negative distance would put the target on the opposite side of its direction
    radius = require_number("distance", distance, 0, strict=True)
    return (radius * math.cos(angle), radius * math.sin(angle))


def xy_from_samples(samples: np.ndarray | Sequence[Sequence[float]]) -> np.ndarray:
    """The (N, 2) x, y columns of an (N, 4) array of (t, x, y, heading) path samples."""
    array = np.asarray(samples, dtype=float)
    if array.ndim != 2 or array.shape[1] != len(SAMPLE_COLUMNS):
        raise ValueError(
            f"samples must have shape (N, {len(SAMPLE_COLUMNS)}) with columns "
            f"{SAMPLE_COLUMNS}, got {array.shape}"
        )
    return array[:, 1:3].copy()


def _checked_path(xy: np.ndarray | Sequence[Sequence[float]]) -> np.ndarray:
    """Return xy as an (N, 2) finite float array with N >= 2, or raise ValueError saying why."""
    path = np.asarray(xy, dtype=float)
    if path.ndim != 2 or path.shape[1] != 2:
        raise ValueError(f"path xy must have shape (N, 2), got {path.shape}")
    if path.shape[0] < 2:
        raise ValueError(f"path needs at least 2 samples (start and end), got {path.shape[0]}")
    bad_rows = np.flatnonzero(~np.isfinite(path).all(axis=1))
    if bad_rows.size:
        row = bad_rows[0]
        raise ValueError(f"path has a non-finite (NaN or inf) sample at row {row}: {path[row]}")
    return path


def path_length(xy: np.ndarray | Sequence[Sequence[float]]) -> float:
    """Sum of the distances between consecutive samples of an (N, 2) path, metres."""
    return polyline_length(_checked_path(xy))


def deviation_angle(delta: float, target_direction: float) -> float:
    """Angle between directions delta and target_direction (radians, any range), in [0, pi].

    Same as the paper's 2 pi - |delta - TD| for |delta - TD| > pi, but it also holds when the
    two angles differ by more than 3 pi (e.g. a target direction given as 600 degrees).
    """
    delta = require_number("delta", delta)
    target_direction = require_number("target_direction", target_direction)
    difference = math.fmod(abs(delta - target_direction), 2.0 * math.pi)
    return min(difference, 2.0 * math.pi - difference)


def score_path(
    xy: np.ndarray | Sequence[Sequence[float]],
    target_direction: float,
    params: FitnessParams = FitnessParams(),
) -> TargetScore:
    """Equation 8 for one trial: an (N, 2) path of x, y samples and a target direction (rad).

    Displacement is measured from the first sample (the paper's O). F is 0 when beta <
    params.min_progress, which includes walking away from the target (beta < 0) and standing
    still (gamma = 0, where theta, beta and alpha are defined as 0).
    """
    path = _checked_path(xy)
    direction = require_number("target_direction", target_direction)
    dx, dy = path[-1] - path[0]
    gamma = float(math.hypot(dx, dy))
    length = path_length(path)
    if gamma == 0.0:
        return TargetScore(0.0, 0.0, 0.0, 0.0, length, 0.0)
    theta = deviation_angle(math.atan2(dy, dx), direction)
    alpha = gamma * math.sin(theta)
    beta = gamma * math.cos(theta)
    if beta < params.min_progress:
        fitness = 0.0
    else:
        fitness = (
            abs(beta) / (length + params.epsilon) * (beta / (theta + 1.0) - params.omega * alpha)
        )
    return TargetScore(beta, alpha, theta, gamma, length, fitness)


def mean_fitness(scores: Sequence[TargetScore]) -> float:
    """Mean fitness over the targets of one assessment: the robot's fitness in the paper."""
    if len(scores) == 0:
        raise ValueError("scores must hold at least one TargetScore, got none")
    return float(np.mean([score.fitness for score in scores]))


def equation8(beta: np.ndarray, theta: np.ndarray, alpha: np.ndarray,
              path_length: np.ndarray, params: FitnessParams = FitnessParams()) -> np.ndarray:
    """Equation 8's expression without its floor at min_progress, elementwise:
    |beta| / (L + eps) * (beta / (theta + 1) - omega * alpha)."""
    beta = np.asarray(beta, dtype=float)
    return (np.abs(beta) / (np.asarray(path_length, dtype=float) + params.epsilon)
            * (beta / (np.asarray(theta, dtype=float) + 1.0)
               - params.omega * np.asarray(alpha, dtype=float)))


def signed_target_fitness(terms: Mapping[str, Sequence | np.ndarray],
                          params: FitnessParams = FitnessParams()) -> np.ndarray:
    """The signed aggregate's value S per target (module docstring): the recorded F where
    beta >= min_progress, equation8 + (beta - min_progress) below it."""
    beta = np.asarray(terms["beta"], dtype=float)
    below = equation8(beta, terms["theta"], terms["alpha"], terms["path_length"], params)
    return np.where(beta >= params.min_progress, np.asarray(terms["fitness"], dtype=float),
                    below + (beta - params.min_progress))


def aggregate_fitness(terms: Mapping[str, Sequence | np.ndarray],
                      params: FitnessParams = FitnessParams()) -> np.ndarray:
    """Robot-level fitness from per-target terms (TARGET_TERMS, each shaped (..., targets):
    one row per brain) under ``params.aggregate``; returns shape (...). ``mean`` and ``min``
    read only F; ``signed`` reads every term."""
    f = np.asarray(terms["fitness"], dtype=float)
    if f.ndim == 0 or f.shape[-1] == 0:
        raise ValueError(f"fitness: must hold one value per target on its last axis, got "
                         f"shape {f.shape}")
    if params.aggregate == "mean":
        return f.mean(axis=-1)
    if params.aggregate == "min":
        return f.min(axis=-1)
    return signed_target_fitness(terms, params).mean(axis=-1)


def displacement_velocity(xy: np.ndarray | Sequence[Sequence[float]], duration: float) -> float:
    """|end - start| / duration in m/s: the authors' displacement-velocity descriptor."""
    path = _checked_path(xy)
    seconds = require_number("duration", duration, 0, strict=True)
    dx, dy = path[-1] - path[0]
    return float(math.hypot(dx, dy)) / seconds
