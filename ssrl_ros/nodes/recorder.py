"""recorder: raw subscriptions to the run's topics, written to rosbag2-compatible MCAP.

Message data are the CDR bytes as received; log_time = receive time, publish_time = source
time. Chunks are closed and flushed every `flush_period_s`, so a killed recorder loses at most
about that much; SIGINT/SIGTERM finish the file (summary, statistics, index). An existing file
is never overwritten. A write error (e.g. a full disk) stops the recording with one error line
and leaves what was written readable; the node keeps running so the run itself is unaffected.

Composed with other nodes (`peers`, nodes/container.py), the recorder shares their protocol
topics instead of reading them with readers of its own: a topic that a peer reads raw with the
same type and QoS is recorded after that peer's callback (the same messages, taken once by the
same participant), and a topic that a peer publishes is recorded as the peer publishes it
(log and publish time: just before the publish), for as long as it has no other publisher
(then a reader of its own takes over: what both saw is written once, and the other
publisher's messages from before that reader matched it, about 0.2 s, are lost). That saves
a delivery and a wake-up per message. The topics it still reads with readers of its own are in
its /diagnostics status (`dds_topics`), for the target publisher's `wait_for_recorder`.
"""

from __future__ import annotations

import collections
import functools
import importlib
import os
import time
from typing import Callable, Sequence

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from rclpy.publisher import Publisher
from rclpy.qos import QoSProfile
from rclpy.serialization import serialize_message
from rclpy.subscription import Subscription

from ..io.mcap_recorder import McapRecorder, qos_yaml
from .common import QOS, declare, no_events, run_node, status_array

DEFAULT_TOPICS = ["target", "target_joints", "action", "reward", "/diagnostics",
                  "/parameter_events"]
PROTOCOL_TOPICS = ("target", "target_joints", "action", "reward")
HANDOVER_S = 2.0  # longest a publisher tap records alongside the reader taking over


# Types of the run's own topics: subscribed at once, before any publisher is discovered.
KNOWN_TYPES = {"target": "geometry_msgs/msg/PoseStamped",
               "target_joints": "sensor_msgs/msg/JointState",
               "action": "sensor_msgs/msg/JointState", "reward": "sensor_msgs/msg/JointState",
               "/diagnostics": "diagnostic_msgs/msg/DiagnosticArray",
               "/parameter_events": "rcl_interfaces/msg/ParameterEvent"}


def message_class(type_name: str):
    pkg, _, name = type_name.split("/")
    return getattr(importlib.import_module(f"{pkg}.msg"), name)


def qos_to_dict(q: QoSProfile) -> dict:
    def dur(d) -> tuple[int, int]:
        ns = int(d.nanoseconds)
        return ns // 1_000_000_000, ns % 1_000_000_000

    return {"history": q.history.name.lower(), "depth": int(q.depth),
            "reliability": q.reliability.name.lower(), "durability": q.durability.name.lower(),
            "deadline": dur(q.deadline), "lifespan": dur(q.lifespan),
            "liveliness": q.liveliness.name.lower(),
            "liveliness_lease_duration": dur(q.liveliness_lease_duration),
            "avoid_ros_namespace_conventions": bool(q.avoid_ros_namespace_conventions)}


Record = Callable[[bytes, dict], None]  # (CDR bytes, message info)


class SubscriptionTap:
    """Records every message a peer's raw subscription takes, after the peer's callback (on
    the protocol's critical path) has run."""

    group = "subscriptions"

    def __init__(self, sub: Subscription, record: Record) -> None:
        self.entity, self._inner = sub, sub.callback
        inner = self._inner
        wants_info = sub._callback_type is Subscription.CallbackType.WithMessageInfo

        def tapped(data, info):
            try:
                return inner(data, info) if wants_info else inner(data)
            finally:
                record(data, info)

        sub.callback = tapped  # rclpy's setter: the callback now receives the message info

    def remove(self) -> None:
        self.entity.callback = self._inner


class Handover:
    """A publisher tap's topic passing to a reader of the recorder's own: the reader skips
    what the tap recorded (sent before the tap was removed, at `cut_ns`)."""

    def __init__(self) -> None:
        self.recorded: collections.Counter = collections.Counter()
        self.started = time.monotonic()
        self.cut_ns: int | None = None
        self.cut_at = 0.0

    def skips(self, data: bytes, info: dict) -> bool:
        if self.cut_ns is not None and info["source_timestamp"] > self.cut_ns:
            return False  # sent after the tap was gone (a re-send may have the same bytes)
        n = self.recorded.get(data, 0)
        if n == 0:
            return False
        if n == 1:
            del self.recorded[data]
        else:
            self.recorded[data] = n - 1
        return True


class PublisherTap:
    """Records every message a peer's publisher publishes, once it is published (source and
    receive time: just before the publish)."""

    group = "publishers"

    def __init__(self, pub: Publisher, type_name: str, record: Record) -> None:
        self.entity, self.type_name = pub, type_name
        self.handover: Handover | None = None
        inner = pub.publish

        def publish(msg) -> None:
            t = time.time_ns()
            inner(msg)
            data = msg if isinstance(msg, bytes) else serialize_message(msg)
            if self.handover is not None:
                self.handover.recorded[data] += 1
            record(data, {"source_timestamp": t, "received_timestamp": t})

        pub.publish = publish  # shadows the method on this one publisher

    def remove(self) -> None:
        self.entity.__dict__.pop("publish", None)


class Recorder(Node):
    def __init__(self, peers: Sequence[Node] = (), **node_options) -> None:
        """`peers`: nodes of this process whose protocol topics the recorder may share;
        `node_options`: rclpy Node's keyword arguments (context, namespace, ...)."""
        super().__init__("recorder", **node_options)
        self.peers = tuple(peers)
        self.output = declare(self, "output", "", "The .mcap file to write (must not exist; "
                              "default runs/recording_<time>.mcap)", read_only=True)
        self.topics = declare(self, "topics", DEFAULT_TOPICS, "Topics to record",
                              read_only=True)
        period = declare(self, "flush_period_s", 0.5, "Close and flush the open chunk this "
                         "often", float_range=(0.05, 60.0), read_only=True)
        batch = declare(self, "batch_period_s", 0.002, "Wake up at most this often and take "
                        "every message that has arrived (0: one wake-up per message)",
                        float_range=(0.0, 1.0), read_only=True)
        # a sink needs no low latency: fewer wake-ups leave the CPU to the graph it records
        self.executor_options = {"batch_period_s": batch}
        if not self.output:
            self.output = time.strftime("runs/recording_%Y%m%d_%H%M%S.mcap")
        os.makedirs(os.path.dirname(os.path.abspath(self.output)), exist_ok=True)
        self.rec = McapRecorder(self.output).start()
        self.failed = False
        self.closed = False
        self.channels: dict[str, int] = {}
        self.subscriptions_by_topic: dict[str, Subscription] = {}  # readers of its own
        self.tapped: dict[str, SubscriptionTap | PublisherTap] = {}
        # the protocol topics it was asked to record: the ones it may share and waits for
        self.protocol_names = ({self._resolve(t) for t in PROTOCOL_TOPICS}
                               & {self._resolve(t) for t in self.topics})
        self._handovers: list[Handover] = []  # ended, their readers may still skip
        self.pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", 10,
                                              **no_events())
        self._last_status = 0.0
        self.create_timer(period, self._flush)
        self.create_timer(0.2, self._discover)
        self.create_timer(0.1, self._announce)
        self._discover()
        shared = f" ({', '.join(sorted(self.tapped))} shared with its peers)" \
            if self.tapped else ""
        self.get_logger().info(f"recording {', '.join(self.topics)} to {self.output}{shared}")

    def _resolve(self, topic: str) -> str:
        return self.resolve_topic_name(topic)

    def _discover(self) -> None:
        """Record each wanted topic once its type is known from the graph: shared with a peer
        where one fits, else with a reader of its own."""
        self._check_taps()
        if len(self.subscriptions_by_topic.keys() | self.tapped.keys()) == len(self.topics):
            return
        known = {self._resolve(t): [ty] for t, ty in KNOWN_TYPES.items()}
        known.update(dict(self.get_topic_names_and_types()))
        for topic in self.topics:
            name = self._resolve(topic)
            if name in self.subscriptions_by_topic or name in self.tapped or name not in known:
                continue
            type_name = known[name][0]
            cls = message_class(type_name)
            tap = self._peer_tap(name, cls, type_name) if name in self.protocol_names else None
            if tap is not None:
                self.tapped[name] = tap
            else:
                self._subscribe(name, cls, type_name)

    def _subscribe(self, name: str, cls, type_name: str,
                   handover: Handover | None = None) -> None:
        """A reader of its own (taking over from a publisher tap: `handover`)."""
        qos = QOS if name not in ("/diagnostics", "/parameter_events") else QoSProfile(
            depth=1000)

        record = functools.partial(self._on_message, name, type_name)
        if handover is None:
            on_message = record
        else:
            def on_message(data, info):
                if not (handover.recorded and handover.skips(data, info)):
                    record(data, info)

        self.subscriptions_by_topic[name] = self.create_subscription(
            cls, name, on_message, qos, raw=True, **no_events())

    def _peer_tap(self, name: str, cls, type_name: str) -> SubscriptionTap | PublisherTap | None:
        """A peer's raw subscription of `name` with our type and QoS (it takes exactly what a
        reader of ours would), else a peer's publisher of it."""
        record = functools.partial(self._on_message, name, type_name)
        for node in self.peers:
            for sub in node.subscriptions:
                if (sub.topic_name == name and sub.raw and sub.msg_type is cls
                        and sub.qos_profile == QOS):
                    return SubscriptionTap(sub, record)
        for node in self.peers:
            for pub in node.publishers:
                if pub.topic_name == name and pub.msg_type is cls and pub.qos_profile == QOS:
                    return PublisherTap(pub, type_name, record)
        return None

    def _check_taps(self) -> None:
        """A tap whose subscription or publisher its node destroyed is dropped (a reader of
        its own follows). A publisher tap on a topic with another publisher (the tap records
        only its own) hands over to a reader of its own: the tap records until that reader
        has matched every publisher (at most HANDOVER_S), and the reader skips what the tap
        recorded. The other publisher's messages before the reader matched it are not
        recorded."""
        now = time.monotonic()
        for h in [h for h in self._handovers if now - h.cut_at >= 1.0]:
            h.recorded.clear()  # what was queued for the reader has been taken by now
            self._handovers.remove(h)
        for name, tap in list(self.tapped.items()):
            if not any(tap.entity in getattr(node, tap.group) for node in self.peers):
                tap.remove()
                del self.tapped[name]
                continue
            if not isinstance(tap, PublisherTap):
                continue
            publishers = self.count_publishers(name)
            if tap.handover is None:
                if publishers > 1:
                    self.get_logger().warn(
                        f"another publisher on {name}: recording it with a reader of my own "
                        "from now on")
                    tap.handover = Handover()
                    self._subscribe(name, tap.entity.msg_type, tap.type_name,
                                    handover=tap.handover)
                continue
            matched = self.subscriptions_by_topic[name].get_publisher_count()
            if matched < publishers and now - tap.handover.started < HANDOVER_S:
                continue
            if matched < publishers:
                self.get_logger().warn(f"{name}: my reader has matched {matched} of "
                                       f"{publishers} publishers after {HANDOVER_S} s; the "
                                       "others are not recorded until it matches them")
            tap.remove()
            tap.handover.cut_ns, tap.handover.cut_at = time.time_ns(), now
            self._handovers.append(tap.handover)
            del self.tapped[name]

    def dds_topics(self) -> list[str]:
        """The topics it reads with readers of its own."""
        return sorted(self.subscriptions_by_topic)

    def ready(self) -> bool:
        """Every protocol topic's subscription has matched a publisher: from now on nothing of
        a trial is missed (the target publisher waits for this with wait_for_recorder). Only
        the protocol topics it was asked to record count; a peer's publisher is matched."""
        for name in self.protocol_names:
            tap = self.tapped.get(name)
            if isinstance(tap, PublisherTap):
                continue
            sub = tap.entity if tap is not None else self.subscriptions_by_topic.get(name)
            if sub is None or sub.get_publisher_count() == 0:
                return False
        return True

    def _announce(self) -> None:
        """The recorder's status on /diagnostics: every 0.1 s until ready, then every 1 s."""
        now = time.monotonic()
        ready = self.ready()
        if ready and now - self._last_status < 1.0:
            return
        self._last_status = now
        self.pub_diag.publish(status_array(self, "recorder", "ready" if ready else "matching",
                                           {"ready": str(ready).lower(),
                                            "messages": self.rec.messages,
                                            "dds_topics": ",".join(self.dds_topics()),
                                            "shared_topics": ",".join(sorted(self.tapped))}))

    def _channel(self, topic: str, type_name: str) -> int:
        cid = self.channels.get(topic)
        if cid is None:
            infos = self.get_publishers_info_by_topic(topic)
            profiles = [qos_to_dict(i.qos_profile) for i in infos]
            type_hash = str(infos[0].topic_type_hash) if infos else ""
            cid = self.rec.add_channel(topic, type_name, qos_yaml(profiles), type_hash)
            self.channels[topic] = cid
        return cid

    def _on_message(self, topic: str, type_name: str, data: bytes, info) -> None:
        if self.failed or self.closed:
            return
        try:
            self.rec.write(self._channel(topic, type_name), data,
                           log_time=int(info["received_timestamp"]),
                           publish_time=int(info["source_timestamp"]))
        except OSError as exc:
            self._fail(exc)

    def _flush(self) -> None:
        if self.failed:
            return
        try:
            self.rec.flush()
        except OSError as exc:
            self._fail(exc)

    def _remove_taps(self) -> None:
        """The peers' subscriptions and publishers as they were."""
        for tap in self.tapped.values():
            tap.remove()
        self.tapped = {}

    def destroy_node(self) -> None:
        self._remove_taps()
        super().destroy_node()

    def _fail(self, exc: OSError) -> None:
        self.failed = True
        self._remove_taps()
        self.rec.abort()
        self.get_logger().error(f"recording stopped: cannot write {self.output} "
                                f"({exc.strerror or exc}); {self.rec.messages} messages before "
                                "the error are readable")

    def close(self) -> None:
        self._remove_taps()
        if self.failed or self.closed:
            return
        self.closed = True
        try:
            self.rec.finish()
            self.get_logger().info(f"wrote {self.output}: {self.rec.messages} messages")
        except OSError as exc:
            self._fail(exc)


def main(args: list[str] | None = None) -> int:
    return run_node(Recorder, args)


if __name__ == "__main__":
    raise SystemExit(main())
