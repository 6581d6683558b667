"""What a run_trials request may ask (tol_sim.requests): every refusal the sim node gives, here
without a node -- the limits, bad bodies, brains that do not fit, values that are not finite.

Requests are built as the service receives them (tol_msgs messages, through
tol_controller.messages), then handed over field by field as the sim node does.
"""

from __future__ import annotations

import math

import pytest
from support import random_brain
from tol_msgs.msg import Module

from tol_controller.body import MAX_HINGES, MAX_MODULES, BodyError, load_body, resolve_robot_file
from tol_controller.brain import BrainError
from tol_controller.messages import body_to_msg, brain_to_msg
from tol_sim.outcome import WORKER_LIMITS
from tol_sim.requests import LimitError, RequestLimits, checked_request

NAN, INF = math.nan, math.inf
SPIDER = load_body(resolve_robot_file("spider"))
BRAINS = [random_brain(SPIDER, seed) for seed in (1, 2)]
TARGETS = [(10.0, 0.0), (-5.0, 8.66)]


class Request:
    """The fields of a tol_msgs/TrialRequest, as messages: edit them, then ``check()``."""

    def __init__(self, brains=BRAINS, targets=TARGETS, duration: float = 2.0,
                 body=SPIDER) -> None:
        self.body = body_to_msg(body)
        self.brains = [brain_to_msg(b) for b in brains]
        self.targets = list(targets)
        self.duration = duration

    def check(self, limits: RequestLimits | None = None):
        return checked_request(self.body.modules, self.body.name, self.brains, self.targets,
                               self.duration, limits or RequestLimits())


def refusal(req: Request, error: type[Exception] = ValueError,
            limits: RequestLimits | None = None) -> str:
    with pytest.raises(error) as info:
        req.check(limits)
    return str(info.value)


def chain(n: int, kind: str) -> list[Module]:
    return [Module(parent=-1, type="core")] + [
        Module(parent=k, face="front", type=kind) for k in range(n)]


def test_a_good_request_gives_its_body_and_brains_back():
    body, brains = Request().check()
    assert body == SPIDER and body.name == SPIDER.name
    assert [b.weights.tolist() for b in brains] == [b.weights.tolist() for b in BRAINS]


def test_the_default_limits_are_the_workers_defaults():
    assert RequestLimits().__dict__ == WORKER_LIMITS


@pytest.mark.parametrize(("edit", "words"), [
    (lambda r: setattr(r, "brains", []), "no brains"),
    (lambda r: setattr(r, "targets", []), "no targets"),
    (lambda r: setattr(r, "targets", [(NAN, 0.0)]), "targets[0]: must be finite, got (nan, 0.0)"),
    (lambda r: setattr(r, "targets", [(1.0, 2.0), (0.0, -INF)]),
     "targets[1]: must be finite, got (0.0, -inf)"),
])
def test_a_request_without_brains_or_targets_or_with_a_target_not_finite_is_refused(edit, words):
    req = Request()
    edit(req)
    message = refusal(req)
    assert message == words


@pytest.mark.parametrize("duration", [NAN, INF, -INF, -1.0, 0.0, -0.0, -5e-324])
def test_a_duration_that_is_not_a_finite_positive_number_is_refused(duration):
    message = refusal(Request(duration=duration))
    assert message.startswith("duration: must be a finite number > 0")
    with pytest.raises(ValueError) as info:
        Request(duration=duration).check()
    assert not isinstance(info.value, LimitError)   # no worker can simulate it


@pytest.mark.parametrize("duration", [1e307, 7.5e305, 1e9, 3600.001])
def test_a_duration_beyond_max_duration_is_beyond_the_limits(duration):
    assert refusal(Request(duration=duration), LimitError).endswith(
        "more than max_duration (3600 s)")


def test_each_limit_is_named_with_its_value():
    assert refusal(Request(brains=BRAINS * 501), LimitError) == \
        "1002 brains: more than max_brains (1000)"
    assert refusal(Request(targets=TARGETS * 51), LimitError) == \
        "102 targets: more than max_targets (100)"
    assert refusal(Request(brains=BRAINS * 50, duration=3000.0), LimitError) == (
        "100 brains x 2 targets x 3000 s = 600000 simulated seconds: more than "
        "max_request_seconds (36000); split the request")


def test_a_worker_with_other_limits_refuses_by_them():
    small = RequestLimits(max_duration=2.0, max_brains=1, max_targets=5,
                          max_request_seconds=100.0)
    assert refusal(Request(BRAINS[:1], duration=2.5), LimitError, small) == \
        "duration: 2.5 s, more than max_duration (2 s)"
    assert refusal(Request(), LimitError, small) == "2 brains: more than max_brains (1)"
    assert Request(brains=BRAINS[:1], duration=2.0).check(small)[1][0].weights.tolist() == \
        BRAINS[0].weights.tolist()


def test_the_limits_are_checked_before_any_brain_is_built():
    """A request of many brains is refused by its count alone: none of them is read."""
    req = Request()
    req.brains = [object()] * 2000
    assert refusal(req, LimitError) == "2000 brains: more than max_brains (1000)"


def test_the_limits_are_checked_before_the_body():
    req = Request(duration=1e9)
    req.body.modules = chain(5000, "brick")
    refusal(req, LimitError)


def edit_module(k: int, **fields):
    def edit(r):
        for name, value in fields.items():
            setattr(r.body.modules[k], name, value)
    return edit


@pytest.mark.parametrize(("edit", "words"), [
    (edit_module(1, type="wheel"), "wheel"),
    (edit_module(2, parent=7), "modules[2].parent"),
    (lambda r: setattr(r.body, "modules", [Module(parent=-1, type="brick")]), "core"),
    (lambda r: setattr(r.body, "modules", []), "core"),
    (lambda r: setattr(r.body, "modules", list(reversed(r.body.modules))), "modules[0]"),
    (edit_module(1, face="top"), "face"),
    (edit_module(1, rotation=45), "rotation"),
    (edit_module(0, rotation=90), "core cannot be rotated"),
    (lambda r: r.body.modules.append(Module(parent=0, face="front", type="brick")),
     "used twice"),
    (lambda r: setattr(r.body, "modules", chain(MAX_HINGES + 1, "hinge")),
     f"more than {MAX_HINGES} hinges"),
    (lambda r: setattr(r.body, "modules", chain(600, "brick")),
     f"more than {MAX_MODULES} modules"),
])
def test_a_body_that_cannot_be_built_is_a_body_error_naming_the_module(edit, words):
    req = Request()
    edit(req)
    assert words in refusal(req, BodyError)


def edit_brain(k: int, **fields):
    def edit(r):
        for name, value in fields.items():
            setattr(r.brains[k], name, value)
    return edit


@pytest.mark.parametrize(("edit", "words"), [
    (edit_brain(0, joints=["joint_front", "joint_back"]), "brains[0]: "),
    (edit_brain(0, joints=list(reversed(BRAINS[0].joints))), "order differs"),
    (edit_brain(1, joints=["joint_wheel", *BRAINS[1].joints[1:]]), "brains[1]: "),
    (edit_brain(0, internal=[0.1] * 3), "brains[0]: brain: 3 internal weights for 4 joints"),
    (edit_brain(0, coupling=[0.1] * 5), "brains[0]: brain: 5 coupling weights"),
    (edit_brain(0, internal=[NAN, 0.1, 0.1, 0.1]), "finite"),
    (edit_brain(1, coupling=[0.1, INF, 0.1, 0.1, 0.1, 0.1]), "finite"),
    (edit_brain(0, pair_first=[0, 0]), "brains[0]: brain: 2 pair_first but 6 pair_second"),
    (edit_brain(0, pair_first=[4, 0, 0, 1, 1, 2]), "brains[0]: "),
    (edit_brain(0, joints=[]), "brains[0]: "),
])
def test_a_brain_that_is_malformed_or_does_not_fit_the_body_is_a_brain_error(edit, words):
    req = Request()
    edit(req)
    assert words in refusal(req, BrainError)


def test_the_refusals_of_a_request_are_all_value_errors():
    """The sim node answers REFUSED_INVALID to any ValueError that is not a LimitError."""
    assert issubclass(BodyError, ValueError) and issubclass(BrainError, ValueError)
    assert issubclass(LimitError, ValueError)


@pytest.mark.parametrize(("field", "value", "words"), [
    ("max_brains", 0, "max_brains: must be an integer >= 1, got 0"),
    ("max_targets", 1.5, "max_targets: must be an integer >= 1, got 1.5"),
    ("max_brains", True, "max_brains: must be an integer >= 1, got True"),
    ("max_duration", 0.0, "max_duration: must be a finite number > 0, got 0.0"),
    ("max_request_seconds", NAN, "max_request_seconds: must be a finite number > 0, got nan"),
])
def test_limits_that_cannot_be_are_refused_naming_the_parameter(field, value, words):
    with pytest.raises(ValueError) as info:
        RequestLimits(**{field: value})
    assert str(info.value) == words


def test_request_checks_need_neither_ros_nor_the_simulator():
    import json
    import subprocess
    import sys

    code = ("import json, sys, tol_sim.requests; "
            "print(json.dumps(sorted({m.split('.')[0] for m in sys.modules})))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120, check=True).stdout
    loaded = set(json.loads(out.strip().splitlines()[-1]))
    assert not loaded & {"rclpy", "pybullet", "tol_msgs"}, loaded

