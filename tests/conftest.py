"""Shared test fixtures: example robots and isolated ROS 2 domains (helpers: support.py)."""

from __future__ import annotations

import pytest
import support
from support import EXAMPLES, domain_lock

from tol_controller.body import Body, load_body, resolve_robot_file


@pytest.hookimpl(tryfirst=True)
def pytest_collection_modifyitems(config, items):
    """Under pytest-xdist (``--dist loadgroup``, what scripts/test runs), a test file whose
    tests share a module-scoped fixture -- recorded runs, a reference experiment -- runs on one
    worker, so the fixture is built once, not once per worker; every other test is handed out
    alone. Those files go first, so no long one starts last and holds up the end of the run."""
    def shares_a_module_fixture(item) -> bool:
        info = getattr(item, "_fixtureinfo", None)
        return info is not None and any(
            defs[-1].scope == "module" for defs in info.name2fixturedefs.values() if defs)

    grouped = {item.module.__name__ for item in items
               if hasattr(item, "module") and shares_a_module_fixture(item)}
    for item in items:
        if not config.pluginmanager.hasplugin("xdist"):
            break
        if hasattr(item, "module") and item.module.__name__ in grouped:
            item.add_marker(pytest.mark.xdist_group(item.module.__name__))
    items.sort(key=lambda item: getattr(item, "module", None) is None
               or item.module.__name__ not in grouped)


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
