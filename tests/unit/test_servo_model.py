"""Tests of tol_controller.servo_model, the servo model of the simulator and the driver alike.

One period closes the exact first-order share of the error, the speed cap and the joint limit
hold, the ramp joins one period's start to its end, bad parameters are refused by name, and
the simulator's World runs this very model (imported, not copied). Plain numpy, no physics
beyond the one World of the last tests.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from tol_controller.limits import JOINT_LIMIT, SERVO_MAX_VELOCITY
from tol_controller.servo_model import SERVO_GAIN, SERVO_RATE, FirstOrderServo


def test_one_period_closes_the_exact_first_order_share_of_a_small_error():
    servo = FirstOrderServo(1)
    servo.command([0.01])
    servo.step()
    assert servo.positions[0] == pytest.approx(0.01 * (1 - math.exp(-SERVO_GAIN / SERVO_RATE)))


def test_a_step_command_is_followed_as_a_first_order_servo_with_time_constant_one_over_gain():
    servo = FirstOrderServo(1, gain=2.0, rate=100.0, max_velocity=1e6)
    servo.command([0.5])
    for _ in range(50):      # 0.5 s = one time constant
        servo.step()
    assert servo.positions[0] == pytest.approx(0.5 * (1 - math.exp(-1.0)), rel=1e-12)


def test_no_servo_moves_faster_than_max_velocity():
    servo = FirstOrderServo(2)
    servo.command([JOINT_LIMIT, -JOINT_LIMIT])
    before = list(servo.positions)
    deltas = servo.step()
    assert deltas == [servo.cap, -servo.cap]
    assert servo.cap == pytest.approx(SERVO_MAX_VELOCITY / SERVO_RATE)
    assert [p - b for p, b in zip(servo.positions, before)] == deltas


def test_commands_are_clamped_to_the_joint_limit_and_a_value_that_is_not_a_number_counts_as_0():
    servo = FirstOrderServo(4, joint_limit=0.5)
    servo.command(np.array([2.0, -math.inf, math.nan, 0.25]))
    assert servo.commands == [0.5, -0.5, 0.0, 0.25]


def test_commands_are_the_numbers_numpy_clipping_gives_bit_for_bit():
    rng = np.random.default_rng(7)
    values = np.concatenate([rng.normal(0, 2, 200), [math.inf, -math.inf, math.nan, -0.0,
                                                    JOINT_LIMIT, np.nextafter(JOINT_LIMIT, 9)]])
    servo = FirstOrderServo(len(values))
    for given in (values, values.tolist(), list(values.astype(np.float32))):
        servo.command(given)
        expected = np.clip(np.nan_to_num(np.asarray(given, dtype=float)), -JOINT_LIMIT,
                           JOINT_LIMIT).tolist()
        assert [v.hex() for v in servo.commands] == [v.hex() for v in expected]
        assert all(type(v) is float for v in servo.commands)


def test_step_ramp_is_step_with_the_ramps_midpoint_and_slope_bit_for_bit():
    a, b = FirstOrderServo(3), FirstOrderServo(3)
    for servo in (a, b):
        servo.reset([0.1, -0.2, 0.0])
    for k in range(40):
        command = [math.sin(k / 5), -0.9, 0.3 * math.cos(k)]
        a.command(command)
        b.command(command)
        middle, slope = a.step_ramp()
        deltas = b.step()
        assert middle == [r + d / 2 for r, d in zip(b.start, deltas)]
        assert slope == [d / b.period for d in deltas]
        assert (a.start, a.deltas, a.positions) == (b.start, b.deltas, b.positions)


def test_the_ramp_joins_the_last_periods_start_to_its_end():
    servo = FirstOrderServo(2)
    servo.reset([0.1, -0.2])
    servo.command([0.4, 0.4])
    servo.step()
    assert servo.ramp(0.0) == servo.start == [0.1, -0.2]
    assert servo.ramp(1.0) == servo.positions
    assert servo.ramp(7.0) == servo.positions
    assert servo.ramp(0.5) == pytest.approx([(a + b) / 2 for a, b in
                                             zip(servo.start, servo.positions)])


def test_a_reset_servo_rests_where_it_was_put():
    servo = FirstOrderServo(2)
    servo.reset([0.3, -0.1])
    servo.step()
    assert servo.positions == [0.3, -0.1] and servo.deltas == [0.0, 0.0]
    with pytest.raises(ValueError, match="positions: 2 values expected, got 1"):
        servo.reset([0.0])


@pytest.mark.parametrize(("kwargs", "name"), [
    ({"gain": 0.0}, "servo_gain"), ({"rate": -1.0}, "servo_rate"),
    ({"max_velocity": math.nan}, "max_velocity"), ({"joint_limit": 0}, "joint_limit"),
    ({"joints": -1}, "joints"), ({"rate": True}, "servo_rate")])
def test_bad_parameters_are_refused_naming_the_parameter(kwargs, name):
    args = {"joints": 1, **kwargs}
    with pytest.raises(ValueError, match=f"^{name}: must be"):
        FirstOrderServo(**args)


def test_the_simulator_imports_this_model_rather_than_a_copy():
    import tol_sim.world as world
    from tol_controller.body import load_body, resolve_robot_file

    assert world.FirstOrderServo is FirstOrderServo and world.SERVO_GAIN is SERVO_GAIN
    assert world.PhysicsSettings().servo_gain == SERVO_GAIN
    assert world.PhysicsSettings().servo_rate == SERVO_RATE
    w = world.World(load_body(resolve_robot_file("lizard")))
    try:
        assert isinstance(w._servo, FirstOrderServo) and w._servo.joints == len(w.joint_indices)
        w.set_joint_targets(np.full(len(w.joint_indices), 9.0))
        assert w._servo.commands == [JOINT_LIMIT] * len(w.joint_indices)
        w.step(w._steps_per_servo)  # one servo period (one step at 120 Hz)
        assert w._servo.positions == [w._servo.cap] * len(w.joint_indices)
    finally:
        w.close()
