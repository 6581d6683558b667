"""Shared test fixtures: robots, brains and isolated ROS 2 environments."""

from __future__ import annotations

import itertools
import os

import numpy as np
import pytest

from tol_controller.body import Body, load_body, resolve_robot_file
from tol_controller.brain import Brain

EXAMPLES = ("spider", "snake", "gecko")


@pytest.fixture(params=EXAMPLES)
def example_body(request) -> Body:
    return load_body(resolve_robot_file(request.param))


@pytest.fixture
def spider() -> Body:
    return load_body(resolve_robot_file("spider"))


def random_brain(body: Body, seed: int = 0, scale: float = 1.0) -> Brain:
    rng = np.random.default_rng(seed)
    return Brain.from_weights(body, rng.uniform(-scale, scale, Brain.size_for(body)))


# ROS domain ids for integration tests: a block per pytest process, one id per test, so tests
# (and parallel test runs) never hear each other. Fast DDS supports ids 0..232 on Linux.
_domains = itertools.count()


@pytest.fixture
def ros_domain() -> int:
    base = int(os.environ.get("ROS_DOMAIN_ID", "0"))
    return 1 + (base * 7 + os.getpid() + next(_domains)) % 200
