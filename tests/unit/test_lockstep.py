"""Pose-triggered control ticks (tol_controller.lockstep): the lockstep pair never freezes."""

from __future__ import annotations

import math

import pytest

from tol_controller.lockstep import LockstepTicks

DT = 0.125


def ticks(stamps):
    t = LockstepTicks(DT)
    return [t.on_stamp(s).value for s in stamps]


def test_a_tick_every_control_period_repeats_answered_between_ticks_skipped():
    # Lockstep stamps: every 0.025 s (the gcd of the control and sample periods), re-sent
    # while the simulator waits.
    assert ticks([0.0, 0.0, 0.025, 0.1, 0.125, 0.125, 0.2, 0.25]) == [
        "new", "repeat", "skip", "skip", "new", "repeat", "skip", "new"]


def test_stamps_going_back_to_zero_start_a_new_episode():
    """A simulator that resets after a blow-up stamps from 0 again."""
    assert ticks([0.0, 0.125, 0.25, 0.0, 0.125]) == ["new", "new", "new", "restart", "new"]


def test_one_stamp_from_the_future_does_not_freeze_the_loop():
    """t = 1e6 once: the old rule waited for t >= 1e6 + dt for good."""
    assert ticks([0.0, 0.125, 1e6, 0.25, 0.25, 0.375]) == [
        "new", "new", "new", "restart", "repeat", "new"]


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_a_stamp_that_is_not_a_time_is_skipped(bad):
    assert ticks([0.0, bad, 0.125]) == ["new", "skip", "new"]


def test_the_period_must_be_positive():
    with pytest.raises(ValueError, match="dt: must be a finite number > 0"):
        LockstepTicks(0.0)
