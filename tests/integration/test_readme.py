"""Every command in README.md's ```bash blocks is run here, so the front page stays true.

``TABLE`` maps each command, as the README writes it, to the test below that runs it and to
how: as written, or in a bounded form (a tiny preset, a short walk, ``--help``) when the
command as written takes minutes. A command the README shows that the table does not know
fails ``test_every_readme_command_is_in_the_table``: a new README command needs a way to run
it, here.

Commands are read with a small parser: a block opens with a ```bash line and ends with a ```
line; a ``#`` that starts a word outside quotes starts a comment; a line ending in ``\\``
goes on on the next one; runs of whitespace count as one space.

``./scripts/test`` and ``./scripts/run`` start with ``./scripts/setup`` (pip, then ``colcon
build``: about 20 s here even when nothing changed, and a build under other tests' feet). They
run as they are, in a copy of the checkout (symbolic links to every file) whose
``scripts/setup`` only notes that it was called. The real bootstrap is what ``./scripts/test``
ran before this test, and what CI runs first.
"""

from __future__ import annotations

import os
import re
import shlex
import subprocess
from dataclasses import dataclass
from pathlib import Path

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosproc import ROOT, client, nodes, ros_env
from sensor_msgs.msg import JointState
from support import summary_of

README = ROOT / "README.md"
TINY = str(ROOT / "tests" / "data" / "tiny.yaml")
RELIABLE = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)


@dataclass(frozen=True)
class Way:
    """How this file runs one README command."""

    test: str                                   # the test below that runs it
    how: str                                    # what it runs, when not the command as written
    replace: tuple[tuple[str, str], ...] = ()   # README word -> the word run ({tmp}: a temp dir)
    append: tuple[str, ...] = ()                # words added at the end


# The tiers of ./scripts/test with pytest's --collect-only, and every test file below a
# directory left out (a file or test id the tier names is still collected): pytest checks that
# every path and test id the tier passes exists, in a second instead of the 10 s that importing
# 1400 tests takes.
TIER = Way("test_the_scripts_take_their_readme_commands",
           "the script in the copy of the checkout; pytest collects the tier without importing "
           "the test files below its directories",
           append=("--collect-only", "-q", "--ignore-glob=*/test_*.py"))
RUN = "ros2 run tol_evolution experiment --preset quick --mode evolution_only --seed 1 " \
      "--workers 2 --out runs/quick-eo-1"

TABLE: dict[str, Way] = {
    "./scripts/test": TIER,
    "./scripts/test fast": TIER,
    "./scripts/test unit": TIER,
    "./scripts/test integration": TIER,
    "./scripts/run": Way(
        "test_the_scripts_take_their_readme_commands",
        "the main job takes half an hour: its --help, in the copy of the checkout, which must "
        "name every flag the README lists for it", append=("--help",)),
    "./scripts/run demo": Way(
        "test_the_demo_walks_and_matches_the_fast_trial",
        "a 1 s walk, no figure, in the copy of the checkout",
        append=("--duration", "1", "--figure", "")),
    "source scripts/env.sh": Way(
        "test_env_sh_gives_a_bare_shell_the_ros_environment",
        "sourced by bash with nothing but PATH and HOME set, then `ros2 pkg executables`"),
    "ros2 run tol_sim sim_node": Way(
        "test_sim_node_and_controller_node_walk_the_lizard",
        "as written, both nodes at once, until the lizard moves and commands come"),
    "ros2 run tol_controller controller_node": Way(
        "test_sim_node_and_controller_node_walk_the_lizard",
        "as written, both nodes at once, until the lizard moves and commands come"),
    RUN: Way(
        "test_an_experiment_records_its_run",
        "the tiny preset (tests/data/tiny.yaml: 8 robots, 3 s trials), into a temp dir",
        replace=(("quick", TINY), ("runs/quick-eo-1", "{tmp}/quick-eo-1"))),
    "ros2 run tol_hardware servo_driver_node --ros-args -p robot:=spider -p backend:=dry": Way(
        "test_the_servo_driver_dry_run", "as written, until it publishes diagnostics"),
}


def strip_comment(line: str) -> str:
    """The line without its shell comment: from a # that starts a word outside quotes."""
    quote = ""
    for k, ch in enumerate(line):
        if quote:
            if ch == quote:
                quote = ""
        elif ch in "'\"":
            quote = ch
        elif ch == "#" and (k == 0 or line[k - 1].isspace()):
            return line[:k]
    return line


def bash_commands(markdown: str) -> list[str]:
    """Every command of the markdown's ```bash blocks, in order, one string each."""
    commands: list[str] = []
    in_block, pending = False, ""
    for raw in markdown.splitlines():
        if not in_block:
            in_block = raw.strip().startswith("```bash")
            continue
        if raw.strip().startswith("```"):
            in_block = False
            continue
        line = strip_comment(raw).rstrip()
        if line.endswith("\\"):
            pending += line[:-1] + " "
            continue
        command, pending = " ".join((pending + line).split()), ""
        if command:
            commands.append(command)
    return commands


def argv(command: str, tmp: Path) -> list[str]:
    way = TABLE[command]
    words = dict(way.replace)
    return [words[w].replace("{tmp}", str(tmp)) if w in words else w
            for w in shlex.split(command)] + list(way.append)


def mine(request, tmp: Path) -> dict[str, list[str]]:
    """The README commands TABLE gives the calling test -> what it runs for each."""
    return {c: argv(c, tmp) for c, w in TABLE.items() if w.test == request.node.name}


def run(args: list[str], cwd: Path, env: dict[str, str], timeout: float = 120):
    return subprocess.run(args, cwd=cwd, env=env, capture_output=True, text=True,
                          timeout=timeout)


@pytest.fixture(scope="module")
def checkout(tmp_path_factory) -> Path:
    """A copy of the checkout made of symbolic links, whose scripts/setup notes its calls."""
    root = tmp_path_factory.mktemp("checkout")
    for entry in ROOT.iterdir():
        if entry.name != "scripts":
            (root / entry.name).symlink_to(entry)
    (root / "scripts").mkdir()
    for entry in (ROOT / "scripts").iterdir():
        if entry.name != "setup":
            (root / "scripts" / entry.name).symlink_to(entry)
    setup = root / "scripts" / "setup"
    setup.write_text('#!/bin/sh\necho called >> "$(dirname "$0")/setup.calls"\n')
    setup.chmod(0o755)
    return root


def setup_calls(root: Path) -> int:
    calls = root / "scripts" / "setup.calls"
    return len(calls.read_text().splitlines()) if calls.exists() else 0


def test_the_parser_reads_continuations_comments_and_only_bash_blocks():
    text = ("text `./not/a/command`\n```bash\n# a comment\nros2 run a b --x \\\n"
            "    --y 'q # r'   # why\n\n./scripts/run  demo\n```\n```python\nprint(1)\n```\n")
    assert bash_commands(text) == ["ros2 run a b --x --y 'q # r'", "./scripts/run demo"]


def test_every_readme_command_is_in_the_table():
    shown = bash_commands(README.read_text())
    assert shown, "no ```bash block in README.md"
    unknown = sorted(set(shown) - set(TABLE))
    assert not unknown, ("README.md shows commands no test runs: add each to TABLE in "
                         f"{Path(__file__).name}, with the test that runs it: {unknown}")
    stale = sorted(set(TABLE) - set(shown))
    assert not stale, f"TABLE has commands README.md no longer shows: {stale}"
    tests = {name for name in globals() if name.startswith("test_")}
    assert {w.test for w in TABLE.values()} <= tests


def test_the_scripts_take_their_readme_commands(request, checkout, tmp_path):
    commands = mine(request, tmp_path)
    assert len(commands) == 5
    readme = README.read_text()
    wrong = []   # every command is tried, so one that fails does not hide the others
    for command, args in commands.items():
        before = setup_calls(checkout)
        # One process: pytest-xdist's workers would each import every conftest for nothing.
        out = run(args, checkout, {**os.environ, "TOL_TEST_WORKERS": "0"})
        said = (f"{shlex.join(args)}: exit {out.returncode}\n"
                f"{out.stdout[-1500:]}{out.stderr[-1500:]}")
        if setup_calls(checkout) != before + 1:
            wrong.append(f"did not bootstrap first: {said}")
        if command == "./scripts/run":
            at = re.search(r"Flags\s+\(`\./scripts/run\s+--help`\)", readme)
            assert at, "README.md no longer lists the main job's flags: say how to check them"
            flags = readme[at.start():].split("\n\n")[0]
            missing = [f for f in re.findall(r"`(--[a-z][a-z-]*)", flags)
                       if not re.search(rf"{f}\b", out.stdout)]
            if out.returncode != 0 or missing:
                wrong.append(f"--help does not name {missing}: {said}")
        # 5: nothing collected (every file below a directory left out); 0: the tier also named
        # files or tests, all found; 4: a path or test id that does not exist.
        elif out.returncode not in (0, 5) or "ERROR" in out.stdout + out.stderr:
            wrong.append(said)
    assert not wrong, "\n\n".join(wrong)


@pytest.mark.slow
@pytest.mark.ros
def test_the_demo_walks_and_matches_the_fast_trial(request, checkout, tmp_path, ros_domain):
    (args,) = mine(request, tmp_path).values()
    out = run(args, checkout, ros_env(ros_domain))
    said = f"{out.stdout[-2000:]}\n{out.stderr[-2000:]}"
    assert out.returncode == 0, said
    assert f"over ROS 2 (domain {ros_domain})" in out.stdout, said
    assert "fitness (equation 8)" in out.stdout, said
    assert "path identical to the live run over ROS" in out.stdout, said


def test_env_sh_gives_a_bare_shell_the_ros_environment(request, tmp_path):
    (args,) = mine(request, tmp_path).values()
    bare = {"PATH": "/usr/bin:/bin", "HOME": str(tmp_path)}
    out = run(["bash", "-c", f"{shlex.join(args)} && ros2 pkg executables tol_sim"], ROOT, bare)
    assert out.returncode == 0, out.stderr
    assert "tol_sim sim_node" in out.stdout.splitlines()


@pytest.mark.ros
def test_sim_node_and_controller_node_walk_the_lizard(request, tmp_path, ros_domain):
    commands = mine(request, tmp_path)
    sim = commands["ros2 run tol_sim sim_node"]
    ctl = commands["ros2 run tol_controller controller_node"]
    assert len(commands) == 2 and sim[:2] == ctl[:2] == ["ros2", "run"]
    with nodes(ros_domain, tuple(sim[2:]), tuple(ctl[2:])) as (s, c), \
            client(ros_domain) as cl:
        odom: list[Odometry] = []
        cmds: list[JointState] = []
        cl.node.create_subscription(Odometry, "odom", odom.append, RELIABLE)
        cl.node.create_subscription(JointState, "joint_commands", cmds.append, RELIABLE)
        cl.spin_until(lambda: len(odom) > 10 and len(cmds) > 5, 60.0,
                      f"odom and joint_commands (sim: {s.output()[-300:]} "
                      f"ctl: {c.output()[-300:]})")
        first, last = odom[0].pose.pose.position, odom[-1].pose.pose.position
        assert (first.x, first.y) != (last.x, last.y), "the lizard did not move"
        assert any(q != 0.0 for m in cmds for q in m.position), "no joint was commanded"
        assert s.alive() and c.alive()


@pytest.mark.slow
@pytest.mark.ros
def test_an_experiment_records_its_run(request, tmp_path, ros_domain):
    (args,) = mine(request, tmp_path).values()
    out = run(args, ROOT, ros_env(ros_domain))
    assert out.returncode == 0, out.stderr[-3000:]
    assert re.search(r"^gen 2: trials \d+/\d+", out.stdout + out.stderr, re.M), out.stderr[-2000:]
    summary = summary_of(out.stdout, ROOT)
    assert summary["mode"] == "evolution_only" and summary["trials"] > 0
    assert Path(summary["bag"]).resolve() == (tmp_path / "quick-eo-1" / "bag").resolve()
    assert (tmp_path / "quick-eo-1" / "run.json").is_file()


@pytest.mark.ros
def test_the_servo_driver_dry_run(request, tmp_path, ros_domain):
    (args,) = mine(request, tmp_path).values()
    with nodes(ros_domain, tuple(args[2:])) as (driver,), client(ros_domain) as cl:
        diagnostics: list[DiagnosticArray] = []
        cl.node.create_subscription(DiagnosticArray, "diagnostics", diagnostics.append,
                                    RELIABLE)
        cl.spin_until(lambda: diagnostics, 30.0, f"diagnostics ({driver.output()[-500:]})")
        assert "dry run (nothing sent)" in driver.output()
        assert "joint_front -> 0" in driver.output()
        assert driver.alive()
