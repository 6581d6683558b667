"""From joint angles to servo pulses, safely: the mapping, the PCA9685's counts, the driver core.

- ``pulse_us(q, joint)``: a joint angle (rad) to a pulse width (us) through the joint's
  calibration: servo angle ``(-q if inverted else q) + offset``, linear between the pulses at
  -45 and +45 degrees, never outside 500..2500 us.
- ``pca9685_prescale`` / ``pca9685_counts``: the PCA9685's prescaler for a PWM frequency
  (datasheet 7.3.5: ``round(25 MHz / (4096 f)) - 1``) and the 12-bit ON/OFF counts of a pulse
  (``on = 0``, ``off = round(pulse_us * f * 4096 / 1e6)``, f the frequency the prescaler gives).
- ``ServoSafety``: what is sent, whatever arrives. Commands are clamped to each joint's
  calibrated limits and rate-limited to its ``max_velocity``; with no command for
  ``command_timeout`` every joint goes to neutral (0 rad), and ``relax_timeout`` later the
  servos are relaxed (no pulses); ``stop()`` relaxes everything and ignores commands until
  ``start()``. Counters say what happened, for diagnostics.
- ``ServoDriver``: a ServoSafety writing its frames to a backend (tol_hardware.backends).

Time is passed in (seconds on any steady clock), so everything here is deterministic. No rclpy.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field, fields
from typing import TYPE_CHECKING, Any, Protocol

from tol_controller.limits import JOINT_LIMIT

if TYPE_CHECKING:
    from tol_hardware.calibration import Calibration, JointCalibration

# The pulse widths a hobby servo accepts (also pigpio's servo range).
PULSE_RANGE_US = (500.0, 2500.0)
NEUTRAL = 0.0

# PCA9685 (NXP datasheet rev. 4): 25 MHz internal oscillator, 12-bit counter per period.
PCA9685_OSCILLATOR_HZ = 25_000_000.0
PCA9685_STEPS = 4096
PCA9685_PRESCALE_RANGE = (3, 255)


def servo_angle(angle: float, joint: JointCalibration) -> float:
    """The servo's angle (rad) for a joint angle: inverted, then shifted by the offset."""
    return (-angle if joint.inverted else angle) + joint.offset


def raw_pulse_us(angle: float, joint: JointCalibration) -> float:
    """The pulse width (us) of a joint angle, linear through pulse_min_us at servo angle
    -45 degrees and pulse_max_us at +45 degrees, not clamped."""
    centre = (joint.pulse_min_us + joint.pulse_max_us) / 2.0
    half = (joint.pulse_max_us - joint.pulse_min_us) / 2.0
    return centre + servo_angle(angle, joint) / JOINT_LIMIT * half


def pulse_us(angle: float, joint: JointCalibration) -> float:
    """The pulse width (us) to send for a joint angle, within PULSE_RANGE_US."""
    low, high = PULSE_RANGE_US
    return min(high, max(low, raw_pulse_us(angle, joint)))


def angle_of_pulse(pulse: float, joint: JointCalibration) -> float:
    """The joint angle (rad) a pulse width stands for (the inverse of raw_pulse_us)."""
    centre = (joint.pulse_min_us + joint.pulse_max_us) / 2.0
    half = (joint.pulse_max_us - joint.pulse_min_us) / 2.0
    servo = (pulse - centre) / half * JOINT_LIMIT - joint.offset
    return -servo if joint.inverted else servo


def pca9685_prescale(frequency_hz: float, oscillator_hz: float = PCA9685_OSCILLATOR_HZ) -> int:
    """PRE_SCALE for a PWM frequency: round(osc / (4096 f)) - 1, within 3..255."""
    if not (math.isfinite(frequency_hz) and frequency_hz > 0):
        raise ValueError(f"frequency_hz: must be a finite number > 0, got {frequency_hz!r}")
    value = round(oscillator_hz / (PCA9685_STEPS * frequency_hz)) - 1
    low, high = PCA9685_PRESCALE_RANGE
    if not low <= value <= high:
        lo_f = oscillator_hz / (PCA9685_STEPS * (high + 1))
        hi_f = oscillator_hz / (PCA9685_STEPS * (low + 1))
        raise ValueError(f"frequency_hz: the PCA9685 reaches {lo_f:.0f}..{hi_f:.0f} Hz, got "
                         f"{frequency_hz:g}")
    return value


def pca9685_frequency(prescale: int, oscillator_hz: float = PCA9685_OSCILLATOR_HZ) -> float:
    """The PWM frequency a PRE_SCALE value gives: osc / (4096 (prescale + 1))."""
    return oscillator_hz / (PCA9685_STEPS * (prescale + 1))


def pca9685_counts(pulse: float, frequency_hz: float) -> tuple[int, int]:
    """(ON, OFF) counts of a pulse of ``pulse`` us at ``frequency_hz``: the output goes high at
    count 0 and low at round(pulse * f * 4096 / 1e6), within 0..4095."""
    off = round(pulse * frequency_hz * PCA9685_STEPS / 1e6)
    return 0, min(PCA9685_STEPS - 1, max(0, off))


class DriverState(enum.Enum):
    WAITING = "relaxed, waiting for the first command"
    ACTIVE = "following joint_commands"
    NEUTRAL = "no command for command_timeout: holding neutral"
    RELAXED = "no command for command_timeout + relax_timeout: relaxed"
    STOPPED = "stopped: relaxed, commands ignored until start"

    @property
    def powered(self) -> bool:
        """The servos get pulses (they hold or move) in this state."""
        return self in (DriverState.ACTIVE, DriverState.NEUTRAL)


@dataclass
class Counters:
    """What the driver has seen and done since it started."""

    commands: int = 0        # messages with at least one usable value
    ignored: int = 0         # messages ignored while stopped
    nonfinite: int = 0       # values that were not finite numbers (ignored)
    unknown: int = 0         # values for joints the robot does not have (ignored)
    clamps: int = 0          # values clamped to a joint's limits
    rate_limited: int = 0    # updates where a joint was held back by its max_velocity
    timeouts: int = 0        # command timeouts (went to neutral)
    relaxes: int = 0         # times the servos were relaxed after a timeout
    updates: int = 0         # update() calls

    def as_dict(self) -> dict[str, int]:
        return {f.name: getattr(self, f.name) for f in fields(self)}


@dataclass(frozen=True)
class CommandResult:
    """What became of one command: the joints taken, and names the robot does not have."""

    accepted: tuple[str, ...] = ()
    unknown: tuple[str, ...] = ()
    clamped: tuple[str, ...] = ()
    nonfinite: tuple[str, ...] = ()
    ignored: bool = False


@dataclass(frozen=True)
class ServoFrame:
    """What to send now: the angle of every joint (rad), or nothing when relaxed."""

    state: DriverState
    angles: dict[str, float] = field(default_factory=dict)

    @property
    def relaxed(self) -> bool:
        return not self.state.powered


class ServoSafety:
    """Clamps, rate limits and a watchdog between incoming commands and the servos.

    ``joints`` maps each joint name to its limits (``min``, ``max``, ``max_velocity``: a
    JointCalibration). ``command(...)`` takes a command, ``update(now)`` gives the frame to
    send, once per servo period. The sent angles start at neutral: a servo's true position is
    not known, so the first pulse after a relaxed spell moves it at its own speed.

    ``relax_timeout`` <= 0 holds neutral until the next command instead of relaxing."""

    def __init__(self, joints: Mapping[str, Any], command_timeout: float = 0.5,
                 relax_timeout: float = 2.0) -> None:
        if not (math.isfinite(command_timeout) and command_timeout > 0):
            raise ValueError(f"command_timeout: must be a finite number > 0, got "
                             f"{command_timeout!r}")
        if not math.isfinite(relax_timeout):
            raise ValueError(f"relax_timeout: must be a finite number, got {relax_timeout!r}")
        self.joints = dict(joints)
        self.names = list(self.joints)
        self.command_timeout = float(command_timeout)
        self.relax_timeout = float(relax_timeout)
        self.state = DriverState.WAITING
        self.counters = Counters()
        self.targets = {n: NEUTRAL for n in self.names}
        self.sent = {n: NEUTRAL for n in self.names}
        self.last_command: float | None = None
        self.neutral_since: float | None = None
        self._last_update: float | None = None

    def command(self, names: Iterable[str], positions: Iterable[float],
                now: float) -> CommandResult:
        """Take one command (JointState names and positions, rad) received at ``now``.
        Unknown names and values that are not finite are ignored (and counted); values beyond
        a joint's limits are clamped. A command with no usable value does not feed the
        watchdog."""
        if self.state is DriverState.STOPPED:
            self.counters.ignored += 1
            return CommandResult(ignored=True)
        accepted, unknown, clamped, nonfinite = [], [], [], []
        for name, value in zip(names, positions):
            joint = self.joints.get(name)
            if joint is None:
                unknown.append(name)
                continue
            try:
                q = float(value)
            except (TypeError, ValueError):
                q = math.nan
            if not math.isfinite(q):
                nonfinite.append(name)
                continue
            if q < joint.min or q > joint.max:
                clamped.append(name)
                q = min(joint.max, max(joint.min, q))
            self.targets[name] = q
            accepted.append(name)
        self.counters.unknown += len(unknown)
        self.counters.nonfinite += len(nonfinite)
        self.counters.clamps += len(clamped)
        if accepted:
            self.counters.commands += 1
            self.last_command = now
            self.neutral_since = None
            self.state = DriverState.ACTIVE
        return CommandResult(tuple(accepted), tuple(unknown), tuple(clamped), tuple(nonfinite))

    def update(self, now: float) -> ServoFrame:
        """The frame to send at ``now``: watchdog first, then each joint moved toward its
        target by at most max_velocity times the time since the last update."""
        self.counters.updates += 1
        dt = 0.0 if self._last_update is None else max(0.0, now - self._last_update)
        self._last_update = now
        if self.state is DriverState.ACTIVE and self.last_command is not None \
                and now - self.last_command > self.command_timeout:
            self.state = DriverState.NEUTRAL
            self.neutral_since = now
            self.counters.timeouts += 1
            self.targets = {n: NEUTRAL for n in self.names}
        if self.state is DriverState.NEUTRAL and self.relax_timeout > 0 \
                and self.neutral_since is not None \
                and now - self.neutral_since >= self.relax_timeout:
            self.state = DriverState.RELAXED
            self.counters.relaxes += 1
        if not self.state.powered:
            return ServoFrame(self.state)
        held_back = False
        for name in self.names:
            step = self.joints[name].max_velocity * dt
            error = self.targets[name] - self.sent[name]
            if abs(error) > step:
                held_back = True
                self.sent[name] += math.copysign(step, error)
            else:
                self.sent[name] = self.targets[name]
        if held_back:
            self.counters.rate_limited += 1
        return ServoFrame(self.state, dict(self.sent))

    def stop(self) -> None:
        """Relax every servo and ignore commands until start()."""
        self.state = DriverState.STOPPED
        self.targets = {n: NEUTRAL for n in self.names}

    def start(self) -> None:
        """Accept commands again; the servos stay relaxed until the next one arrives."""
        if self.state is DriverState.STOPPED:
            self.state = DriverState.WAITING
            self.last_command = None
            self.neutral_since = None


class Backend(Protocol):
    """What the driver needs of a servo output (tol_hardware.backends)."""

    name: str

    def set_pulse(self, channel: int, pulse: float) -> None: ...

    def relax_all(self) -> None: ...

    def close(self) -> None: ...


class ServoDriver:
    """ServoSafety plus a calibration and a backend: ``update(now)`` writes the pulses."""

    def __init__(self, calibration: Calibration, backend: Backend,
                 command_timeout: float = 0.5, relax_timeout: float = 2.0) -> None:
        self.calibration = calibration
        self.backend = backend
        self.safety = ServoSafety(calibration.joints, command_timeout, relax_timeout)
        self.pulses: dict[str, float | None] = {n: None for n in calibration.joints}
        self._relaxed = True
        self.backend.relax_all()

    @property
    def state(self) -> DriverState:
        return self.safety.state

    @property
    def counters(self) -> Counters:
        return self.safety.counters

    def command(self, names: Iterable[str], positions: Iterable[float],
                now: float) -> CommandResult:
        return self.safety.command(names, positions, now)

    def update(self, now: float) -> ServoFrame:
        frame = self.safety.update(now)
        if frame.relaxed:
            self.relax()
            return frame
        for name, angle in frame.angles.items():
            joint = self.calibration.joints[name]
            pulse = pulse_us(angle, joint)
            self.backend.set_pulse(joint.channel, pulse)
            self.pulses[name] = pulse
        self._relaxed = False
        return frame

    def relax(self) -> None:
        """Relax every servo (once per relaxed spell)."""
        if not self._relaxed:
            self.backend.relax_all()
            self._relaxed = True
        self.pulses = {n: None for n in self.pulses}

    def stop(self) -> None:
        self.safety.stop()
        self._relaxed = False      # relax now, even if the backend thinks it is relaxed
        self.relax()

    def start(self) -> None:
        self.safety.start()

    def close(self) -> None:
        """Relax every servo and release the backend."""
        try:
            self._relaxed = False
            self.relax()
        finally:
            self.backend.close()
