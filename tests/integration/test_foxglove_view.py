"""``--view`` end to end: `experiment --view`, `campaign --view` and `demo --view` start
foxglove_bridge beside them, print the one line to paste into Foxglove, and stop it when they
end.

A Foxglove WebSocket client (test_foxglove_bridge's, decoding with rosbags from the schema the
bridge advertised) connects to the address the command printed. The experiment waits for a
worker (``--discover --min-workers 1``) until the client has subscribed to ``generations``, so
its first generation is sent while the client listens; the ones decoded, up to the run's last,
must be the bag's. A campaign's runs publish under their own names
(``/evolution_only_seed1/generations``).
"""

from __future__ import annotations

import queue
import re
import socket
import subprocess
import threading
from pathlib import Path

import pytest
from rosproc import ROS2, nodes, ros_env
from test_foxglove_bridge import FoxgloveClient

from tol_evolution.bag.reader import read_run
from tol_evolution.ros.evolution_node import worker_params
from tol_evolution.run.config import load_config

pytestmark = [pytest.mark.ros, pytest.mark.slow]
SMALLEST = str(Path(__file__).resolve().parents[1] / "data" / "smallest.yaml")
VIEW_LINE = re.compile(r"view: open ws://127\.0\.0\.1:(\d+) in Foxglove \(Open connection > "
                       r"Foxglove WebSocket\); layout docs/foxglove/tol\.layout\.json")


class Lines:
    """A process's stdout, line by line, read on a thread (the test waits with a timeout)."""

    def __init__(self, proc: subprocess.Popen) -> None:
        self.proc, self.seen, self._q = proc, [], queue.Queue()
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        for line in self.proc.stdout:
            self._q.put(line.rstrip("\n"))
        self._q.put(None)

    def until(self, pattern: re.Pattern, timeout: float) -> re.Match:
        while True:
            line = self._q.get(timeout=timeout)
            if line is None:
                raise AssertionError(f"the command ended without the line: {self.seen[-20:]}")
            self.seen.append(line)
            if found := pattern.fullmatch(line):
                return found

    def rest(self, timeout: float) -> list[str]:
        while (line := self._q.get(timeout=timeout)) is not None:
            self.seen.append(line)
        return self.seen


def start(*args: str, domain: int) -> subprocess.Popen:
    return subprocess.Popen([str(ROS2), "run", "tol_evolution", *args], env=ros_env(domain),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)


def refused(port: int) -> bool:
    """Whether nothing serves on 127.0.0.1:``port`` any more."""
    try:
        socket.create_connection(("127.0.0.1", port), timeout=5).close()
    except ConnectionRefusedError:
        return True
    return False


def test_experiment_view_serves_its_generations_to_a_foxglove_client(ros_domain, tmp_path):
    out = tmp_path / "run"
    proc = start("experiment", "--preset", SMALLEST, "--mode", "evolution_only", "--out",
                 str(out), "--workers", "0", "--discover", "--min-workers", "1",
                 "--discover-wait", "60", "--view", "--view-port", "0", domain=ros_domain)
    fg = None
    try:
        lines = Lines(proc)
        port = int(lines.until(VIEW_LINE, 60).group(1))
        fg = FoxgloveClient(port)
        fg.pump(lambda: "/generations" in fg.topics(), 30.0, "generations advertised")
        channel = fg.topics()["/generations"]
        assert channel["schemaName"] == "tol_msgs/msg/GenerationSummary"
        assert channel["encoding"] == "cdr" and channel["schemaEncoding"] == "ros2msg"
        fg.subscribe("/generations")
        worker = ("tol_sim", "sim_node", "--ros-args", "-r", "__ns:=/view_worker", "-p",
                  "live:=false", *[a for p in worker_params(load_config(SMALLEST))
                                   for a in ("-p", p)])
        with nodes(ros_domain, worker):
            fg.pump(lambda: fg.count("/generations") >= 1, 120.0, "a generation over the "
                    "WebSocket")
            assert proc.wait(timeout=120) == 0, proc.stderr.read()[-3000:]
        assert lines.rest(30)[-1] == f"summary: {out / 'summary.json'}"
        # The run's last generation too, published just before the run ended: the experiment
        # waits for the bridge to have it, and the bridge serves a moment longer (view.LINGER).
        fg.drain(30.0)
        seen = fg.received("/generations")
    finally:
        if fg is not None:
            fg.close()
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    recorded = read_run(out).generations
    assert [(g.generation, list(g.population), g.max_fitness) for g in seen] == [
        (g.generation, list(g.population), g.max_fitness) for g in recorded]
    assert refused(port), "the bridge still serves after the experiment ended"


def test_campaign_view_publishes_every_runs_progress_under_its_name(ros_domain, tmp_path):
    out = tmp_path / "campaign"
    proc = start("campaign", "--preset", SMALLEST, "--methods", "evolution_only",
                 "--repetitions", "2", "--no-analysis", "--out", str(out), "--workers", "0",
                 "--discover", "--min-workers", "1", "--discover-wait", "60", "--view",
                 "--view-port", "0", domain=ros_domain)
    topics = ["/evolution_only_seed1/generations", "/evolution_only_seed2/generations"]
    fg = None
    try:
        lines = Lines(proc)
        port = int(lines.until(VIEW_LINE, 60).group(1))
        fg = FoxgloveClient(port)
        fg.pump(lambda: set(topics) <= set(fg.topics()), 30.0, "the runs' generations")
        assert "/generations" not in fg.topics()
        assert {f"/evolution_only_seed1/best_path_{k}" for k in range(3)} <= set(fg.topics())
        fg.subscribe(*topics)
        worker = ("tol_sim", "sim_node", "--ros-args", "-r", "__ns:=/view_worker", "-p",
                  "live:=false", *[a for p in worker_params(load_config(SMALLEST))
                                   for a in ("-p", p)])
        with nodes(ros_domain, worker):
            fg.pump(lambda: all(fg.count(t) >= 1 for t in topics), 120.0,
                    "a generation of each run over the WebSocket")
            first = {t: fg.received(t)[0] for t in topics}
            assert proc.wait(timeout=120) == 0, proc.stderr.read()[-3000:]
    finally:
        if fg is not None:
            fg.close()
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    for seed, topic in enumerate(topics, 1):
        recorded = read_run(out / f"evolution_only-seed{seed}").generations[0]
        got = first[topic]
        assert (got.generation, list(got.population), got.max_fitness) == (
            recorded.generation, list(recorded.population), recorded.max_fitness)
    assert refused(port), "the bridge still serves after the campaign ended"


def test_demo_view_prints_one_line_and_the_bridge_is_gone_after(ros_domain):
    proc = start("demo", "--view", "--view-port", "0", "--real-time", "--duration", "6",
                 "--figure", "", domain=ros_domain)
    fg = None
    try:
        lines = Lines(proc)
        port = int(lines.until(VIEW_LINE, 60).group(1))
        fg = FoxgloveClient(port)
        fg.pump(lambda: "/odom" in fg.topics(), 60.0, "the demo's odom advertised")
        assert proc.wait(timeout=120) == 0, proc.stderr.read()[-3000:]
        seen = lines.rest(30)
    finally:
        if fg is not None:
            fg.close()
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert sum(line.startswith("view: ") for line in seen) == 1, seen
    assert any("path identical to the live run over ROS" in line for line in seen), seen
    assert refused(port), "the bridge still serves after the demo ended"


def test_view_with_in_process_is_refused_in_one_line(ros_domain, tmp_path):
    done = subprocess.run([str(ROS2), "run", "tol_evolution", "experiment", "--preset",
                           SMALLEST, "--mode", "evolution_only", "--out", str(tmp_path / "r"),
                           "--in-process", "--view"], env=ros_env(ros_domain),
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 2
    said = [ln for ln in done.stderr.splitlines() if ln.startswith("experiment: ")]
    assert said == ["experiment: --view needs ROS (the bridge serves the ROS graph): it cannot "
                    "go with --in-process"], done.stderr
    assert not (tmp_path / "r").exists()
