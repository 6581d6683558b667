"""Foxglove bridge node: the live ROS graph over the Foxglove WebSocket protocol (foxglove-sdk).

    ros2 run tol_sim foxglove_bridge                                  # ws://127.0.0.1:8765
    ros2 run tol_sim foxglove_bridge --ros-args -p address:=0.0.0.0   # viewed from a laptop

Every topic that has a publisher is advertised as a channel of raw CDR with the ``ros2msg``
schema of its type (as foxglove_bridge and rosbag2 do), when it appears; a topic that goes is
unadvertised. The bridge subscribes to a topic on ROS (a generic raw subscription) only while a
client subscribes to its channel; transient-local topics (``robot_description``) it always
follows, and a client subscribing late gets their last messages. A client that reads slowly or
never loses the oldest of its ``queue_size`` queued messages; no publisher waits for it. The
decisions are in tol_sim.foxglove_graph; this file is wiring.
"""

from __future__ import annotations

import importlib
import queue
import time
from typing import Any

import foxglove
from foxglove import Channel, Schema
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from tol_controller.node_main import declare_settings, run_node
from tol_sim.foxglove_graph import (
    BridgeSettings,
    Latched,
    PublisherQos,
    SchemaError,
    Subscribers,
    SubscriptionQos,
    graph_change,
    message_definition,
    subscription_qos,
)

# foxglove-sdk 0.30.3 finishes registering a new channel, and a client's new subscription,
# on its own thread, which needs the GIL: until then a client's subscription to the channel is
# refused ("Unknown channel ID"; seen), and a message logged for a new subscriber may be dropped
# (foxglove-sdk's open pull request 533 describes that one; not seen here). The
# bridge lets go of the GIL this long after each: that makes it rarer, not impossible (a
# subscription sent at once was refused in 1 of 12 runs with it, 2 of 6 without).
SDK_SETTLE = 0.005


class BridgeError(RuntimeError):
    """The server cannot start (the address is not this host's, the port is taken)."""


def message_class(type_name: str) -> type:
    """The generated Python class of ``pkg/msg/Type`` (rclpy needs it even for raw bytes)."""
    pkg, _, name = type_name.split("/")
    try:
        return getattr(importlib.import_module(f"{pkg}.msg"), name)
    except (ImportError, AttributeError) as exc:
        raise SchemaError(f"no Python message package for {type_name}: {exc}") from None


class _Listener:
    """The SDK server's callbacks (its own thread): queued for the executor, which is woken."""

    def __init__(self, events: queue.SimpleQueue, wake: Any) -> None:
        self._requests, self._wake = events, wake

    def _post(self, kind: str, client: Any, channel: Any) -> None:
        self._requests.put((kind, channel.id, client.id))
        try:
            self._wake.trigger()
        except Exception:  # noqa: BLE001 - the node is shutting down
            pass

    def on_subscribe(self, client: Any, channel: Any) -> None:
        self._post("subscribe", client, channel)

    def on_unsubscribe(self, client: Any, channel: Any) -> None:
        self._post("unsubscribe", client, channel)


class FoxgloveBridge(Node):
    def __init__(self) -> None:
        super().__init__("foxglove_bridge")
        self.settings = s = declare_settings(self, BridgeSettings)
        self._requests: queue.SimpleQueue = queue.SimpleQueue()
        self._wake = self.create_guard_condition(self._on_events)
        self._channels: dict[str, Channel] = {}     # topic -> its channel
        self._types: dict[str, str] = {}            # topic -> the type advertised
        self._topic_of: dict[int, str] = {}         # channel id -> topic
        self._subs: dict[str, Any] = {}             # topic -> the bridge's ROS subscription
        self._schemas: dict[str, str | SchemaError] = {}
        self._refused: dict[str, str] = {}          # topic -> why it is not bridged (reported)
        self._viewers = Subscribers()
        self._latched = Latched()
        try:
            self.server = foxglove.start_server(
                name="tol foxglove_bridge", host=s.address, port=s.port,
                server_listener=_Listener(self._requests, self._wake),
                supported_encodings=["cdr"], message_backlog_size=s.queue_size)
        except Exception as exc:  # noqa: BLE001 - the SDK raises its own error types
            raise BridgeError(f"cannot serve on {s.address}:{s.port}: {exc}") from None
        self.url = f"ws://{s.address}:{self.server.port}"
        self.get_logger().info(f"serving the ROS graph on {self.url} (Foxglove: Open "
                               f"connection > Foxglove WebSocket > {self.url})")
        self._discover()
        self.create_timer(s.discovery_period, self._discover)

    # -- the graph ----------------------------------------------------------------------
    def _discover(self) -> None:
        self._on_events()   # as well as on the guard condition: none waits longer than this
        published = {topic: types for topic, types in self.get_topic_names_and_types()
                     if self.count_publishers(topic) > 0}
        change = graph_change(published, self._types, self._refused)
        for topic in change.removed:
            self._unadvertise(topic)
        for topic, reason in change.refused.items():
            self._refuse(topic, reason)
        for topic, type_name in change.added.items():
            self._advertise(topic, type_name)

    def _refuse(self, topic: str, reason: str) -> None:
        if self._refused.get(topic) != reason:
            self._refused[topic] = reason
            self.get_logger().warning(f"not bridged: {reason}")

    def _schema(self, type_name: str) -> str:
        if type_name not in self._schemas:
            try:
                message_class(type_name)
                self._schemas[type_name] = message_definition(type_name)
            except SchemaError as exc:
                self._schemas[type_name] = exc
        found = self._schemas[type_name]
        if isinstance(found, SchemaError):
            raise found
        return found

    def _advertise(self, topic: str, type_name: str) -> None:
        try:
            text = self._schema(type_name)
        except SchemaError as exc:
            self._refuse(topic, f"topic {topic}: {exc}")
            return
        self._refused.pop(topic, None)
        channel = Channel(topic, schema=Schema(name=type_name, encoding="ros2msg",
                                               data=text.encode()), message_encoding="cdr")
        time.sleep(SDK_SETTLE)
        self._channels[topic], self._types[topic] = channel, type_name
        self._topic_of[channel.id()] = topic
        qos = self._qos(topic)
        if qos.transient_local:
            self._latched.track(topic, qos.depth)
            self._subscribe(topic, qos)

    def _unadvertise(self, topic: str) -> None:
        channel = self._channels.pop(topic)
        del self._types[topic], self._topic_of[channel.id()]
        self._viewers.drop(channel.id())
        self._latched.forget(topic)
        self._unsubscribe(topic)
        channel.close()

    # -- subscriptions ------------------------------------------------------------------
    def _qos(self, topic: str) -> SubscriptionQos:
        offered = []
        for info in self.get_publishers_info_by_topic(topic):
            q = info.qos_profile
            offered.append(PublisherQos(q.reliability == ReliabilityPolicy.RELIABLE,
                                        q.durability == DurabilityPolicy.TRANSIENT_LOCAL,
                                        int(q.depth)))
        return subscription_qos(offered)

    def _subscribe(self, topic: str, qos: SubscriptionQos | None = None) -> None:
        if topic in self._subs:
            return
        q = qos or self._qos(topic)
        profile = QoSProfile(
            history=HistoryPolicy.KEEP_LAST, depth=q.depth,
            reliability=ReliabilityPolicy.RELIABLE if q.reliable else
            ReliabilityPolicy.BEST_EFFORT,
            durability=DurabilityPolicy.TRANSIENT_LOCAL if q.transient_local else
            DurabilityPolicy.VOLATILE)
        channel, latched, pending = self._channels[topic], self._latched, self._on_events

        def forward(data: bytes) -> None:
            # A client's subscription that the SDK has taken already gets this message live;
            # if its event still waited in the queue (the executor may run this callback
            # before the guard condition's), it would also get it again as a kept one. So
            # the waiting events go first (CI saw a latched message twice).
            pending()
            latched.keep(topic, data)
            channel.log(data)

        self._subs[topic] = self.create_subscription(
            message_class(self._types[topic]), topic, forward, profile, raw=True)

    def _unsubscribe(self, topic: str) -> None:
        sub = self._subs.pop(topic, None)
        if sub is not None:
            self.destroy_subscription(sub)

    def _on_events(self) -> None:
        while True:
            try:
                kind, channel_id, client_id = self._requests.get_nowait()
            except queue.Empty:
                return
            topic = self._topic_of.get(channel_id)
            if topic is None:           # unsubscribed because the topic went
                continue
            if kind == "subscribe":
                self._viewers.add(channel_id, client_id)
                self._subscribe(topic)
                # A late client gets what a transient-local reader would (the others a copy).
                kept = self._latched.messages(topic)
                if kept:
                    time.sleep(SDK_SETTLE)
                for data in kept:
                    self._channels[topic].log(data)
            elif (self._viewers.remove(channel_id, client_id)
                  and not self._latched.tracked(topic)):
                self._unsubscribe(topic)

    def shutdown(self) -> None:
        self.server.stop()
        for channel in self._channels.values():
            channel.close()


def main(args: list[str] | None = None) -> None:
    run_node("foxglove_bridge", FoxgloveBridge, args, refused=(BridgeError,))


if __name__ == "__main__":
    main()
