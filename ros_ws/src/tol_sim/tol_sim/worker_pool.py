"""A pool of trial workers on this host, for experiments and campaigns run elsewhere.

    ros2 run tol_sim worker_pool                       # one sim_node worker per core
    ros2 run tol_sim worker_pool --workers 8 --ros-args -p physics_rate:=240.0

Starts N ``sim_node`` processes (``live:=false``) in namespaces
``/tol_pool_<host>_<pid>_<k>`` -- unique across hosts and pools -- passes them every
``--ros-args`` argument (their physics and controller settings), starts one again when it dies,
and stops them all on Ctrl-C or SIGTERM. An experiment or campaign with ``--discover`` finds
them over DDS (the same ROS_DOMAIN_ID; SUBNET discovery or a discovery server: docs/scale.md),
checks that their settings are the run's, and sends them work; it notices a pool that goes
away (its workers stop reporting) and one that comes back. Nothing here uses rclpy: the pool is
a process supervisor, the workers are the ROS nodes.
"""

from __future__ import annotations

import argparse
import os
import re
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from tol_controller.processes import stop_groups

RESTART_DELAY = 1.0     # s before a dead worker is started again (no busy loop on a crash)
# sim_node workers one machine may start per core: each is one busy process (~100 MB), so more
# only compete for the same cores and memory -- and a typo such as --workers 100000 must not
# fork a machine to death.
WORKERS_PER_CORE = 4


def local_worker_problem(count: int, option: str = "--workers") -> str:
    """'' if ``count`` sim_node workers may be started on this machine, else why not."""
    cores = os.cpu_count() or 1
    most = WORKERS_PER_CORE * cores
    if count > most:
        return (f"{option} {count}: more than the {most} sim_node workers this machine may run "
                f"({WORKERS_PER_CORE} per core, {cores} cores; more would only compete for "
                f"them); for more workers run worker_pool on other machines and --discover them")
    return ""


def die_with_parent() -> None:
    """In a worker (Linux): get SIGKILL when the process that started it dies, even by
    kill -9, so no orphaned simulator keeps running."""
    try:
        import ctypes

        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except OSError:
        pass


def pool_prefix(host: str | None = None, pid: int | None = None) -> str:
    """``/tol_pool_<host>_<pid>``, the host name made a valid ROS name token."""
    name = re.sub(r"[^A-Za-z0-9_]", "_", (host or socket.gethostname()).split(".")[0]) or "host"
    if name[0].isdigit():
        name = "h" + name
    return f"/tol_pool_{name}_{os.getpid() if pid is None else pid}"


def sim_node_executable() -> str:
    from ament_index_python.packages import get_package_prefix

    return os.path.join(get_package_prefix("tol_sim"), "lib", "tol_sim", "sim_node")


def start_worker(name: str, ros_args: list[str], log_dir: str | os.PathLike | None = None,
                 exe: str | None = None) -> subprocess.Popen:
    """One trial worker: ``sim_node`` with ``live:=false`` in namespace ``name`` and the given
    ``--ros-args``, its output to LOG_DIR/<name>.log (else nowhere), in a session of its own
    and killed when its starter dies. The pool here and the experiment's RosWorkers both
    start their workers with it."""
    args = [exe or sim_node_executable(), "--ros-args", "-r", f"__ns:={name}", "-p",
            "live:=false", *ros_args]
    log = subprocess.DEVNULL
    if log_dir is not None:
        os.makedirs(log_dir, exist_ok=True)
        log = open(os.path.join(log_dir, f"{name.strip('/')}.log"), "ab")  # noqa: SIM115
    try:
        return subprocess.Popen(args, stdout=log, stderr=subprocess.STDOUT,
                                start_new_session=True, preexec_fn=die_with_parent)
    finally:
        if log is not subprocess.DEVNULL:
            log.close()


class PoolError(RuntimeError):
    """The pool cannot run: its workers refuse their settings (the message says why)."""


class Pool:
    """N sim_node processes kept alive until ``stop``. Without ``log_dir`` their output goes
    to a temporary folder, removed at ``stop``, so a refusal can be told."""

    def __init__(self, count: int, prefix: str, ros_args: list[str],
                 log_dir: Path | None = None, exe: str | None = None) -> None:
        self.names = [f"{prefix}_{k}" for k in range(count)]
        self.ros_args = ros_args
        self._tmp = None if log_dir is not None else tempfile.TemporaryDirectory(
            prefix="tol_worker_pool_")
        self.log_dir = log_dir if log_dir is not None else Path(self._tmp.name)
        self.exe = exe or sim_node_executable()
        self.procs: dict[str, subprocess.Popen] = {}
        self.restarts = 0

    def _refusal(self, name: str) -> str:
        """The one line in which worker ``name`` said why it would not start."""
        try:
            text = (self.log_dir / f"{name.strip('/')}.log").read_text(errors="replace")
        except OSError:
            text = ""
        lines = [ln for ln in text.splitlines() if ln.startswith("sim_node: ")]
        return lines[-1] if lines else "(its log says nothing)"

    def _start(self, name: str) -> None:
        self.procs[name] = start_worker(name, self.ros_args, self.log_dir, self.exe)

    def start(self) -> None:
        for name in self.names:
            self._start(name)

    def check(self) -> list[str]:
        """Start the workers that died again; returns a line per restart. PoolError when one
        exited with code 2: sim_node refused its settings, which every restart would repeat."""
        lines = []
        for name, proc in list(self.procs.items()):
            if proc.poll() == 2:
                raise PoolError(f"worker {name} refused its settings "
                                f"({' '.join(self.ros_args) or 'none'}): {self._refusal(name)}")
            if proc.poll() is not None:
                self.restarts += 1
                lines.append(f"worker {name} exited with code {proc.returncode}: starting it "
                             f"again")
                self._start(name)
        return lines

    def stop(self) -> None:
        stop_groups(self.procs.values(), 10.0)
        if self._tmp is not None:
            self._tmp.cleanup()


def main(argv: list[str] | None = None) -> None:
    argv = sys.argv[1:] if argv is None else list(argv)
    own, ros_args = argv, []
    if "--ros-args" in argv:
        k = argv.index("--ros-args")
        own, ros_args = argv[:k], argv[k + 1:]
    ap = argparse.ArgumentParser(prog="worker_pool", description=__doc__.split("\n")[0])
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1,
                    help="sim_node workers to run (default: one per core)")
    ap.add_argument("--prefix", default=None,
                    help="namespace prefix (default /tol_pool_<host>_<pid>)")
    ap.add_argument("--log-dir", type=Path, default=None, help="one log file per worker")
    args = ap.parse_args(own)
    if args.workers < 1:
        ap.error("--workers must be >= 1")
    if problem := local_worker_problem(args.workers):
        ap.error(problem)
    if args.prefix is not None and not re.fullmatch(r"(/[A-Za-z_][A-Za-z0-9_]*)+", args.prefix):
        ap.error(f"--prefix must be a ROS namespace such as /lab_pool, got {args.prefix!r}")
    pool = Pool(args.workers, args.prefix or pool_prefix(), ros_args, args.log_dir)
    stopping = False

    def stop(signum, _frame) -> None:
        nonlocal stopping
        stopping = True

    signal.signal(signal.SIGINT, stop)
    signal.signal(signal.SIGTERM, stop)
    pool.start()
    print(f"worker_pool: {args.workers} sim_node workers: {', '.join(pool.names)}"
          f"{' with ' + ' '.join(ros_args) if ros_args else ''}", flush=True)
    try:
        while not stopping:
            time.sleep(RESTART_DELAY)
            for line in pool.check():
                print(f"worker_pool: {line}", flush=True)
    except PoolError as exc:
        print(f"worker_pool: {exc}", file=sys.stderr, flush=True)
        raise SystemExit(2) from None
    finally:
        pool.stop()
    print(f"worker_pool: stopped ({pool.restarts} restarts)", flush=True)


if __name__ == "__main__":
    main()
