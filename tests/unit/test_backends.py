"""Servo outputs (tol_hardware.backends): the PCA9685's registers on a fake I2C bus, checked
against values worked out by hand from the datasheet; pigpio through a fake pi; the dry run."""

from __future__ import annotations

import json
import sys

import pytest

from tol_hardware.backends import (
    BackendError,
    DryBackend,
    FakeI2CBus,
    Pca9685Backend,
    PigpioBackend,
    open_backend,
    open_smbus,
)
from tol_hardware.calibration import default_calibration
from tol_hardware.pca9685 import (
    ALL_LED_OFF_H,
    FULL_BIT,
    MODE1,
    MODE1_AI,
    MODE1_SLEEP,
    MODE2,
    PRE_SCALE,
    led_register,
)


def pca(frequency_hz: float = 50.0, **bus_args):
    bus = FakeI2CBus(**bus_args)
    sleeps: list[float] = []
    return Pca9685Backend(bus, 0x40, frequency_hz, sleep=sleeps.append), bus, sleeps


def test_setup_turns_everything_off_then_sets_the_prescaler_asleep_and_wakes_up():
    backend, bus, sleeps = pca()
    regs = bus.registers[0x40]
    assert regs[PRE_SCALE] == 121                 # round(25e6 / (4096 * 50)) - 1
    assert regs[MODE1] & MODE1_AI and not regs[MODE1] & MODE1_SLEEP
    assert regs[MODE2] == 0x04                    # totem pole
    assert all(bus.channel_counts(k)[2] for k in range(16)), "a channel is not off"
    assert sleeps == [500e-6]                     # the oscillator's wake-up time
    sequence = [(reg, data[0]) for _, _, reg, data in bus.writes]
    assert sequence[0] == (ALL_LED_OFF_H, FULL_BIT)              # outputs off before anything
    k = sequence.index((PRE_SCALE, 121))
    assert sequence[k - 1][0] == MODE1 and sequence[k - 1][1] & MODE1_SLEEP
    assert sequence[k + 1] == (MODE1, 0x21)       # awake, auto-increment, all-call
    assert sequence[k + 2] == (MODE1, 0xA1)       # RESTART
    assert backend.frequency_hz == pytest.approx(50.0288, abs=1e-4)


# off = round(pulse_us * f * 4096 / 1e6), f the prescaler's frequency 25e6 / (4096 (p + 1))
@pytest.mark.parametrize(("frequency", "pulse", "off"), [
    (50, 1500, 307),      # p = 121, f = 50.029 Hz: 307.38
    (50, 1000, 205),      # 204.92
    (50, 2000, 410),      # 409.84
    (50, 500, 102),       # 102.46
    (50, 2500, 512),      # 512.29
    (60, 1500, 368),      # p = round(101.73) - 1 = 101, f = 59.838 Hz: 367.65
    (200, 1500, 1210),    # p = round(30.52) - 1 = 30, f = 196.89 Hz: 1209.67
])
def test_a_pulse_is_written_as_the_channels_four_led_registers(frequency, pulse, off):
    backend, bus, _ = pca(frequency)
    backend.set_pulse(3, pulse)
    _, _, reg, data = bus.writes[-1]
    assert reg == led_register(3) == 0x12
    assert data == (0, 0, off & 0xFF, off >> 8)
    assert bus.channel_counts(3) == (0, off, False)


def test_hand_computed_register_bytes_at_50_hz():
    backend, bus, _ = pca()
    backend.set_pulse(0, 1500)        # 307 = 0x133
    backend.set_pulse(15, 2000)       # 410 = 0x19A
    regs = bus.registers[0x40]
    assert [regs[r] for r in range(0x06, 0x0A)] == [0x00, 0x00, 0x33, 0x01]
    assert [regs[r] for r in range(0x42, 0x46)] == [0x00, 0x00, 0x9A, 0x01]


def test_unchanged_pulses_are_not_written_again_and_relaxing_sets_the_full_off_bits():
    backend, bus, _ = pca()
    backend.set_pulse(2, 1500)
    n = len(bus.writes)
    backend.set_pulse(2, 1500.4)                  # the same count
    assert len(bus.writes) == n
    backend.relax(2)
    assert bus.writes[-1][2:] == (led_register(2), (0, 0, 0, FULL_BIT))
    assert bus.channel_counts(2)[2]
    backend.set_pulse(2, 1500)                    # written again after a relax
    backend.set_pulse(5, 1200)
    assert not bus.channel_counts(2)[2] and not bus.channel_counts(5)[2]
    backend.relax_all()
    assert bus.writes[-1][2:] == (ALL_LED_OFF_H, (FULL_BIT,))
    assert all(bus.channel_counts(k)[2] for k in range(16))
    backend.set_pulse(5, 1200)
    assert bus.channel_counts(5) == (0, 246, False)       # 1200 * 50.029 * 4096e-6 = 245.9
    backend.close()
    assert all(bus.channel_counts(k)[2] for k in range(16))
    assert not bus.closed                         # the caller's bus stays open


def test_pulses_are_clamped_and_channels_checked():
    backend, bus, _ = pca()
    backend.set_pulse(1, 9000)
    assert bus.channel_counts(1)[1] == 512        # 2500 us
    with pytest.raises(ValueError, match=r"0\.\.15"):
        backend.set_pulse(16, 1500)


def test_the_fake_bus_behaves_like_a_pca9685_where_the_driver_relies_on_it(tmp_path):
    bus = FakeI2CBus(path=tmp_path / "bus.jsonl", clock=lambda: 12.5)
    bus.write_byte_data(0x40, PRE_SCALE, 50)      # awake? no: asleep at power-on, so taken
    assert bus.read_byte_data(0x40, PRE_SCALE) == 50
    bus.write_byte_data(0x40, MODE1, 0x01)        # awake, no auto-increment
    bus.write_byte_data(0x40, PRE_SCALE, 99)      # blocked while awake
    assert bus.read_byte_data(0x40, PRE_SCALE) == 50
    bus.write_i2c_block_data(0x40, 0x06, [1, 2, 3, 4])
    assert [bus.registers[0x40][r] for r in range(6, 10)] == [4, 0, 0, FULL_BIT]
    bus.write_byte_data(0x40, MODE1, 0x21)
    bus.write_i2c_block_data(0x40, 0x06, [1, 2, 3, 4])
    assert bus.read_i2c_block_data(0x40, 0x06, 4) == [1, 2, 3, 4]
    bus.write_byte_data(0x40, 0xFD, FULL_BIT)
    assert bus.read_byte_data(0x40, 0xFD) == 0 and bus.registers[0x40][0x09] == FULL_BIT
    with pytest.raises(OSError, match="no device at 0x41"):
        bus.read_byte_data(0x41, MODE1)
    bus.close()
    lines = [json.loads(line) for line in (tmp_path / "bus.jsonl").read_text().splitlines()]
    assert lines[0] == {"t": 12.5, "address": 0x40, "register": PRE_SCALE, "data": [50]}
    assert len(lines) == len(bus.writes) == 7


def test_no_pca9685_at_the_address_is_a_clear_error():
    with pytest.raises(BackendError, match=r"no PCA9685 answers at address 0x41 on /dev/i2c-1"):
        Pca9685Backend(FakeI2CBus((0x40,)), 0x41)
    with pytest.raises(ValueError, match="frequency_hz"):
        Pca9685Backend(FakeI2CBus(), 0x40, 5000)


def test_smbus2_opens_a_real_bus_or_says_why_not(monkeypatch):
    with pytest.raises(BackendError, match=r"cannot open /dev/i2c-99: .*enable I2C"):
        open_smbus(99)
    monkeypatch.setitem(sys.modules, "smbus2", None)
    with pytest.raises(BackendError, match="needs the Python package smbus2"):
        open_smbus(1)


class FakePi:
    def __init__(self, connected: bool = True) -> None:
        self.connected = connected
        self.calls: list[tuple[int, int]] = []
        self.stopped = False

    def set_servo_pulsewidth(self, pin: int, width: int) -> None:
        self.calls.append((pin, width))

    def stop(self) -> None:
        self.stopped = True


def test_pigpio_sends_whole_microseconds_and_zero_to_relax(monkeypatch):
    pi = FakePi()
    backend = PigpioBackend([17, 4], pi=pi)
    assert pi.calls == [(4, 0), (17, 0)]
    backend.set_pulse(17, 1600.4)
    backend.set_pulse(17, 1600.2)                 # the same width: not sent again
    backend.set_pulse(4, 100)                     # clamped to 500
    backend.set_pulse(22, 1500)                   # a pin moved to later: relaxed with the rest
    assert pi.calls[2:] == [(17, 1600), (4, 500), (22, 1500)]
    backend.close()
    assert pi.calls[-3:] == [(4, 0), (17, 0), (22, 0)] and pi.stopped
    with pytest.raises(ValueError, match=r"GPIO pin 0\.\.31"):
        backend.set_pulse(40, 1500)
    with pytest.raises(BackendError, match="cannot reach the pigpio daemon"):
        PigpioBackend([4], pi=FakePi(connected=False))
    monkeypatch.setitem(sys.modules, "pigpio", None)
    with pytest.raises(BackendError, match="needs the Python package pigpio"):
        PigpioBackend([4])


def test_dry_backend_records_what_it_would_send():
    dry = DryBackend()
    dry.set_pulse(1, 1500)
    dry.set_pulse(1, 1500)
    dry.relax(1)
    dry.set_pulse(2, 1700)
    dry.close()
    assert dry.log == [("pulse", 1, 1500), ("relax", 1), ("pulse", 2, 1700), ("relax_all",)]
    assert dry.pulses == {1: None, 2: None} and dry.closed


def test_open_backend_follows_the_calibration(spider, tmp_path):
    cal = default_calibration(spider)
    assert isinstance(open_backend(cal.with_backend("dry")), DryBackend)
    fake = open_backend(cal, tmp_path / "bus.jsonl")
    assert isinstance(fake, Pca9685Backend) and "0x40" in fake.describe()
    fake.set_pulse(0, 1500)
    fake.close()
    assert fake.bus.closed
    lines = (tmp_path / "bus.jsonl").read_text().splitlines()
    assert json.loads(lines[-1])["register"] == ALL_LED_OFF_H
    with pytest.raises(ValueError, match="fake_bus: a fake I2C bus needs backend pca9685"):
        open_backend(cal.with_backend("pigpio"), tmp_path / "x.jsonl")


def test_the_hardware_libraries_are_imported_only_by_the_backend_that_needs_them():
    import subprocess

    code = ("import sys, tol_hardware.backends, tol_hardware.servo_driver_node; "
            "print(sorted({'smbus2', 'pigpio'} & set(sys.modules)))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120, check=True).stdout
    assert out.strip() == "[]"
