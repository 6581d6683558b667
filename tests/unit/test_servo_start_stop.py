"""The rate limit starts from the last angle sent across ``~/stop`` / ``~/start`` and any spell
without pulses (issue 22, "safe start and stop"), in tol_hardware.servo's core, time passed in.

A servo relaxed at 0.7 rad stays there; the first pulse after it is powered again is the last
angle sent moved by at most max_velocity times the time since the command that powered it,
whether or not the driver's update ran while it was relaxed, and with the servo model exactly
the last angle sent.
"""

from __future__ import annotations

import pytest

from tol_controller.limits import SERVO_MAX_VELOCITY
from tol_controller.servo_model import FirstOrderServo
from tol_hardware.calibration import JointCalibration
from tol_hardware.servo import DriverState, ServoSafety

STEP = SERVO_MAX_VELOCITY * 0.02         # rad: one 50 Hz update at the servo's speed


def at_0_7(model: FirstOrderServo | None = None) -> tuple[ServoSafety, float]:
    """A joint commanded to 0.7 rad and settled there at 50 Hz, then stopped; returns it and
    the time."""
    s = ServoSafety({"a": JointCalibration(channel=0)}, model=model)
    t = 0.0
    for m in range(100):
        t = m / 50
        s.command(["a"], [0.7], t)
        s.update(t)
    assert s.sent["a"] == pytest.approx(0.7, abs=1e-6)
    s.stop()
    return s, t


@pytest.mark.parametrize("updates_while_stopped", [True, False])
def test_after_a_relax_at_0_7_rad_the_first_pulse_after_start_is_one_step_from_0_7(
        updates_while_stopped):
    s, t = at_0_7()
    last = s.sent["a"]
    if updates_while_stopped:
        for m in range(1, 151):
            assert s.update(t + m / 50).relaxed
    s.start()
    s.command(["a"], [0.0], t + 3.0)
    first = s.update(t + 3.02)
    assert first.state is DriverState.ACTIVE
    assert first.angles["a"] == pytest.approx(last - STEP)
    second = s.update(t + 3.04).angles["a"]
    assert second == pytest.approx(last - 2 * STEP)


def test_the_first_pulse_is_the_last_angle_sent_when_the_command_comes_with_the_update():
    s, t = at_0_7()
    s.start()
    s.command(["a"], [-0.7], t + 10.0)
    assert s.update(t + 10.0).angles["a"] == s.sent["a"] == pytest.approx(0.7, abs=1e-6)


def test_a_relax_by_the_watchdog_and_a_command_later_start_from_the_last_angle_sent_too():
    s = ServoSafety({"a": JointCalibration(channel=0)}, command_timeout=0.5, relax_timeout=1e-3)
    s.command(["a"], [0.3], 0.0)
    for m in range(60):
        s.update(m / 50)             # neutral after 0.5 s, relaxed just after
    assert s.state is DriverState.RELAXED
    last = s.sent["a"]
    s.command(["a"], [0.7], 100.0)
    assert s.update(100.01).angles["a"] == pytest.approx(last + SERVO_MAX_VELOCITY * 0.01)


def test_with_the_servo_model_the_first_pulse_after_start_is_the_last_angle_sent():
    s, t = at_0_7(FirstOrderServo(1))
    last = s.sent["a"]
    s.start()
    s.command(["a"], [0.0], t + 3.0)
    assert s.update(t + 3.02).angles["a"] == last
    assert last - STEP <= s.update(t + 3.04).angles["a"] < last
