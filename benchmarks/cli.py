"""The command line of ./scripts/bench: one argparse subcommand per benchmark.

    ./scripts/bench --list            each benchmark: name, rough duration, what it measures
    ./scripts/bench NAME [options]    run one; ``NAME --help`` lists the options it takes
    ./scripts/bench                   run the default benchmark (speed) with its defaults

Contract: ``MODULES`` registers every benchmark module of the package (``HELPER_MODULES``
names the others), ``BENCHMARKS`` is what each declares (``common.Benchmark``), the first the
default; ``parse`` turns a command line into a namespace without running anything
(``run`` is the chosen benchmark's, ``list`` the flag); ``main`` lists or runs. A benchmark
prints its figures and asserts nothing about them.
"""

from __future__ import annotations

import argparse

from benchmarks import (
    campaign_gain,
    candidates,
    foxglove,
    gaits,
    hosts,
    loop,
    orchestration,
    rates,
    robot_inputs,
    scheduler,
    speed,
    split,
    twin,
    versions,
    video,
)
from benchmarks.common import Benchmark, HelpFormatter

MODULES = (speed, rates, gaits, loop, split, candidates, video, orchestration, hosts,
           scheduler, campaign_gain, foxglove, robot_inputs, twin, versions)
BENCHMARKS: tuple[Benchmark, ...] = tuple(Benchmark.of(m) for m in MODULES)
HELPER_MODULES = frozenset({"__main__", "bodies", "cli", "common", "fake_workers",
                            "scheduler_costs", "scheduler_profile",
                            "version_worker"})
DEFAULT = BENCHMARKS[0]

EPILOG = f"""\
Options belong to a benchmark: give them after its name (./scripts/bench NAME --help).
With no name, ./scripts/bench runs '{DEFAULT.name}' with its defaults.
Figures are printed, never asserted; the machine's other load changes them."""


def list_lines() -> list[str]:
    """One line per benchmark: name, rough duration (defaults, 2 cores), what it measures."""
    width = max(len(b.name) for b in BENCHMARKS)
    return [f"{b.name:{width}}  {b.duration:>8}  {b.measures}" for b in BENCHMARKS]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="scripts/bench", description="The project's benchmarks, one subcommand each.",
        epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--list", action="store_true",
                        help="list the benchmarks (name, rough duration, what it measures)")
    sub = parser.add_subparsers(dest="benchmark", metavar="NAME", title="benchmarks")
    for b in BENCHMARKS:
        p = sub.add_parser(b.name, help=f"{b.measures} [{b.duration}]",
                           description=b.description, formatter_class=HelpFormatter)
        b.add_arguments(p)
        p.set_defaults(run=b.run)
    return parser


def parse(argv: list[str] | None = None) -> argparse.Namespace:
    """The namespace of a command line; with neither a name nor --list, DEFAULT's defaults."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.benchmark is None and not args.list:
        args = parser.parse_args([DEFAULT.name])
    return args


def main(argv: list[str] | None = None) -> None:
    args = parse(argv)
    if args.list:
        print("\n".join(list_lines()))
        return
    args.run(args)


if __name__ == "__main__":
    main()
