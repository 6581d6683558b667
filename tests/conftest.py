"""Shared test fixtures: example robots and isolated ROS 2 domains (helpers: support.py)."""

from __future__ import annotations

import ast
from functools import cache
from pathlib import Path

import pytest
import support
from support import EXAMPLES, domain_lock

from tol_controller.body import Body, load_body, resolve_robot_file


@cache
def shares_a_module_fixture(path: str) -> bool:
    """Whether the test file at ``path`` defines a module-scoped fixture (read with ast)."""
    try:
        tree = ast.parse(Path(path).read_text())
    except (OSError, SyntaxError):
        return False
    return any(isinstance(node, ast.keyword) and node.arg == "scope"
               and isinstance(node.value, ast.Constant) and node.value.value == "module"
               for node in ast.walk(tree))


@pytest.hookimpl(optionalhook=True)   # a hook of pytest-xdist's: unknown with -p no:xdist
def pytest_xdist_make_scheduler(config, log):
    """pytest-xdist (what scripts/test runs): a test file whose tests share a module-scoped
    fixture -- recorded runs, a reference experiment -- runs on one worker, so the fixture is
    built once, not once per worker; every other test is handed out alone. (xdist's own
    ``--dist loadgroup`` marks do not take under pytest 9: it renames ``item._nodeid``, which
    pytest 9 no longer reads.)"""
    from xdist.scheduler import LoadScopeScheduling

    root = config.rootpath

    class SharedFixtureScheduling(LoadScopeScheduling):
        def _split_scope(self, nodeid: str) -> str:
            path = nodeid.split("::", 1)[0]
            return path if shares_a_module_fixture(str(root / path)) else nodeid

    return SharedFixtureScheduling(config, log)


def pytest_collection_modifyitems(config, items):
    """The files that run on one worker go first, so no long one starts last and holds up the
    end of the run (the order is the same in every worker: xdist checks it)."""
    items.sort(key=lambda item: not shares_a_module_fixture(str(item.path)))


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
