"""versions: the trial's cost under two versions of the code (git revisions), interleaved.

``--before REV`` (default HEAD: what a change in the working tree buys) and ``--after REV``
(default: the working tree) each run in a worker process of
their own (benchmarks/version_worker.py): the revision's tol_controller and tol_sim, taken with
``git archive`` and imported ahead of the installed ones, each with its own default physics,
or both with ``--physics FIELD=VALUE,...`` (fields both versions know). That is "old and new
interleaved in one run": the settings and the code of a day against those of another.

The robots are those of the other trial benchmarks (benchmarks/bodies.py: the examples with
their shipped brains and, with ``--runs``, the evolved bodies of recorded runs' final
populations with their counting brains), each with ``--brains`` - 1 random brains more (the
gait scale of today), 50 s toward each of the paper's three targets. The two workers take every
trial in turn, which one goes first alternating from trial to trial; the time is the worker's
CPU (time.process_time around TrialRunner.run), less disturbed by the machine's other load than
wall time. Prints per robot the median CPU per trial of each version and their ratio, then per
group (example, evolved) the medians over the group's trials and the per-robot median ratio
with its range; with the same physics on both, how many trials gave bit for bit the same path.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tarfile
import tempfile
from pathlib import Path

from benchmarks.bodies import Robot, add_bodies_options, robots_from
from benchmarks.common import DEFAULT_SCALE, TRIAL_SECONDS, option, random_brains
from tol_controller.body import tree_from_modules
from tol_evolution.bag.records import body_record
from tol_evolution.run.fitness import TARGET_DIRECTIONS_RAD, target_point

NAME = "versions"
DURATION = "~2 min"
MEASURES = ("CPU per 50 s trial under two git revisions (each its own default physics), "
            "interleaved trial by trial on the same bodies and brains")

ROOT = Path(__file__).resolve().parents[1]
WORKER = Path(__file__).with_name("version_worker.py")
PACKAGES = ("ros_ws/src/tol_sim", "ros_ws/src/tol_controller")


def tree_of(rev: str, into: Path) -> Path:
    """The ros_ws/src of ``rev`` ("" for the working tree)."""
    if not rev:
        return ROOT / "ros_ws" / "src"
    try:
        data = subprocess.run(["git", "-C", str(ROOT), "archive", rev, *PACKAGES],
                              check=True, capture_output=True).stdout
    except subprocess.CalledProcessError as exc:
        raise SystemExit(f"--before/--after: git archive {rev}: "
                         f"{exc.stderr.decode().strip()}") from None
    out = into / rev.replace("/", "_")
    out.mkdir(parents=True)
    archive = out / "src.tar"
    archive.write_bytes(data)
    with tarfile.open(archive) as tar:
        tar.extractall(out, filter="data")
    return out / "ros_ws" / "src"


class Worker:
    def __init__(self, label: str, src: Path) -> None:
        self.label = label
        self.proc = subprocess.Popen([sys.executable, str(WORKER), str(src)],
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
                                     cwd=str(src))
        ready = json.loads(self.proc.stdout.readline() or "{}")
        if "ready" not in ready:
            raise SystemExit(f"{label}: the worker did not start (its errors are above)")
        self.where = ready["ready"]

    def trial(self, job: dict) -> dict:
        self.proc.stdin.write(json.dumps(job) + "\n")
        self.proc.stdin.flush()
        answer = json.loads(self.proc.stdout.readline())
        if "error" in answer:
            raise SystemExit(f"{self.label}: {answer['error']}")
        return answer

    def close(self) -> None:
        self.proc.stdin.close()
        self.proc.wait(timeout=30)


def parse_physics(text: str) -> dict | None:
    if not text:
        return None
    out: dict[str, object] = {}
    for item in filter(None, text.split(",")):
        key, _, value = item.partition("=")
        out[key] = value.lower() == "true" if value.lower() in ("true", "false") else (
            int(value) if value.isdigit() else float(value))
    return out


def jobs_for(robot: Robot, brains: int, physics: dict | None) -> list[dict]:
    tree = tree_from_modules(body_record(robot.body)["modules"])
    chosen = [robot.brain, *random_brains(robot.body, DEFAULT_SCALE, brains - 1)]
    return [{"body": tree, "name": robot.body.name, "brain": brain.to_dict(),
             "target": list(target_point(d)), "duration": TRIAL_SECONDS, "physics": physics}
            for brain in chosen for d in TARGET_DIRECTIONS_RAD]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_bodies_options(parser)
    option(parser, "--before", "HEAD", "the old revision (a commit, tag or branch)")
    option(parser, "--after", "", "the new revision (default: the working tree)")
    option(parser, "--brains", 3, "brains per robot: its own and random ones")
    option(parser, "--physics", "", "FIELD=VALUE,... for both versions (default: each its own)")


def run(args: argparse.Namespace) -> None:
    robots = robots_from(args)
    physics = parse_physics(args.physics)
    with tempfile.TemporaryDirectory(prefix="bench-versions-") as tmp:
        before = Worker("before", tree_of(args.before, Path(tmp)))
        after = Worker("after", tree_of(args.after, Path(tmp)))
        print(f"versions: before {args.before} ({before.where}), after "
              f"{args.after or 'the working tree'} ({after.where}); physics "
              f"{args.physics or 'each its own defaults'}; {len(robots)} robots x "
              f"{args.brains} brains x 3 targets, 50 s trials", flush=True)
        groups: dict[str, list[dict]] = {}
        same = trials = 0
        k = 0
        for robot in robots:
            cpu = {"before": [], "after": []}
            for job in jobs_for(robot, args.brains, physics):
                order = (before, after) if k % 2 == 0 else (after, before)
                k += 1
                answers = {w.label: w.trial(job) for w in order}
                for label, a in answers.items():
                    cpu[label].append(a["cpu"])
                same += answers["before"]["path"] == answers["after"]["path"]
                trials += 1
            b, a = statistics.median(cpu["before"]), statistics.median(cpu["after"])
            groups.setdefault(robot.group, []).append({"before": cpu["before"],
                                                       "after": cpu["after"], "ratio": b / a})
            print(f"  {robot.label:24} {len(robot.body.joints)} h  before {b:.3f} s  after "
                  f"{a:.3f} s  ({b / a:.2f}x)", flush=True)
        before.close()
        after.close()
    for group, rows in groups.items():
        b = statistics.median(c for r in rows for c in r["before"])
        a = statistics.median(c for r in rows for c in r["after"])
        ratios = [r["ratio"] for r in rows]
        print(f"{group} ({len(rows)} robots): median CPU per trial before {b:.3f} s, after "
              f"{a:.3f} s; per-robot median ratio {statistics.median(ratios):.2f}x "
              f"({min(ratios):.2f}-{max(ratios):.2f}x)")
    note = "" if physics is not None else " (each version its own physics: they may differ)"
    print(f"paths bit for bit the same in {same} of {trials} trials{note}")
