"""What assessing robots produces: the key of a trial, a trial's score, a robot's result.

Plain records, below both their producer and their recorder: run/assessment.py and the
Scheduler make them, bag/records.py converts them to and from the bag's messages, and neither
the bag nor these records import anything of the run (the layers: genome, optim, results,
bag, run, ros, cli; tests/unit/test_layers.py checks the order). No rclpy, no pybullet.

A trial is identified by its key (robot, phase, iteration, candidate, target index): the
inherited brain is candidate 0 of iteration 0, phase "inherited"; every other brain is
"learning". ``trial_key`` is the one definition, used by the assessment's batches, the
scheduler's cache, the recorder and the bag reader.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tol_sim.outcome import TrialOutcome

PHASE_INHERITED, PHASE_LEARNING = "inherited", "learning"

TrialKey = tuple[int, str, int, int, int]


def trial_key(robot_id: int, iteration: int, candidate: int, target_index: int) -> TrialKey:
    """The key of a trial: (robot, phase, iteration, candidate, target index)."""
    phase = PHASE_INHERITED if (iteration == 0 and candidate == 0) else PHASE_LEARNING
    return (int(robot_id), phase, int(iteration), int(candidate), int(target_index))


@dataclass
class TrialScore:
    """One recorded trial: the key, the brain, the outcome and its equation-8 terms.

    ``path_length`` is equation 8's L, the length of the whole path (a /trials record keeps it
    as result.path_length, whatever part of the path it keeps): the signed aggregate reads it
    (run/fitness.py), and a resumed run must read the same value as the run it continues."""

    robot_id: int
    generation: int
    phase: str
    iteration: int
    candidate: int
    target_index: int
    direction: float
    weights: np.ndarray
    outcome: TrialOutcome
    beta: float = 0.0
    alpha: float = 0.0
    theta: float = 0.0
    gamma: float = 0.0
    fitness: float = 0.0
    path_length: float = 0.0    # equation 8's L (see above)

    @property
    def key(self) -> TrialKey:
        return (self.robot_id, self.phase, self.iteration, self.candidate, self.target_index)


@dataclass
class RobotResult:
    """One robot's assessment: its inherited and learned fitness and brains, how many
    assessments (brains) and trials it took, and why no trial could run ('' when they did)."""

    inherited_fitness: float
    learned_fitness: float
    inherited_weights: np.ndarray
    best_weights: np.ndarray
    assessments: int
    trials: int
    failure: str = ""

    @property
    def learning_delta(self) -> float:
        return self.learned_fitness - self.inherited_fitness
