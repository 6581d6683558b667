"""Stopping the ROS processes the project starts: each child runs in a session of its own
(``start_new_session=True``), so a signal to its process group reaches whatever it started in
turn. A node is asked to stop with SIGINT (rclpy's shutdown: the bag closes, the servos relax,
the worker answers what it runs) and killed only if it has not gone after a grace period.
One module instead of a copy per caller: the trial, the worker pools, the live view, the demo
and the benchmarks stop their children the same way."""

from __future__ import annotations

import os
import signal
import subprocess
import time
from collections.abc import Iterable


def signal_group(proc: subprocess.Popen, sig: int) -> None:
    """``sig`` to the process group of ``proc`` if it still runs (a group already gone is no
    error: the child may exit between the check and the signal)."""
    if proc.poll() is None:
        try:
            os.killpg(proc.pid, sig)
        except ProcessLookupError:
            pass


def stop_group(proc: subprocess.Popen, grace: float = 10.0) -> None:
    """SIGINT to the group of ``proc``, SIGKILL if it has not exited after ``grace`` s; returns
    once it has exited."""
    stop_groups([proc], grace)


def stop_groups(procs: Iterable[subprocess.Popen], grace: float = 10.0) -> None:
    """SIGINT to every group at once (they shut down in parallel), then SIGKILL to those still
    running ``grace`` s later; returns once every process has exited."""
    procs = list(procs)
    for proc in procs:
        signal_group(proc, signal.SIGINT)
    end = time.monotonic() + grace
    for proc in procs:
        try:
            proc.wait(timeout=max(0.0, end - time.monotonic()))
        except subprocess.TimeoutExpired:
            signal_group(proc, signal.SIGKILL)
            proc.wait()
