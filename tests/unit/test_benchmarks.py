"""./scripts/bench's command line holds together: every benchmark module is registered and
says what it measures and roughly how long it takes, --list names them all, every subcommand's
--help parses, and no name means the default benchmark. Nothing here runs a benchmark."""

from __future__ import annotations

import importlib
import pkgutil
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
if str(ROOT) not in sys.path:  # benchmarks/ is a top-level package of the checkout
    sys.path.insert(0, str(ROOT))
cli = importlib.import_module("benchmarks.cli")
common = importlib.import_module("benchmarks.common")
NAMES = [b.name for b in cli.BENCHMARKS]


def test_every_benchmark_module_is_registered():
    package = importlib.import_module("benchmarks")
    modules = {m.name for m in pkgutil.iter_modules(package.__path__)}
    registered = {m.__name__.rpartition(".")[2] for m in cli.MODULES}
    assert modules - cli.HELPER_MODULES == registered
    assert not registered & cli.HELPER_MODULES


def test_every_benchmark_says_what_it_measures_and_how_long_it_takes():
    assert len(set(NAMES)) == len(NAMES)
    for b in cli.BENCHMARKS:
        assert b.name and b.measures.strip() and b.description.strip(), b.name
        assert b.duration.startswith("~") and b.duration.endswith(("s", "min", "h")), b.name


def test_list_names_every_benchmark(capsys):
    cli.main(["--list"])
    lines = capsys.readouterr().out.splitlines()
    assert [line.split()[0] for line in lines] == NAMES
    for line, b in zip(lines, cli.BENCHMARKS):
        assert b.duration in line and b.measures in line


@pytest.mark.parametrize("name", NAMES)
def test_each_subcommand_help_parses(name, capsys):
    with pytest.raises(SystemExit) as info:
        cli.parse([name, "--help"])
    assert info.value.code == 0
    assert f"usage: scripts/bench {name}" in capsys.readouterr().out


@pytest.mark.parametrize("name", NAMES)
def test_each_subcommand_parses_its_defaults(name):
    args = cli.parse([name])
    assert args.benchmark == name and callable(args.run)


def test_an_option_belongs_to_its_benchmark(capsys):
    with pytest.raises(SystemExit) as info:
        cli.parse(["gaits", "--workers", "4"])
    assert info.value.code == 2
    assert "unrecognized arguments: --workers 4" in capsys.readouterr().err
    assert cli.parse(["scheduler"]).workers == [64, 128, 256]
    assert cli.parse(["campaign-gain"]).workers == [2, 4, 8, 16, 64]


def test_no_name_means_the_default_benchmark():
    args = cli.parse([])
    assert args.benchmark == cli.DEFAULT.name == "speed"
    assert args.run is cli.DEFAULT.run and args.robots == list(common.ROBOTS)
