"""tol_evolution.ros.view: the bridge beside a command, with a stand-in bridge executable (a
script that says it serves, then writes down when it was stopped): it serves a moment longer
after a block that ended normally, so the run's last messages reach the viewer, and stops at
once after an error."""

from __future__ import annotations

import re
import sys
import time
from pathlib import Path

import pytest

from tol_evolution.ros.view import ViewError, foxglove_view

BRIDGE = """\
import signal, sys, time
def stopped(*_):
    open(sys.argv[1], "w").write(repr(time.time()))
    sys.exit(0)
signal.signal(signal.SIGINT, stopped)
print("[INFO] [foxglove_bridge]: serving the ROS graph on ws://127.0.0.1:4321 (...)", flush=True)
while True:
    time.sleep(0.05)
"""


def stand_in(tmp_path: Path) -> tuple[str, Path]:
    """An executable bridge that records the time of its SIGINT in the file returned."""
    script, stamp = tmp_path / "bridge.py", tmp_path / "stopped"
    script.write_text(BRIDGE)
    exe = tmp_path / "bridge"
    exe.write_text(f"#!/bin/sh\nexec {sys.executable} {script} {stamp} \"$@\"\n")
    exe.chmod(0o755)
    return str(exe), stamp


def test_after_a_normal_end_the_bridge_serves_linger_seconds_more(tmp_path):
    exe, stamp = stand_in(tmp_path)
    said = []
    with foxglove_view(0, say=said.append, exe=exe, linger=0.6) as url:
        assert url == "ws://127.0.0.1:4321"
        ended = time.time()
    assert said == ["view: open ws://127.0.0.1:4321 in Foxglove (Open connection > Foxglove "
                    "WebSocket); layout docs/foxglove/tol.layout.json"]
    assert float(stamp.read_text()) - ended >= 0.6


def test_after_an_error_the_bridge_stops_at_once(tmp_path):
    exe, stamp = stand_in(tmp_path)
    with pytest.raises(KeyboardInterrupt), foxglove_view(0, say=lambda _: None, exe=exe,
                                                          linger=30.0):
        ended = time.time()
        raise KeyboardInterrupt
    assert float(stamp.read_text()) - ended < 10.0      # not the 30 s linger


def test_a_bridge_that_stops_before_serving_is_a_view_error_with_its_reason(tmp_path):
    exe = tmp_path / "bridge"
    exe.write_text("#!/bin/sh\necho 'foxglove_bridge: cannot serve on 127.0.0.1:1: taken'\n"
                   "exit 2\n")
    exe.chmod(0o755)
    reason = re.escape("did not start: foxglove_bridge: cannot serve on 127.0.0.1:1: taken")
    with pytest.raises(ViewError, match=reason), foxglove_view(1, say=lambda _: None,
                                                                exe=str(exe)):
        pass
