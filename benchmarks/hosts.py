"""hosts: trials per second of one run with 2 workers on this host against 1 worker on each
of 2 network hosts.

The hosts are Linux network namespaces, built as tests/integration/test_hosts.py builds them
(it needs the permission to create them; without it the benchmark says why and stops). The
run is ``--preset`` (default tests/data/hosts.yaml), evolution_learning, seed 1; across hosts
the campaign runs on a third host and finds the workers by discovery. The rate is the run's
own (trials / its wall time), so discovery and start-up are left out; median of ``--repeats``.
"""

from __future__ import annotations

import argparse
import importlib
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

from benchmarks.common import (
    ROOT,
    ROS2,
    option,
    run_experiment,
    summary_of,
)

NAME = "hosts"
DURATION = "~4 min"
MEASURES = ("trials/s of one run: 2 workers on this host vs 1 worker on each of 2 "
            "network-namespace hosts")

DEFAULT_PRESET = ROOT / "tests" / "data" / "hosts.yaml"
ONE_HOST, TWO_HOSTS = "one host, 2 workers", "2 hosts x 1 worker"


def netns():
    """tests/integration/netns.py, which builds the namespace hosts for the tests (it imports
    the tests' helpers: tests/ and tests/integration/ go on the path)."""
    for folder in (ROOT / "tests", ROOT / "tests" / "integration"):
        if str(folder) not in sys.path:
            sys.path.insert(0, str(folder))
    return importlib.import_module("netns")


def temp_path(name: str) -> Path:
    return Path(tempfile.mkdtemp()) / name


def one_host_rate(cmd: list[str]) -> float:
    """Trials/s of the run with 2 workers of its own on this host."""
    s = run_experiment([*cmd, "--workers", "2", "--out", str(temp_path("run"))],
                       env={**os.environ, "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"})
    return s["trials"] / s["wall_time"]


def two_hosts_rate(cmd: list[str], domain: int) -> float:
    """Trials/s of the run on host 2 over one worker pool on each of hosts 0 and 1."""
    with netns().Hosts(3) as hosts:
        env = hosts.env(domain)
        for k in (0, 1):
            hosts.popen(k, [str(ROS2), "run", "tol_sim", "worker_pool", "--workers", "1",
                            "--prefix", f"/bench_host_{k}"], env, temp_path("pool.log"))
        time.sleep(3.0)
        log = temp_path("run.log")
        run = hosts.popen(2, [*cmd, "--workers", "0", "--discover", "--out",
                              str(temp_path("run"))], env, log)
        if run.wait(timeout=900) != 0:
            raise SystemExit(log.read_text()[-2000:])
        s = summary_of(log.read_text())
    return s["trials"] / s["wall_time"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    option(parser, "--preset", str(DEFAULT_PRESET), "the run's preset or config file")
    option(parser, "--repeats", 3, "runs each way, median printed")


def run(args: argparse.Namespace) -> None:
    why = netns().unavailable()
    if why:
        raise SystemExit(f"hosts: {why}")
    cmd = [str(ROS2), "run", "tol_evolution", "experiment", "--preset", args.preset,
           "--mode", "evolution_learning", "--seed", "1"]
    domain = int(os.environ.get("ROS_DOMAIN_ID", "0"))
    rows: dict[str, list[float]] = {ONE_HOST: [], TWO_HOSTS: []}
    for _ in range(args.repeats):
        rows[ONE_HOST].append(one_host_rate(cmd))
        rows[TWO_HOSTS].append(two_hosts_rate(cmd, domain))
    print(f"hosts: {Path(args.preset).name} (evolution_learning, seed 1), {args.repeats} repeats; "
          f"trials/s of the run (its own wall time, discovery and start-up apart)")
    for label, rates in rows.items():
        print(f"  {label:20}: {statistics.median(rates):5.2f} trials/s (median; "
              f"{', '.join(f'{r:.2f}' for r in rates)})")
    one, two = (statistics.median(r) for r in rows.values())
    print(f"  across hosts / one host: {two / one:.2f}")
