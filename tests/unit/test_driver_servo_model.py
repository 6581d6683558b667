"""The driver moves each joint as the simulator's servo did (issue 22, "a servo that moves as
simulated"): one command stream, two paths, the same angles.

The stream: the lizard's shipped brain through tol_controller's controller toward a target, in
a 50 s fast trial (tol_sim.trial.TrialRunner, 8 Hz control ticks). The simulator's path: the
World's own servo model (tol_controller.servo_model), read every servo period while the trial
runs, and between two periods along its ramp. The driver's path: tol_hardware.servo's core,
given each command at its tick's time and updated on its own 50 Hz clock, as
servo_driver_node runs it. They must agree within 0.01 rad (the issue's target) at every
driver update; ``servo_model`` direct must give the angles of the driver before the model
(clamp, then the rate limit). Then the model's place in the driver's safety semantics:
rate limit on top, watchdog, relax, stop and start, a model restarted from the last angles
sent. Plain pytest, no ROS.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from tol_controller.body import brain_file_for, load_body, resolve_robot_file
from tol_controller.brain import load_brain
from tol_controller.servo_model import SERVO_GAIN, SERVO_RATE, FirstOrderServo
from tol_hardware.backends import DryBackend
from tol_hardware.calibration import JointCalibration, default_calibration, pulse_us
from tol_hardware.servo import DriverState, ServoDriver, ServoSafety, servo_model

DURATION = 50.0
TARGET = (-0.5, math.sqrt(3) / 2)       # 1 m at 120 degrees
DRIVER_RATE = 50.0
TOLERANCE = 0.01                        # rad: the target


class SimStream:
    """What the fast trial did: the commands at their ticks, the servo model's positions at
    every servo period (``servo``: one row per period, time k / SERVO_RATE) and PyBullet's
    joint angles then (``joints``, the physics tracking the model under load)."""

    def __init__(self, body, commands, servo, joints):
        self.body, self.commands, self.servo, self.joints = body, commands, servo, joints

    def servo_at(self, t: float) -> np.ndarray:
        """The simulator's servo positions at ``t``: along the ramp of the period holding t."""
        x = t * SERVO_RATE
        k = min(int(math.floor(x + 1e-6)), len(self.servo) - 2)
        f = min(1.0, max(0.0, x - k))
        return self.servo[k] + (self.servo[k + 1] - self.servo[k]) * f


@pytest.fixture(scope="module")
def lizard() -> SimStream:
    import pybullet as pb

    from tol_sim.trial import TrialRunner

    body_file = resolve_robot_file("lizard")
    body, brain = load_body(body_file), load_brain(brain_file_for(body_file))
    commands: list[tuple[float, list[float]]] = []
    servo: dict[int, list[float]] = {}
    joints: dict[int, list[float]] = {}

    def observe(world, command):
        k = int(round(world.time * SERVO_RATE))
        servo[k] = list(world._servo.positions)
        joints[k] = [s[0] for s in pb.getJointStates(world.robot, world.joint_indices,
                                                     physicsClientId=world._client)]
        if command is not None:
            commands.append((world.time, [float(q) for q in command]))

    runner = TrialRunner()
    try:
        out = runner.run(body, brain, TARGET, DURATION, observer=observe,
                         observe_period=1.0 / SERVO_RATE)
    finally:
        runner.close()
    assert out.status == "ok", out.error
    assert sorted(servo) == list(range(int(DURATION * SERVO_RATE) + 1))
    assert len(commands) == int(DURATION * 8)
    return SimStream(body, commands, np.array([servo[k] for k in sorted(servo)]),
                     np.array([joints[k] for k in sorted(joints)]))


def feed(stream: SimStream, safety: ServoSafety | ServoDriver, update_times) -> list:
    """Each command at its tick's time and an update at each of ``update_times`` (a command
    first when both fall at one time); returns (time, angles in joint order) per update."""
    names = stream.body.joint_names
    commands, i, out = stream.commands, 0, []
    for t in update_times:
        while i < len(commands) and commands[i][0] <= t + 1e-9:
            safety.command(names, commands[i][1], commands[i][0])
            i += 1
        frame = safety.update(t)
        out.append((t, [frame.angles[n] for n in names]))
    return out


def driver_times(rate: float = DRIVER_RATE) -> list[float]:
    return [m / rate for m in range(int(DURATION * rate) + 1)]


def first_order_safety(body) -> ServoSafety:
    joints = default_calibration(body).joints
    return ServoSafety(joints, model=servo_model("first_order", len(joints), SERVO_GAIN,
                                                 SERVO_RATE, 5.236))


def test_the_driver_moves_each_joint_within_0_01_rad_of_the_simulators_servo_over_50_s(lizard):
    sent = feed(lizard, first_order_safety(lizard.body), driver_times())
    gap = max(float(np.max(np.abs(np.array(q) - lizard.servo_at(t)))) for t, q in sent)
    assert gap < TOLERANCE, gap
    # The same stream is no gentle one: sent straight, the servo would be far from the model.
    direct = feed(lizard, ServoSafety(default_calibration(lizard.body).joints), driver_times())
    off = max(float(np.max(np.abs(np.array(q) - lizard.servo_at(t)))) for t, q in direct)
    assert off > 10 * TOLERANCE, off
    physics = float(np.max(np.abs(lizard.joints - lizard.servo)))
    print(f"driver vs the simulator's servo model, 50 s of the lizard: max {gap:.2e} rad "
          f"(direct: {off:.3f} rad); PyBullet's joints vs the model: max {physics:.3f} rad")


def test_the_servo_follows_the_model_whatever_the_jitter_of_the_drivers_timer(lizard):
    rng = np.random.default_rng(22)
    times = sorted({max(0.0, t + rng.uniform(-0.006, 0.006)) for t in driver_times()})
    sent = feed(lizard, first_order_safety(lizard.body), times)
    gap = max(float(np.max(np.abs(np.array(q) - lizard.servo_at(t)))) for t, q in sent)
    assert gap < TOLERANCE, gap


def test_the_pulses_written_are_the_calibrations_pulses_of_the_model_angles(lizard):
    cal = default_calibration(lizard.body)
    backend = DryBackend()
    driver = ServoDriver(cal, backend, model=FirstOrderServo(len(cal.joints)))
    sent = feed(lizard, driver, driver_times()[:200])
    t, angles = sent[-1]
    for name, q in zip(lizard.body.joint_names, angles):
        assert backend.pulses[cal.joints[name].channel] == pulse_us(q, cal.joints[name])
    assert float(np.max(np.abs(np.array(angles) - lizard.servo_at(t)))) < TOLERANCE


def today(stream: SimStream, update_times) -> list:
    """The driver before the model: each target clamped, then moved toward by at most
    max_velocity x the time since the last update."""
    cal = default_calibration(stream.body)
    names = stream.body.joint_names
    targets, sent, last, out, i = [0.0] * len(names), [0.0] * len(names), None, [], 0
    for t in update_times:
        while i < len(stream.commands) and stream.commands[i][0] <= t + 1e-9:
            targets = [min(cal.joints[n].max, max(cal.joints[n].min, q))
                       for n, q in zip(names, stream.commands[i][1])]
            i += 1
        dt = 0.0 if last is None else t - last
        last = t
        for k, n in enumerate(names):
            step, error = cal.joints[n].max_velocity * dt, targets[k] - sent[k]
            sent[k] = sent[k] + math.copysign(step, error) if abs(error) > step else targets[k]
        out.append((t, list(sent)))
    return out


def test_servo_model_direct_gives_the_angles_of_the_driver_before_the_model(lizard):
    assert servo_model("direct", 4, SERVO_GAIN, SERVO_RATE, 5.236) is None
    cal = default_calibration(lizard.body)
    sent = feed(lizard, ServoSafety(cal.joints, model=None), driver_times())
    assert sent == today(lizard, driver_times())


def joint(**changes) -> JointCalibration:
    return JointCalibration(channel=0, **changes)


def one_joint(**changes) -> ServoSafety:
    return ServoSafety({"a": joint(**changes)}, command_timeout=0.5, relax_timeout=1.0,
                       model=FirstOrderServo(1))


def held_at(q: float, updates: int) -> ServoSafety:
    """one_joint commanded to ``q`` at 0 s, then updated at 50 Hz ``updates`` times from 0 s."""
    s = one_joint()
    s.command(["a"], [q], 0.0)
    for m in range(updates):
        s.update(m / 50)
    return s


def test_a_step_command_is_approached_as_the_first_order_servo_not_snapped_to():
    s = one_joint(max_velocity=1e6)
    s.command(["a"], [0.05], 0.0)
    assert s.update(0.0).angles["a"] == 0.0
    q = s.update(0.1).angles["a"]        # 12 model periods: the exact first-order response
    assert q == pytest.approx(0.05 * (1 - math.exp(-SERVO_GAIN * 0.1)), rel=1e-12)


def test_a_joints_own_rate_limit_still_holds_on_top_of_the_model():
    s = one_joint(max_velocity=0.5)
    s.command(["a"], [0.7], 0.0)
    angles = [s.update(m / 50).angles["a"] for m in range(26)]
    assert float(np.max(np.diff(angles))) <= 0.5 / 50 + 1e-12
    assert s.counters.rate_limited > 0


def test_the_watchdog_takes_the_model_to_neutral_and_relaxes_as_before():
    s = held_at(0.4, 26)
    held = s.sent["a"]
    assert held == pytest.approx(0.4, abs=0.02)
    assert s.update(0.52).state is DriverState.NEUTRAL
    toward = s.update(0.6).angles["a"]
    assert 0 < toward < held                         # on the way, at the model's pace
    for m in range(31, 78):
        frame = s.update(m / 50)
    assert frame.relaxed and frame.state is DriverState.RELAXED


def test_the_model_restarts_from_the_last_angles_sent_when_the_servos_are_powered_again():
    s = held_at(0.4, 51)
    last = s.sent["a"]
    s.stop()
    assert s.update(1.02).relaxed
    s.start()
    s.command(["a"], [-0.4], 5.0)
    first = s.update(5.0).angles["a"]
    assert first == last                             # no jump: the model starts where it was
    second = s.update(5.02).angles["a"]
    assert second < first and first - second <= 5.236 / 50 + 1e-9


def test_a_model_for_another_number_of_joints_and_an_unknown_kind_are_refused():
    with pytest.raises(ValueError, match="model: a servo model of 1 joints expected, got 2"):
        ServoSafety({"a": joint()}, model=FirstOrderServo(2))
    with pytest.raises(ValueError, match="servo_model: must be one of first_order, direct"):
        servo_model("snappy", 1, SERVO_GAIN, SERVO_RATE, 5.236)


@pytest.mark.parametrize(("values", "message"), [
    ({"servo_model": "snap"}, "servo_model: must be one of first_order, direct, got 'snap'"),
    ({"servo_gain": 0.0}, "servo_gain: must be a finite number > 0"),
    ({"servo_rate": math.inf}, "servo_rate: must be a finite number > 0 and <= 10000"),
    ({"max_velocity": -1.0}, "max_velocity: must be a finite number > 0")])
def test_the_drivers_servo_model_settings_are_checked_naming_the_parameter(values, message):
    from tol_hardware.servo_driver_node import ServoDriverSettings

    with pytest.raises(ValueError, match="^" + message.replace("(", r"\(")):
        ServoDriverSettings(**values)
