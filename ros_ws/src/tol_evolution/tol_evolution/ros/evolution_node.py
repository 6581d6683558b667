"""Experiments over ROS workers: the `evolution_node` and the ROS half of `experiment` and
`campaign`.

    ros2 run tol_evolution evolution_node --ros-args -p preset:=quick \\
        -p mode:=evolution_only -p seed:=1 -p workers:=2 -p out:=runs/quick-eo-1

Both run the same experiment (tol_evolution.run.evolution.EvolutionRun) over a pool of
``sim_node`` workers (tol_evolution.ros.workers): spawned here (``workers``) and/or found on the
ROS graph (``discover``: other machines of the same ROS domain included; ``min_workers``: wait
up to ``discover_wait`` s until that many serve). See tol_evolution.cli.experiment for the
command line. At the end the node writes the run's summary to ``OUT/summary.json``, as
`experiment` does, and logs a line naming it: ``done: ... summary: OUT/summary.json``.

evolution_node (and `experiment` over ROS) also publishes the run's progress as it is
recorded (ProgressTopics): ``generations`` (tol_msgs/GenerationSummary, transient local) and
``individuals`` (tol_msgs/Individual), the bag's records, and ``best_path_K`` (nav_msgs/Path in
frame ``odom``, transient local) for each target K: the path the best robot so far walked
toward it (tol_evolution.ros.live_progress). Foxglove sees them through foxglove_bridge
(`experiment --view` starts it: tol_evolution.ros.view).
"""

from __future__ import annotations

import os
import re
import time
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager, nullcontext
from dataclasses import dataclass, field
from typing import Any

import rclpy
from geometry_msgs.msg import PoseStamped
from mcap_ros2._dynamic import serialize_dynamic
from nav_msgs.msg import Path as NavPath
from rclpy.duration import Duration
from rclpy.exceptions import InvalidParameterTypeException
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from tol_msgs.msg import GenerationSummary, Individual

from tol_controller.messages import stamp
from tol_controller.node_main import declare_settings, init
from tol_controller.parameters import group
from tol_evolution.bag.recorder import TOPICS, message_definition, plain_message
from tol_evolution.ros.live_progress import BestPaths, heading_quaternion
from tol_evolution.ros.view import ViewError, foxglove_view
from tol_evolution.ros.workers import RosWorkers, WorkerError
from tol_evolution.run.campaign import Campaign
from tol_evolution.run.config import ConfigError, ExperimentConfig, load_config, validate_run
from tol_evolution.run.evolution import EvolutionRun, RunError, write_summary
from tol_evolution.run.pool import PoolSpec
from tol_sim.outcome import WORKER_LIMITS


def worker_settings(cfg: ExperimentConfig) -> dict[str, Any]:
    """The physics and controller settings of the config, by sim_node parameter name: every
    physics setting (sim_node declares them all), so a worker's world is the config's."""
    c = cfg.controller_settings()
    return {**dict(cfg.physics), "control_rate": c.control_rate, "integrator": c.integrator,
            "steering_exponent": c.steering_exponent}


def worker_needs(cfg: ExperimentConfig, brains_per_request: int = 1) -> dict[str, float]:
    """The least each sim_node limit must allow for the run's requests (``brains_per_request``
    brains toward every target for the trial duration), by parameter name."""
    targets, duration = len(cfg.trial.target_directions_deg), cfg.trial.duration
    return {"max_duration": duration, "max_brains": brains_per_request,
            "max_targets": targets, "max_request_seconds": brains_per_request * targets * duration}


def worker_params(cfg: ExperimentConfig, brains_per_request: int = 1) -> list[str]:
    """worker_settings as ``name:=value`` arguments of a sim_node, with the limits raised where
    the run's requests need more than a sim_node's defaults (many targets, say)."""
    params = dict(worker_settings(cfg))
    for key, need in worker_needs(cfg, brains_per_request).items():
        if need > WORKER_LIMITS[key]:
            params[key] = int(need) if isinstance(WORKER_LIMITS[key], int) else float(need)
    return [f"{key}:={value!r}" if not isinstance(value, str) else f"{key}:={value}"
            for key, value in params.items()]


@contextmanager
def worker_pool(node: Node, cfg: ExperimentConfig, spec: PoolSpec, log_dir: str,
                log: Callable[[str], None]) -> Iterator[RosWorkers]:
    """Start ``spec.workers`` sim_nodes (and find running ones with ``spec.discover``), wait
    until they serve, yield the pool, and stop the ones started here afterwards."""
    pool = RosWorkers(node)
    try:
        if spec.workers:
            pool.spawn(spec.workers, worker_params(cfg), log_dir=log_dir)
        if spec.discover:
            pool.discover(expected=worker_settings(cfg), needs=worker_needs(cfg),
                          min_workers=spec.min_workers, timeout=spec.discover_wait)
        if not pool.workers and pool.left_out:
            raise WorkerError(f"no workers: the ones found do not fit the run (left out: "
                              f"{', '.join(pool.left_out)}; the warnings above say why)")
        if not pool.workers:
            raise WorkerError("no workers: use --workers N to start some or --discover to find "
                              "running sim_node workers")
        pool.wait_ready()
        log(f"{len(pool.workers)} workers: {', '.join(w.name for w in pool.workers)}")
        yield pool
    finally:
        pool.close()


# The bag's records that evolution_node publishes as they are written, and their types.
PUBLISHED = {"/generations": GenerationSummary, "/individuals": Individual}
FLUSH_TIMEOUT = 5.0     # s, in all, that a run's end waits for its readers' acks (flush)


class ProgressTopics:
    """A run's progress on ROS: its /generations and /individuals records published as they
    are written (raw CDR, as the bag holds them), and best_path_K for each target K."""

    def __init__(self, node: Node, targets: int, prefix: str = "") -> None:
        """``prefix``: before every topic's name (a campaign's ``<run>/``, see run_topics)."""
        latched = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self._pubs = {topic: node.create_publisher(
            kind, prefix + topic.lstrip("/"), latched if topic == "/generations" else
            QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))
            for topic, kind in PUBLISHED.items()}
        self._encode = {topic: serialize_dynamic(TOPICS[topic], message_definition(
            TOPICS[topic]))[TOPICS[topic]] for topic in PUBLISHED}
        latest = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                            durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self._paths = [node.create_publisher(NavPath, f"{prefix}best_path_{k}", latest)
                       for k in range(targets)]
        self.best = BestPaths()

    def record(self, topic: str, message: Any) -> None:
        if topic == "/trials":
            self.best.trial(message)
            return
        if topic in self._pubs:
            self._pubs[topic].publish(self._encode[topic](plain_message(message)))
        if topic == "/individuals" and self.best.individual(message):
            for k, pub in enumerate(self._paths):
                pub.publish(path_msg(self.best.paths.get(k)))

    @property
    def publishers(self) -> list[Any]:
        return [*self._pubs.values(), *self._paths]


def flush(topics: Iterable[ProgressTopics], timeout: float = FLUSH_TIMEOUT) -> bool:
    """Wait, at most ``timeout`` s in all, until every subscriber (a Foxglove bridge among
    them) has acknowledged what ``topics`` published: at the end of a run, before the view
    stops. False if one had not by then (the runs are recorded either way). Fast DDS acknowledges
    on its writers' heartbeat (every 3 s by default), so this takes up to 3 s when a reader is
    matched, none when none is."""
    deadline, acked = time.monotonic() + timeout, True
    for pub in [p for t in topics for p in t.publishers]:
        left = max(0.0, deadline - time.monotonic())
        acked = pub.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9))) and acked
    return acked


def path_msg(path: Any) -> NavPath:
    """A path (n, 4: t, x, y, heading) as nav_msgs/Path in frame odom (None: empty)."""
    msg = NavPath()
    msg.header.frame_id = "odom"
    for t, x, y, heading in [] if path is None else path:
        pose = PoseStamped()
        pose.header.frame_id, pose.header.stamp = "odom", stamp(float(t))
        pose.pose.position.x, pose.pose.position.y = float(x), float(y)
        o = pose.pose.orientation
        o.x, o.y, o.z, o.w = heading_quaternion(float(heading))
        msg.poses.append(pose)
    return msg


class _Tee:
    """A run's bag writer whose records also go to ``also`` (a failure there is logged once
    and never stops the run)."""

    def __init__(self, writer: Any, also: Callable[[str, Any], None],
                 log: Callable[[str], None]) -> None:
        self._writer, self._also, self._log, self._failed = writer, also, log, False

    def write(self, topic: str, message: Any, *args: Any, **kwargs: Any) -> None:
        self._writer.write(topic, message, *args, **kwargs)
        try:
            self._also(topic, message)
        except Exception as exc:  # noqa: BLE001 - the run goes on without its live topics
            if not self._failed:
                self._failed = True
                self._log(f"progress topics: {type(exc).__name__}: {exc}")

    def __getattr__(self, name: str) -> Any:
        return getattr(self._writer, name)


class PublishedRun(EvolutionRun):
    """An EvolutionRun whose bag records also go to ``topics`` (ProgressTopics), if set."""

    topics: ProgressTopics | None = None

    def _prepare(self) -> Any:
        writer = super()._prepare()
        return writer if self.topics is None else _Tee(writer, self.topics.record, self.log)


def run_with_workers(node: Node, cfg: ExperimentConfig, mode: str, seed: int, spec: PoolSpec,
                     out: str, resume: bool, log: Callable[[str], None],
                     topics: ProgressTopics | None = None) -> dict:
    """One run over a worker pool (see worker_pool); its directory is claimed first, so a
    second process on the same run is refused before it starts any worker. ``topics``: the
    run's progress is published there as well."""
    run = PublishedRun(cfg, mode, seed, out, None, resume, log)
    run.topics = topics
    run.lock()
    try:
        with worker_pool(node, cfg, spec, os.path.join(out, "workers"), log) as pool:
            run.backend = pool
            return run.run()
    finally:
        run.unlock()


@contextmanager
def ros_node(name: str, ros_args: list[str]) -> Iterator[Node]:
    """rclpy and one node named ``name`` for the length of the block; a worker problem comes
    out as RunError (the commands print it), a ROS shutdown as KeyboardInterrupt."""
    init(name, ros_args)        # an unreadable command line: one line, exit 2
    node = rclpy.create_node(name)
    try:
        yield node
    except (WorkerError, ViewError) as exc:
        raise RunError(str(exc)) from None
    except ExternalShutdownException:
        raise KeyboardInterrupt from None
    finally:
        node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()


def run_namespace(name: str) -> str:
    """A campaign run's name (``evolution_only-seed1``) as a ROS name token
    (``evolution_only_seed1``): ROS names hold letters, digits and underscores."""
    token = re.sub(r"[^A-Za-z0-9_]", "_", name)
    return token if token[:1].isalpha() else f"run_{token}"


def publish_runs(node: Node, campaign: Campaign) -> dict[str, ProgressTopics]:
    """Every claimed run of ``campaign`` publishes its progress under ``/<run>/`` (ProgressTopics
    with that prefix): its bag writer is teed as PublishedRun's is. Returns the namespaces
    and their topics."""
    spaces = {}
    for r in campaign.runs:
        ns = run_namespace(r.out.name)
        topics = ProgressTopics(node, len(r.cfg.trial.target_directions_deg), f"{ns}/")
        prepare, log = r.run._prepare, r.run.log

        def teed(prepare: Callable[[], Any] = prepare, topics: ProgressTopics = topics,
                 log: Callable[[str], None] = log) -> Any:
            return _Tee(prepare(), topics.record, log)

        r.run._prepare = teed
        spaces[f"/{ns}"] = topics
    return spaces


def campaign_over_ros(campaign: Campaign, spec: PoolSpec, ros_args: list[str],
                      view_port: int | None = None) -> dict:
    """`campaign` over one pool of sim_node workers, as a node named ``campaign``; every run
    directory is claimed before any worker starts. ``view_port``: foxglove_bridge serves
    there beside it, and every run publishes its progress under ``/<run>/`` (publish_runs)."""
    campaign.claim()
    try:
        with ros_node("campaign", ros_args) as node, (
                nullcontext() if view_port is None else foxglove_view(view_port)):
            spaces = {} if view_port is None else publish_runs(node, campaign)
            if spaces:
                names = list(spaces)
                campaign.log(f"progress topics: {names[0]}/generations ... "
                             f"{names[-1]}/generations ({len(names)} runs)")
            with worker_pool(node, campaign.cfg, spec, str(campaign.out / "workers"),
                             campaign.log) as pool:
                campaign.backend = pool
                summary = campaign.run()
            flush(spaces.values())  # the view's bridge has every run's last generation
            return summary
    finally:
        campaign.release()


def run_over_ros(cfg: ExperimentConfig, mode: str, seed: int, spec: PoolSpec, out: str,
                 resume: bool, ros_args: list[str], view_port: int | None = None) -> dict:
    """`experiment` over ROS: a node named ``experiment`` for the length of the run, which
    publishes the run's progress as evolution_node does (ProgressTopics); ``view_port``: with
    foxglove_bridge serving there beside it (tol_evolution.ros.view; 0: a free port)."""
    with ros_node("experiment", ros_args) as node, (
            nullcontext() if view_port is None else foxglove_view(view_port)):
        topics = ProgressTopics(node, len(cfg.trial.target_directions_deg))
        summary = run_with_workers(node, cfg, mode, seed, spec, out, resume, print, topics)
        flush([topics])     # the view's bridge has the last generation before it stops
        return summary


@dataclass(frozen=True)
class EvolutionNodeSettings:
    """evolution_node's parameters: the experiment (preset, mode, seed), its run directory
    (``out``, required) and the worker pool (PoolSpec's workers, discover, min_workers and
    discover_wait, which also takes an integer)."""

    preset: str = "quick"
    mode: str = "evolution_learning"
    seed: int = 0
    out: str = ""
    resume: bool = False
    pool: PoolSpec = field(default_factory=PoolSpec, metadata=group(numbers=True))


def node_main(args: list[str] | None = None) -> None:
    """`evolution_node`: the experiment configured by ROS parameters."""
    init("evolution_node", args)
    node = rclpy.create_node("evolution_node")
    try:
        s = declare_settings(node, EvolutionNodeSettings)
        if not s.out:
            raise RunError("parameter out (the run directory) is required")
        if problem := s.pool.problem(lambda key: f"parameter {key}"):
            raise RunError(problem)
        cfg = load_config(s.preset)
        validate_run(s.mode, cfg)    # lamarckian needs the grid brain encoding
        topics = ProgressTopics(node, len(cfg.trial.target_directions_deg))
        summary = run_with_workers(node, cfg, s.mode, s.seed, s.pool, s.out, s.resume,
                                   node.get_logger().info, topics)
        path = write_summary(s.out, summary)
        node.get_logger().info(f"done: best fitness {summary['best_fitness']:.4f}, "
                               f"{summary['trials']} trials; summary: {path}")
    except (RunError, WorkerError, ConfigError, ValueError, FileNotFoundError,
            InvalidParameterTypeException) as exc:
        node.get_logger().error(str(exc))
        raise SystemExit(2) from None
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
