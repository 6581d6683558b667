"""Workers on other hosts, for real: three network hosts built from Linux network namespaces
(tests/integration/netns.py), worker pools on two of them, the campaign or experiment on the
third. Checked: SUBNET discovery finds both hosts; a host whose cable is pulled mid-run loses no
trial, is left out, and is used again when plugged back in; where multicast is blocked, SUBNET
discovery finds nobody and a Fast DDS discovery server finds both. Every run ends identical to
the same run in one process. Skipped, with the reason, where namespaces are not permitted."""

from __future__ import annotations

import json
import time
from pathlib import Path

import pytest
from netns import Hosts, unavailable
from rosproc import ROOT, ROS2
from test_experiment import essence

from tol_evolution.cli.experiment import run_in_process
from tol_evolution.run.config import load_config

pytestmark = [pytest.mark.ros, pytest.mark.slow,
              pytest.mark.skipif(bool(unavailable()), reason=unavailable())]
DATA = Path(__file__).resolve().parents[1] / "data"


def in_process(tmp_path: Path, preset: Path, mode: str, seed: int) -> Path:
    out = tmp_path / f"one-process-{mode}-{seed}"
    run_in_process(load_config(str(preset)), mode, seed, str(out), False, log=lambda _: None)
    return out


def pool(hosts: Hosts, host: int, prefix: str, env: dict, tmp_path: Path):
    """A worker_pool of one worker on a host, returned once its sim_node serves (under load
    a worker can take longer to start than the experiment's discovery waits)."""
    logs = tmp_path / f"pool-logs-{prefix.strip('/')}-{len(hosts.procs)}"
    proc = hosts.popen(host, [str(ROS2), "run", "tol_sim", "worker_pool", "--workers", "1",
                              "--prefix", prefix, "--log-dir", str(logs)], env,
                       tmp_path / f"pool{host}-{len(hosts.procs)}.log")
    worker_log = logs / f"{prefix.strip('/')}_0.log"
    wait_for(f"{prefix}_0 to serve", lambda: worker_log.exists()
             and "trial worker ready" in worker_log.read_text(errors="replace"), 60)
    return proc


def wait_for(what: str, done, timeout: float) -> None:
    end = time.monotonic() + timeout
    while not done():
        assert time.monotonic() < end, f"timed out waiting for {what}"
        time.sleep(0.2)


def test_pools_on_two_hosts_are_found_and_a_host_that_drops_out_loses_no_trial(ros_domain,
                                                                             tmp_path):
    preset = DATA / "hosts.yaml"
    reference = in_process(tmp_path, preset, "evolution_learning", 1)
    out = tmp_path / "campaign"
    log = tmp_path / "campaign.log"
    with Hosts(3) as hosts:
        env = hosts.env(ros_domain)
        pool(hosts, 0, "/host_a", env, tmp_path)
        pool(hosts, 1, "/host_b", env, tmp_path)
        camp = hosts.popen(2, [str(ROS2), "run", "tol_evolution", "campaign", "--preset",
                               str(preset), "--methods", "evolution_learning",
                               "--repetitions", "1", "--workers", "0", "--discover",
                               "--min-workers", "2", "--out", str(out), "--no-analysis"],
                           env, log)
        bag = out / "evolution_learning-seed1" / "bag" / "bag_0.mcap"
        wait_for("the first trials", lambda: bag.exists() and bag.stat().st_size > 200, 120)
        assert "/host_a_0" in log.read_text() and "/host_b_0" in log.read_text()
        hosts.link(1, up=False)                  # host b's cable out, mid-run
        wait_for("host b to be left out",
                 lambda: "/host_b_0" in log.read_text().split("2 workers:")[1]
                 and ("went silent" in log.read_text() or "no progress" in log.read_text()),
                 40)
        hosts.link(1, up=True)
        wait_for("host b to be back", lambda: "worker /host_b_0 is back" in log.read_text(), 60)
        camp.wait(timeout=300)
        text = log.read_text()
        assert camp.returncode == 0, text[-3000:]
    assert f"summary: {out / 'summary.json'}" in text.splitlines()
    summary = json.loads((out / "summary.json").read_text())
    assert [r["name"] for r in summary["runs"]] == ["evolution_learning-seed1"]
    run_dir = out / "evolution_learning-seed1"
    assert essence(run_dir) == essence(reference)


def test_without_multicast_a_discovery_server_finds_the_hosts(ros_domain, tmp_path):
    preset = DATA / "tiny.yaml"
    reference = in_process(tmp_path, preset, "evolution_only", 3)
    experiment = [str(ROS2), "run", "tol_evolution", "experiment", "--preset", str(preset),
                  "--mode", "evolution_only", "--seed", "3", "--workers", "0", "--discover"]
    with Hosts(3, multicast=False) as hosts:
        env = hosts.env(ros_domain)
        pool(hosts, 0, "/host_a", env, tmp_path)
        # The control: with multicast blocked, SUBNET discovery finds nobody.
        blind = hosts.popen(2, [*experiment, "--out", str(tmp_path / "blind")], env,
                            tmp_path / "blind.log")
        assert blind.wait(timeout=120) == 2
        assert "no workers" in (tmp_path / "blind.log").read_text()
        for proc in hosts.procs:
            hosts.stop(proc)
        server = f"{hosts.addresses[2]}:11811"
        hosts.popen(2, [str(ROOT / "scripts" / "discovery-server"), "-i", "0", "-l",
                        hosts.addresses[2], "-p", "11811"], env, tmp_path / "server.log")
        env_ds = hosts.env(ros_domain, ROS_DISCOVERY_SERVER=server)
        pool(hosts, 0, "/host_a", env_ds, tmp_path)
        pool(hosts, 1, "/host_b", env_ds, tmp_path)
        out, log = tmp_path / "found", tmp_path / "found.log"
        # Discovery data through a server can take seconds to come in: wait for both hosts.
        run = hosts.popen(2, [*experiment, "--min-workers", "2", "--out", str(out)],
                          {**env_ds, "ROS_SUPER_CLIENT": "TRUE"}, log)
        assert run.wait(timeout=300) == 0, log.read_text()[-3000:]
        text = log.read_text()
        assert "2 workers: " in text and "/host_a_0" in text.split("2 workers: ")[1].split(
            "\n")[0] and "/host_b_0" in text.split("2 workers: ")[1].split("\n")[0], text
    assert essence(out) == essence(reference)
