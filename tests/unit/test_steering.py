"""Unit tests for the steering policy (paper equations 4-6)."""

import math

import numpy as np
import pytest

from tol_controller.steering import (
    AXIS,
    DEFAULT_EXPONENT,
    LEFT,
    RIGHT,
    heading_error,
    side_of,
    slow_down,
    steering_gains,
    yaw_from_quaternion,
)

SIDES = np.array([LEFT, RIGHT, AXIS, LEFT, RIGHT])
HALF_TURN_GAIN = 0.5**7


def test_default_exponent_is_paper_value():
    assert DEFAULT_EXPONENT == 7


def test_target_straight_ahead_gives_zero_error_and_unit_gains():
    theta = heading_error(0.0, 0.0, 0.0, 10.0, 0.0)
    assert theta == 0.0
    np.testing.assert_array_equal(steering_gains(theta, SIDES), np.ones(5))


def test_target_on_left_slows_only_left_joints():
    theta = heading_error(0.0, 0.0, 0.0, 0.0, 10.0)
    assert theta == pytest.approx(-math.pi / 2)
    gains = steering_gains(theta, SIDES)
    np.testing.assert_allclose(gains, [HALF_TURN_GAIN, 1, 1, HALF_TURN_GAIN, 1])


def test_target_on_right_slows_only_right_joints():
    theta = heading_error(0.0, 0.0, 0.0, 0.0, -10.0)
    assert theta == pytest.approx(math.pi / 2)
    gains = steering_gains(theta, SIDES)
    np.testing.assert_allclose(gains, [1, HALF_TURN_GAIN, 1, 1, HALF_TURN_GAIN])


def test_target_behind_stops_the_slowed_side():
    theta = heading_error(0.0, 0.0, 0.0, -10.0, 0.0)
    assert abs(theta) == pytest.approx(math.pi)
    assert slow_down(theta) == pytest.approx(0.0, abs=1e-12)
    gains = steering_gains(theta, SIDES)
    slowed = LEFT if theta < 0 else RIGHT
    np.testing.assert_allclose(gains[SIDES == slowed], 0.0, atol=1e-12)
    np.testing.assert_array_equal(gains[SIDES != slowed], 1.0)


def test_heading_error_wraps_around_pi():
    # Heading just below +pi, target bearing just above -pi: 0.02 rad apart, not ~2 pi.
    heading = math.pi - 0.01
    bearing = -math.pi + 0.01
    theta = heading_error(0.0, 0.0, heading, 10 * math.cos(bearing), 10 * math.sin(bearing))
    assert theta == pytest.approx(-0.02)
    theta = heading_error(0.0, 0.0, -heading, 10 * math.cos(-bearing), 10 * math.sin(-bearing))
    assert theta == pytest.approx(0.02)


@pytest.mark.parametrize("heading", np.linspace(-10, 10, 41))
def test_heading_error_is_in_minus_pi_to_pi(heading):
    theta = heading_error(1.0, 2.0, heading, -3.0, 5.0)
    assert -math.pi <= theta <= math.pi


def test_rotated_robot_sees_target_on_its_left():
    theta = heading_error(0.0, 0.0, math.pi / 2, -10.0, 0.0)
    assert theta == pytest.approx(-math.pi / 2)
    gains = steering_gains(theta, SIDES)
    np.testing.assert_allclose(gains, [HALF_TURN_GAIN, 1, 1, HALF_TURN_GAIN, 1])


def test_heading_error_uses_robot_position():
    # Robot at (5, 5) facing +x; target (5, 15) is directly to its left.
    assert heading_error(5.0, 5.0, 0.0, 5.0, 15.0) == pytest.approx(-math.pi / 2)


def test_robot_on_target_gives_zero_error():
    assert heading_error(3.0, -2.0, 1.2, 3.0, -2.0) == 0.0


@pytest.mark.parametrize("theta", [-math.pi, -2.0, -1e-9, 0.0, 1e-9, 2.0, math.pi])
def test_axis_joints_are_never_slowed(theta):
    gains = steering_gains(theta, np.array([AXIS, AXIS, AXIS]))
    np.testing.assert_array_equal(gains, 1.0)


def test_slow_down_is_one_at_zero_and_decreases_with_abs_theta():
    assert slow_down(0.0) == 1.0
    thetas = np.linspace(0, math.pi, 50)
    values = np.array([slow_down(t) for t in thetas])
    assert np.all(np.diff(values) < 0)
    mirrored = np.array([slow_down(-t) for t in thetas])
    np.testing.assert_array_equal(values, mirrored)
    assert np.all((values >= 0) & (values <= 1))
    assert slow_down(math.pi) == 0.0


def test_slow_down_matches_formula():
    theta = 0.7
    assert slow_down(theta, 3) == pytest.approx(((math.pi - theta) / math.pi) ** 3)


def test_exponent_zero_means_no_slow_down():
    for theta in (-3.0, -1.0, 0.5, 3.0):
        assert slow_down(theta, 0) == 1.0
        np.testing.assert_array_equal(steering_gains(theta, SIDES, exponent=0), 1.0)


def test_gains_have_sides_length_and_float_dtype():
    gains = steering_gains(0.3, [LEFT, RIGHT])
    assert gains.dtype == float
    assert gains.shape == (2,)
    assert steering_gains(0.3, np.array([], dtype=int)).shape == (0,)


def test_side_of_lateral_coordinate():
    assert side_of(0.2) == LEFT
    assert side_of(-0.2) == RIGHT
    assert side_of(0.0) == AXIS
    assert side_of(1e-12) == AXIS
    assert side_of(-1e-12) == AXIS
    assert side_of(0.05, tol=0.1) == AXIS


@pytest.mark.parametrize("sides", [[LEFT, 2], [RIGHT, -2], [0.5], [math.nan]])
def test_bad_sides_raise_naming_entry(sides):
    with pytest.raises(ValueError, match=r"sides\[\d+\]"):
        steering_gains(0.3, np.array(sides))


def test_two_dimensional_sides_raise():
    with pytest.raises(ValueError, match="1-D"):
        steering_gains(0.3, np.array([[LEFT, RIGHT]]))


@pytest.mark.parametrize("theta", [math.nan, math.inf])
def test_non_finite_theta_raises(theta):
    with pytest.raises(ValueError, match="theta"):
        slow_down(theta)
    with pytest.raises(ValueError, match="theta"):
        steering_gains(theta, SIDES)


@pytest.mark.parametrize("exponent", [-1.0, math.nan, math.inf])
def test_bad_exponent_raises(exponent):
    with pytest.raises(ValueError, match="exponent"):
        slow_down(0.3, exponent)


def test_non_finite_pose_raises():
    with pytest.raises(ValueError, match="finite"):
        heading_error(math.nan, 0.0, 0.0, 1.0, 0.0)


def test_non_finite_lateral_raises():
    with pytest.raises(ValueError, match="lateral"):
        side_of(math.nan)


@pytest.mark.parametrize("q", [(0.0, 0.0, math.inf, 1.0), (0.0, 0.0, 0.0, 0.0),
                               (math.nan, 0.0, 0.0, 1.0), (0.0, 0.0, 1e-12, 0.0)])
def test_a_quaternion_that_is_not_one_gives_no_heading(q):
    assert math.isnan(yaw_from_quaternion(*q))


def test_an_unnormalised_quaternion_gives_the_heading_of_its_direction():
    half = math.radians(30.0) / 2                      # yaw 30 deg about z
    unit = (0.0, 0.0, math.sin(half), math.cos(half))
    assert yaw_from_quaternion(*unit) == pytest.approx(math.radians(30.0))
    for scale in (1e-6, 3.0, 1e200):
        assert yaw_from_quaternion(*(scale * v for v in unit)) == pytest.approx(
            math.radians(30.0))
