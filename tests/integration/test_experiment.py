"""Whole experiments over ROS: `experiment` with spawned sim_node workers, recorded to MCAP.

Runs use tests/data/tiny.yaml (8 robots, 3 s trials). Results are compared across worker
counts, a kill -9 + resume, and a worker killed mid-run: all must end with the same
individuals, the same fitness and the same set of trials.
"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from rosbags.highlevel import AnyReader
from rosproc import ROS2, ros_env
from support import summary_of

from tol_evolution.bag.reader import read_run
from tol_evolution.run.evolution import LOCK_FILE

pytestmark = [pytest.mark.ros, pytest.mark.slow]
TINY = str(Path(__file__).resolve().parents[1] / "data" / "tiny.yaml")
SEED = 3
# Runs a command so that it kills itself right after recording N trials (the crash tests').
KILLED_AFTER = str(Path(__file__).with_name("killed_after.py"))


def command(name: str, killed_after: int = 0) -> list[str]:
    """How to start tol_evolution's ``name``: as `ros2 run` does, or with ``killed_after``
    through killed_after.py, SIGKILLed right after recording that many trials of a run."""
    if killed_after:
        return [sys.executable, KILLED_AFTER, str(killed_after), name]
    return [str(ROS2), "run", "tol_evolution", name]


def experiment(domain: int, out: Path, mode: str, *extra: str,
               killed_after: int = 0) -> subprocess.Popen:
    return subprocess.Popen([*command("experiment", killed_after), "--preset", TINY,
                             "--mode", mode, "--seed", str(SEED), "--out", str(out), *extra],
                            env=ros_env(domain), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)


def finish(proc: subprocess.Popen, timeout: float = 300) -> dict:
    out, err = proc.communicate(timeout=timeout)
    assert proc.returncode == 0, err[-3000:]
    return summary_of(out)


def essence(run_dir: Path) -> dict:
    """What must not depend on workers, kills or resumes: every individual and every trial,
    without the worker names and wall times."""
    run = read_run(run_dir)
    inds = {i.id: (tuple(i.parents), i.generation, i.body_genome, i.brain_genome,
                   i.inherited_fitness, i.learned_fitness, tuple(i.best_weights),
                   tuple(i.descriptor_values)) for i in run.individuals}
    trials = {}
    for t in run.trials:
        key = run.trial_key(t)
        assert key not in trials, f"trial {key} recorded twice"
        trials[key] = (t.fitness, tuple(t.weights), tuple((s.x, s.y) for s in t.result.path))
    gens = [(g.generation, tuple(g.population), g.max_fitness) for g in run.generations]
    return {"individuals": inds, "trials": trials, "generations": gens}


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """An uninterrupted learning run with two workers, and one with a single worker."""
    from support import domain_lock

    runs = {}
    base = tmp_path_factory.mktemp("ref")
    with domain_lock() as domain:
        for workers in (2, 1):
            out = base / f"w{workers}"
            summary = finish(experiment(domain, out, "evolution_learning", "--workers",
                                        str(workers)))
            runs[workers] = (out, summary)
    return runs


def test_learning_run_over_two_workers_records_every_trial_individual_and_generation(reference):
    out, summary = reference[2]
    run = read_run(out)
    assert not run.partial
    assert run.config["mode"] == "evolution_learning" and run.config["seed"] == SEED
    assert run.config["config"]["evolution"]["population"] == 4
    assert "pybullet" in run.config["versions"]
    assert summary["robots_built"] == 8 == len(run.individuals)
    assert [g.generation for g in run.generations] == [0, 1, 2]
    assert len(run.trials) == sum(i.trials for i in run.individuals) == summary["trials"]
    workers = {t.result.worker for t in run.trials}
    assert len(workers) == 2 and all(w.startswith("/tol_worker_") and w.endswith("/sim_node")
                                     for w in workers), workers
    for ind in run.individuals:
        assert ind.learned_fitness >= ind.inherited_fitness
        assert ind.learning_delta == pytest.approx(ind.learned_fitness - ind.inherited_fitness)
        assert list(ind.descriptor_names)[:7] == ["size", "bricks", "hinges", "proportion",
                                                  "limbs", "symmetry", "branching"]
        mine = [t for t in run.trials if t.robot_id == ind.id]
        inherited = [t for t in mine if t.phase == "inherited"]
        assert len(inherited) == 3 and {t.iteration for t in inherited} == {0}
        assert len(mine) == ind.trials
    gen2 = run.generations[-1]
    assert gen2.robots_built == 8 and gen2.evaluations == sum(i.assessments
                                                              for i in run.individuals)


def test_bag_reads_with_the_independent_rosbags_reader(reference):
    out, _ = reference[2]
    with AnyReader([out / "bag"]) as reader:
        topics = {c.topic: c.msgtype for c in reader.connections}
        count = 0
        for conn, _, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            count += 1
            if conn.topic == "/trials":
                assert len(msg.result.path) == 16  # 3 s every 0.2 s, first at t = 0
        assert count == reader.message_count
    # /events appears only once something happened (a worker failed, a resume): this run had
    # no such event, so exactly the four result topics are there.
    assert topics == {"/config": "std_msgs/msg/String", "/trials": "tol_msgs/msg/TrialRecord",
                      "/individuals": "tol_msgs/msg/Individual",
                      "/generations": "tol_msgs/msg/GenerationSummary"}


def test_same_seed_gives_the_same_run_with_one_or_two_workers(reference):
    assert essence(reference[1][0]) == essence(reference[2][0])


def test_evolution_only_run_assesses_each_inherited_brain_once(ros_domain, tmp_path):
    out = tmp_path / "eo"
    summary = finish(experiment(ros_domain, out, "evolution_only", "--workers", "2"))
    run = read_run(out)
    assert summary["evaluations"] == 8 and len(run.trials) == 8 * 3
    assert all(t.phase == "inherited" for t in run.trials)
    assert all(i.learned_fitness == i.inherited_fitness and i.learning_delta == 0
               for i in run.individuals)
    # evolution_node, configured by ROS parameters, runs the same experiment.
    node_out = tmp_path / "eo-node"
    node = subprocess.run([str(ROS2), "run", "tol_evolution", "evolution_node", "--ros-args",
                           "-p", f"preset:={TINY}", "-p", "mode:=evolution_only",
                           "-p", f"seed:={SEED}", "-p", "workers:=1", "-p", f"out:={node_out}"],
                          env=ros_env(ros_domain), capture_output=True, text=True, timeout=300)
    assert node.returncode == 0, node.stderr[-2000:]
    assert essence(node_out) == essence(out)
    # It writes its summary where `experiment` does and logs where it is.
    assert f"summary: {node_out / 'summary.json'}" in node.stdout + node.stderr
    node_summary = json.loads((node_out / "summary.json").read_text())
    assert node_summary["evaluations"] == summary["evaluations"]


@pytest.mark.parametrize(("params", "error"), [
    (["seed:=1.5"], "Trying to set parameter 'seed' to '1.5' of type 'DOUBLE', expecting type "
                    "'INTEGER'"),
    (["discover_wait:=soon"], "parameter discover_wait must be a number, got 'soon'"),
    (["workers:=1", "min_workers:=3"], "parameter min_workers 3 is more than the 1 workers "
                                       "started here: add parameter discover"),
    (["sed:=7"], "unknown parameter 'sed' (did you mean 'seed'?)"),
])
def test_evolution_node_refuses_a_bad_parameter_in_one_line(ros_domain, tmp_path, params, error):
    out = tmp_path / "run"
    node = subprocess.run([str(ROS2), "run", "tol_evolution", "evolution_node", "--ros-args",
                           "-p", f"preset:={TINY}", "-p", f"out:={out}",
                           *[a for p in params for a in ("-p", p)]],
                          env=ros_env(ros_domain), capture_output=True, text=True, timeout=120)
    assert node.returncode == 2, node.stderr[-2000:]
    assert error in node.stderr and "Traceback" not in node.stderr, node.stderr[-2000:]
    assert not out.exists()


def _children(pid: int) -> list[int]:
    kids = []
    for p in Path("/proc").iterdir():
        if p.name.isdigit():
            try:
                if int((p / "stat").read_text().rsplit(")", 1)[1].split()[1]) == pid:
                    kids.append(int(p.name))
            except (OSError, IndexError, ValueError):
                pass
    return kids


def _wait_for_trials(out: Path, proc: subprocess.Popen, n_bytes: int, timeout: float) -> None:
    bag = out / "bag" / "bag_0.mcap"
    end = time.monotonic() + timeout
    while not (bag.exists() and bag.stat().st_size > n_bytes):
        assert proc.poll() is None, proc.stderr.read()[-2000:]
        assert time.monotonic() < end, "no trials recorded in time"
        time.sleep(0.05)


def test_kill_9_and_resume_ends_exactly_like_the_uninterrupted_run(ros_domain, tmp_path,
                                                                   reference):
    out = tmp_path / "killed"
    # The run is killed (SIGKILL) right after recording its 100th trial, by the test's bag
    # writer (killed_after.py): the same point in every test run; what reached the disk is the
    # chunks written before it.
    proc = experiment(ros_domain, out, "evolution_learning", "--workers", "2",
                      killed_after=100)
    proc.communicate(timeout=300)
    assert proc.returncode in (-signal.SIGKILL, 128 + signal.SIGKILL)
    partial = read_run(out)
    assert partial.partial and 0 < len(partial.trials) < 100
    summary = finish(experiment(ros_domain, out, "evolution_learning", "--workers", "2",
                                "--resume"))
    assert summary["trials_replayed"] > 0
    assert essence(out) == essence(reference[2][0])
    run = read_run(out)
    assert any(e.kind == "resumed" for e in run.events)
    # Resuming a finished run replays everything and records nothing new.
    again = finish(experiment(ros_domain, out, "evolution_learning", "--workers", "1",
                              "--resume"))
    assert again["trials_replayed"] == summary["trials"]
    assert essence(out) == essence(reference[2][0])


def test_a_dead_worker_loses_no_trial(ros_domain, tmp_path, reference):
    out = tmp_path / "dead"
    proc = experiment(ros_domain, out, "evolution_learning", "--workers", "2")
    _wait_for_trials(out, proc, 200, 120)  # the first chunk of trials landed
    workers = _children(proc.pid)
    assert len(workers) == 2, workers
    os.kill(workers[1], signal.SIGKILL)
    finish(proc)
    run = read_run(out)
    assert any(e.kind == "worker_failed" for e in run.events)
    assert essence(out) == essence(reference[2][0])


def test_a_hung_worker_is_found_by_its_stalled_progress_and_loses_no_trial(ros_domain, tmp_path,
                                                                           reference):
    """SIGSTOP: the worker is alive (its process runs) but does nothing. Its worker_status
    stops, so it is declared hung after stall_timeout (10 s), killed and replaced, whatever
    the trials' duration; the run ends identical."""
    out = tmp_path / "hung"
    proc = experiment(ros_domain, out, "evolution_learning", "--workers", "2")
    _wait_for_trials(out, proc, 200, 120)
    workers = _children(proc.pid)
    assert len(workers) == 2, workers
    stopped = time.monotonic()
    os.kill(workers[1], signal.SIGSTOP)
    try:
        finish(proc)
    finally:
        try:
            os.kill(workers[1], signal.SIGKILL)
        except ProcessLookupError:
            pass
    wall = time.monotonic() - stopped
    hung = [e for e in read_run(out).events
            if e.kind == "worker_failed" and "made no progress for" in e.detail]
    assert hung, [e.detail for e in read_run(out).events]
    quiet = float(re.search(r"no progress for ([0-9.]+) s", hung[0].detail).group(1))
    print(f"hang detected {quiet:.1f} s after the worker's last progress (run ended "
          f"{wall:.1f} s after SIGSTOP)")
    assert 10.0 <= quiet < 14.0
    assert essence(out) == essence(reference[2][0])


def test_a_resume_while_the_run_still_goes_is_refused_and_the_run_ends_intact(ros_domain,
                                                                             tmp_path):
    """The run (tests/data/hosts.yaml: long enough to still go when the second process is
    up) keeps its directory; the second process is refused at once, naming the holder."""
    out = tmp_path / "busy"
    hosts_preset = str(Path(TINY).with_name("hosts.yaml"))
    args = ["--preset", hosts_preset, "--mode", "evolution_learning", "--seed", str(SEED),
            "--out", str(out)]
    proc = subprocess.Popen([str(ROS2), "run", "tol_evolution", "experiment", *args,
                             "--workers", "2"], env=ros_env(ros_domain),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    # Once the run holds its directory it has all its ~30 s of trials ahead (waiting for its
    # first recorded chunk instead left too little of it under load).
    lock, end = out / LOCK_FILE, time.monotonic() + 120
    while not (lock.exists() and lock.read_text().startswith(f"process {proc.pid} ")):
        assert proc.poll() is None, proc.stderr.read()[-2000:]
        assert time.monotonic() < end, "the run did not claim its directory in time"
        time.sleep(0.05)
    second = subprocess.run([str(ROS2), "run", "tol_evolution", "experiment", *args,
                             "--workers", "1", "--resume"],
                            env=ros_env(ros_domain), capture_output=True, text=True, timeout=120)
    still_going = proc.poll() is None
    finish(proc)
    assert still_going, "the first run ended before the second was refused: make it longer"
    assert second.returncode == 2, second.stderr[-2000:]
    assert f"is in use by process {proc.pid} " in second.stderr
    assert [p.name for p in (out / "bag").glob("*.mcap")] == ["bag_0.mcap"]
    run = read_run(out)
    assert not run.partial and len(run.individuals) == 8


def test_a_found_worker_whose_limits_refuse_the_runs_trials_is_left_out_naming_the_limit(
        ros_domain, tmp_path, reference):
    """A worker host set to trials of at most 2 s (the run's last 3 s) would refuse every
    request: it is not used, and the run, over its own worker, ends as the 1-worker run.
    Found alone, the run stops at once and says why, rather than record refusals as 0."""
    from rosproc import nodes

    small = ("tol_sim", "sim_node", "--ros-args", "-r", "__ns:=/small", "-p", "live:=false",
             "-p", "max_duration:=2.0")
    with nodes(ros_domain, small):
        alone = experiment(ros_domain, tmp_path / "alone", "evolution_learning",
                           "--workers", "0", "--discover", "--discover-wait", "3")
        _, err = alone.communicate(timeout=120)
        assert alone.returncode == 2, err[-3000:]
        assert "worker /small not used: its max_duration is 2.0, below the 3 the run's " \
               "requests need" in err
        assert "no workers: the ones found do not fit the run (left out: /small" in err
        assert not (tmp_path / "alone" / "bag").exists() or not read_run(
            tmp_path / "alone").trials

        proc = experiment(ros_domain, tmp_path / "mixed", "evolution_learning",
                          "--workers", "1", "--discover", "--discover-wait", "3")
        finish(proc)
    assert essence(tmp_path / "mixed") == essence(reference[1][0])
    workers = {t.result.worker for t in read_run(tmp_path / "mixed").trials}
    assert workers and not any(w.startswith("/small") for w in workers), workers


def test_refuses_a_bad_config_and_an_occupied_run_directory(ros_domain, tmp_path, reference):
    bad = tmp_path / "bad.yaml"
    bad.write_text("base: quick\nlearning:\n  population: 2\n")
    out = subprocess.run([str(ROS2), "run", "tol_evolution", "experiment", "--preset", str(bad),
                          "--mode", "evolution_learning", "--out", str(tmp_path / "y")],
                         env=ros_env(ros_domain), capture_output=True, text=True, timeout=60)
    assert out.returncode == 2 and "learning.population" in out.stderr
    assert not (tmp_path / "y").exists()
    out = subprocess.run([str(ROS2), "run", "tol_evolution", "experiment", "--preset", TINY,
                          "--mode", "evolution_learning", "--seed", str(SEED),
                          "--out", str(reference[2][0])],
                         env=ros_env(ros_domain), capture_output=True, text=True, timeout=60)
    assert out.returncode == 2 and "--resume" in out.stderr
