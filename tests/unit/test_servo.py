"""Angle -> pulse (tol_hardware.calibration) -> PCA9685 counts (tol_hardware.pca9685), and the
driver core's limits, rate limit and watchdog (tol_hardware.servo), with time passed in."""

from __future__ import annotations

import math

import pytest

from tol_controller.limits import SERVO_MAX_VELOCITY
from tol_hardware.backends import DryBackend
from tol_hardware.calibration import (
    JointCalibration,
    angle_of_pulse,
    default_calibration,
    pulse_us,
)
from tol_hardware.pca9685 import pca9685_counts, pca9685_frequency, pca9685_prescale
from tol_hardware.servo import DriverState, ServoDriver, ServoSafety

DEG = math.pi / 180


def test_pulse_is_linear_between_the_pulses_at_minus_and_plus_45_degrees():
    j = JointCalibration(channel=0)
    assert pulse_us(0.0, j) == 1500
    assert pulse_us(45 * DEG, j) == pytest.approx(2000)
    assert pulse_us(-45 * DEG, j) == pytest.approx(1000)
    assert pulse_us(9 * DEG, j) == pytest.approx(1600)
    inverted = JointCalibration(channel=0, inverted=True)
    assert pulse_us(45 * DEG, inverted) == pytest.approx(1000)
    offset = JointCalibration(channel=0, offset=4.5 * DEG)     # 4.5 deg = 50 us
    assert pulse_us(0.0, offset) == pytest.approx(1550)
    both = JointCalibration(channel=0, inverted=True, offset=-9 * DEG, pulse_min_us=1100,
                            pulse_max_us=1900)                  # 400 us per 45 degrees
    assert pulse_us(9 * DEG, both) == pytest.approx(1500 - 18 / 45 * 400)
    for q in (-0.7, -0.1, 0.0, 0.3, 0.77):
        assert angle_of_pulse(pulse_us(q, both), both) == pytest.approx(q)


def test_pulse_never_leaves_500_to_2500_us():
    wide = JointCalibration(channel=0, pulse_min_us=500, pulse_max_us=2500, offset=20 * DEG)
    assert pulse_us(45 * DEG, wide) == 2500
    assert pulse_us(-90 * DEG, wide) == 500


def test_pca9685_prescale_and_counts_by_the_datasheet_formula():
    # prescale = round(25 MHz / (4096 f)) - 1
    assert pca9685_prescale(50) == 121          # 25e6 / 204800 = 122.07
    assert pca9685_prescale(60) == 101          # 101.73 -> 102
    assert pca9685_prescale(200) == 30          # 30.52 -> 31
    assert pca9685_prescale(24) == 253          # 254.31 -> 254
    assert pca9685_prescale(1526) == 3          # 4.0 -> 4: the fastest
    for bad in (20, 2000, 0, math.nan):
        with pytest.raises(ValueError, match="frequency_hz"):
            pca9685_prescale(bad)
    f = pca9685_frequency(121)
    assert f == pytest.approx(25e6 / (4096 * 122)) == pytest.approx(50.0288, abs=1e-4)
    # counts = pulse_us * f * 4096 / 1e6
    assert pca9685_counts(1500, 50) == (0, 307)          # 307.2
    assert pca9685_counts(1000, 50) == (0, 205)          # 204.8
    assert pca9685_counts(2000, 50) == (0, 410)          # 409.6
    assert pca9685_counts(1500, f) == (0, 307)           # 307.38
    assert pca9685_counts(2500, f) == (0, 512)           # 512.2
    assert pca9685_counts(1500, 60) == (0, 369)          # 368.64
    assert pca9685_counts(1e6, 50) == (0, 4095)


def joints(max_velocity: float = SERVO_MAX_VELOCITY, **limits) -> dict[str, JointCalibration]:
    return {"a": JointCalibration(channel=0, max_velocity=max_velocity, **limits),
            "b": JointCalibration(channel=1, max_velocity=max_velocity, **limits)}


def test_commands_are_clamped_to_the_calibrated_limits():
    s = ServoSafety(joints(1e6, min=-0.2, max=0.5))
    result = s.command(["a", "b"], [1.0, -1.0], now=0.0)
    assert result.clamped == ("a", "b") and s.counters.clamps == 2
    assert s.update(0.0).angles == {"a": 0.0, "b": 0.0}      # dt 0: nothing moves yet
    assert s.update(0.02).angles == {"a": 0.5, "b": -0.2}
    s.command(["a"], [0.1], now=0.03)
    assert s.update(0.04).angles == {"a": 0.1, "b": -0.2}    # b keeps its last target
    assert s.counters.clamps == 2


def test_each_joint_is_rate_limited_to_its_servo_speed():
    s = ServoSafety(joints())
    s.command(["a", "b"], [0.5, -0.05], now=0.0)
    s.update(0.0)
    frame = s.update(0.02)
    assert frame.angles["a"] == pytest.approx(SERVO_MAX_VELOCITY * 0.02)
    assert frame.angles["b"] == pytest.approx(-0.05)
    t, angles = 0.02, frame.angles
    while angles["a"] != 0.5:
        t += 0.02
        s.command(["a", "b"], [0.5, -0.05], now=t)
        new = s.update(t).angles
        assert new["a"] - angles["a"] <= SERVO_MAX_VELOCITY * 0.02 + 1e-12
        angles = new
    assert t == pytest.approx(0.1)          # 0.5 rad at 5.236 rad/s: 5 updates of 20 ms
    assert s.counters.rate_limited == 5     # t = 0 (dt 0), 0.02, 0.04, 0.06, 0.08
    slow = ServoSafety(joints(max_velocity=1.0))
    slow.command(["a"], [0.5], now=0.0)
    slow.update(0.0)
    assert slow.update(0.1).angles["a"] == pytest.approx(0.1)


def test_unknown_and_non_finite_values_are_ignored_and_do_not_feed_the_watchdog():
    s = ServoSafety(joints(1e6))
    s.update(0.0)
    r = s.command(["a", "zz", "b"], [0.1, 0.2, math.nan], now=0.0)
    assert r.accepted == ("a",) and r.unknown == ("zz",) and r.nonfinite == ("b",)
    assert s.update(0.01).angles == {"a": 0.1, "b": 0.0}
    s.command(["a", "b"], [math.inf, math.nan], now=0.3)
    s.command(["zz"], [0.0], now=0.4)
    s.command(["a"], ["x"], now=0.45)
    assert s.update(0.45).angles == {"a": 0.1, "b": 0.0}
    assert s.update(0.51).state is DriverState.NEUTRAL      # 0.5 s after the one good command
    assert s.counters.as_dict() == {"commands": 1, "ignored": 0, "nonfinite": 4,
                                         "unknown": 2, "clamps": 0, "rate_limited": 0,
                                         "timeouts": 1, "relaxes": 0, "updates": 4}


def test_watchdog_goes_to_neutral_then_relaxes():
    s = ServoSafety(joints(), command_timeout=0.5, relax_timeout=2.0)
    assert s.update(0.0).relaxed and s.state is DriverState.WAITING
    s.command(["a", "b"], [0.3, -0.3], now=0.0)
    t = 0.0
    while t < 0.5 - 1e-9:
        t = round(t + 0.02, 10)
        assert s.update(t).state is DriverState.ACTIVE
    assert s.update(0.5).angles == {"a": pytest.approx(0.3), "b": pytest.approx(-0.3)}
    frame = s.update(0.52)
    assert frame.state is DriverState.NEUTRAL and s.counters.timeouts == 1
    assert frame.angles["a"] == pytest.approx(0.3 - SERVO_MAX_VELOCITY * 0.02)  # rate-limited
    assert s.update(0.62).angles == {"a": 0.0, "b": 0.0}
    assert not s.update(2.51).relaxed
    frame = s.update(2.52)
    assert frame.relaxed and frame.angles == {} and s.state is DriverState.RELAXED
    assert s.counters.relaxes == 1
    s.command(["a"], [0.1], now=3.0)                 # a command wakes it up again
    assert s.update(3.02).state is DriverState.ACTIVE


def test_relax_timeout_zero_or_less_holds_neutral():
    s = ServoSafety(joints(1e6), relax_timeout=0.0)
    s.command(["a"], [0.2], now=0.0)
    s.update(0.0)
    assert s.update(0.6).angles == {"a": 0.0, "b": 0.0}
    assert s.update(1000.0).state is DriverState.NEUTRAL


def test_stop_relaxes_and_ignores_commands_until_start():
    s = ServoSafety(joints(1e6))
    s.command(["a"], [0.2], now=0.0)
    s.update(0.01)
    s.stop()
    assert s.update(0.02).relaxed and s.state is DriverState.STOPPED
    assert s.command(["a"], [0.4], now=0.03).ignored and s.counters.ignored == 1
    assert s.update(10.0).state is DriverState.STOPPED        # no timeout while stopped
    s.start()
    assert s.state is DriverState.WAITING and s.update(10.01).relaxed
    s.command(["a"], [0.4], now=10.02)
    assert s.update(10.03).angles["a"] == pytest.approx(0.4)


def test_time_going_back_moves_nothing_and_bad_timeouts_are_refused():
    s = ServoSafety(joints())
    s.command(["a"], [0.4], now=5.0)
    s.update(5.0)
    assert s.update(4.0).angles["a"] == 0.0
    with pytest.raises(ValueError, match="command_timeout"):
        ServoSafety(joints(), command_timeout=0.0)
    with pytest.raises(ValueError, match="relax_timeout"):
        ServoSafety(joints(), relax_timeout=math.nan)


def test_servo_driver_writes_pulses_through_the_calibration_and_relaxes(spider):
    cal = default_calibration(spider)
    cal = cal.with_joint("joint_back", inverted=True, max_velocity=1e6)
    cal = cal.with_joint("joint_front", channel=5, max_velocity=1e6)
    backend = DryBackend()
    driver = ServoDriver(cal, backend, command_timeout=0.5, relax_timeout=1.0)
    assert backend.log == [("relax_all",)]
    driver.update(0.0)
    assert backend.log == [("relax_all",)]                 # waiting: nothing sent
    driver.command(["joint_front", "joint_back"], [9 * DEG, 9 * DEG], now=0.0)
    driver.update(0.02)
    assert backend.pulses == {5: pytest.approx(1600), 1: pytest.approx(1400), 2: 1500.0,
                              3: 1500.0}
    assert driver.pulses["joint_front"] == pytest.approx(1600)
    driver.update(0.6)                                     # timeout: neutral
    assert backend.pulses[5] == 1500.0 and backend.pulses[1] == 1500.0
    driver.update(1.6)
    assert backend.log[-1] == ("relax_all",) and set(backend.pulses.values()) == {None}
    n = len(backend.log)
    driver.update(1.7)
    assert len(backend.log) == n                           # relaxed once, not every update
    assert driver.pulses == dict.fromkeys(spider.joint_names)
    driver.command(["joint_left"], [0.1], now=2.0)
    driver.update(2.02)
    driver.stop()
    assert backend.log[-1] == ("relax_all",) and driver.state is DriverState.STOPPED
    driver.close()
    assert backend.closed and backend.log[-1] == ("relax_all",)
