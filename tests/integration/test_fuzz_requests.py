"""Seeded fuzz of the sim node's run_trials service: one worker (live:=false), one good request
kept as the reference, then ~200 malformed requests -- the issue cases and random field
mutations of the good one.

Every malformed request must come back within CALL_TIMEOUT with ok = false, no results and a
non-empty error shorter than MAX_ERROR characters; a mutation that happens to stay valid must
come back ok = true with one sane result per brain and target (counted apart). After every
GOOD_EVERY requests and at the end the good request is sent again: its results must equal the
first response bit for bit (paths, path length, simulated time, status), and the node must
still be alive. A timeout is a hang, a dead node a crash: both fail the test. The tally is
printed (``pytest -s``).

Every refusal is shorter than MAX_ERROR, even for a huge bad value (bug B1 of
tests/unit/test_fuzz_inputs.py, fixed: refusals once repeated it unabridged).
"""

from __future__ import annotations

import copy
import math
import time
from collections import Counter
from dataclasses import dataclass

import numpy as np
import pytest
from geometry_msgs.msg import Point
from rosproc import client, nodes, trials_request
from support import chain_tree
from tol_msgs.msg import Module
from tol_msgs.srv import RunTrials

from tol_controller.body import (
    MAX_HINGES,
    MAX_MODULES,
    load_body,
    parse_body,
    resolve_robot_file,
)

pytestmark = pytest.mark.ros

SEED = 2026
CALL_TIMEOUT = 30.0      # s per call: longer is a hang
MAX_ERROR = 500          # characters of a refusal's error
GOOD_EVERY = 20          # bad requests between two checks of the good request
RANDOM_CASES = 150
HUGE = 100_000           # characters of a huge string
GOOD_TARGET = (3.0, 4.0)
INT32 = (-(2**31), 2**31 - 1)
UINT32_MAX = 2**32 - 1
NAN, INF = math.nan, math.inf
LIMIT = RunTrials.Response.REFUSED_LIMIT   # beyond a worker's limits: another may serve it


@dataclass
class Case:
    label: str
    request: RunTrials.Request
    must_fail: bool = True           # False: a random mutation that may stay valid
    words: tuple[str, ...] = ()      # what the error must name
    # The refusal a hand-picked case must get: the request cannot be simulated by any worker,
    # or it is beyond this worker's limits (another worker may serve it). Never FAILED: that
    # is an error the checks before the trials missed.
    refusal: int = RunTrials.Response.REFUSED_INVALID


def make_request(body, brains, targets, duration=2.0, rid="fuzz") -> RunTrials.Request:
    return trials_request(body, brains, targets, float(duration), rid)


def chain(n: int, kind: str = "brick") -> list[Module]:
    """The core and a straight chain of ``n`` modules on its front face, flattened."""
    return [Module(parent=-1, type="core")] + [
        Module(parent=k, face="front", type=kind) for k in range(n)]


def fingerprint(resp) -> list[tuple]:
    """What must not change between two answers to the same request (wall time aside)."""
    return [(r.id, r.brain_index, r.target.x, r.target.y, r.status, r.error, r.sample_period,
             r.path_length, r.sim_time, r.worker,
             np.array([(s.t, s.x, s.y, s.heading) for s in r.path], dtype=float).tobytes())
            for r in resp.results]


def issue_cases(good) -> list[Case]:
    """The hand-picked cases: each limit and each kind of malformed field."""
    cases: list[Case] = []

    def bad(label, edit, words=(), refusal=RunTrials.Response.REFUSED_INVALID):
        req = good()
        edit(req.request)
        cases.append(Case(label, req, True, words, refusal))

    _body_cases(bad)
    _brain_cases(bad)
    _request_cases(bad)
    return cases


def _body_cases(bad) -> None:
    """Durations, then the body: its size, its module types, faces, parents, rotations."""
    for d in (1e307, 7.5e305, 1e9, 3600.001):
        bad(f"duration {d!r}", lambda r, d=d: setattr(r, "duration", d),
            ("more than max_duration (3600 s)",), LIMIT)
    for d in (NAN, INF, -INF, -1.0, 0.0, -0.0, -5e-324):
        bad(f"duration {d!r}", lambda r, d=d: setattr(r, "duration", d),
            ("duration: must be a finite number > 0",))
    bad("128 hinges", lambda r: setattr(r.body, "modules", chain(MAX_HINGES + 1, "hinge")),
        (f"more than {MAX_HINGES} hinges",))
    bad("300 hinges", lambda r: setattr(r.body, "modules", chain(300, "hinge")),
        (f"more than {MAX_HINGES} hinges",))
    for n in (MAX_MODULES, 500, 1000, 5000):
        bad(f"chain of {n}", lambda r, n=n: setattr(r.body, "modules", chain(n)),
            (f"more than {MAX_MODULES} modules",))
    bad("201 modules in four arms", lambda r: setattr(r.body, "modules", [
        Module(parent=-1, type="core")] + [
        Module(parent=0 if k < 4 else k - 3, face=("front", "back", "left", "right")[k % 4]
               if k < 4 else "front", type="brick") for k in range(204)]),
        (f"more than {MAX_MODULES} modules",))
    for t in ("wheel", "", "Core", "HINGE", "hinge ", "\u00e9", "core"):
        bad(f"module type {t!r}", lambda r, t=t: setattr(r.body.modules[1], "type", t),
            ("exactly one core" if t == "core" else "type",))
    # A ROS string ends at its first NUL: "brick\x00" arrives as "brick", and the hinge that
    # became a brick leaves the brain with a joint the body lacks.
    bad("module type 'brick\\x00'", lambda r: setattr(r.body.modules[1], "type", "brick\x00"),
        ("joint_front",))
    for f in ("", "top", "FRONT", "front ", "back\n"):
        bad(f"face {f!r}", lambda r, f=f: setattr(r.body.modules[1], "face", f), ("face",))
    bad("left face of a hinge", lambda r: setattr(r.body.modules[5], "face", "left"),
        ("hinge has no face",))
    for p in (-1, -2, INT32[0], INT32[1], 1, 2, 8, 9):   # modules[1]: parent must be 0
        bad(f"parent {p}", lambda r, p=p: setattr(r.body.modules[1], "parent", p),
            ("modules[1].parent",))
    bad("cycle 1 <-> 2", lambda r: (setattr(r.body.modules[1], "parent", 2),
                                    setattr(r.body.modules[2], "parent", 1)), ("parent",))
    bad("self parent", lambda r: setattr(r.body.modules[3], "parent", 3), ("parent",))
    bad("core not first", lambda r: setattr(r.body, "modules", list(reversed(r.body.modules))),
        ("modules[0]",))
    bad("core with a parent", lambda r: setattr(r.body.modules[0], "parent", 0),
        ("modules[0]",))
    bad("no modules", lambda r: setattr(r.body, "modules", []), ("core",))
    bad("only bricks", lambda r: setattr(r.body, "modules", [Module(parent=-1, type="brick")]),
        ("core",))
    bad("two modules on one face", lambda r: r.body.modules.append(
        Module(parent=0, face="front", type="brick")), ("used twice",))
    bad("loop into the core's cell", lambda r: setattr(r.body, "modules", [
        Module(parent=-1, type="core"), Module(parent=0, face="front", type="brick"),
        Module(parent=1, face="left", type="brick"), Module(parent=2, face="left", type="brick"),
        Module(parent=3, face="left", type="brick")]), ("two modules in one cell",))
    for rot in (45, -90, 360, 1, INT32[0], INT32[1]):
        bad(f"rotation {rot}", lambda r, rot=rot: setattr(r.body.modules[1], "rotation", rot),
            ("rotation",))
    for rot in (90, 180, -1, INT32[1]):
        bad(f"core rotation {rot}", lambda r, rot=rot: setattr(r.body.modules[0], "rotation",
                                                               rot), ("core cannot be rotated",))


def _brain_cases(bad) -> None:
    """Brains: weight counts, weights that are not finite, pairs, joints."""
    for n in (0, 3, 5, 10000):
        bad(f"{n} internal weights", lambda r, n=n: setattr(r.brains[0], "internal", [0.1] * n),
            ("brains[0]",))
    for n in (0, 5, 7):
        bad(f"{n} coupling weights", lambda r, n=n: setattr(r.brains[0], "coupling", [0.1] * n),
            ("brains[0]",))
    for field in ("internal", "coupling"):
        for k, v in ((0, NAN), (1, INF), (2, -INF), (3, NAN)):
            bad(f"{field}[{k}] = {v}", lambda r, f=field, k=k, v=v: getattr(
                r.brains[0], f).__setitem__(k, v), ("finite",))
    for first, second in (([4, 0, 0, 1, 1, 2], None), ([UINT32_MAX] * 6, None),
                          ([1, 0, 0, 1, 1, 2], [0, 2, 3, 2, 3, 3]), ([0] * 6, [1] * 6),
                          ([0, 0], [1, 2])):
        def edit(r, first=first, second=second):
            r.brains[0].pair_first = first
            if second is not None:
                r.brains[0].pair_second = second
        bad(f"pairs {first} {second}", edit, ("brains[0]",))
    bad("joints reversed", lambda r: setattr(r.brains[0], "joints",
                                             list(reversed(r.brains[0].joints))), ("order",))
    bad("joints renamed", lambda r: r.brains[0].joints.__setitem__(0, "joint_wheel"),
        ("joint_wheel",))
    bad("no joints", lambda r: setattr(r.brains[0], "joints", []), ("brains[0]",))


def _request_cases(bad) -> None:
    """The request: counts beyond the limits, none at all, targets not finite, huge values."""
    bad("1001 brains", lambda r: setattr(r, "brains", list(r.brains) * 1001),
        ("more than max_brains (1000)",), LIMIT)
    bad("101 targets", lambda r: setattr(r, "targets", list(r.targets) * 101),
        ("more than max_targets (100)",), LIMIT)
    bad("no brains", lambda r: setattr(r, "brains", []), ("no brains",))
    bad("no targets", lambda r: setattr(r, "targets", []), ("no targets",))
    bad("100 x 100 x 10 s", lambda r: (setattr(r, "brains", list(r.brains) * 100),
                                       setattr(r, "targets", list(r.targets) * 100),
                                       setattr(r, "duration", 10.0)),
        ("max_request_seconds",), LIMIT)
    for x, y in ((NAN, 0.0), (0.0, INF), (-INF, -INF), (NAN, NAN)):
        bad(f"target ({x}, {y})", lambda r, x=x, y=y: setattr(r, "targets", [Point(x=x, y=y)]),
            ("targets[0]: must be finite",))
    bad("second target nan", lambda r: r.targets.append(Point(x=NAN)), ("targets[1]",))
    # Huge strings: the id is cut to 80 characters in the error.
    bad("huge id, bad duration", lambda r: (setattr(r, "id", "i" * HUGE),
                                            setattr(r, "duration", -1.0)), ("duration",))
    # Huge values in a request (bug B1, fixed): the error names them, cut short.
    bad("huge module type", lambda r: setattr(r.body.modules[1], "type", "t" * HUGE),
        ("type",))
    bad("huge face", lambda r: setattr(r.body.modules[1], "face", "f" * HUGE), ("face",))
    bad("huge joint name", lambda r: r.brains[0].joints.__setitem__(0, "j" * HUGE),
        ("brains[0]",))
    bad("10000 extra joints", lambda r: (
        setattr(r.brains[0], "joints", list(r.brains[0].joints) + [f"j{k}" for k in
                                                                   range(10000)]),
        setattr(r.brains[0], "internal", [0.1] * 10004)), ("brains[0]",))
    bad("huge body name, wrong brain", lambda r: (
        setattr(r.body, "name", "n" * HUGE),
        r.brains[0].joints.__setitem__(0, "joint_wheel")), ("brains[0]",))


def valid_extremes(good) -> list[Case]:
    """Requests at the edge that are valid: they must be answered ok."""
    out = []
    for label, edit in [
        ("huge id", lambda r: setattr(r, "id", "i" * HUGE)),
        ("huge body name", lambda r: setattr(r.body, "name", "n" * HUGE)),
        ("tiny duration", lambda r: setattr(r, "duration", 5e-324)),
        ("far targets", lambda r: setattr(r, "targets", [Point(x=1e308, y=-1e308),
                                                         Point(x=-1e308, y=1e308)])),
        ("huge finite weights (rk4 refuses per trial)", lambda r: setattr(
            r.brains[0], "internal", [1e308, -1e308, 1e308, 5e-324])),
        ("bricks rolled 180 (the same joints)", lambda r: [
            setattr(m, "rotation", 180) for m in r.body.modules if m.type == "brick"]),
    ]:
        req = good()
        edit(req.request)
        out.append(Case(label, req, must_fail=False))
    # The largest bodies allowed, for half a second: PyBullet's 128 links (~2 s of wall time
    # here), and 200 modules (the chain falls through the ground: status unstable).
    from support import random_brain

    for label, tree in [(f"{MAX_HINGES} hinges", chain_tree(MAX_HINGES, "hinge")),
                        (f"{MAX_MODULES} modules", chain_tree(MAX_MODULES - 1, "brick"))]:
        big = parse_body(tree, name=label)
        out.append(Case(label, make_request(big, [random_brain(big, 1, 0.1)], [GOOD_TARGET],
                                            0.5), must_fail=False))
    return out


def random_cases(good, rng: np.random.Generator, n: int) -> list[Case]:
    """``n`` requests with 1-3 random field mutations of the good one (they may stay valid;
    a valid one runs at most 3 brains x 3 targets x 2 s)."""
    floats = [NAN, INF, -INF, 0.0, -0.0, 5e-324, 1e-300, 1.0, -1.0, 1e10, 1e308, -1e308]
    durations = [NAN, INF, -INF, -1.0, 0.0, -0.0, 1e307, 1e9, 3600.5, 5e-324, 0.1, 1.0, 2.0]
    ints = [INT32[0], -2, -1, 0, 1, 2, 3, 4, 5, 8, 9, 45, 90, 180, 270, 360, INT32[1]]
    faces = ["front", "back", "left", "right", "", "top", "Front", "\u00e9"]
    types = ["core", "brick", "hinge", "wheel", "", "Hinge", "hinge\x00"]
    joint_names = ["joint_front", "joint_back", "joint_left", "joint_right", "joint_x", ""]
    cases = []
    for k in range(n):
        req = good()
        r = req.request
        done = []
        for _ in range(int(rng.integers(1, 4))):
            op = int(rng.integers(16))
            mods = r.body.modules
            m = mods[rng.integers(len(mods))] if len(mods) else None
            brain = r.brains[rng.integers(len(r.brains))] if len(r.brains) else None
            if op == 0:
                r.duration = float(rng.choice(durations))
            elif op == 1 and m is not None:
                m.parent = int(rng.choice(ints))
            elif op == 2 and m is not None:
                m.face = str(rng.choice(faces))
            elif op == 3 and m is not None:
                m.type = str(rng.choice(types))
            elif op == 4 and m is not None:
                m.rotation = int(rng.choice(ints))
            elif op == 5 and len(mods):
                del mods[int(rng.integers(len(mods)))]
            elif op == 6:
                mods.append(Module(parent=int(rng.integers(-1, len(mods) + 1)),
                                   face=str(rng.choice(faces)), type=str(rng.choice(types)),
                                   rotation=int(rng.choice([0, 90, 180, 270, 45]))))
            elif op == 7 and len(mods) > 1:
                i, j = (int(v) for v in rng.integers(len(mods), size=2))
                mods[i], mods[j] = mods[j], mods[i]
            elif op == 8 and brain is not None and len(brain.internal):
                brain.internal[int(rng.integers(len(brain.internal)))] = float(rng.choice(floats))
            elif op == 9 and brain is not None and len(brain.coupling):
                brain.coupling[int(rng.integers(len(brain.coupling)))] = float(rng.choice(floats))
            elif op == 10 and brain is not None and len(brain.joints):
                brain.joints[int(rng.integers(len(brain.joints)))] = str(rng.choice(joint_names))
            elif op == 11 and brain is not None and len(brain.pair_first):
                side = brain.pair_first if rng.integers(2) else brain.pair_second
                side[int(rng.integers(len(side)))] = int(rng.choice([0, 1, 2, 3, 4, UINT32_MAX]))
            elif op == 12 and brain is not None:
                seq = ("internal", "coupling", "pair_first", "joints")[rng.integers(4)]
                values = list(getattr(brain, seq))
                if values and rng.integers(2):
                    values.pop()
                else:
                    values.append(values[0] if values else 0)
                setattr(brain, seq, values)
            elif op == 13:
                target = r.targets[int(rng.integers(len(r.targets)))] if len(r.targets) else None
                if target is not None:
                    setattr(target, ("x", "y")[rng.integers(2)], float(rng.choice(floats)))
            elif op == 14:
                count = int(rng.choice([0, 1, 2, 3, 101]))
                r.targets = [Point(x=float(rng.normal(0, 5)), y=float(rng.normal(0, 5)))
                             for _ in range(count)]
            else:
                r.brains = [copy.deepcopy(r.brains[0]) for _ in range(
                    int(rng.choice([0, 1, 2, 3, 1001])))] if len(r.brains) else []
            done.append(op)
        cases.append(Case(f"random {k} (ops {done})", req, must_fail=False))
    return cases


def check_answer(case: Case, resp) -> str:
    """'' if the answer is what the case must get."""
    if not resp.ok:
        if list(resp.results):
            return "refused, yet results came back"
        if not resp.error.strip():
            return "refused with an empty error"
        if len(resp.error) >= MAX_ERROR:
            return f"an error of {len(resp.error)} characters: {resp.error[:200]!r}..."
        if len(resp.error) > 2100:
            return f"an error of {len(resp.error)} characters (the node cuts at 2000)"
        missing = [w for w in case.words if w not in resp.error]
        if missing:
            return f"the error does not name {missing}: {resp.error[:300]!r}"
        kinds = {RunTrials.Response.REFUSED_INVALID, RunTrials.Response.REFUSED_LIMIT}
        if resp.refusal not in kinds or (case.must_fail and resp.refusal != case.refusal):
            return (f"refusal {resp.refusal} ({resp.error[:200]!r}), expected "
                    f"{case.refusal if case.must_fail else sorted(kinds)}")
        return ""
    if case.must_fail:
        return "accepted, but it must be refused"
    req = case.request.request
    if len(resp.results) != len(req.brains) * len(req.targets):
        return f"{len(resp.results)} results for {len(req.brains)} x {len(req.targets)}"
    for r in resp.results:
        path = np.array([(s.t, s.x, s.y, s.heading) for s in r.path], dtype=float)
        if r.status not in (0, 1, 2) or not np.isfinite(path).all():
            return f"a result with status {r.status} and a path that is not finite"
    return ""


@pytest.mark.slow
def test_fuzzed_requests_are_refused_clearly_and_the_worker_keeps_its_answers(ros_domain):
    from support import random_brain

    body = load_body(resolve_robot_file("spider"))
    brain = random_brain(body, 1)

    def good() -> RunTrials.Request:
        return make_request(body, [brain], [GOOD_TARGET], 2.0)

    cases = issue_cases(good) + valid_extremes(good) + random_cases(
        good, np.random.default_rng(SEED), RANDOM_CASES)
    tally: Counter = Counter()
    problems: list[str] = []
    slowest = (0.0, "")
    start = time.monotonic()
    with nodes(ros_domain, ("tol_sim", "sim_node", "--ros-args", "-r", "__ns:=/fuzz",
                            "-p", "live:=false")) as (sim,), client(ros_domain) as c:
        cli = c.node.create_client(RunTrials, "/fuzz/run_trials")
        first = c.call(cli, good(), timeout=60.0)
        assert first.ok, first.error
        assert len(first.results) == 1 and first.results[0].status == 0
        reference = fingerprint(first)

        def good_again(after: str) -> None:
            resp = c.call(cli, good(), timeout=CALL_TIMEOUT)
            tally["good repeats"] += 1
            if not resp.ok or fingerprint(resp) != reference:
                problems.append(f"after {after}: the good request got a different answer "
                                f"(ok {resp.ok}, error {resp.error[:200]!r})")

        for k, case in enumerate(cases):
            tally["cases"] += 1
            t0 = time.monotonic()
            try:
                resp = c.call(cli, case.request, timeout=CALL_TIMEOUT)
            except TimeoutError:
                tally["hangs"] += 1
                problems.append(f"{case.label}: no answer within {CALL_TIMEOUT:g} s (a hang)")
                break
            took = time.monotonic() - t0
            slowest = max(slowest, (took, case.label))
            if not sim.alive():
                tally["crashes"] += 1
                problems.append(f"{case.label}: the node died:\n{sim.output()[-3000:]}")
                break
            problem = check_answer(case, resp)
            if problem:
                problems.append(f"{case.label}: {problem}")
                tally["unclear"] += 1
            elif resp.ok:
                tally["accepted"] += 1
            else:
                tally["errors"] += 1
            if (k + 1) % GOOD_EVERY == 0:
                good_again(case.label)
        if not tally["hangs"] and not tally["crashes"]:
            good_again("the last case")
            assert sim.alive(), sim.output()
        if "Traceback" in sim.output():      # an exception the node survived is a bug too
            problems.append(f"the node's log holds a traceback:\n{sim.output()[-3000:]}")
    elapsed = time.monotonic() - start
    print(f"\nfuzz run_trials: {tally['cases']} cases, {tally['errors']} clear errors, "
          f"{tally['accepted']} accepted as valid, {tally['unclear']} unclear, "
          f"{tally['crashes']} crashes, "
          f"{tally['hangs']} hangs; good request repeated {tally['good repeats']} times, "
          f"identical; slowest call {slowest[0]:.2f} s ({slowest[1]}); {elapsed:.1f} s in all")
    assert not problems, "\n".join(problems[:30])
