"""``python -m benchmarks``: what ./scripts/bench runs (after sourcing the environment)."""

from benchmarks.cli import main

main()
