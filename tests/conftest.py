"""Shared test fixtures: example robots and isolated ROS 2 domains (helpers: support.py)."""

from __future__ import annotations

import pytest
from support import EXAMPLES, domain_lock

from tol_controller.body import Body, load_body, resolve_robot_file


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
