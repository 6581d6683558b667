"""The servo driver end to end, without hardware: servo_driver_node on a fake PCA9685 (its
register writes logged to a file) driven by controller_node, which walks on a pose stream this
test plays back from a fast trial. The pulse widths in the registers are worked out here from
the datasheet and the calibration, independently of tol_hardware.servo."""

from __future__ import annotations

import itertools
import json
import math
import os
import signal
import time
from pathlib import Path

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosproc import NodeProcess, client, nodes
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from tol_controller.body import brain_file_for, load_body, resolve_robot_file
from tol_controller.brain import load_brain
from tol_hardware.calibration import calibration_text, default_calibration
from tol_sim.trial import TrialRunner

pytestmark = pytest.mark.ros
RELIABLE = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
LIMIT = math.pi / 4
# The PCA9685 at 50 Hz: prescale round(25e6 / (4096 * 50)) - 1 = 121, so the PWM runs at
# 25e6 / (4096 * 122) Hz and one count is 1e6 / (f * 4096) = 4.88 us.
FREQUENCY = 25e6 / (4096 * 122)
# The test robot's wiring: channels out of joint order, one joint inverted, one with an offset,
# one with other end pulses, narrow limits on two (the spider's brain asks for +-45 degrees, so
# they clamp), and a servo speed no command reaches (no rate limit: every command is sent as
# it is, with servo_model direct: the simulator's servo model has tests of its own in
# tests/unit/test_driver_servo_model.py).
JOINTS = {
    "joint_front": {"channel": 5, "inverted": False, "offset": 0.0, "pulse_min_us": 1000,
                    "pulse_max_us": 2000, "min": -0.5, "max": 0.6, "max_velocity": 1000.0},
    "joint_back": {"channel": 0, "inverted": True, "offset": 0.0, "pulse_min_us": 1000,
                   "pulse_max_us": 2000, "min": -LIMIT, "max": LIMIT, "max_velocity": 1000.0},
    "joint_left": {"channel": 11, "inverted": False, "offset": math.radians(4.0),
                   "pulse_min_us": 1000, "pulse_max_us": 2000, "min": -0.7, "max": 0.7,
                   "max_velocity": 1000.0},
    "joint_right": {"channel": 2, "inverted": False, "offset": 0.0, "pulse_min_us": 1100,
                    "pulse_max_us": 1950, "min": -LIMIT, "max": LIMIT, "max_velocity": 1000.0},
}
CHANNEL = {name: j["channel"] for name, j in JOINTS.items()}


def expected_count(name: str, q: float) -> int:
    """The OFF count a joint angle must give: clamp, invert, offset, linear pulse, counts."""
    j = JOINTS[name]
    q = min(j["max"], max(j["min"], q))
    servo = (-q if j["inverted"] else q) + j["offset"]
    centre = (j["pulse_min_us"] + j["pulse_max_us"]) / 2
    half = (j["pulse_max_us"] - j["pulse_min_us"]) / 2
    pulse = min(2500.0, max(500.0, centre + servo / LIMIT * half))
    return round(pulse * FREQUENCY * 4096 / 1e6)


def write_calibration(path: Path) -> None:
    lines = ["backend: pca9685", "frequency_hz: 50", "i2c_bus: 1", "address: 0x40", "joints:"]
    for name, j in JOINTS.items():
        lines.append(f"  {name}:")
        lines += [f"    {k}: {json.dumps(v)}" for k, v in j.items()]
    path.write_text("\n".join(lines) + "\n")


class Registers:
    """The fake PCA9685's channels replayed from the driver's write log: after each write,
    (time, {channel: OFF count, or None when the full-off bit is set})."""

    def __init__(self, log: Path) -> None:
        self.log = log
        self.prescale: int | None = None
        self.states: list[tuple[float, dict[int, int | None]]] = []
        self.writes: list[dict] = []

    def read(self) -> Registers:
        self.states, self.writes, self.prescale = [], [], None
        channels: dict[int, int | None] = dict.fromkeys(range(16))
        text = self.log.read_text() if self.log.exists() else ""
        for line in text.splitlines():
            if not line.endswith("}"):
                continue                   # a line being written
            w = json.loads(line)
            self.writes.append(w)
            reg, data = w["register"], w["data"]
            if reg == 0xFE:
                self.prescale = data[0]
            elif reg == 0xFD:              # ALL_LED_OFF_H
                if data[0] & 0x10:
                    channels = dict.fromkeys(range(16))
            elif 0x06 <= reg < 0x46 and (reg - 0x06) % 4 == 0 and len(data) == 4:
                ch = (reg - 0x06) // 4
                on, off = data[0] | data[1] << 8, data[2] | (data[3] & 0x0F) << 8
                assert on == 0, f"channel {ch}: ON count {on}"
                channels[ch] = None if data[3] & 0x10 else off
            else:
                continue
            self.states.append((w["t"], dict(channels)))
        return self

    def at(self, t: float) -> dict[int, int | None]:
        state: dict[int, int | None] = dict.fromkeys(range(16))
        for ts, s in self.states:
            if ts > t:
                break
            state = s
        return state

    def first_time(self, ok, after: float) -> float | None:
        return next((t for t, s in self.states if t >= after and ok(s)), None)


def stamp(msg) -> float:
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


def matches(state: dict[int, int | None], names, positions) -> bool:
    return all(state[CHANNEL[n]] is not None
               and abs(state[CHANNEL[n]] - expected_count(n, q)) <= 1
               for n, q in zip(names, positions))


NEUTRAL = {CHANNEL[n]: expected_count(n, 0.0) for n in JOINTS}


def is_neutral(state) -> bool:
    return all(state[ch] is not None and abs(state[ch] - c) <= 1 for ch, c in NEUTRAL.items())


def all_off(state) -> bool:
    return all(v is None for v in state.values())


def recorded_poses(duration: float = 5.0):
    body_file = resolve_robot_file("spider")
    runner = TrialRunner()
    try:
        trial = runner.run(load_body(body_file), load_brain(brain_file_for(body_file)),
                           (10.0, 0.0), duration)
    finally:
        runner.close()
    assert trial.ok and len(trial.path) > 10
    return [(float(x), float(y), float(h)) for _, x, y, h in trial.path]


class Rig:
    """The client's side of the end-to-end test: what the controller commands, what the driver
    reports, and the pose stream the controller walks on (a fast trial's path, played back)."""

    def __init__(self, c, driver, ctl, bus_log: Path, poses) -> None:
        self.c, self.driver, self.ctl, self.bus_log = c, driver, ctl, bus_log
        self.poses = poses
        # (the controller's stamp, names, positions): the stamp is when it was published,
        # however late this process hears of it.
        self.commands: list[tuple[float, list[str], list[float]]] = []
        self.states: list[JointState] = []
        self.diagnostics: list[DiagnosticArray] = []
        c.node.create_subscription(
            JointState, "joint_commands",
            lambda m: self.commands.append((stamp(m), list(m.name), list(m.position))),
            RELIABLE)
        c.node.create_subscription(JointState, "joint_states", self.states.append, RELIABLE)
        c.node.create_subscription(DiagnosticArray, "diagnostics", self.diagnostics.append,
                                   RELIABLE)
        self.pose_pub = c.node.create_publisher(PoseStamped, "pose", RELIABLE)
        self.k, self.last_pose = 0, 0.0

    def stream(self, seconds: float) -> None:
        """Play the trial's path as PoseStamped at 10 Hz, stamped now."""
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            x, y, h = self.poses[self.k % len(self.poses)]
            self.k += 1
            msg = PoseStamped()
            msg.header.stamp = self.c.node.get_clock().now().to_msg()
            msg.header.frame_id = "world"
            msg.pose.position.x, msg.pose.position.y = x, y
            msg.pose.orientation.z, msg.pose.orientation.w = math.sin(h / 2), math.cos(h / 2)
            self.pose_pub.publish(msg)
            self.last_pose = time.time()
            self.c.spin_for(0.1)

    def walking(self) -> bool:
        return any(any(abs(q) > 0.05 for q in p) for _, _, p in self.commands[-3:])

    def walk_until_walking(self, step: float, timeout: float = 30.0) -> None:
        deadline = time.monotonic() + timeout
        while not self.walking():
            assert time.monotonic() < deadline, f"no walking ({self.ctl.output()[-500:]})"
            self.stream(step)


def check_walking(rig: Rig) -> None:
    """1. Walking: every command reaches the registers through the calibration."""
    rig.walk_until_walking(0.5)
    start = time.time()
    rig.stream(4.0)
    rig.c.spin_for(0.3)
    regs = Registers(rig.bus_log).read()
    assert regs.prescale == 121
    walk = [cmd for cmd in rig.commands if cmd[0] >= start]
    assert len(walk) >= 25, len(walk)
    assert all(n == list(JOINTS) for _, n, _ in walk)
    # The driver's ticks, from the stamps of the joint_states it publishes at each one.
    ticks = sorted(stamp(m) for m in rig.states)
    if not ticks or ticks[0] > start - 0.1:
        ticks.insert(0, start - 1.0)      # a driver that had not run yet was stalled too
    stalls = [(a, b) for a, b in itertools.pairwise(ticks) if b - a > 0.1]
    missed, excused = [], []
    for (t, names, positions), nxt in itertools.pairwise(walk):
        lo, hi = t - 0.01, nxt[0] + 0.1
        window = [regs.at(lo)] + [s for ts, s in regs.states if lo <= ts <= hi]
        if any(matches(s, names, positions) for s in window):
            continue
        # A 50 Hz driver sends the newest command at each tick, so it may skip one that the
        # next replaced within two ticks (the controller's timer catching up after a delay)
        # and those that came while it did not run for 100 ms or in the 0.3 s after, when it
        # works off a queue of commands (starved on a loaded machine: 3 test workers on 2
        # cores). A command held while the driver ticked and still not sent is a fault.
        stalled = any(a <= hi and b + 0.3 >= t for a, b in stalls)
        if nxt[0] - t < 0.04 or stalled:
            excused.append(round(t - start, 3))
        else:
            missed.append(round(t - start, 3))
    assert not missed, f"commands (s after start) not sent while the driver ran: {missed}; " \
                       f"excused: {excused}; driver stalls: {stalls}"
    assert len(walk) - len(excused) >= 15, f"the driver ran too little to judge: {stalls}"
    # ... and nothing but commanded pulses is written: on each channel the writes are the
    # commands in their order (a starved driver may send one late or skip some, never one
    # that was not commanded or one older than the last it sent), or the watchdog's neutral.
    commands = sorted(rig.commands, key=lambda c: c[0])
    for name, ch in CHANNEL.items():
        k, j = list(JOINTS).index(name), 0
        for w in regs.writes:
            if w["t"] < start or w["register"] != 0x06 + 4 * ch or w["data"][3] & 0x10:
                continue
            off = w["data"][2] | (w["data"][3] & 0x0F) << 8
            if abs(off - NEUTRAL[ch]) <= 1:
                continue
            j = next((i for i in range(j, len(commands)) if commands[i][0] <= w["t"]
                      and abs(off - expected_count(name, commands[i][2][k])) <= 1), None)
            assert j is not None, f"{name}: a write of count {off} at " \
                                  f"{w['t'] - start:.3f} s that no command since the last " \
                                  f"one sent asks for"
    clamped = [p for _, _, p in walk if not -0.5 <= p[0] <= 0.6]
    assert clamped, "the test should exercise the limits"
    # joint_states carries what was sent: the clamped commands.
    sent = [list(m.position) for m in rig.states]
    assert sent and all(-0.5 - 1e-9 <= p[0] <= 0.6 + 1e-9 for p in sent)
    assert all(list(m.name) == list(JOINTS) for m in rig.states)


def check_poses_stop(rig: Rig) -> None:
    """2. Poses stop: the controller holds neutral after its input_timeout (0.5 s, checked at
    its 8 Hz ticks), and the driver sends it."""
    last_pose = rig.last_pose
    rig.c.spin_for(1.5)
    regs = Registers(rig.bus_log).read()
    t_neutral = regs.first_time(is_neutral, last_pose)
    assert t_neutral is not None, "no neutral pulses after the poses stopped"
    assert t_neutral - last_pose <= 0.5 + 0.125 + 0.1, t_neutral - last_pose
    assert all(q == 0.0 for q in rig.commands[-1][2])


def check_controller_dies(rig: Rig) -> None:
    """3. The controller dies mid-stride: the driver's own watchdog sends neutral within
    command_timeout, then relaxes every servo relax_timeout later."""
    rig.stream(1.0)
    while not rig.walking():
        rig.stream(0.3)
    rig.ctl.stop()
    rig.c.spin_for(2.0)
    last_command, names, positions = rig.commands[-1]
    regs = Registers(rig.bus_log).read()
    held = regs.at(last_command + 0.35)       # the last command, held until timeout
    assert matches(held, names, positions) and not is_neutral(held), (held, positions)
    t_neutral = regs.first_time(is_neutral, last_command + 0.35)
    assert t_neutral is not None, f"no neutral after the commands stopped " \
                                  f"({rig.driver.output()[-500:]})"
    assert 0.45 <= t_neutral - last_command <= 0.6, t_neutral - last_command
    t_off = regs.first_time(all_off, t_neutral)
    assert t_off is not None and 0.8 <= t_off - t_neutral <= 1.3, t_off
    assert any(s.values and {v.key: v.value for v in s.values}["timeouts"] != "0"
               for d in rig.diagnostics[-3:] for s in d.status)


def check_stop_and_start(rig: Rig) -> None:
    """4. ~/stop relaxes every channel and keeps them relaxed whatever arrives; ~/start
    resumes."""
    c, bus_log = rig.c, rig.bus_log
    cmd_pub = c.node.create_publisher(JointState, "joint_commands", RELIABLE)

    def command(seconds: float, q: float = 0.3) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            cmd_pub.publish(JointState(name=list(JOINTS), position=[q] * 4))
            c.spin_for(0.05)

    command(1.0)
    assert matches(Registers(bus_log).read().at(time.time()), list(JOINTS), [0.3] * 4)
    stop = c.node.create_client(Trigger, "servo_driver_node/stop")
    start_srv = c.node.create_client(Trigger, "servo_driver_node/start")
    before = time.time()
    reply = c.call(stop, Trigger.Request())
    assert reply.success, reply.message
    command(0.7)
    regs = Registers(bus_log).read()
    assert all_off(regs.at(time.time()))
    after_stop = [w for w in regs.writes if w["t"] >= before]
    assert [w["register"] for w in after_stop] == [0xFD] and after_stop[0]["data"] == [0x10]
    assert c.call(start_srv, Trigger.Request()).success
    command(0.7, 0.1)
    assert matches(Registers(bus_log).read().at(time.time()), list(JOINTS), [0.1] * 4)
    n = len(rig.diagnostics)
    while len(rig.diagnostics) == n:          # commands go on: the driver stays active
        command(0.1, 0.1)
    diag = {v.key: v.value for v in rig.diagnostics[-1].status[0].values}
    assert diag["backend"] == "pca9685" and diag["state"] == "active"
    assert int(diag["clamps"]) > 0 and int(diag["timeouts"]) >= 1
    assert diag["rate_hz"] == "50"


@pytest.mark.slow
def test_driver_follows_the_controller_through_the_calibration_and_its_watchdogs(
        ros_domain, tmp_path):
    poses = recorded_poses()
    cal_file, bus_log = tmp_path / "spider.calibration.yaml", tmp_path / "bus.jsonl"
    write_calibration(cal_file)
    driver_args = ("tol_hardware", "servo_driver_node", "--ros-args", "-p", "robot:=spider",
                   "-p", f"calibration:={cal_file}", "-p", f"fake_bus:={bus_log}",
                   "-p", "command_timeout:=0.5", "-p", "relax_timeout:=1.0", "-p", "rate:=50.0",
                   "-p", "servo_model:=direct", "-p", "start_speed:=0.0")
    # start_speed 0: every command as it is from the first (the safe start has its own test)
    with nodes(ros_domain, driver_args) as (driver,), client(ros_domain) as c:
        ctl = NodeProcess(ros_domain, "tol_controller", "controller_node", "--ros-args",
                          "-p", "robot:=spider", "-p", "pose_source:=pose")
        try:
            rig = Rig(c, driver, ctl, bus_log, poses)
            c.spin_until(lambda: len(rig.commands) >= 3 and bool(rig.diagnostics), 60.0,
                         f"controller commands and driver diagnostics (driver: "
                         f"{driver.output()[-500:]} ctl: {ctl.output()[-500:]})")
            check_walking(rig)
            check_poses_stop(rig)
            check_controller_dies(rig)
        finally:
            ctl.stop()
        check_stop_and_start(rig)
        # 5. SIGTERM: the servos are relaxed on the way out.
        os.kill(driver.proc.pid, signal.SIGTERM)
        assert driver.proc.wait(timeout=15) == 0, driver.output()[-1000:]
        regs = Registers(bus_log).read()
        assert regs.writes[-1]["register"] == 0xFD and all_off(regs.states[-1][1])


@pytest.mark.slow
def test_dry_run_works_anywhere_and_bad_parameters_exit_with_code_2(ros_domain, tmp_path):
    with nodes(ros_domain, ("tol_hardware", "servo_driver_node", "--ros-args",
                            "-p", "robot:=spider", "-p", "backend:=dry")) as (drv,), \
            client(ros_domain) as c:
        states: list[JointState] = []
        c.node.create_subscription(JointState, "joint_states", states.append, RELIABLE)
        pub = c.node.create_publisher(JointState, "joint_commands", RELIABLE)
        body = load_body(resolve_robot_file("spider"))
        start = time.monotonic()
        deadline = start + 60
        # the safe start powers the joints one by one: until all are, joint_states names fewer
        while not states or len(states[-1].name) < len(body.joint_names):
            assert time.monotonic() < deadline, drv.output()[-500:]
            pub.publish(JointState(name=[*body.joint_names, "joint_nope"],
                                   position=[0.1, math.nan, 0.2, 0.0, 1.0]))
            c.spin_for(0.1)
        assert list(states[-1].name) == body.joint_names
        c.spin_for(0.5)
        assert drv.alive()
        elapsed = time.monotonic() - start
    out = drv.output()
    assert "servo model first_order (gain 7.2 1/s, 120 Hz, max 5.236 rad/s)" in out, out
    assert 1 <= out.count("no joint 'joint_nope'") <= 1 + elapsed // 5   # one per 5 s
    assert "not a finite number for joint_back" in out
    bad = tmp_path / "bad.yaml"
    bad.write_text(calibration_text(default_calibration(body)).replace("channel: 0",
                                                                      "chanel: 0"))
    gecko = tmp_path / "gecko.calibration.yaml"      # same joint names as the spider's
    gecko.write_text(calibration_text(default_calibration(body)).replace('robot: "spider"',
                                                                        'robot: "gecko"'))
    fifo = tmp_path / "fifo.yaml"
    os.mkfifo(fifo)
    for args, message in [
        (["-p", "backend:=servo"], "backend: must be one of pca9685, pigpio, dry, got 'servo'"),
        (["-p", "rate:=0"], "rate: must be a finite number > 0 and <= 1000, got 0"),
        (["-p", "servo_model:=snap"],
         "servo_model: must be one of first_order, direct, got 'snap'"),
        (["-p", f"calibration:={bad}"],
         "joints.joint_front.chanel: unknown key (did you mean 'channel'?)"),
        (["-p", "robot:=nosuch"], "no robot file 'nosuch'"),
        # rclpy's RCLError traceback, before: one line now, for every node (node_main.init)
        (["-p", "calibration:="], "parameter calibration: no value after ':='"),
        (["-p", f"calibration:={gecko}"], "robot: this calibration is for robot 'gecko', not "
                                          "'spider'"),
        (["-p", f"calibration:={fifo}"], "fifo.yaml is not a regular file (a FIFO)"),
        (["-p", f"fake_bus:={fifo}"], "parameter fake_bus: '" + str(fifo) + "' is a FIFO"),
        (["--params-file", str(fifo)], "--params-file '" + str(fifo) + "' is a FIFO"),
        # A typo is not ignored (rclpy's default): the node says which name it does not have.
        (["-p", "backend:=dry", "-p", "rat:=10.0"], "unknown parameter 'rat' (did you mean "
                                                    "'rate'?)"),
    ]:
        proc = NodeProcess(ros_domain, "tol_hardware", "servo_driver_node", "--ros-args",
                           "-p", "robot:=spider", *args)
        assert proc.proc.wait(timeout=60) == 2, proc.output()
        lines = [ln for ln in proc.output().splitlines() if ln.startswith("servo_driver_node:")]
        assert len(lines) == 1 and message in lines[0], proc.output()


@pytest.mark.slow
def test_a_command_of_10000_unknown_names_is_one_warning_and_no_stall(ros_domain):
    """Once 10,000 WARN lines and a 5.1 s stall without servo updates or joint_states."""
    body = load_body(resolve_robot_file("spider"))
    with nodes(ros_domain, ("tol_hardware", "servo_driver_node", "--ros-args",
                            "-p", "robot:=spider", "-p", "backend:=dry",
                            "-p", "servo_model:=direct", "-p", "start_speed:=0.0")
               ) as (drv,), client(ros_domain) as c:
        states: list[tuple[float, JointState]] = []
        c.node.create_subscription(JointState, "joint_states",
                                   lambda m: states.append((time.monotonic(), m)), RELIABLE)
        pub = c.node.create_publisher(JointState, "joint_commands", RELIABLE)
        good = JointState(name=body.joint_names, position=[0.1] * len(body.joint_names))
        deadline = time.monotonic() + 60
        while not states:
            assert time.monotonic() < deadline, drv.output()[-500:]
            pub.publish(good)
            c.spin_for(0.1)
        names = [f"nope_{k}" for k in range(10_000)]
        flood = JointState(name=[*names, *body.joint_names],
                           position=[0.0] * len(names) + [0.3] * len(body.joint_names))
        start = time.monotonic()
        deadline = start + 30
        for k in itertools.count():      # until the flood's own joints are sent (3 at least)
            if k >= 3 and all(abs(q - 0.3) < 1e-6 for q in states[-1][1].position):
                break
            assert time.monotonic() < deadline, drv.output()[-500:]
            pub.publish(flood)
            c.spin_for(0.2)
        c.spin_for(1.0)
        end = time.monotonic()
        assert drv.alive()
    out = drv.output()
    warned = [ln for ln in out.splitlines() if "no joint 'nope_0'" in ln]
    assert 1 <= len(warned) <= 1 + (end - start) // 5, warned     # one per 5 s, not 10,000
    assert "and 9997 more in the robot" in warned[0], warned
    assert "nope_5000" not in out
    # joint_states kept coming at the driver's rate while the floods arrived (50 Hz; the
    # stall once left a 5.1 s gap): no gap of a second between two
    times = [t for t, _ in states if start <= t <= end]
    assert len(times) > 10 and max(b - a for a, b in itertools.pairwise(times)) < 1.0


def channel_series(regs: Registers) -> dict[int, list[tuple[float, int | None]]]:
    """Each channel's (time, OFF count or None: no pulses) at every write that set it."""
    out: dict[int, list[tuple[float, int | None]]] = {ch: [] for ch in range(16)}
    for w in regs.writes:
        reg, data = w["register"], w["data"]
        if reg == 0xFD and data[0] & 0x10:
            for series in out.values():
                series.append((w["t"], None))
        elif 0x06 <= reg < 0x46 and (reg - 0x06) % 4 == 0 and len(data) == 4:
            off = data[2] | (data[3] & 0x0F) << 8
            out[(reg - 0x06) // 4].append((w["t"], None if data[3] & 0x10 else off))
    return out


TICK = 1 / 50.0     # s, the driver's default period (its rate parameter)


@pytest.mark.slow
def test_at_start_up_the_joints_power_one_by_one_and_none_moves_faster_than_start_speed(
        ros_domain, tmp_path):
    """Decoded from the fake PCA9685's register writes: the joints' first pulses come in
    joint order start_interval apart, at neutral, and no joint moves faster than start_speed
    (one count of slack for the 4.9 us steps) until all got to the first command's pose."""
    cal_file, bus_log = tmp_path / "spider.calibration.yaml", tmp_path / "bus.jsonl"
    write_calibration(cal_file)         # max_velocity 1000 rad/s: only start_speed limits
    speed, interval = 0.8, 0.2
    pose = {"joint_front": 0.5, "joint_back": -0.6, "joint_left": 0.6, "joint_right": -0.7}
    with nodes(ros_domain, ("tol_hardware", "servo_driver_node", "--ros-args",
                            "-p", "robot:=spider", "-p", f"calibration:={cal_file}",
                            "-p", f"fake_bus:={bus_log}", "-p", f"start_speed:={speed}",
                            "-p", f"start_interval:={interval}")) as (drv,), \
            client(ros_domain) as c:
        pub = c.node.create_publisher(JointState, "joint_commands", RELIABLE)
        c.spin_until(lambda: pub.get_subscription_count() > 0, 30.0, drv.output()[-300:])
        names = list(JOINTS)
        end = time.monotonic() + 3.0
        while time.monotonic() < end:
            pub.publish(JointState(name=names, position=[pose[n] for n in names]))
            c.spin_for(0.05)
        assert drv.alive(), drv.output()[-500:]
    series = channel_series(Registers(bus_log).read())
    firsts = []
    for name in names:
        j, s = JOINTS[name], series[CHANNEL[name]]
        pulses = [(t, n) for t, n in s if n is not None]
        assert pulses and abs(pulses[0][1] - expected_count(name, 0.0)) <= 1, (name, pulses[:2])
        firsts.append(pulses[0][0])
        counts_per_rad = (j["pulse_max_us"] - j["pulse_min_us"]) / 2 / LIMIT * FREQUENCY \
            * 4096 / 1e6
        # The log's times are those of the writes, which follow the driver's ticks: a write
        # held back by a starved process (one 50 Hz tick, CI saw 3 counts in 18.9 ms) shows
        # the next move as faster than the tick-to-tick move it was. A driver that ignored
        # start_speed would jump to the pose (65-90 counts away) in one tick, far beyond this.
        for (t1, n1), (t2, n2) in itertools.pairwise(pulses):
            assert abs(n2 - n1) - 1 <= speed * (t2 - t1 + TICK) * counts_per_rad + 1e-9, \
                (name, t2 - firsts[0], n1, n2, t2 - t1)
        assert abs(pulses[-1][1] - expected_count(name, pose[name])) <= 1, (name, pulses[-1])
    gaps = [b - a for a, b in itertools.pairwise(firsts)]
    assert all(interval - 0.03 <= g for g in gaps), gaps


@pytest.mark.slow
def test_a_driver_killed_mid_stride_leaves_no_servo_pulsing(ros_domain, tmp_path):
    """SIGKILL of the driver's whole process group (no shutdown, no relax of its own): its
    guard, a process of its own session, relaxes every channel over its own bus."""
    cal_file, bus_log = tmp_path / "spider.calibration.yaml", tmp_path / "bus.jsonl"
    write_calibration(cal_file)
    drv = NodeProcess(ros_domain, "tol_hardware", "servo_driver_node", "--ros-args",
                      "-p", "robot:=spider", "-p", f"calibration:={cal_file}",
                      "-p", f"fake_bus:={bus_log}", "-p", "start_speed:=0.0",
                      "-p", "relax_timeout:=100.0", "-p", "command_timeout:=100.0")
    try:
        with client(ros_domain) as c:
            pub = c.node.create_publisher(JointState, "joint_commands", RELIABLE)
            deadline = time.monotonic() + 60
            while not matches(Registers(bus_log).read().at(time.time()), list(JOINTS),
                              [0.3] * 4):
                assert time.monotonic() < deadline and drv.alive(), drv.output()[-500:]
                pub.publish(JointState(name=list(JOINTS), position=[0.3] * 4))
                c.spin_for(0.05)
        assert "guard pid" in drv.output()
        killed = time.time()
        os.killpg(drv.proc.pid, signal.SIGKILL)
        drv.proc.wait()
        deadline = time.monotonic() + 20
        while not all_off(Registers(bus_log).read().at(time.time())):
            assert time.monotonic() < deadline, "still pulsing after the driver died"
            time.sleep(0.05)
        regs = Registers(bus_log).read()
        last = [w for w in regs.writes if w["t"] >= killed]
        assert [(w["register"], w["data"]) for w in last] == [(0xFD, [0x10])]
    finally:
        drv.kill()
