"""Helpers for integration tests: real nodes in separate processes, an rclpy client per test.

Every test passes its own ROS domain id (conftest.ros_domain) to the processes it starts and
to its client context, with localhost-only discovery, so tests never hear each other.
"""

from __future__ import annotations

import os
import signal
import subprocess
import tempfile
import time
from collections.abc import Callable
from contextlib import contextmanager
from pathlib import Path

import rclpy
import support
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node

ROOT = Path(__file__).resolve().parents[2]
ROS2 = ROOT / "scripts" / "bin" / "ros2"


def trials_request(body, brains, targets, duration: float = 2.0, rid: str = "test"):
    """A tol_msgs/srv/RunTrials request: every brain toward every (x, y) target."""
    from geometry_msgs.msg import Point
    from tol_msgs.srv import RunTrials

    from tol_controller.messages import body_to_msg, brain_to_msg

    req = RunTrials.Request()
    req.request.id = rid
    req.request.body = body_to_msg(body)
    req.request.brains = [brain_to_msg(b) for b in brains]
    req.request.targets = [Point(x=float(x), y=float(y)) for x, y in targets]
    req.request.duration = duration
    return req


def ros_env(domain: int) -> dict[str, str]:
    env = dict(os.environ)
    env["ROS_DOMAIN_ID"] = str(domain)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["PYTHONUNBUFFERED"] = "1"
    return env


class NodeProcess:
    """`ros2 run PKG EXE ARGS` in its own process group, output kept in a log file."""

    def __init__(self, domain: int, pkg: str, exe: str, *args: str) -> None:
        self.log = tempfile.NamedTemporaryFile(  # noqa: SIM115 - output() reads it to the end
            "w+", prefix=f"{exe}-", suffix=".log", delete=False, dir=support.LOG_DIR)
        self.proc = subprocess.Popen([str(ROS2), "run", pkg, exe, *args], env=ros_env(domain),
                                     stdout=self.log, stderr=subprocess.STDOUT,
                                     start_new_session=True)

    def output(self) -> str:
        self.log.flush()
        return Path(self.log.name).read_text()

    def alive(self) -> bool:
        return self.proc.poll() is None

    def stop(self) -> int:
        if self.alive():
            os.killpg(self.proc.pid, signal.SIGINT)
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                os.killpg(self.proc.pid, signal.SIGKILL)
                self.proc.wait()
        return self.proc.returncode

    def kill(self) -> None:
        if self.alive():
            os.killpg(self.proc.pid, signal.SIGKILL)
            self.proc.wait()


@contextmanager
def nodes(domain: int, *specs: tuple[str, ...]):
    """Start several nodes; stop them all afterwards (even when the test fails)."""
    procs = [NodeProcess(domain, *spec) for spec in specs]
    try:
        yield procs
    finally:
        for p in procs:
            p.stop()


class Client:
    """An rclpy node in its own context (domain), spun by hand with spin_once."""

    def __init__(self, domain: int, name: str = "test_client") -> None:
        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.node: Node = rclpy.create_node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def spin_until(self, done: Callable[[], bool], timeout: float, what: str = "") -> None:
        deadline = time.monotonic() + timeout
        while not done():
            if time.monotonic() > deadline:
                raise TimeoutError(f"timed out after {timeout:g} s waiting for {what or done}")
            self.executor.spin_once(timeout_sec=0.05)

    def spin_for(self, seconds: float) -> None:
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.05)

    def wait_for_service(self, client, timeout: float = 30.0) -> None:
        """Wait until a service can answer this client.

        service_is_ready means the request path is matched; the response path may match a
        moment later, and a response sent before that is lost (seen in about 1 of 100 CI
        runs): once ready, give discovery a second to finish."""
        if not client.service_is_ready():
            self.spin_until(client.service_is_ready, timeout, f"service {client.srv_name}")
            self.spin_for(1.0)

    def call(self, client, request, timeout: float = 60.0):
        """Call a service with a spin_once loop (spin_until_future_complete leaks in this
        rclpy wheel, see ROS2-FROM-PIP)."""
        self.wait_for_service(client)
        future = client.call_async(request)
        self.spin_until(future.done, timeout, f"a response from {client.srv_name}")
        return future.result()

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)


@contextmanager
def client(domain: int, name: str = "test_client"):
    c = Client(domain, name)
    try:
        yield c
    finally:
        c.close()
