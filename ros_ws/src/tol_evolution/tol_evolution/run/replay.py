"""Replay a recorded trial: re-simulate it, check it against the bag, write what a live robot
would have published (a bag to watch in Foxglove or RViz) and optionally a video.

    run = read_run("runs/x/evolution_learning-seed1")
    trial = pick(run, best=True, target=1)                   # or robot=17, brain="inherited"
    result = replay(trial, bag="best.mcap", video="best.gif")
    result.deviation    # 0.0: the path equals the recorded one

A run records every trial's path but not its joint motion; the simulation is deterministic,
so re-running the recorded brain on the recorded body with the run's own physics and
controller settings gives the same path, and ``replay`` checks that it does (sample by sample,
at the recorded sample times: a run recorded with ``record.path_every`` kept fewer).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from std_msgs.msg import String

from tol_controller.body import Body
from tol_controller.brain import Brain, BrainError
from tol_controller.markers import PathTrace, robot_markers, target_marker
from tol_controller.messages import stamp
from tol_controller.urdf import to_urdf
from tol_evolution.bag.reader import RunRecords
from tol_evolution.bag.recorder import McapFile
from tol_evolution.bag.records import body_from_record, body_record_of
from tol_evolution.run.config import ExperimentConfig, load_recorded_config
from tol_evolution.run.fitness import target_point
from tol_sim.outcome import SAMPLE_PERIOD, TrialOutcome, path_array
from tol_sim.state import clock_msg, command_msg, joint_state_msg, odom_msg
from tol_sim.trial import TrialRunner

BRAINS = ("learned", "inherited")
# The replay bag's topics and types: what a live sim_node and controller_node publish.
TOPICS = {
    "/clock": "rosgraph_msgs/msg/Clock",
    "/odom": "nav_msgs/msg/Odometry",
    "/joint_states": "sensor_msgs/msg/JointState",
    "/joint_commands": "sensor_msgs/msg/JointState",
    "/robot_markers": "visualization_msgs/msg/MarkerArray",
    "/path": "nav_msgs/msg/Path",
    "/target_marker": "visualization_msgs/msg/Marker",
    "/robot_description": "std_msgs/msg/String",
}
LATCHED = ("/target_marker", "/robot_description")
STATE_PERIOD = 0.05     # s of sim time between states written to a replay bag (20 Hz)
# A replayed path equals the recorded one if no sample differs by more than this (m, rad):
# the same build on the same machine gives 0; other CPUs may differ in the last bits.
TOLERANCE = 1e-9


class ReplayError(ValueError):
    """The run does not hold what was asked for (the message names it)."""


@dataclass(frozen=True)
class RecordedTrial:
    """One trial of a run, everything needed to run it again."""

    robot_id: int
    generation: int
    brain_kind: str               # learned | inherited
    target_index: int
    direction: float              # rad
    target: tuple[float, float]
    duration: float
    body: Body
    brain: Brain
    fitness: float                # the recorded trial's fitness (equation 8)
    path: np.ndarray              # the recorded path, rows t, x, y, heading
    config: ExperimentConfig

    @property
    def label(self) -> str:
        return (f"robot {self.robot_id} (generation {self.generation}), {self.brain_kind} "
                f"brain, target {self.target_index} ({math.degrees(self.direction):g} deg)")


@dataclass
class ReplayResult:
    trial: RecordedTrial
    outcome: TrialOutcome
    deviation: float              # largest |replayed - recorded| over the recorded samples
    compared: int                 # recorded samples compared
    messages: int = 0             # messages written to the bag

    @property
    def identical(self) -> bool:
        return self.compared > 0 and self.deviation <= TOLERANCE

    def summary(self) -> str:
        out = self.outcome
        if self.identical:
            check = f"the path equals the recorded one ({self.compared} samples)"
        else:
            check = (f"the path DIFFERS from the recorded one: up to {self.deviation:.3g} "
                     f"over {self.compared} samples")
        return (f"{self.trial.label}: {out.sim_time:g} s simulated in {out.wall_time:.2f} s, "
                f"fitness {self.trial.fitness:.4f}; {check}")


def run_config(run: RunRecords) -> ExperimentConfig:
    meta = run.config or {}
    if "config" not in meta:
        raise ReplayError(f"{run.path}: the bag holds no /config record (not a run bag?)")
    return load_recorded_config(meta["config"])


def best_robot(run: RunRecords) -> Any:
    """The individual whose fitness counts highest (ties: lower id)."""
    if not run.individuals:
        raise ReplayError(f"{run.path}: no robot was recorded yet")
    return min(run.individuals, key=lambda i: (-float(i.learned_fitness), int(i.id)))


def pick(run: RunRecords, robot: int | None = None, best: bool = False, target: int = 0,
         brain: str = "learned") -> RecordedTrial:
    """The recorded trial of ``robot`` (or the best robot) with its ``brain`` (the learned
    one: the brain whose fitness counts; in Evolution Only the inherited one) toward target
    ``target``; ReplayError naming what the run lacks."""
    if brain not in BRAINS:
        raise ReplayError(f"brain: must be one of {', '.join(BRAINS)}, got {brain!r}")
    if (robot is None) == (not best):
        raise ReplayError("say which robot: a robot id or best")
    cfg = run_config(run)
    directions = [math.radians(d) for d in cfg.trial.target_directions_deg]
    if not 0 <= target < len(directions):
        raise ReplayError(f"target: this run has targets 0..{len(directions) - 1} "
                          f"({', '.join(f'{d:g}' for d in cfg.trial.target_directions_deg)} "
                          f"deg), got {target}")
    if best:
        ind = best_robot(run)
    else:
        found = [i for i in run.individuals if int(i.id) == robot]
        if not found:
            ids = sorted(int(i.id) for i in run.individuals)
            shown = ", ".join(map(str, ids[:10])) + (" ..." if len(ids) > 10 else "")
            raise ReplayError(f"robot {robot} is not in {run.path} (robots: {shown or 'none'})")
        ind = found[0]
    if ind.failure:
        raise ReplayError(f"robot {int(ind.id)} was not assessed: {ind.failure}")
    weights = tuple(ind.best_weights if brain == "learned" else ind.inherited_weights)
    trials = [t for t in run.trials if int(t.robot_id) == int(ind.id)
              and int(t.target_index) == target and tuple(t.weights) == weights]
    if not trials:
        raise ReplayError(f"robot {int(ind.id)}: no recorded trial of its {brain} brain toward "
                          f"target {target}")
    rec = min(trials, key=lambda t: (int(t.iteration), int(t.candidate)))
    body = body_from_record(body_record_of(ind.body))
    try:
        brain_obj = Brain.from_weights(body, np.asarray(weights, dtype=float))
    except BrainError as exc:
        raise ReplayError(f"robot {int(ind.id)}: its recorded brain does not fit its body: "
                          f"{exc}") from None
    direction = directions[target]
    if (run.config or {}).get("mode") == "evolution_only":
        brain = "inherited"     # Evolution Only learns nothing: the brain that counts is inherited
    return RecordedTrial(int(ind.id), int(ind.generation), brain, target, direction,
                         target_point(direction, cfg.trial.target_distance),
                         float(cfg.trial.duration), body, brain_obj, float(rec.fitness),
                         path_array(rec.result.path), cfg)


def path_deviation(replayed: np.ndarray, recorded: np.ndarray, period: float) -> tuple[float,
                                                                                        int]:
    """Largest difference in x, y or heading between the recorded samples and the replayed
    samples at the same times, and how many samples were compared. A recorded sample with no
    replayed counterpart counts as infinitely far."""
    if not len(recorded):
        return math.inf, 0
    index = {int(round(t / period)): row for t, *row in replayed}
    worst = 0.0
    for t, *row in recorded:
        other = index.get(int(round(t / period)))
        if other is None:
            return math.inf, len(recorded)
        d = np.abs(np.asarray(row) - np.asarray(other))
        d[2] = abs(math.remainder(float(d[2]), 2 * math.pi))
        worst = max(worst, float(d.max()))
    return worst, len(recorded)


class _BagObserver:
    """Writes the replayed trial's topics at every control tick and STATE_PERIOD."""

    def __init__(self, out, trial: RecordedTrial) -> None:
        self.out, self.trial = out, trial
        self.count = 0
        self.trace = None
        self.samples_seen = -1

    def write(self, topic: str, msg: Any, t: float) -> None:
        self.out.write(topic, msg, log_time_ns=int(round(t * 1e9)))
        self.count += 1

    def __call__(self, world, command) -> None:
        t = world.time
        st = stamp(t)
        if self.trace is None:
            self.trace = PathTrace()
            self.write("/robot_description", String(data=to_urdf(self.trial.body)), t)
            self.write("/target_marker", target_marker(self.trial.target, st), t)
        self.write("/clock", clock_msg(st), t)
        if command is not None:
            self.write("/joint_commands", command_msg(world, command, st), t)
        self.write("/joint_states", joint_state_msg(world, st), t)
        odom = odom_msg(world, st)
        self.write("/odom", odom, t)
        self.write("/robot_markers", robot_markers(world.boxes(), st), t)
        sample = int(round(t / SAMPLE_PERIOD))
        if abs(t - sample * SAMPLE_PERIOD) < 1e-9 and sample != self.samples_seen:
            self.samples_seen = sample
            p = odom.pose.pose.position
            x, y, heading = world.pose2d()
            self.trace.add(st, x, y, heading, p.z)
            self.write("/path", self.trace.msg, t)


class _Observers:
    def __init__(self, *observers) -> None:
        self.observers = [o for o in observers if o is not None]

    def __call__(self, world, command) -> None:
        for o in self.observers:
            o(world, command)


def replay(trial: RecordedTrial, bag: str | Path | None = None,
           video: str | Path | None = None, fps: float = 10.0,
           size: tuple[int, int] = (480, 360), title: str | None = None) -> ReplayResult:
    """Run the trial again; write the bag (a single MCAP file) and the video if asked (its
    title: the trial's label unless given); compare the path with the recorded one. Nothing
    is written over: an existing file is refused."""
    for p in (bag, video):
        if p is not None and Path(p).exists():
            raise ReplayError(f"{p} exists already: choose another file")
    cfg = trial.config
    physics, control = cfg.physics_settings(), cfg.controller_settings()
    recorder = None
    if video is not None:
        from tol_sim.video import VideoRecorder

        recorder = VideoRecorder(trial.target, fps=fps, size=size,
                                 title=trial.label if title is None else title)
    out = McapFile(bag, TOPICS, LATCHED, library="tol_evolution replay (mcap)") if bag else None
    bag_observer = _BagObserver(out, trial) if out is not None else None
    # Observe at every bag state and every video frame: the gcd of their physics steps.
    steps = [physics.steps_per(STATE_PERIOD, "the bag's state period")] if out else []
    if recorder is not None:
        steps.append(physics.steps_per(1.0 / fps, f"a video frame ({fps:g} fps)"))
    observer = _Observers(bag_observer, recorder)
    runner = TrialRunner(physics, control, visuals=recorder is not None)
    try:
        outcome = runner.run(trial.body, trial.brain, trial.target, trial.duration,
                             observer=observer if observer.observers else None,
                             observe_period=math.gcd(*steps) * physics.dt if steps else None)
    finally:
        runner.close()
        if out is not None:
            out.close()
    deviation, compared = path_deviation(outcome.path, trial.path, SAMPLE_PERIOD)
    if recorder is not None:
        recorder.caption = f"fitness {trial.fitness:.3f}"
        recorder.save(video)
    return ReplayResult(trial, outcome, deviation, compared,
                        bag_observer.count if bag_observer else 0)
