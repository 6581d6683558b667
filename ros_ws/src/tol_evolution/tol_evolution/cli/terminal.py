"""Command-line manners shared by every executable of tol_evolution and tol_analysis.

    @command
    def main(argv=None): ...

- A closed pipe ends a command quietly: ``evaluate lizard --indent 2 | head -1`` exits 141
  (128 + SIGPIPE, what a shell reports for a program its pipe's reader left) with no
  BrokenPipeError traceback, however far the command had got with its output.
- Machine output (``evaluate``, ``describe``: JSON on stdout) is one line in a pipe and, on a
  terminal, readable: one key per line, every flat record (a path sample) on one line of its
  own (``print_json``); the same values either way.
- A long run ends with a short summary for the person reading the terminal; the
  machine-readable summary goes to a file in the run's folder (``summary_line``: OUT/
  summary.json, run.evolution.write_summary), and the last line says where: ``summary: PATH``.
"""

from __future__ import annotations

import functools
import json
import os
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any, TextIO

from tol_evolution.run.evolution import write_summary

# What a shell reports for a program killed by SIGPIPE: its reader went away.
EXIT_CLOSED_PIPE = 128 + 13


def command(main: Callable[..., Any]) -> Callable[..., Any]:
    """A command's ``main`` that ends quietly (exit EXIT_CLOSED_PIPE, no traceback) when its
    standard output is a pipe whose reader has gone: stdout is flushed before ``main``
    returns or exits, so the error cannot surface later, at the interpreter's exit."""

    @functools.wraps(main)
    def quiet_main(*args: Any, **kwargs: Any) -> Any:
        try:
            try:
                return main(*args, **kwargs)
            finally:
                sys.stdout.flush()
        except BrokenPipeError:
            # Nothing more can reach the reader; point stdout at /dev/null so the
            # interpreter's own flush at exit has nowhere to fail.
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, sys.stdout.fileno())
            os.close(devnull)
            raise SystemExit(EXIT_CLOSED_PIPE) from None

    quiet_main.quiet_on_closed_pipe = True
    return quiet_main


def json_text(value: Any, indent: int | None = None, terminal: bool = False) -> str:
    """``value`` as JSON: ``indent`` if given; else on a ``terminal`` one key or item per line
    with every flat record (no list or mapping inside) on one line; else one line."""
    if indent is not None or not terminal:
        return json.dumps(value, indent=indent)
    return _readable(value, "")


def _flat(value: Any) -> bool:
    items = value.values() if isinstance(value, dict) else value
    return not any(isinstance(v, (dict, list, tuple)) for v in items)


def _key(key: Any) -> str:
    """A mapping key as json.dumps writes it (a string; 1 -> "1", True -> "true")."""
    return json.dumps(key if isinstance(key, str) else json.dumps(key))


def _readable(value: Any, margin: str) -> str:
    if not isinstance(value, (dict, list, tuple)) or not value or _flat(value):
        return json.dumps(value)
    inner = margin + "  "
    if isinstance(value, dict):
        lines = [f"{inner}{_key(k)}: {_readable(v, inner)}" for k, v in value.items()]
        return "{\n" + ",\n".join(lines) + f"\n{margin}}}"
    lines = [f"{inner}{_readable(v, inner)}" for v in value]
    return "[\n" + ",\n".join(lines) + f"\n{margin}]"


def print_json(value: Any, indent: int | None = None, out: TextIO | None = None) -> None:
    """Machine output: ``value`` as JSON and a newline on ``out`` (stdout), in the readable
    form when ``out`` is a terminal and no ``indent`` is asked for (see ``json_text``)."""
    out = sys.stdout if out is None else out
    out.write(json_text(value, indent, terminal=out.isatty()) + "\n")


def summary_line(folder: str | Path, summary: dict[str, Any]) -> str:
    """Write a run's or campaign's machine-readable summary into ``folder``
    (run.evolution.write_summary) and return the line that ends the command's output:
    ``summary: PATH``."""
    return f"summary: {write_summary(folder, summary)}"
