"""The architecture holds: each layer imports only what it says it does, downward only.

Every module is imported in a fresh interpreter and ``sys.modules`` is checked afterwards, so a
test fails the moment a pure module (genomes, optimisers, the run, the bag format, the analysis)
pulls in rclpy or pybullet, directly or through another module. The bag reader and the analysis
must not need the tol_msgs Python package either: a bag copied to a laptop reads anywhere.

The order of the layers is checked on the source (``ast``: every import statement, those inside
functions included, since an import put off until a call is still a dependency): a module
imports only from its own layer or the layers below it (LAYERS); no two modules of the project
import each other, even through others (no import cycle); and no function outside the figure
code is longer than MAX_FUNCTION_LINES.
"""

from __future__ import annotations

import ast
import json
import subprocess
import sys
from functools import cache
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[2] / "ros_ws" / "src"

NO_ROS_NO_PHYSICS = (
    "tol_controller.body", "tol_controller.brain", "tol_controller.cpg",
    "tol_controller.steering", "tol_controller.controller", "tol_controller.limits",
    "tol_controller.parameters", "tol_controller.servo_model", "tol_controller.msg_schema",
    "tol_controller.yaml_files",
    "tol_controller.throttle", "tol_controller.frames", "tol_controller.processes",
    "tol_sim.outcome", "tol_sim.requests", "tol_sim.foxglove_graph",
    "tol_sim.foxglove_layout", "tol_hardware.calibration", "tol_hardware.pca9685",
    "tol_hardware.servo", "tol_evolution.ros.live_progress", "tol_evolution.ros.view",
    "tol_hardware.guard",
    "tol_hardware.backends", "tol_hardware.calibrate", "tol_hardware.robot_folder",
    "tol_hardware.twin.registers", "tol_hardware.twin.camera", "tol_hardware.trial.plan",
    "tol_hardware.trial.figure",
    "tol_evolution.genome.genes", "tol_evolution.genome.cppn", "tol_evolution.genome.decode",
    "tol_evolution.genome.grid",
    "tol_evolution.optim.ea", "tol_evolution.optim.revde", "tol_evolution.results.scores",
    "tol_evolution.run.config", "tol_evolution.run.fitness", "tol_evolution.run.descriptors",
    "tol_evolution.run.assessment", "tol_evolution.run.scheduler",
    "tol_evolution.run.evolution",
    "tol_evolution.bag.records", "tol_evolution.bag.recorder", "tol_evolution.bag.reader",
    "tol_evolution.cli.terminal", "tol_evolution.cli.experiment", "tol_evolution.cli.describe",
    "tol_evolution.cli.build_sheet", "tol_evolution.cli.export",
    "tol_analysis.runs", "tol_analysis.stat_tools", "tol_analysis.stats", "tol_analysis.claims",
    "tol_analysis.figures", "tol_analysis.report", "tol_analysis.analyze",
    "tol_analysis.threeway", "tol_analysis.threeway_figures", "tol_analysis.threeway_report",
    "tol_tracking.aruco", "tol_tracking.images", "tol_tracking.marker_image",
    "tol_tracking.sources", "tol_tracking.frame_rate",
)
# Read bags without the generated message package (the schema is in the bag); and the
# helpers below the nodes (limits, parameters, servo model, request checks, PCA9685 counts,
# terminal) need no messages either.
NO_MESSAGE_PACKAGE = (
    "tol_controller.limits", "tol_controller.parameters", "tol_controller.servo_model",
    "tol_controller.yaml_files", "tol_controller.throttle", "tol_controller.processes",
    "tol_sim.requests",
    "tol_sim.foxglove_graph", "tol_sim.foxglove_layout", "tol_hardware.pca9685",
    "tol_evolution.ros.live_progress", "tol_evolution.cli.terminal",
    "tol_evolution.cli.build_sheet", "tol_evolution.cli.export",
    "tol_sim.outcome", "tol_evolution.results.scores", "tol_evolution.run.evolution",
    "tol_evolution.bag.records", "tol_evolution.bag.reader",
    "tol_analysis.runs", "tol_analysis.stat_tools", "tol_analysis.stats", "tol_analysis.claims",
    "tol_analysis.figures", "tol_analysis.report", "tol_analysis.analyze",
    "tol_analysis.threeway", "tol_analysis.threeway_figures", "tol_analysis.threeway_report",
)
FORBIDDEN = ("rclpy", "pybullet")


# Imports in a fresh interpreter cost a second or more each (numpy, scipy, matplotlib, OpenCV):
# one interpreter loads those libraries -- allowed in every layer, and checked to pull in
# nothing forbidden -- and forks a child per module, which imports it and reports sys.modules.
# A child starts from a clean copy of the parent, so each module is still imported alone.
_ALLOWED_EVERYWHERE = ("numpy", "scipy.stats", "scipy.integrate", "scipy.spatial",
                       "sklearn.neighbors", "yaml", "matplotlib", "matplotlib.pyplot", "mcap",
                       "mcap_ros2.decoder", "cv2", "PIL.Image")
_FORK_SERVER = """
import importlib, json, os, sys
import matplotlib
matplotlib.use("Agg")
for lib in json.loads(sys.argv[1]):
    try:
        importlib.import_module(lib)
    except ImportError:
        pass
def top_level():
    return sorted({m.split(".")[0] for m in sys.modules})
report = {"": top_level()}
for module in json.loads(sys.argv[2]):
    read, write = os.pipe()
    pid = os.fork()
    if pid == 0:
        os.close(read)
        try:
            importlib.import_module(module)
            out = {"loaded": top_level()}
        except BaseException as exc:
            out = {"error": f"{type(exc).__name__}: {exc}"}
        os.write(write, json.dumps(out).encode())
        os._exit(0)
    os.close(write)
    with os.fdopen(read) as pipe:
        report[module] = json.loads(pipe.read() or '{"error": "the child died"}')
    os.waitpid(pid, 0)
print(json.dumps(report))
"""
_CONTROLS = ("tol_sim.world", "tol_evolution.ros.workers", "tol_controller.messages")


@pytest.fixture(scope="module")
def loaded_after_import() -> dict[str, set[str]]:
    """Top-level package names in sys.modules after importing each module alone, for every
    module this file checks (keyed by module name; "" is what the fork server preloaded)."""
    modules = sorted({*NO_ROS_NO_PHYSICS, *NO_MESSAGE_PACKAGE, *_CONTROLS})
    proc = subprocess.run([sys.executable, "-c", _FORK_SERVER, json.dumps(_ALLOWED_EVERYWHERE),
                           json.dumps(modules)], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    report = json.loads(proc.stdout.strip().splitlines()[-1])
    preloaded = set(report.pop(""))
    assert not preloaded & {*FORBIDDEN, "tol_msgs"}, "the preloaded libraries pull in ROS"
    errors = {m: r["error"] for m, r in report.items() if "error" in r}
    assert not errors, f"importing failed: {errors}"
    return {m: set(r["loaded"]) for m, r in report.items()}


@pytest.mark.parametrize("module", NO_ROS_NO_PHYSICS)
def test_pure_modules_import_neither_rclpy_nor_pybullet(module, loaded_after_import):
    loaded = loaded_after_import[module]
    assert not loaded & set(FORBIDDEN), f"{module} pulls in {sorted(loaded & set(FORBIDDEN))}"
    if module in NO_MESSAGE_PACKAGE:
        assert "tol_msgs" not in loaded, f"{module} needs the tol_msgs Python package"


def test_the_check_sees_a_module_that_does_import_them(loaded_after_import):
    """The check itself can fail: the simulator and the ROS layer do load them."""
    assert "pybullet" in loaded_after_import["tol_sim.world"]
    assert "rclpy" in loaded_after_import["tol_evolution.ros.workers"]
    assert "tol_msgs" in loaded_after_import["tol_controller.messages"]


def test_status_codes_and_event_kinds_are_the_messages_constants():
    from tol_msgs.msg import RunEvent, TrialResult

    from tol_evolution.bag import records
    from tol_sim import outcome

    assert outcome.STATUS_CODES == {"ok": TrialResult.STATUS_OK,
                                    "unstable": TrialResult.STATUS_UNSTABLE,
                                    "invalid": TrialResult.STATUS_INVALID}
    kinds = {v for k, v in vars(RunEvent).items() if k.startswith("KIND_")}
    assert set(records.EVENT_KINDS) == kinds


# --- the order of the layers ---------------------------------------------------------------
# Each layer and the layers right below it; "lower" is everything reachable from there. A
# module's layer is the longest key that is a prefix of its name. tol_evolution's layers, lowest
# first: genome and optim side by side (the optimisers know nothing of genomes: the EA is handed
# callables), results (what assessing robots produces: trial keys, scores, robot results), bag
# (the records and the MCAP format), run (the run, its configs, assessment and scheduler), ros
# (the ROS backend and node), cli (the executables). tol_analysis reads bags and uses the run's
# configs, fitness and replay: it sits on run, beside ros and cli (its command, analyze, on top
# of cli), and nothing in tol_evolution imports it.
LAYERS: dict[str, tuple[str, ...]] = {
    "tol_controller": (),
    "tol_sim": ("tol_controller",),
    "tol_hardware": ("tol_controller",),
    # The digital twin of a desk (PyBullet for the world, OpenCV for the camera) and the
    # physical trial (scored and compared with the simulation): tools around the robot's
    # software, which nothing on the robot imports.
    "tol_hardware.twin": ("tol_hardware", "tol_sim", "tol_tracking"),
    "tol_hardware.trial": ("tol_hardware", "tol_evolution.run"),
    "tol_tracking": ("tol_controller",),
    "tol_evolution.genome": ("tol_controller",),
    "tol_evolution.optim": ("tol_controller",),
    "tol_evolution.results": ("tol_evolution.genome", "tol_evolution.optim", "tol_sim"),
    "tol_evolution.bag": ("tol_evolution.results",),
    "tol_evolution.run": ("tol_evolution.bag",),
    "tol_evolution.ros": ("tol_evolution.run",),
    "tol_evolution.cli": ("tol_evolution.ros",),
    "tol_analysis": ("tol_evolution.run",),
    # The analysis's command: the library below it and the commands' manners (cli/terminal.py).
    "tol_analysis.analyze": ("tol_analysis", "tol_evolution.cli"),
}
# --- function length ------------------------------------------------------------------------
MAX_FUNCTION_LINES = 80
# Figure code draws one panel after another (axes, labels, legends): a long function there is
# a list of drawing calls, not tangled logic. These modules alone may exceed the limit.
FIGURE_MODULES = ("tol_analysis.figures", "tol_analysis.plotting", "tol_analysis.robot_figures")


@cache
def project_modules() -> dict[str, Path]:
    """Every module of the project's packages (ros_ws/src/PKG/PKG/...) by dotted name."""
    modules = {}
    for package in sorted(p for p in SRC.iterdir() if (p / p.name).is_dir()):
        for path in sorted((package / package.name).rglob("*.py")):
            parts = list(path.relative_to(package).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts.pop()
            modules[".".join(parts)] = path
    return modules


@cache
def parsed(module: str) -> ast.Module:
    path = project_modules()[module]
    return ast.parse(path.read_text(), filename=str(path))


def project_imports(module: str, modules: dict[str, Path] | None = None
                    ) -> list[tuple[str, int]]:
    """(imported project module, line) of every import statement in ``module``: ``from a
    import b`` is a.b when that is a module, else a; relative imports resolved."""
    modules = project_modules() if modules is None else modules
    is_package = modules[module].name == "__init__.py"
    found = []
    for node in ast.walk(parsed(module)):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                here = module.split(".") if is_package else module.split(".")[:-1]
                here = here[:len(here) - node.level + 1]
                base = ".".join([*here, base] if base else here)
            names = [f"{base}.{a.name}" if f"{base}.{a.name}" in modules else base
                     for a in node.names]
        else:
            continue
        found += [(name, node.lineno) for name in names if name in modules]
    return found


def import_graph() -> dict[str, set[str]]:
    return {m: {name for name, _ in project_imports(m)} for m in project_modules()}


def layer_of(module: str) -> str | None:
    keys = [k for k in LAYERS if module == k or module.startswith(k + ".")]
    return max(keys, key=len, default=None)


def below(layer: str) -> set[str]:
    """The layers ``layer`` may import: itself and everything below it."""
    seen, todo = {layer}, [layer]
    while todo:
        for lower in LAYERS[todo.pop()]:
            if lower not in seen:
                seen.add(lower)
                todo.append(lower)
    return seen


def layer_problems(imports: dict[str, list[tuple[str, int]]]) -> list[str]:
    """What breaks the order: a module without a layer that imports the project, or an import
    of a layer that is not the module's own or below it (module:line, what, both layers)."""
    problems = []
    for module, found in sorted(imports.items()):
        layer = layer_of(module)
        if layer is None:
            if found:
                problems.append(f"{module} has no layer in LAYERS but imports "
                                f"{found[0][0]}: give its package a layer")
            continue
        for name, line in found:
            other = layer_of(name)
            if other not in below(layer):
                problems.append(f"{module}:{line} imports {name}: layer {other} is not below "
                                f"{layer}")
    return problems


def import_cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """One cycle (a, b, ..., a) through each group of modules that import one another
    (Tarjan's strongly connected components, then a shortest way back inside each)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    groups: list[set[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            group = set()
            while True:
                w = stack.pop()
                group.add(w)
                if w == v:
                    break
            if len(group) > 1 or v in graph.get(v, ()):
                groups.append(group)

    for v in sorted(graph):
        if v not in index:
            visit(v)
    cycles = []
    for group in groups:
        start = min(group)
        paths = {w: [start, w] for w in sorted(graph[start] & group)}
        frontier = list(paths)
        while start not in paths:
            nxt = []
            for v in frontier:
                for w in sorted(graph[v] & group):
                    if w not in paths:
                        paths[w] = [*paths[v], w]
                        nxt.append(w)
            frontier = nxt
        cycles.append(paths[start])
    return sorted(cycles)


def test_every_module_imports_only_its_own_layer_or_lower_ones():
    imports = {m: project_imports(m) for m in project_modules()}
    problems = layer_problems(imports)
    assert not problems, "imports against the layer order:\n" + "\n".join(problems)


def test_the_layer_check_names_an_import_from_a_higher_layer():
    """The check itself can fail: a bag module importing the run is named, with its line."""
    problems = layer_problems({
        "tol_evolution.bag.records": [("tol_evolution.run.assessment", 26),
                                      ("tol_evolution.results.scores", 27)],
        "tol_evolution.run.evolution": [("tol_evolution.bag.records", 3)],
        "tol_newpackage.thing": [("tol_controller.body", 1)],
    })
    assert problems == [
        "tol_evolution.bag.records:26 imports tol_evolution.run.assessment: layer "
        "tol_evolution.run is not below tol_evolution.bag",
        "tol_newpackage.thing has no layer in LAYERS but imports tol_controller.body: give its "
        "package a layer"]


def test_every_layer_lies_above_the_ones_it_names_and_none_above_itself():
    for layer, lower in LAYERS.items():
        assert all(name in LAYERS for name in lower), layer
        assert not any(layer in below(name) for name in lower), f"{layer} is in a loop"
    assert below("tol_evolution.cli") >= {"tol_evolution.genome", "tol_evolution.bag",
                                          "tol_sim", "tol_controller"}
    assert "tol_analysis" not in below("tol_evolution.cli")
    assert "tol_evolution.genome" not in below("tol_evolution.optim")
    assert not below("tol_analysis") & {"tol_evolution.ros", "tol_evolution.cli"}
    assert "tol_analysis.analyze" not in below("tol_evolution.cli")


def test_no_module_of_the_project_imports_itself_through_others():
    cycles = import_cycles(import_graph())
    for cycle in cycles:
        print("import cycle: " + " -> ".join(cycle))
    assert not cycles, "import cycles:\n" + "\n".join(" -> ".join(c) for c in cycles)


def test_the_cycle_check_finds_a_cycle_through_three_modules():
    graph = {"a": {"b"}, "b": {"c", "d"}, "c": {"a"}, "d": set(), "e": {"e"}}
    assert import_cycles(graph) == [["a", "b", "c", "a"], ["e", "e"]]
    assert import_cycles({"a": {"b"}, "b": set()}) == []


def functions(tree: ast.AST, prefix: str = ""):
    """(qualified name, def node) of every function and method in ``tree``, nested ones too."""
    for node in ast.iter_child_nodes(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            name = f"{prefix}{node.name}"
            if not isinstance(node, ast.ClassDef):
                yield name, node
            yield from functions(node, name + ".")
        else:
            yield from functions(node, prefix)


def long_functions(module: str, limit: int = MAX_FUNCTION_LINES) -> list[str]:
    """The functions (and methods) of a module longer than ``limit`` lines, counted from their
    def to their last line: module.qualified name (line): length."""
    return [f"{module}.{name} (line {node.lineno}): {node.end_lineno - node.lineno + 1} lines"
            for name, node in functions(parsed(module))
            if node.end_lineno - node.lineno + 1 > limit]


def test_no_function_outside_the_figure_code_is_longer_than_80_lines():
    assert all(m in project_modules() for m in FIGURE_MODULES), "a figure module moved"
    found = [f for m in project_modules() if m not in FIGURE_MODULES for f in long_functions(m)]
    assert not found, (f"functions over {MAX_FUNCTION_LINES} lines (cut them into named "
                       f"steps):\n" + "\n".join(found))


def test_the_length_check_counts_a_function_from_its_def_to_its_last_line():
    """The check itself can fail: a method one line over the limit is named, not one at it."""
    tree = parsed("tol_evolution.run.scheduler")
    run = dict(functions(tree))["Scheduler.run"]
    length = run.end_lineno - run.lineno + 1
    assert any(f.startswith("tol_evolution.run.scheduler.Scheduler.run (")
               for f in long_functions("tol_evolution.run.scheduler", length - 1))
    assert not any(f.startswith("tol_evolution.run.scheduler.Scheduler.run (")
                   for f in long_functions("tol_evolution.run.scheduler", length))
