"""Shared test fixtures: example robots and isolated ROS 2 domains (helpers: support.py)."""

from __future__ import annotations

import pytest
import support
from support import EXAMPLES, domain_lock

from tol_controller.body import Body, load_body, resolve_robot_file


@pytest.fixture(scope="session", autouse=True)
def node_logs(tmp_path_factory):
    """The output of every node a test starts goes under pytest's temporary directory."""
    support.LOG_DIR = tmp_path_factory.mktemp("node-logs")
    yield support.LOG_DIR
    support.LOG_DIR = None


@pytest.fixture(params=EXAMPLES)
def example_body(request) -> Body:
    return load_body(resolve_robot_file(request.param))


@pytest.fixture
def spider() -> Body:
    return load_body(resolve_robot_file("spider"))


@pytest.fixture
def ros_domain():
    with domain_lock() as domain:
        yield domain
