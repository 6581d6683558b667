"""Separate network hosts on one machine, for the tests of workers on other hosts.

    with Hosts(3) as hosts:                  # three hosts on one switch, 10.<x>.<y>.1 .. .3
        hosts.popen(0, ["ros2", "run", ...], env)
        hosts.link(1, up=False)              # unplug host 1's cable (at the switch)

Each host is a Linux network namespace with one veth cable to a bridge in a "switch"
namespace; each has its own IP on a /24 of 10.0.0.0/8 chosen per test run, a default route on
its cable (so multicast has a way out) and loopback up. With ``multicast=False`` the hosts'
interfaces carry no multicast (``ip link set ... multicast off``): SUBNET discovery then finds
nobody, as on a cloud network. Everything is created by the test and removed at the end, even
on failure: deleting a namespace deletes its cables. Traffic stays on these interfaces.

Processes in different network namespaces still share /dev/shm, so Fast DDS's shared-memory
transport would let them talk with the cable unplugged: ``ros_env`` restricts Fast DDS to UDP.
"""

from __future__ import annotations

import os
import random
import shutil
import signal
import subprocess
from pathlib import Path

from rosproc import ros_env


def _ip(*args: str, ns: str | None = None) -> None:
    cmd = ["ip", *args] if ns is None else ["ip", "netns", "exec", ns, "ip", *args]
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=10)
    if out.returncode != 0:
        raise OSError(f"{' '.join(cmd)}: {out.stderr.strip()}")


def _bridge(*args: str, ns: str) -> None:
    cmd = ["ip", "netns", "exec", ns, "bridge", *args]
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=10)
    if out.returncode != 0:
        raise OSError(f"{' '.join(cmd)}: {out.stderr.strip()}")


def unavailable() -> str:
    """Why network namespaces cannot be used here ('' when they can)."""
    if shutil.which("ip") is None:
        return "the ip tool (iproute2) is not installed"
    name = f"tolprobe{os.getpid()}"
    try:
        _ip("netns", "add", name)
    except OSError as exc:
        return f"network namespaces are not permitted here ({exc})"
    subprocess.run(["ip", "netns", "del", name], capture_output=True, timeout=10)
    return ""


class Hosts:
    def __init__(self, count: int, multicast: bool = True) -> None:
        self.count, self.multicast = count, multicast
        tag = f"{os.getpid() % 1000}{random.SystemRandom().randrange(100):02d}"
        self.tag = tag
        self.switch = f"tolsw{tag}"
        self.names = [f"tolh{k}x{tag}" for k in range(count)]
        net = random.SystemRandom().randrange(1, 250)
        sub = random.SystemRandom().randrange(1, 250)
        self.addresses = [f"10.{net}.{sub}.{k + 1}" for k in range(count)]
        self.procs: list[subprocess.Popen] = []

    def __enter__(self) -> Hosts:
        try:
            _ip("netns", "add", self.switch)
            _ip("link", "add", "br0", "type", "bridge", ns=self.switch)
            _ip("link", "set", "br0", "up", ns=self.switch)
            for k, (ns, addr) in enumerate(zip(self.names, self.addresses, strict=True)):
                _ip("netns", "add", ns)
                host_end, switch_end = f"th{k}x{self.tag}", f"ts{k}x{self.tag}"
                _ip("link", "add", host_end, "type", "veth", "peer", "name", switch_end)
                _ip("link", "set", host_end, "netns", ns)
                _ip("link", "set", switch_end, "netns", self.switch)
                _ip("link", "set", switch_end, "master", "br0", ns=self.switch)
                if not self.multicast:     # the switch forwards no multicast to this port
                    _bridge("link", "set", "dev", switch_end, "mcast_flood", "off",
                            ns=self.switch)
                _ip("link", "set", switch_end, "up", ns=self.switch)
                _ip("link", "set", "lo", "up", ns=ns)
                _ip("addr", "add", f"{addr}/24", "dev", host_end, ns=ns)
                _ip("link", "set", host_end, "up", ns=ns)
                _ip("route", "add", "default", "dev", host_end, ns=ns)
        except BaseException:
            self.close()
            raise
        return self

    def env(self, domain: int, **extra: str) -> dict[str, str]:
        """The ROS environment of a process on these hosts: its own domain, discovery over
        the subnet, Fast DDS over UDP only (no shared memory between the hosts)."""
        env = ros_env(domain)
        env.pop("ROS_LOCALHOST_ONLY", None)
        env.update(ROS_AUTOMATIC_DISCOVERY_RANGE="SUBNET", FASTDDS_BUILTIN_TRANSPORTS="UDPv4")
        env.update(extra)
        return env

    def popen(self, host: int, cmd: list[str], env: dict[str, str], log: Path,
              **kwargs) -> subprocess.Popen:
        """Start ``cmd`` on a host, its output to ``log``; stopped at the end."""
        out = open(log, "w")  # noqa: SIM115 - closed with the process
        proc = subprocess.Popen(["ip", "netns", "exec", self.names[host], *cmd], env=env,
                                stdout=out, stderr=subprocess.STDOUT, start_new_session=True,
                                **kwargs)
        out.close()
        self.procs.append(proc)
        return proc

    def link(self, host: int, up: bool) -> None:
        """Plug in or pull out a host's cable (its port on the switch)."""
        _ip("link", "set", f"ts{host}x{self.tag}", "up" if up else "down", ns=self.switch)

    def stop(self, proc: subprocess.Popen) -> None:
        """Ctrl-C to a process's whole group (its leader may be gone, its children not), then
        SIGKILL after 10 s."""
        try:
            os.killpg(proc.pid, signal.SIGINT)
        except ProcessLookupError:
            return
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            pass
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        proc.wait()

    def close(self) -> None:
        for proc in self.procs:
            self.stop(proc)
        for ns in [*self.names, self.switch]:
            subprocess.run(["ip", "netns", "del", ns], capture_output=True, timeout=10)

    def __exit__(self, *exc) -> None:
        self.close()
