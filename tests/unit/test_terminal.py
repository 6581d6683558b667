"""Command-line manners (tol_evolution.cli.terminal): a closed pipe ends a command quietly,
machine output is JSON that a person can read on a terminal, and a long run ends with a short
summary for a person and its machine-readable summary in a file (no ROS needed)."""

from __future__ import annotations

import ast
import importlib
import io
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from tol_evolution.cli import campaign, experiment
from tol_evolution.cli.terminal import EXIT_CLOSED_PIPE, command, json_text, print_json

ROOT = Path(__file__).resolve().parents[2]
TINY = str(ROOT / "tests" / "data" / "tiny.yaml")
# Entry points that are ROS nodes, not commands: their output is the node's log.
NODES = {"evolution_node"}


def entry_points(package: str) -> dict[str, str]:
    """console_scripts of a package's setup.py: executable -> 'module:function'."""
    tree = ast.parse((ROOT / "ros_ws" / "src" / package / "setup.py").read_text())
    scripts = next(node for node in ast.walk(tree) if isinstance(node, ast.Dict)
                   and any(isinstance(k, ast.Constant) and k.value == "console_scripts"
                           for k in node.keys))
    (lines,) = [v for k, v in zip(scripts.keys, scripts.values, strict=True)
                if k.value == "console_scripts"]
    return dict(tuple(part.strip() for part in e.value.split("=")) for e in lines.elts)


@pytest.mark.parametrize("package", ["tol_evolution", "tol_analysis"])
def test_every_command_of_the_package_ends_quietly_on_a_closed_pipe(package):
    commands = {name: target for name, target in entry_points(package).items()
                if name not in NODES}
    assert commands
    for name, target in commands.items():
        module, function = target.split(":")
        main = getattr(importlib.import_module(module), function)
        assert getattr(main, "quiet_on_closed_pipe", False), f"{name} ({target}) is not @command"


def into_closed_pipe(*argv: str) -> subprocess.CompletedProcess:
    """Run ``python -m argv...`` with its stdout a pipe whose reader is already gone."""
    read, write = os.pipe()
    os.close(read)
    try:
        return subprocess.run([sys.executable, "-m", *argv], stdout=write,
                              stderr=subprocess.PIPE, text=True, timeout=120)
    finally:
        os.close(write)


@pytest.mark.parametrize("argv", [
    ("tol_evolution.cli.describe", "lizard", "--indent", "2"),
    ("tol_evolution.cli.evaluate", "lizard", "--duration", "1"),
])
def test_a_command_writing_into_a_closed_pipe_exits_141_without_a_traceback(argv):
    proc = into_closed_pipe(*argv)
    assert proc.returncode == EXIT_CLOSED_PIPE, proc.stderr[-2000:]
    assert "Traceback" not in proc.stderr and "BrokenPipeError" not in proc.stderr, proc.stderr


def test_evaluate_piped_into_head_ends_quietly():
    """`evaluate lizard | head -1`: head leaves after one line, the rest has nowhere to go."""
    proc = subprocess.run(
        ["bash", "-c", f'"{sys.executable}" -m tol_evolution.cli.evaluate lizard --duration 1 '
                       f'--indent 2 | head -1; exit "${{PIPESTATUS[0]}}"'],
        capture_output=True, text=True, timeout=120)
    assert proc.stdout == "{\n"
    assert proc.returncode in (0, EXIT_CLOSED_PIPE), proc.stderr[-2000:]
    assert "Traceback" not in proc.stderr and "BrokenPipeError" not in proc.stderr, proc.stderr


def test_a_command_that_exits_with_its_output_still_buffered_ends_quietly_too():
    @command
    def main() -> None:
        print("x" * 100)
        raise SystemExit(1)

    class ClosedPipe(io.StringIO):
        def flush(self) -> None:
            raise BrokenPipeError(32, "Broken pipe")

        def fileno(self) -> int:
            return self._fd

    r, w = os.pipe()
    out = ClosedPipe()
    out._fd = w
    saved = sys.stdout
    sys.stdout = out
    try:
        with pytest.raises(SystemExit) as info:
            main()
    finally:
        sys.stdout = saved
        os.close(r)
        os.close(w)
    assert info.value.code == EXIT_CLOSED_PIPE


class Terminal(io.StringIO):
    """An output that says it is a terminal."""

    def isatty(self) -> bool:
        return True


TRIAL = {"robot": "lizard", "fitness": 0.25, "target": [10.0, 0.0],
         "path": [{"t": 0.0, "x": 0.0, "y": 0.0, "heading": 1.5},
                  {"t": 0.2, "x": 0.01, "y": 0.0, "heading": 1.5}],
         "trials": [{"status": "ok", "error": "a } and a \"quote\""}], "empty": {}, 7: True}


def test_json_is_one_line_in_a_pipe_and_one_record_per_line_on_a_terminal():
    piped, terminal = io.StringIO(), Terminal()
    print_json(TRIAL, out=piped)
    print_json(TRIAL, out=terminal)
    assert piped.getvalue() == json.dumps(TRIAL) + "\n"
    text = terminal.getvalue()
    assert json.loads(text) == json.loads(piped.getvalue())
    lines = text.splitlines()
    assert '    {"t": 0.0, "x": 0.0, "y": 0.0, "heading": 1.5},' in lines
    assert '  "target": [10.0, 0.0],' in lines and '  "7": true' in lines
    assert max(len(line) for line in lines) < 80


def test_an_indent_asked_for_is_the_usual_indented_json_anywhere():
    terminal = Terminal()
    print_json(TRIAL, indent=2, out=terminal)
    assert terminal.getvalue() == json.dumps(TRIAL, indent=2) + "\n"
    assert json_text([1, 2], terminal=True) == "[1, 2]"


def test_an_experiment_ends_with_a_line_for_a_person_and_its_summary_in_the_run_folder(
        tmp_path, capsys):
    out = tmp_path / "run"
    experiment.main(["--preset", TINY, "--mode", "evolution_only", "--seed", "1", "--out",
                     str(out), "--in-process"])
    lines = capsys.readouterr().out.strip().splitlines()
    assert lines[-1] == f"summary: {out / 'summary.json'}"
    assert lines[-2].startswith("experiment: evolution_only seed 1: best fitness ")
    assert not any(line.lstrip().startswith(("{", "[")) for line in lines)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["mode"] == "evolution_only" and summary["seed"] == 1
    assert summary["robots_built"] == 8 and Path(summary["bag"]) == out / "bag"
    # The run directory takes its summary: it resumes (a finished run replays).
    experiment.main(["--preset", TINY, "--mode", "evolution_only", "--seed", "1", "--out",
                     str(out), "--in-process", "--resume"])
    again = json.loads((out / "summary.json").read_text())
    assert again["trials_replayed"] == summary["trials"]


def test_a_campaign_writes_its_summary_beside_its_runs(tmp_path, capsys):
    out = tmp_path / "c"
    campaign.main(["--preset", TINY, "--methods", "evolution_only", "--repetitions", "1",
                   "--in-process", "--no-analysis", "--out", str(out)])
    lines = capsys.readouterr().out.strip().splitlines()
    assert lines[-1] == f"summary: {out / 'summary.json'}"
    assert any(line.startswith("  evolution_only-seed1") and "best fitness" in line
               for line in lines)
    summary = json.loads((out / "summary.json").read_text())
    assert [r["name"] for r in summary["runs"]] == ["evolution_only-seed1"]
    assert sorted(p.name for p in out.iterdir()) == ["campaign.json", "evolution_only-seed1",
                                                     "summary.json"]
