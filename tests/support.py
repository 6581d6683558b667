"""Helpers shared by the tests (import them: ``from support import core, hinge``); the
fixtures built on them are in conftest.py."""

from __future__ import annotations

import fcntl
import json
import random
import tempfile
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from tol_controller.body import Body
from tol_controller.brain import Brain

EXAMPLES = ("spider", "snake", "gecko", "lizard")

# Where the processes the tests start write their output (tests/integration/rosproc.py): set to
# a pytest temporary directory by conftest.py (kept for the last 3 runs, not piling up in /tmp).
LOG_DIR: Path | None = None


# Builders of description trees, for tests that draw bodies by hand.
def core(**children):
    return {"type": "core", "children": children}


def brick(rotation=0, **children):
    return {"type": "brick", "rotation": rotation, "children": children}


def hinge(rotation=0, **children):
    return {"type": "hinge", "rotation": rotation, "children": children}


def chain_tree(n: int, kind: str = "brick") -> dict:
    """The core with a straight chain of ``n`` modules on its front face (built without
    recursion, so it can be thousands deep)."""
    root = leaf = {"type": "core", "children": {}}
    for _ in range(n):
        nxt = {"type": kind, "children": {}}
        leaf["children"]["front"] = nxt
        leaf = nxt
    return root


def random_brain(body: Body, seed: int = 0, scale: float = 1.0) -> Brain:
    rng = np.random.default_rng(seed)
    return Brain.from_weights(body, rng.uniform(-scale, scale, Brain.size_for(body)))


def summary_of(stdout: str, cwd: Path | None = None) -> dict:
    """The summary an experiment or campaign wrote, from the file its last line names
    (``summary: PATH``; a relative PATH is from ``cwd``, the command's working directory)."""
    last = stdout.strip().splitlines()[-1] if stdout.strip() else ""
    assert last.startswith("summary: "), stdout[-2000:]
    return json.loads(((cwd or Path()) / last.removeprefix("summary: ")).read_text())


# ROS domain ids for integration tests: each test holds an exclusive lock on its id for its
# whole duration, so no two tests -- in this run or in a parallel one on the same machine --
# share a domain. Fast DDS supports ids 0..232 on Linux; 1..200 are used here.
_LOCKS = Path(tempfile.gettempdir()) / "tol-ros-domains"


@contextmanager
def domain_lock():
    """Claim a free ROS domain id for as long as the block runs."""
    _LOCKS.mkdir(exist_ok=True)
    start = random.SystemRandom().randrange(200)
    for k in range(200):
        domain = 1 + (start + k) % 200
        handle = open(_LOCKS / f"{domain}.lock", "w")  # noqa: SIM115 - held for the block
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            handle.close()
            continue
        try:
            yield domain
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)
            handle.close()
        return
    raise RuntimeError("no free ROS domain id in 1..200")
