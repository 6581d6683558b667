"""The evolution node and the `experiment` command: run an experiment over ROS workers.

    ros2 run tol_evolution experiment --preset quick --mode evolution_learning --seed 1 \\
        --workers 2 --out runs/quick-el-1            # starts 2 sim_node workers itself
    ros2 run tol_evolution experiment ... --resume   # continue a stopped run (even kill -9)
    ros2 run tol_evolution experiment ... --workers 0 --discover   # use workers already up
    ros2 run tol_evolution evolution_node --ros-args -p preset:=quick \\
        -p mode:=evolution_only -p seed:=1 -p workers:=2 -p out:=runs/quick-eo-1

Both run the same experiment (tol_evolution.evolution.EvolutionRun): batches of trials go to
``sim_node`` workers through their ``run_trials`` service, keeping every worker busy; the run
is recorded to ``OUT/bag`` (MCAP). Workers on other machines of the same ROS domain are found
with ``--discover``. The config is checked before any worker starts.
"""

from __future__ import annotations

import argparse
import json
import os
import sys

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node

from tol_evolution.config import ConfigError, load_config, validate_mode
from tol_evolution.evolution import EvolutionRun, RunError
from tol_evolution.experiment import InProcessBackend
from tol_evolution.workers import RosWorkers, WorkerError
from tol_sim.trial import TrialRunner


def worker_params(cfg) -> list[str]:
    """The physics and controller settings of the config, as sim_node parameters."""
    c = cfg.controller_settings()
    # Every physics setting (sim_node declares them all), so a worker's world is the config's.
    physics = [f"{key}:={value!r}" for key, value in cfg.physics.items()]
    return physics + [f"control_rate:={c.control_rate}", f"integrator:={c.integrator}",
                      f"steering_exponent:={c.steering_exponent}"]


def run_experiment(node: Node | None, preset: str, mode: str, seed: int, workers: int,
                   out: str, resume: bool, discover: bool, in_process: bool) -> dict:
    cfg = load_config(preset)
    validate_mode(mode)
    log = node.get_logger().info if node is not None else print
    if in_process:
        backend = InProcessBackend(TrialRunner(cfg.physics_settings(),
                                               cfg.controller_settings()))
        return EvolutionRun(cfg, mode, seed, out, backend, resume, log).run()
    pool = RosWorkers(node)
    try:
        if workers:
            pool.spawn(workers, worker_params(cfg), log_dir=os.path.join(out, "workers"))
        if discover:
            pool.discover()
        if not pool.workers:
            raise WorkerError("no workers: use --workers N to start some or --discover to find "
                              "running sim_node workers")
        pool.wait_ready()
        log(f"{len(pool.workers)} workers: {', '.join(w.name for w in pool.workers)}")
        return EvolutionRun(cfg, mode, seed, out, pool, resume, log).run()
    finally:
        pool.close()


def main(argv: list[str] | None = None) -> None:
    """`experiment`: the plain command."""
    ap = argparse.ArgumentParser(prog="experiment", description=__doc__.split("\n")[0])
    ap.add_argument("--preset", default="quick", help="quick, paper or a YAML file")
    ap.add_argument("--mode", required=True, help="evolution_only or evolution_learning")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--workers", type=int, default=2, help="sim_node workers to start")
    ap.add_argument("--discover", action="store_true", help="also use running workers")
    ap.add_argument("--in-process", action="store_true",
                    help="run trials in this process, without ROS (debugging, benchmarks)")
    ap.add_argument("--out", required=True, help="run directory")
    ap.add_argument("--resume", action="store_true", help="continue the run in --out")
    args, ros_args = ap.parse_known_args(argv)
    if args.workers < 0:
        ap.error("--workers must be >= 0")
    try:
        load_config(args.preset)
        validate_mode(args.mode)
    except (ConfigError, ValueError, FileNotFoundError) as exc:
        print(f"experiment: {exc}", file=sys.stderr)
        raise SystemExit(2) from None
    node = None
    if not args.in_process:
        rclpy.init(args=ros_args)
        node = rclpy.create_node("experiment")
    try:
        summary = run_experiment(node, args.preset, args.mode, args.seed, args.workers,
                                 args.out, args.resume, args.discover, args.in_process)
        print(json.dumps(summary))
    except (RunError, WorkerError, ConfigError) as exc:
        print(f"experiment: {exc}", file=sys.stderr)
        raise SystemExit(2) from None
    except (KeyboardInterrupt, ExternalShutdownException):
        raise SystemExit(130) from None
    finally:
        if node is not None:
            node.destroy_node()
            if rclpy.ok():
                rclpy.shutdown()


def node_main(args: list[str] | None = None) -> None:
    """`evolution_node`: the same experiment configured by ROS parameters."""
    rclpy.init(args=args)
    node = rclpy.create_node("evolution_node")
    p = node.declare_parameter
    params = dict(preset=p("preset", "quick").value, mode=p("mode", "evolution_learning").value,
                  seed=int(p("seed", 0).value), workers=int(p("workers", 2).value),
                  out=p("out", "").value, resume=bool(p("resume", False).value),
                  discover=bool(p("discover", False).value), in_process=False)
    try:
        if not params["out"]:
            raise RunError("parameter out (the run directory) is required")
        summary = run_experiment(node, **params)
        node.get_logger().info(f"done: {json.dumps(summary)}")
    except (RunError, WorkerError, ConfigError, ValueError) as exc:
        node.get_logger().error(str(exc))
        raise SystemExit(2) from None
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()


if __name__ == "__main__":
    main()
