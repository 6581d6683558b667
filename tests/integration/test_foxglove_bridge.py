"""foxglove_bridge end to end: sim_node and controller_node (what the demo runs) and the bridge
in separate processes, and a Foxglove WebSocket client of this file's own (the `websockets`
library, the protocol's JSON and binary frames) that decodes what it receives with an
independent CDR reader: rosbags' typestore, built from the schema text the bridge advertised.

What a client gets is compared with what an rclpy subscriber in this test gets from the same
nodes; every advertised schema is read by Foxglove's own parser (@foxglove/rosmsg with
``ros2: true``, installed with npm); a client that never reads or goes away abruptly does not
stop the bridge serving others.
"""

from __future__ import annotations

import fcntl
import json
import re
import shutil
import socket
import struct
import subprocess
import time

import pytest
from nav_msgs.msg import Odometry
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosproc import ROOT, NodeProcess, client, nodes
from std_msgs.msg import Int32, String
from visualization_msgs.msg import MarkerArray
from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect

from tol_sim.foxglove_graph import message_definition
from tol_sim.foxglove_layout import TOPICS as LAYOUT_TOPICS

RELIABLE = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
# The SDK's server (0.30) accepts foxglove.sdk.v1 only; the protocol's older name is offered too.
SUBPROTOCOLS = ["foxglove.sdk.v1", "foxglove.websocket.v1"]
ROSMSG = "@foxglove/rosmsg@5.0.5"
NPM_DIR = ROOT / ".venv" / "foxglove-npm"
DEMO = (("tol_sim", "sim_node", "--ros-args", "-p", "real_time_factor:=2.0"),
        ("tol_controller", "controller_node", "--ros-args", "-p", "target:=[2.0, -1.0]"))


def bridge(*params: str) -> tuple[str, ...]:
    args = ("tol_sim", "foxglove_bridge", "--ros-args", "-p", "port:=0")
    for p in params:
        args += ("-p", p)
    return args


def bridge_port(proc, c=None, timeout: float = 30.0) -> int:
    """The port a bridge started with port:=0 serves on (its log line names it)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        found = re.search(r"serving the ROS graph on ws://127\.0\.0\.1:(\d+)", proc.output())
        if found:
            return int(found.group(1))
        assert proc.alive(), f"the bridge stopped: {proc.output()[-2000:]}"
        if c is not None:
            c.spin_for(0.1)
        else:
            time.sleep(0.1)
    raise TimeoutError(f"no serving line from the bridge: {proc.output()[-2000:]}")


class FoxgloveClient:
    """A Foxglove WebSocket client: channels advertised (id -> advertisement), subscriptions
    (topic -> subscription id), binary message frames received (subscription id -> payloads)."""

    def __init__(self, port: int, rcvbuf: int | None = None) -> None:
        sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        if rcvbuf is not None:      # before connecting: the window the server may fill
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, rcvbuf)
        sock.connect(("127.0.0.1", port))
        self.ws = connect(f"ws://127.0.0.1:{port}", sock=sock, subprotocols=SUBPROTOCOLS,
                          max_queue=4, open_timeout=10, ping_interval=None, legacy=True)
        self.sock = sock
        self.channels: dict[int, dict] = {}
        self.unadvertised: list[int] = []
        self.subscriptions: dict[str, int] = {}
        self.frames: dict[int, list[bytes]] = {}
        self.info: dict = {}
        self.subscribed: dict[str, dict] = {}     # topic -> its advertisement when subscribed
        self.statuses: list[str] = []
        self._retry: list[int] = []
        self._stores: dict[str, object] = {}

    def topics(self) -> dict[str, dict]:
        return {c["topic"]: c for c in self.channels.values()}

    def handle(self, message: str | bytes) -> None:
        if isinstance(message, bytes):
            assert message[0] == 0x01, f"binary opcode {message[0]}"
            sub_id = struct.unpack_from("<I", message, 1)[0]
            self.frames.setdefault(sub_id, []).append(message[13:])
            return
        op = json.loads(message)
        if op["op"] == "serverInfo":
            self.info = op
        elif op["op"] == "advertise":
            self.channels.update({c["id"]: c for c in op["channels"]})
        elif op["op"] == "status":
            self.statuses.append(op["message"])
            # foxglove-sdk 0.30 advertises a new channel a moment before it knows it: a
            # subscription sent at once can be refused. The app shows this error; a client
            # that wants the channel asks again.
            refused = re.fullmatch(r"Unknown channel ID: (\d+)", op["message"])
            if refused and int(refused.group(1)) in self.channels:
                self._retry.append(int(refused.group(1)))
        elif op["op"] == "unadvertise":
            for cid in op["channelIds"]:
                self.unadvertised.append(cid)
                self.channels.pop(cid, None)

    def pump(self, done, timeout: float, what: str, ros=None) -> None:
        """Receive (and spin the rclpy client ``ros``) until ``done()``."""
        deadline = time.monotonic() + timeout
        while not done():
            if time.monotonic() > deadline:
                raise TimeoutError(f"timed out after {timeout:g} s waiting for {what}")
            try:
                self.handle(self.ws.recv(timeout=0.02))
            except TimeoutError:
                pass
            except ConnectionClosed as exc:
                raise AssertionError(
                    f"the bridge closed the connection ({exc}) before {what}; channels "
                    f"{sorted(self.topics())}, subscriptions {self.subscriptions}, frames "
                    f"{ {k: len(v) for k, v in self.frames.items()} }, statuses "
                    f"{self.statuses[-5:]}") from None
            if self._retry:
                self._resubscribe()
            for _ in range(10 if ros is not None else 0):    # keep up with the topics
                ros.executor.spin_once(timeout_sec=0)

    def drain(self, timeout: float) -> None:
        """Receive what is left until the server closes the connection (or ``timeout``)."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            try:
                self.handle(self.ws.recv(timeout=0.1))
            except TimeoutError:
                pass
            except ConnectionClosed:
                return

    def subscribe(self, *topics: str) -> None:
        subs = []
        for topic in topics:
            sub_id = self.subscriptions[topic] = len(self.subscriptions) + 1
            self.subscribed[topic] = self.topics()[topic]
            subs.append({"id": sub_id, "channelId": self.topics()[topic]["id"]})
        self.ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))

    def _resubscribe(self) -> None:
        by_channel = {c["id"]: t for t, c in self.subscribed.items()}
        subs = [{"id": self.subscriptions[by_channel[cid]], "channelId": cid}
                for cid in self._retry if cid in by_channel]
        self._retry.clear()
        if subs:
            self.ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))

    def unsubscribe(self, topic: str) -> None:
        self.ws.send(json.dumps({"op": "unsubscribe",
                                 "subscriptionIds": [self.subscriptions[topic]]}))

    def received(self, topic: str) -> list:
        """The messages received on ``topic``, decoded with the schema it was advertised with
        (also after it was unsubscribed or unadvertised)."""
        return [self.decode(topic, data)
                for data in self.frames.get(self.subscriptions.get(topic, -1), [])]

    def decode(self, topic: str, data: bytes):
        channel = self.subscribed[topic]
        assert channel["encoding"] == "cdr" and channel["schemaEncoding"] == "ros2msg"
        name = channel["schemaName"]
        if name not in self._stores:
            store = get_typestore(Stores.EMPTY)
            store.register(get_types_from_msg(channel["schema"], name))
            self._stores[name] = store
        return self._stores[name].deserialize_cdr(data, name)

    def count(self, topic: str) -> int:
        return len(self.frames.get(self.subscriptions.get(topic, -1), []))

    def last(self, topic: str):
        """The last message received on ``topic``, decoded (None before the first)."""
        frames = self.frames.get(self.subscriptions.get(topic, -1), [])
        return self.decode(topic, frames[-1]) if frames else None

    def close(self) -> None:
        self.ws.close()


def stamp_of(msg) -> tuple[int, int]:
    return msg.header.stamp.sec, msg.header.stamp.nanosec


# --- Foxglove's own schema parser ------------------------------------------------------------

def foxglove_parse(schemas: dict[str, str]) -> dict[str, dict]:
    """What @foxglove/rosmsg's ``parse(text, {ros2: true})`` makes of each schema: the root's
    field names, or the error (its parse error, or a nested type it cannot resolve)."""
    if not (shutil.which("node") and shutil.which("npm")):
        pytest.skip("Foxglove's parser needs Node.js and npm (not on this machine)")
    package = NPM_DIR / "node_modules" / "@foxglove" / "rosmsg"
    NPM_DIR.mkdir(parents=True, exist_ok=True)
    with open(NPM_DIR / ".lock", "w") as lock:      # one install at a time (xdist workers)
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not (package / "package.json").exists():
            done = subprocess.run(["npm", "install", "--prefix", str(NPM_DIR), "--no-audit",
                                   "--no-fund", "--no-save", "--loglevel=error", ROSMSG],
                                  timeout=300, capture_output=True, text=True)
            if done.returncode != 0:
                pytest.fail(f"npm install {ROSMSG} failed: {done.stderr[-1000:]}")
    script = """
const {parse} = require(process.argv[1]);
const out = {};
for (const [name, text] of Object.entries(JSON.parse(require('fs').readFileSync(0, 'utf8')))) {
  try {
    const defs = parse(text, {ros2: true});
    const known = new Set(defs.map(d => d.name).filter(Boolean));
    const missing = [];
    for (const d of defs) for (const f of d.definitions)
      if (f.isComplex && !known.has(f.type)) missing.push(f.type);
    out[name] = missing.length ? {error: 'unresolved ' + missing.join(', ')}
      : {fields: defs[0].definitions.filter(f => !f.isConstant).map(f => f.name)};
  } catch (e) { out[name] = {error: String(e && e.message || e)}; }
}
process.stdout.write(JSON.stringify(out));
"""
    proc = subprocess.run(["node", "-e", script, str(package)], input=json.dumps(schemas),
                          capture_output=True, text=True, timeout=60, check=True)
    return json.loads(proc.stdout)


def check_with_foxglove_parser(schemas: dict[str, str]) -> None:
    """Every schema parses, resolves every nested type, and has the fields rosbags reads."""
    parsed = foxglove_parse(schemas)
    errors = {name: r["error"] for name, r in parsed.items() if "error" in r}
    assert not errors, errors
    for name, text in schemas.items():
        fields = [f for f, _ in get_types_from_msg(text, name)[name][1]]
        assert parsed[name]["fields"] == fields, name


def test_every_demo_and_experiment_type_parses_with_foxglove_rosmsg():
    """The schemas of every message type the project defines (an experiment's topics) and of
    the standard ones its nodes publish, read by Foxglove's parser; and the check can fail."""
    share = ROOT / "ros_ws" / "src" / "tol_msgs" / "msg"
    types = [f"tol_msgs/msg/{p.stem}" for p in sorted(share.glob("*.msg"))]
    types += ["nav_msgs/msg/Odometry", "nav_msgs/msg/Path", "sensor_msgs/msg/JointState",
              "visualization_msgs/msg/MarkerArray", "visualization_msgs/msg/Marker",
              "std_msgs/msg/String", "rosgraph_msgs/msg/Clock", "rcl_interfaces/msg/Log",
              "rcl_interfaces/msg/ParameterEvent", "geometry_msgs/msg/PointStamped",
              "geometry_msgs/msg/PoseStamped", "diagnostic_msgs/msg/DiagnosticArray"]
    check_with_foxglove_parser({t: message_definition(t) for t in types})
    broken = foxglove_parse({"x/msg/Broken": "int32 a\nNested b\n",
                             "x/msg/Bad": "int32 a b c\n"})
    assert all("error" in r for r in broken.values()), broken


# --- the live bridge -------------------------------------------------------------------------

def odom_readers(c) -> set[str]:
    """The names of the nodes that subscribe to odom, as this test's node sees the graph."""
    return {info.node_name for info in c.node.get_subscriptions_info_by_topic("odom")}


@pytest.mark.slow
def test_a_client_gets_the_pose_the_simulator_published(ros_domain):
    """Advertisements with schemas, odom and robot_markers decoded equal to what rclpy got for
    the same stamp, robot_description to a client that subscribed long after it was
    published, and the bridge's ROS subscription to odom only while a client wants it."""
    with nodes(ros_domain, *DEMO, bridge()) as (sim, ctl, fox), client(ros_domain) as c:
        odom: dict[tuple[int, int], Odometry] = {}
        markers: dict[tuple[int, int], MarkerArray] = {}
        got: dict[str, String] = {}
        c.node.create_subscription(Odometry, "odom", lambda m: odom.__setitem__(stamp_of(m), m),
                                   RELIABLE)
        c.node.create_subscription(MarkerArray, "robot_markers",
                                   lambda m: markers.__setitem__(stamp_of(m.markers[0]), m),
                                   RELIABLE)
        c.node.create_subscription(String, "robot_description",
                                   lambda m: got.setdefault("urdf", m), LATCHED)
        port = bridge_port(fox, c)
        c.spin_until(lambda: len(odom) > 20 and "urdf" in got, 60.0, "odom from sim_node")
        fg = FoxgloveClient(port)
        try:
            wanted = {"/odom", "/robot_markers", "/robot_description", "/path", "/joint_states",
                      "/clock", "/joint_commands", "/target_marker"}
            fg.pump(lambda: wanted <= set(fg.topics()), 30.0, "the demo's topics advertised",
                    ros=c)
            assert fg.info["supportedEncodings"] == ["cdr"]
            # What the shipped layout shows live is there, of the type it expects.
            live = {t: ty for t, ty in LAYOUT_TOPICS.items()
                    if t != "/generations" and not t.startswith("/best_path")}
            assert {t: fg.topics()[t]["schemaName"] for t in live} == live
            check_with_foxglove_parser({ch["schemaName"]: ch["schema"]
                                        for ch in fg.channels.values()})
            # Before a client wants odom, its readers are this test's and controller_node's
            # (which, on a loaded machine, may still be starting), not the bridge's.
            c.spin_until(lambda: odom_readers(c) == {c.node.get_name(), "controller_node"},
                         60.0, "controller_node reading odom (and no bridge)")
            assert "foxglove_bridge" not in odom_readers(c)
            fg.subscribe("/odom", "/robot_markers", "/robot_description")
            fg.pump(lambda: fg.count("/odom") >= 40 and fg.count("/robot_markers") >= 5
                    and fg.count("/robot_description"), 60.0,
                "odom, robot_markers and robot_description over the WebSocket", ros=c)
            c.spin_until(lambda: "foxglove_bridge" in odom_readers(c), 30.0,
                         "the bridge reading odom")
            assert c.node.count_subscribers("odom") == 3      # and the test's, controller's
            # The same messages on both sides: at least 20 that both got (a process starved
            # on a loaded machine loses what its reliable reader's writer no longer keeps, so
            # rclpy and the WebSocket may each miss some), and every one equal.
            fg.pump(lambda: sum(stamp_of(m) in odom for m in fg.received("/odom")) >= 20,
                    60.0, "20 odom messages that rclpy got too", ros=c)
            poses = fg.received("/odom")
            both = [m for m in poses if stamp_of(m) in odom]
            for msg in both:
                mine = odom[stamp_of(msg)]
                p, q = mine.pose.pose.position, mine.pose.pose.orientation
                fp, fq = msg.pose.pose.position, msg.pose.pose.orientation
                assert (fp.x, fp.y, fp.z, fq.x, fq.y, fq.z, fq.w) == (p.x, p.y, p.z, q.x, q.y,
                                                                      q.z, q.w)
                assert msg.header.frame_id == "odom" and msg.child_frame_id == "base_link"
                fv, v = msg.twist.twist.linear, mine.twist.twist.linear
                assert (fv.x, fv.y, fv.z) == (v.x, v.y, v.z)
            assert len({round(m.pose.pose.position.x, 9) for m in poses}) > 5   # it walks
            arrays = [a for a in fg.received("/robot_markers")
                      if stamp_of(a.markers[0]) in markers]
            assert len(arrays) >= 3
            for array in arrays:
                mine = markers[stamp_of(array.markers[0])]
                assert [(m.id, m.pose.position.x, m.pose.position.y, m.pose.position.z,
                         m.scale.x) for m in array.markers] == [
                    (m.id, m.pose.position.x, m.pose.position.y, m.pose.position.z, m.scale.x)
                    for m in mine.markers]
            assert fg.received("/robot_description")[0].data == got["urdf"].data
            # Unsubscribed: the bridge leaves the topic on ROS, and no more odom comes.
            fg.unsubscribe("/odom")
            c.spin_until(lambda: c.node.count_subscribers("odom") == 2, 30.0,
                         "the bridge unsubscribing from odom")
        finally:
            fg.close()
        assert sim.alive() and ctl.alive() and fox.alive()
    assert fox.proc.returncode == 0, fox.output()[-2000:]


@pytest.mark.slow
def test_topics_are_advertised_when_they_appear_and_unadvertised_when_they_go(ros_domain):
    """A topic published after the client connected is advertised, its messages reach the
    client, and when its publisher goes the channel is unadvertised; a client connecting
    later still gets robot_description (transient local)."""
    with nodes(ros_domain, DEMO[0], bridge("discovery_period:=0.2")) as (sim, fox), \
            client(ros_domain) as c:
        port = bridge_port(fox, c)
        fg = FoxgloveClient(port)
        try:
            fg.pump(lambda: "/odom" in fg.topics(), 30.0, "odom advertised", ros=c)
            assert "/late_news" not in fg.topics()
            pub = c.node.create_publisher(String, "late_news", LATCHED)
            pub.publish(String(data="first"))
            fg.pump(lambda: "/late_news" in fg.topics(), 30.0, "/late_news advertised", ros=c)
            channel_id = fg.topics()["/late_news"]["id"]
            assert fg.topics()["/late_news"]["schemaName"] == "std_msgs/msg/String"
            fg.subscribe("/late_news")
            fg.pump(lambda: fg.count("/late_news"), 30.0, "the latched message", ros=c)
            pub.publish(String(data="second"))
            fg.pump(lambda: fg.count("/late_news") >= 2, 30.0, "a second message",
                    ros=c)
            assert [m.data for m in fg.received("/late_news")] == ["first", "second"]
            c.node.destroy_publisher(pub)
            fg.pump(lambda: channel_id in fg.unadvertised, 30.0, "/late_news unadvertised",
                    ros=c)
            assert "/late_news" not in fg.topics() and "/odom" in fg.topics()
            # A topic of two types at once cannot be one channel: reported, not bridged.
            # (Two participants: one refuses a second type on a topic.)
            with client(ros_domain, "other_client") as other:
                mixed = [c.node.create_publisher(String, "mixed", 10),
                         other.node.create_publisher(Int32, "mixed", 10)]
                c.spin_until(lambda: "not bridged: topic /mixed has 2 types" in fox.output(),
                             30.0, "the bridge refusing /mixed")
                assert len(mixed) == 2 and "/mixed" not in fg.topics()
            late = FoxgloveClient(port)
            try:
                late.pump(lambda: "/robot_description" in late.topics(), 30.0,
                          "robot_description advertised")
                late.subscribe("/robot_description")
                late.pump(lambda: late.count("/robot_description"), 30.0,
                          "robot_description for a late client")
                assert late.received("/robot_description")[0].data.startswith("<?xml")
            finally:
                late.close()
        finally:
            fg.close()
        assert sim.alive() and fox.alive()


@pytest.mark.slow
def test_a_client_that_never_reads_or_vanishes_does_not_stall_the_bridge(ros_domain):
    """One client subscribes to everything and never reads (a 4 KiB receive window, a queue of
    8 messages at the bridge), another drops its connection without a close handshake: the
    simulation goes on publishing, and a third client gets fresh poses all along, equal to the
    simulator's; the stalled client, read at last, has lost messages, not stalled anyone."""
    with nodes(ros_domain, DEMO[0], bridge("queue_size:=8")) as (sim, fox), \
            client(ros_domain) as c:
        odom: dict[tuple[int, int], Odometry] = {}
        c.node.create_subscription(Odometry, "odom", lambda m: odom.__setitem__(stamp_of(m), m),
                                   RELIABLE)
        port = bridge_port(fox, c)
        stalled = FoxgloveClient(port, rcvbuf=4096)
        vanishing = FoxgloveClient(port)
        served = FoxgloveClient(port)
        try:
            for fg in (stalled, vanishing, served):
                fg.pump(lambda fg=fg: {"/odom", "/robot_markers", "/joint_states",
                                       "/robot_description"} <= set(fg.topics()), 30.0,
                        "the topics advertised", ros=c)
            stalled.subscribe(*sorted(stalled.topics()))
            vanishing.subscribe("/odom", "/robot_markers")
            served.subscribe("/odom")
            vanishing.pump(lambda: vanishing.count("/odom"), 30.0, "odom", ros=c)
            vanishing.sock.shutdown(socket.SHUT_RDWR)     # gone, no close frame
            vanishing.sock.close()
            # The stalled client's window and queue fill many times over meanwhile.
            for _ in range(5):
                seen = served.count("/odom")
                served.pump(lambda seen=seen: served.count("/odom") >= seen + 200,
                            120.0, "200 more odom messages while a client never reads",
                            ros=c)
            c.spin_for(0.5)
            recent = [m for m in served.received("/odom")[-50:] if stamp_of(m) in odom]
            assert len(recent) >= 40
            for msg in recent:
                assert msg.pose.pose.position.x == odom[stamp_of(msg)].pose.pose.position.x
            last = max(odom)
            served.pump(lambda: stamp_of(served.last("/odom")) >= last, 30.0,
                        "the served client up to date", ros=c)
            stalled.pump(lambda: stalled.count("/odom") and stamp_of(stalled.last("/odom"))
                         >= last, 60.0, "the stalled client catching up", ros=c)
            got = [stamp_of(m) for m in stalled.received("/odom")]
            lo, hi = max(got[0], min(odom)), got[-1]
            published = [s for s in odom if lo <= s <= hi]
            kept = [s for s in got if lo <= s <= hi]
            assert len(kept) < len(published), "the stalled client lost no message"
        finally:
            for fg in (stalled, served):
                fg.close()
        assert sim.alive() and fox.alive(), fox.output()[-2000:]


@pytest.mark.parametrize(("params", "says"), [
    (("port:=70000",), "foxglove_bridge: port: must be an integer >= 0 and <= 65535, got 70000"),
    (("address:=10.9.9.9",), "foxglove_bridge: cannot serve on 10.9.9.9:8765: "),
    (("prot:=1",), "foxglove_bridge: unknown parameter 'prot' (did you mean 'port'?)"),
])
def test_bad_parameters_are_one_line_and_exit_2(ros_domain, params, says):
    args = ["--ros-args"]
    for p in params:
        args += ["-p", p]
    proc = NodeProcess(ros_domain, "tol_sim", "foxglove_bridge", *args)
    assert proc.proc.wait(timeout=60) == 2
    lines = [line for line in proc.output().splitlines() if "ros2cli is not installed" not in line]
    assert len(lines) == 1 and lines[0].startswith(says), lines


def test_a_taken_port_is_one_line_and_exit_2(ros_domain):
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        proc = NodeProcess(ros_domain, "tol_sim", "foxglove_bridge", "--ros-args", "-p",
                           f"port:={port}")
        assert proc.proc.wait(timeout=60) == 2
    lines = [line for line in proc.output().splitlines() if "ros2cli is not installed" not in line]
    assert lines == [f"foxglove_bridge: cannot serve on 127.0.0.1:{port}: FoxgloveError: "
                     f"Failed to bind port: Address already in use (os error 98)"]
