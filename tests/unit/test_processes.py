"""Stopping a child's process group (tol_controller.processes): SIGINT first, so a node can
shut down (close its bag, relax its servos), SIGKILL after the grace period, and whatever the
child started goes with it."""

from __future__ import annotations

import os
import subprocess
import sys
import time

from tol_controller.processes import stop_group, stop_groups

# A child that starts a grandchild (which prints its pid), then waits; with "ignore" both
# ignore SIGINT. Each sets its handler itself, as rclpy does: a child started in the background
# of a non-interactive shell (CI under nohup ... &) inherits SIGINT ignored.
CHILD = """
import signal, subprocess, sys, time
# exit code 3 says the SIGINT was handled, wherever it lands (even before the sleep below)
signal.signal(signal.SIGINT, signal.SIG_IGN if sys.argv[1] == "ignore"
              else lambda *_: sys.exit(3))
grand = subprocess.Popen([sys.executable, "-c",
    "import signal, sys, time\\n"
    "signal.signal(signal.SIGINT, signal.SIG_IGN if sys.argv[1] == 'ignore' "
    "else signal.SIG_DFL)\\n"
    "time.sleep(60)", sys.argv[1]])
print(grand.pid, flush=True)
time.sleep(60)
"""


def start(mode: str) -> tuple[subprocess.Popen, int]:
    proc = subprocess.Popen([sys.executable, "-c", CHILD, mode], stdout=subprocess.PIPE,
                            text=True, start_new_session=True)
    return proc, int(proc.stdout.readline())


def gone(pid: int, within: float = 5.0) -> bool:
    end = time.monotonic() + within
    while time.monotonic() < end:
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return True
        # A grandchild whose parent is gone is reaped by init; until then it is a zombie.
        with open(f"/proc/{pid}/stat") as f:
            if f.read().split(") ")[1].startswith("Z"):
                return True
        time.sleep(0.05)
    return False


def test_sigint_stops_the_child_and_its_grandchild_within_the_grace():
    proc, grand = start("obey")
    t = time.monotonic()
    stop_group(proc, grace=10.0)
    assert proc.returncode == 3           # it ran its KeyboardInterrupt handler: SIGINT
    assert time.monotonic() - t < 5.0
    assert gone(grand)


def test_a_child_that_ignores_sigint_is_killed_after_the_grace():
    proc, grand = start("ignore")
    t = time.monotonic()
    stop_group(proc, grace=0.5)
    assert proc.returncode == -9
    assert time.monotonic() - t >= 0.5
    assert gone(grand)


def test_groups_stop_together_and_one_already_gone_is_no_error():
    a, grand_a = start("ignore")
    b, grand_b = start("ignore")
    done = subprocess.Popen([sys.executable, "-c", "pass"], start_new_session=True)
    done.wait()
    t = time.monotonic()
    stop_groups([a, done, b], grace=0.5)
    # one grace for all, not one each
    assert time.monotonic() - t < 2.0
    assert a.returncode == b.returncode == -9 and done.returncode == 0
    assert gone(grand_a) and gone(grand_b)
