"""Unit tests for the targeted-locomotion controller (tol_controller.controller).

The spider (robots/spider.json) is the workhorse: its joints (body.joints) are
0 joint_front AXIS, 1 joint_back AXIS, 2 joint_left LEFT, 3 joint_right RIGHT, and every pair
of its hinges is a neighbour pair (6 pairs), so a brain has 4 + 6 = 10 weights.
"""

import math

import numpy as np
import pytest
from support import random_brain

from tol_controller.body import load_body, robots_dir
from tol_controller.brain import Brain, BrainError
from tol_controller.controller import (
    ControllerSettings,
    ControlStatus,
    TargetedLocomotionController,
)
from tol_controller.cpg import INITIAL_STATE, CpgNetwork
from tol_controller.limits import JOINT_LIMIT
from tol_controller.steering import AXIS, LEFT, RIGHT

ROBOTS = ("spider", "snake", "gecko")
BODIES = {name: load_body(robots_dir() / f"{name}.json") for name in ROBOTS}
SPIDER = BODIES["spider"]
SPIDER_LEFT, SPIDER_RIGHT = 2, 3

POSE = (0.0, 0.0, 0.0)
# Robot at the origin facing +x. heading_error = heading - atan2(dy, dx):
AHEAD = (10.0, 0.0)    # theta = 0 - atan2(0, 10) = 0              -> all gains 1
LEFT_T = (0.0, 10.0)   # theta = 0 - atan2(10, 0) = -pi/2 (left)   -> LEFT gain g
RIGHT_T = (0.0, -10.0)  # theta = 0 - atan2(-10, 0) = +pi/2 (right) -> RIGHT gain g
# g(pi/2) = ((pi - pi/2) / pi) ** 7 = 0.5 ** 7 = 1/128 (exact in binary floating point).
HALF_TURN_GAIN = 1 / 128
# The first output of every CPG: x = y = sqrt(2)/2, so tanh(sqrt(2)/2) = 0.6089 < 0.785.
FIRST_OUTPUT = math.tanh(math.sqrt(2) / 2)


def make(body=SPIDER, seed: int = 0, scale: float = 1.0, **settings):
    return TargetedLocomotionController(body, random_brain(body, seed, scale),
                                        ControllerSettings(**settings))


def drive(ctl, ticks: int, target=AHEAD) -> np.ndarray:
    """Positions of ``ticks`` good commands (rows), checking every one is OK."""
    rows = []
    for _ in range(ticks):
        cmd = ctl.command(POSE, target)
        assert cmd.status is ControlStatus.OK
        rows.append(cmd.positions)
    return np.array(rows)


def assert_neutral(cmd, status) -> None:
    assert cmd.status is status
    assert not cmd.ok
    np.testing.assert_array_equal(cmd.positions, np.zeros(len(SPIDER.joints)))


# -- construction -------------------------------------------------------------------------


def test_brain_of_another_body_is_refused_naming_the_joints():
    snake_brain = random_brain(BODIES["snake"], 0)
    with pytest.raises(BrainError) as info:
        TargetedLocomotionController(SPIDER, snake_brain)
    message = str(info.value)
    assert "does not fit body 'spider'" in message
    # The spider has joint_back/left/right, the snake's brain has joint_front_front...
    assert "missing joint_back, joint_left, joint_right" in message
    assert "not in the body joint_front_front" in message


def test_brain_with_other_neighbour_pairs_is_refused_naming_the_pair():
    # The spider's 6 pairs minus the last one, (2, 3) = joint_left-joint_right.
    brain = Brain(tuple(SPIDER.joint_names), SPIDER.pairs[:-1], np.full(4, 0.5),
                  np.full(5, 0.5), "spider")
    with pytest.raises(BrainError, match="neighbour pairs missing joint_left-joint_right"):
        TargetedLocomotionController(SPIDER, brain)


def test_brain_with_joints_in_another_order_is_refused():
    names = tuple(reversed(SPIDER.joint_names))
    brain = Brain(names, SPIDER.pairs, np.zeros(4), np.zeros(6), "spider")
    with pytest.raises(BrainError, match="order differs"):
        TargetedLocomotionController(SPIDER, brain)


def test_unstable_rk4_settings_are_refused_naming_rk4():
    # All weights 50: the fastest CPG mode is far above 2.8 / dt = 2.8 * 8 = 22.4 rad/s.
    brain = Brain.from_weights(SPIDER, np.full(10, 50.0))
    with pytest.raises(ValueError, match="rk4") as info:
        TargetedLocomotionController(SPIDER, brain)
    assert "exact" in str(info.value)  # the message tells the user the way out


def test_the_same_huge_brain_is_accepted_with_the_exact_integrator():
    brain = Brain.from_weights(SPIDER, np.full(10, 50.0))
    ctl = TargetedLocomotionController(SPIDER, brain, ControllerSettings(integrator="exact"))
    positions = drive(ctl, 300)
    # The exact propagator of an antisymmetric M is a rotation: the state stays bounded.
    assert np.all(np.isfinite(positions))
    assert np.all(np.abs(positions) <= JOINT_LIMIT)


def test_rk4_stability_bound_is_the_fastest_mode_times_dt():
    # Uncoupled CPGs with internal weight w oscillate at exactly w rad/s (eigenvalues +-i w).
    # At 8 Hz (dt = 0.125 s) the bound |w| dt < 2.8 allows w < 22.4.
    def uncoupled(w):
        return Brain.from_weights(SPIDER, [w] * 4 + [0.0] * 6)

    TargetedLocomotionController(SPIDER, uncoupled(22.0))   # 22 * 0.125 = 2.75: accepted
    with pytest.raises(ValueError, match="rk4"):
        TargetedLocomotionController(SPIDER, uncoupled(23.0))  # 2.875: refused
    # A higher control rate is the other way out: 23 / 16 = 1.44.
    TargetedLocomotionController(SPIDER, uncoupled(23.0), ControllerSettings(control_rate=16))


# -- commands are always safe -------------------------------------------------------------

EXTREMES = (0.0, -0.0, 1e-300, 1e6, -1e6, 1e300, -1e300, 1.7e308, -1.7e308)


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("robot", ROBOTS)
def test_commands_are_finite_and_within_the_joint_limit(robot, seed):
    body = BODIES[robot]
    ctl = make(body, seed)
    rng = np.random.default_rng(100 + seed)
    for _ in range(300):
        x, y, tx, ty = (float(v) for v in rng.choice(EXTREMES, 4))
        heading = float(rng.choice([0.0, math.pi, -math.pi, 1e10, -1e300]))
        cmd = ctl.command((x, y, heading), (tx, ty))
        assert cmd.status is ControlStatus.OK
        assert cmd.positions.shape == (len(body.joints),)
        assert np.all(np.isfinite(cmd.positions))
        assert np.all(np.abs(cmd.positions) <= JOINT_LIMIT)
        assert math.isfinite(cmd.theta) and abs(cmd.theta) <= math.pi


@pytest.mark.parametrize("robot", ROBOTS)
def test_outputs_beyond_the_joint_limit_are_clipped_to_it(robot):
    # tanh is in (-1, 1) but the limit is 45 deg = 0.785 rad. The CPG conserves |z|^2 (M is
    # antisymmetric): |z|^2 = 2n * (sqrt(2)/2)^2 = n, so with coupling one x can reach
    # sqrt(n) >= 2 and tanh(2) = 0.96 > 0.785: the clip must act. Weights up to 3 (rk4-stable:
    # the fastest mode stays well under 22.4 rad/s).
    body = BODIES[robot]
    positions = drive(make(body, seed=0, scale=3.0), 400)
    assert np.all(np.abs(positions) <= JOINT_LIMIT)
    assert np.max(np.abs(positions)) == JOINT_LIMIT  # clipping happened, exactly at the limit


def test_a_configured_joint_limit_is_honoured():
    # First output tanh(sqrt(2)/2) = 0.609 > 0.3: every joint is clipped to 0.3.
    ctl = make(joint_limit=0.3)
    np.testing.assert_array_equal(ctl.command(POSE, AHEAD).positions, np.full(4, 0.3))
    assert np.all(np.abs(drive(ctl, 200)) <= 0.3)


def test_euler_divergence_holds_neutral_and_restarts_the_cpg_instead_of_sending_nan():
    """Explicit Euler grows every oscillator: each tick multiplies a mode of angular frequency
    w by sqrt(1 + (w dt)^2) > 1. For the spider with all weights 1 the fastest mode is
    2.77 rad/s, a growth of 1.058 per tick, so the state overflows after ~12,500 ticks. The
    controller must then hold the neutral pose (status CPG_DIVERGED), restart the CPG and never
    send a NaN."""
    brain = Brain.from_weights(SPIDER, np.full(10, 1.0))
    ctl = TargetedLocomotionController(SPIDER, brain, ControllerSettings(integrator="euler"))
    with np.errstate(over="ignore", invalid="ignore"):
        for tick in range(13_000):
            cmd = ctl.command(POSE, AHEAD)
            assert np.all(np.isfinite(cmd.positions)), f"NaN command at tick {tick}"
            if not cmd.ok:
                break
    assert cmd.status is ControlStatus.CPG_DIVERGED, "Euler never diverged"
    np.testing.assert_array_equal(cmd.positions, np.zeros(4))
    np.testing.assert_array_equal(ctl.cpg.state, np.full(8, math.sqrt(2) / 2))  # restarted
    assert np.all(np.isfinite(ctl.command(POSE, AHEAD).positions))


# -- bad, missing and stale input ---------------------------------------------------------

NAN, INF = float("nan"), float("inf")


@pytest.mark.parametrize("pose", [(NAN, 0.0, 0.0), (0.0, INF, 0.0), (0.0, 0.0, NAN),
                                  (-INF, 0.0, 0.0), (0.0, 0.0, INF)])
def test_non_finite_pose_gives_neutral_and_freezes_the_cpg(pose):
    ctl, fresh = make(), make()
    assert_neutral(ctl.command(pose, AHEAD), ControlStatus.BAD_POSE)
    assert ctl.ticks == 0
    # The CPG did not advance: the next good command is the very first one.
    np.testing.assert_array_equal(ctl.command(POSE, AHEAD).positions,
                                  fresh.command(POSE, AHEAD).positions)


@pytest.mark.parametrize("target", [(NAN, 0.0), (0.0, NAN), (INF, 0.0), (0.0, -INF)])
def test_non_finite_target_gives_neutral_and_freezes_the_cpg(target):
    ctl, fresh = make(), make()
    assert_neutral(ctl.command(POSE, target), ControlStatus.BAD_TARGET)
    np.testing.assert_array_equal(ctl.command(POSE, AHEAD).positions,
                                  fresh.command(POSE, AHEAD).positions)


def test_bad_input_mid_run_resumes_where_the_cpg_stopped():
    ctl, reference = make(), make()
    drive(ctl, 3)
    assert_neutral(ctl.command((NAN, 0.0, 0.0), AHEAD), ControlStatus.BAD_POSE)
    assert_neutral(ctl.command(POSE, (0.0, INF)), ControlStatus.BAD_TARGET)
    assert ctl.ticks == 3
    # 3 good + 2 held + 1 good == 4 good in a row.
    np.testing.assert_array_equal(ctl.command(POSE, AHEAD).positions, drive(reference, 4)[-1])


def test_missing_pose_or_target_gives_neutral():
    ctl, fresh = make(), make()
    assert_neutral(ctl.command(None, AHEAD), ControlStatus.NO_POSE)
    assert_neutral(ctl.command(POSE, None), ControlStatus.NO_TARGET)
    assert_neutral(ctl.command(None, None), ControlStatus.NO_POSE)
    np.testing.assert_array_equal(ctl.command(POSE, AHEAD).positions,
                                  fresh.command(POSE, AHEAD).positions)


def test_stale_pose_gives_neutral():
    ctl = make()
    # Default input_timeout 0.5 s: an age of 0.625 s is stale (binary-exact times).
    assert_neutral(ctl.command(POSE, AHEAD, now=10.625, pose_time=10.0),
                   ControlStatus.STALE_POSE)
    assert ctl.ticks == 0


def test_stale_target_gives_neutral():
    ctl = make()
    assert_neutral(ctl.command(POSE, AHEAD, now=10.625, pose_time=10.5, target_time=10.0),
                   ControlStatus.STALE_TARGET)


def test_input_exactly_input_timeout_old_is_still_fresh():
    # "older than input_timeout" is stale; an age of exactly 0.5 s is not.
    cmd = make().command(POSE, AHEAD, now=10.5, pose_time=10.0, target_time=10.0)
    assert cmd.status is ControlStatus.OK


def test_input_without_times_is_fresh():
    # A time of None means fresh (fixed target parameter, simulator pose of this tick).
    assert make().command(POSE, AHEAD, now=1e6).status is ControlStatus.OK


def test_a_configured_input_timeout_is_honoured():
    ctl = make(input_timeout=2.0)
    assert ctl.command(POSE, AHEAD, now=11.5, pose_time=10.0).status is ControlStatus.OK
    assert_neutral(ctl.command(POSE, AHEAD, now=12.5, pose_time=10.0),
                   ControlStatus.STALE_POSE)
    assert_neutral(ctl.command(POSE, AHEAD, now=12.5, pose_time=12.5, target_time=10.0),
                   ControlStatus.STALE_TARGET)


def test_commands_resume_from_the_frozen_cpg_state_when_fresh_input_returns():
    ctl, reference = make(), make()
    for k in range(5):   # 5 good ticks at t = 0, 0.125, ... 0.5, inputs of this tick
        now = 0.125 * k
        assert ctl.command(POSE, AHEAD, now=now, pose_time=now, target_time=now).ok
    for k in range(5, 20):  # the inputs stop at t = 0.5: stale from t = 1.125 on
        now = 0.125 * k
        cmd = ctl.command(POSE, AHEAD, now=now, pose_time=0.5, target_time=0.5)
        expected = ControlStatus.OK if now - 0.5 <= 0.5 else ControlStatus.STALE_POSE
        assert cmd.status is expected
    # Good ticks so far: k = 0..8 (t <= 1.0, age <= 0.5), i.e. 9. The next fresh one is the
    # 10th good command, whatever the time in between.
    assert ctl.ticks == 9
    cmd = ctl.command(POSE, AHEAD, now=2.5, pose_time=2.5, target_time=2.5)
    np.testing.assert_array_equal(cmd.positions, drive(reference, 10)[-1])


def test_reset_returns_to_the_first_command():
    ctl, fresh = make(), make()
    drive(ctl, 17)
    ctl.reset()
    assert ctl.ticks == 0
    np.testing.assert_array_equal(drive(ctl, 5), drive(fresh, 5))


# -- steering inside the controller -------------------------------------------------------


def test_spider_sides_are_as_the_tests_assume():
    assert list(SPIDER.sides) == [AXIS, AXIS, LEFT, RIGHT]


@pytest.mark.parametrize(("target", "theta", "slowed"),
                         [(LEFT_T, -math.pi / 2, SPIDER_LEFT),
                          (RIGHT_T, math.pi / 2, SPIDER_RIGHT)])
def test_target_to_one_side_attenuates_only_that_sides_joints(target, theta, slowed):
    ahead_ctl, side_ctl = make(seed=3), make(seed=3)
    ahead, side = [], []
    for _ in range(60):
        a = ahead_ctl.command(POSE, AHEAD)
        s = side_ctl.command(POSE, target)
        assert a.theta == 0.0
        assert s.theta == pytest.approx(theta, abs=1e-15)
        ahead.append(a.positions)
        side.append(s.positions)
    ahead, side = np.array(ahead), np.array(side)
    others = [j for j in range(4) if j != slowed]
    # Steering only scales outputs; the CPGs run the same in both controllers.
    np.testing.assert_array_equal(side[:, others], ahead[:, others])
    # The slowed joint gets out / 128; where ``ahead`` is not clipped that is ahead / 128.
    unclipped = np.abs(ahead[:, slowed]) < JOINT_LIMIT
    assert unclipped.sum() > 10
    np.testing.assert_allclose(side[unclipped, slowed], ahead[unclipped, slowed] / 128,
                               rtol=1e-12, atol=0)
    assert np.all(np.abs(side[:, slowed]) < 1 / 128)  # |tanh| < 1, times 1/128
    assert np.abs(ahead[:, slowed]).max() > 0.3      # ... which really is an attenuation


def test_first_command_for_a_target_on_the_left_slows_the_left_joint():
    cmd = make().command(POSE, LEFT_T)
    expected = np.full(4, FIRST_OUTPUT)
    expected[SPIDER_LEFT] = FIRST_OUTPUT * HALF_TURN_GAIN
    np.testing.assert_allclose(cmd.positions, expected, rtol=1e-15)


# -- settings -----------------------------------------------------------------------------


def test_default_settings_are_the_authors():
    s = ControllerSettings()
    assert (s.control_rate, s.dt, s.integrator, s.steering_exponent, s.input_timeout) == (
        8.0, 0.125, "rk4", 7, 0.5)
    assert s.joint_limit == pytest.approx(0.7853981633974483)  # 45 degrees = pi/4


@pytest.mark.parametrize(("field", "value"), [
    ("control_rate", 0), ("control_rate", -8.0), ("control_rate", NAN), ("control_rate", INF),
    ("input_timeout", 0.0), ("input_timeout", NAN), ("joint_limit", -0.5),
    ("integrator", "rk5"), ("integrator", ""),
    ("steering_exponent", -1.0), ("steering_exponent", NAN),
])
def test_settings_reject_bad_values_naming_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        ControllerSettings(**{field: value})


# -- the first command ---------------------------------------------------------------------


@pytest.mark.parametrize("robot", ROBOTS)
def test_first_command_uses_the_initial_cpg_state(robot):
    body = BODIES[robot]
    n = len(body.joints)
    # x = y = sqrt(2)/2 for every CPG, gains 1 straight ahead, tanh(0.7071) = 0.6089 < 0.785.
    assert INITIAL_STATE == math.sqrt(2) / 2
    expected = np.clip(np.tanh(np.full(n, math.sqrt(2) / 2)) * np.ones(n), -JOINT_LIMIT,
                       JOINT_LIMIT)
    cmd = make(body, seed=5).command(POSE, AHEAD)
    assert cmd.ok and cmd.theta == 0.0
    np.testing.assert_array_equal(cmd.positions, expected)
    np.testing.assert_array_equal(cmd.positions, np.full(n, FIRST_OUTPUT))


def test_command_k_uses_the_cpg_state_at_k_dt():
    # Timing contract: the command at tick k is tanh(x(k dt)) (clipped), then the CPG steps.
    brain = random_brain(SPIDER, 4)
    net = CpgNetwork(brain.internal, brain.pairs, brain.coupling, dt=0.125, integrator="rk4")
    expected = []
    for _ in range(50):
        expected.append(np.clip(net.output(), -JOINT_LIMIT, JOINT_LIMIT))
        net.step()
    ctl = TargetedLocomotionController(SPIDER, brain)
    np.testing.assert_array_equal(drive(ctl, 50), np.array(expected))
    assert ctl.ticks == 50


@pytest.mark.parametrize("stamp, clock, expected", [
    (100.0, 100.2, ""),
    (100.3, 100.0, ""),                         # a little ahead: another clock tick
    (0.0, 1.7e9, "before the clock"),            # 1970 on a 2026 clock
    (2.0e9, 1.7e9, "after the clock"),           # 2033
    (99.0, 100.0, "before the clock"),
    (float("nan"), 100.0, "not a time"),
    (float("inf"), 100.0, "not a time"),
])
def test_stamp_problem_says_why_a_stamp_is_not_current(stamp, clock, expected):
    from tol_controller.controller import stamp_problem

    got = stamp_problem(stamp, clock, 0.5)
    assert (expected in got) if expected else got == ""
