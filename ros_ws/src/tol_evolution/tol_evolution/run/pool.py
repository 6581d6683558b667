"""Which workers a run uses (PoolSpec): pure settings, checked by the commands before rclpy
starts; tol_evolution.ros.evolution_node builds the pool from them."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from tol_sim.worker_pool import local_worker_problem


@dataclass(frozen=True)
class PoolSpec:
    """Which workers a run uses: ``workers`` sim_nodes started here, plus with ``discover``
    the ones serving on the ROS graph (other hosts). ``min_workers``: do not start before that
    many are found (started ones included), waiting up to ``discover_wait`` s, so a run on a
    cluster does not begin with the first host whose discovery data came in. Workers found
    later still join mid-run; results never depend on how many there are."""

    workers: int = 2
    discover: bool = False
    min_workers: int = 0
    discover_wait: float = 60.0

    def problem(self, name: Callable[[str], str] = lambda key: "--" + key.replace("_", "-")
                ) -> str | None:
        """What is wrong with the spec, each setting called by ``name(field)`` (default: the
        command-line option); None if nothing."""
        if self.workers < 0:
            return f"{name('workers')} must be >= 0"
        if problem := local_worker_problem(self.workers, name("workers")):
            return problem
        if self.min_workers < 0:
            return f"{name('min_workers')} must be >= 0"
        if not self.discover_wait > 0:  # also refuses NaN
            return f"{name('discover_wait')} must be > 0 seconds"
        if self.min_workers > self.workers and not self.discover:
            return (f"{name('min_workers')} {self.min_workers} is more than the "
                    f"{self.workers} workers started here: add {name('discover')} to find "
                    f"the others")
        return None
