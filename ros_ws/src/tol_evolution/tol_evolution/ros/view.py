"""``--view``: tol_sim's foxglove_bridge started beside a command (`experiment`, `demo`).

The bridge is a child process started as the commands start their ``sim_node`` workers
(tol_sim.worker_pool: a session of its own, killed when its starter dies, even by kill -9), in
the same ROS domain. Once it serves, the command prints one line to paste into Foxglove
(view_line); at the end of the block, Ctrl-C included, the bridge is stopped (SIGINT, then
SIGKILL after 10 s). After a block that ended normally it serves ``linger`` seconds longer
first: the bridge relays what was published last (a run's final generation) on its own time,
and a bridge stopped at once could drop it, most of all on a loaded machine (the commands also
wait until the bridge has acknowledged their last messages: evolution_node.flush). A bridge
that cannot start (its port taken, say) is ViewError, with the bridge's own one-line reason.
Nothing here uses rclpy.
"""

from __future__ import annotations

import os
import re
import subprocess
import tempfile
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager

from tol_controller.processes import stop_group
from tol_sim.worker_pool import die_with_parent

LAYOUT = "docs/foxglove/tol.layout.json"
DEFAULT_PORT = 8765
LINGER = 1.0    # s the bridge serves after the block ends normally (see the module's docstring)
_SERVING = re.compile(r"serving the ROS graph on (ws://\S+)")


class ViewError(RuntimeError):
    """The bridge did not start serving (the message says why)."""


def view_line(url: str) -> str:
    """The one line a command prints for the person who wants to watch."""
    return (f"view: open {url} in Foxglove (Open connection > Foxglove WebSocket); "
            f"layout {LAYOUT}")


def serving_url(log: str) -> str | None:
    """The address a bridge's log says it serves on (None before it says so)."""
    found = _SERVING.search(log)
    return found.group(1) if found else None


def refusal(log: str) -> str:
    """The bridge's own line on why it stopped (``foxglove_bridge: ...``), else its last."""
    lines = [ln.strip() for ln in log.splitlines() if ln.strip()]
    said = [ln for ln in lines if ln.startswith("foxglove_bridge: ")]
    return (said or lines or ["(it said nothing)"])[-1]


def bridge_executable() -> str:
    from ament_index_python.packages import get_package_prefix

    return os.path.join(get_package_prefix("tol_sim"), "lib", "tol_sim", "foxglove_bridge")


def stop_bridge(proc: subprocess.Popen, grace: float = 10.0) -> None:
    """SIGINT to the bridge's session, SIGKILL if it has not gone in ``grace`` s."""
    stop_group(proc, grace)


def _wait_serving(proc: subprocess.Popen, log_fd: int, timeout: float) -> str:
    deadline = time.monotonic() + timeout
    while True:
        text = os.pread(log_fd, 1 << 20, 0).decode(errors="replace")
        if url := serving_url(text):
            return url
        if proc.poll() is not None:
            raise ViewError(f"the Foxglove bridge did not start: {refusal(text)}")
        if time.monotonic() > deadline:
            raise ViewError(f"the Foxglove bridge did not serve within {timeout:g} s: "
                            f"{refusal(text)}")
        time.sleep(0.1)


@contextmanager
def foxglove_view(port: int = DEFAULT_PORT, say: Callable[[str], None] | None = None,
                  timeout: float = 30.0, exe: str | None = None,
                  linger: float = LINGER) -> Iterator[str]:
    """foxglove_bridge on 127.0.0.1:``port`` (0: a free one) for the length of the block
    (and ``linger`` s after it, if it ended normally); yields its address once it serves,
    after ``say``-ing view_line (default: print)."""
    args = [exe or bridge_executable(), "--ros-args", "-p", f"port:={int(port)}"]
    with tempfile.TemporaryFile() as log:
        proc = subprocess.Popen(args, stdout=log, stderr=subprocess.STDOUT,
                                stdin=subprocess.DEVNULL, start_new_session=True,
                                preexec_fn=die_with_parent)
        try:
            url = _wait_serving(proc, log.fileno(), timeout)
            (say or (lambda line: print(line, flush=True)))(view_line(url))
            yield url
            time.sleep(linger)      # not after an exception or Ctrl-C
        finally:
            stop_bridge(proc)
