"""recorder: raw subscriptions to the run's topics, written to rosbag2-compatible MCAP.

Message data are the CDR bytes as received; log_time = receive time, publish_time = source
time. Chunks are closed and flushed every `flush_period_s`, so a killed recorder loses at most
about that much; SIGINT/SIGTERM finish the file (summary, statistics, index). An existing file
is never overwritten. A write error (e.g. a full disk) stops the recording with one error line
and leaves what was written readable; the node keeps running so the run itself is unaffected.
"""

from __future__ import annotations

import importlib
import os
import time

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from rclpy.qos import QoSProfile

from ..io.mcap_recorder import McapRecorder, qos_yaml
from .common import QOS, declare, no_events, run_node, status_array

DEFAULT_TOPICS = ["target", "target_joints", "action", "reward", "/diagnostics",
                  "/parameter_events"]
PROTOCOL_TOPICS = ("target", "target_joints", "action", "reward")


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


class Recorder(Node):
    def __init__(self) -> None:
        super().__init__("recorder")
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
        self.channels: dict[str, int] = {}
        self.subscriptions_by_topic: dict[str, object] = {}
        self.pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", 10,
                                              **no_events())
        self._last_status = 0.0
        self.create_timer(period, self._flush)
        self.create_timer(0.2, self._discover)
        self.create_timer(0.1, self._announce)
        self._discover()
        self.get_logger().info(f"recording {', '.join(self.topics)} to {self.output}")

    def _resolve(self, topic: str) -> str:
        return self.resolve_topic_name(topic)

    def _discover(self) -> None:
        """Subscribe to each wanted topic once its type is known from the graph."""
        if len(self.subscriptions_by_topic) == len(self.topics):
            return
        known = {self._resolve(t): [ty] for t, ty in KNOWN_TYPES.items()}
        known.update(dict(self.get_topic_names_and_types()))
        for topic in self.topics:
            name = self._resolve(topic)
            if name in self.subscriptions_by_topic or name not in known:
                continue
            type_name = known[name][0]
            cls = message_class(type_name)
            qos = QOS if name not in ("/diagnostics", "/parameter_events") else QoSProfile(
                depth=1000)
            self.subscriptions_by_topic[name] = self.create_subscription(
                cls, name, lambda data, info, n=name, t=type_name: self._on_message(n, t, data,
                                                                                    info),
                qos, raw=True, **no_events())

    def ready(self) -> bool:
        """Every protocol topic's subscription has matched a publisher: from now on nothing of
        a trial is missed (the target publisher waits for this with wait_for_recorder)."""
        for topic in PROTOCOL_TOPICS:
            sub = self.subscriptions_by_topic.get(self._resolve(topic))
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
                                            "messages": self.rec.messages}))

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
        if self.failed:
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

    def _fail(self, exc: OSError) -> None:
        self.failed = True
        self.rec.abort()
        self.get_logger().error(f"recording stopped: cannot write {self.output} "
                                f"({exc.strerror or exc}); {self.rec.messages} messages before "
                                "the error are readable")

    def close(self) -> None:
        if self.failed:
            return
        try:
            self.rec.finish()
            self.get_logger().info(f"wrote {self.output}: {self.rec.messages} messages")
        except OSError as exc:
            self._fail(exc)


def main(args: list[str] | None = None) -> int:
    return run_node(Recorder, args)


if __name__ == "__main__":
    raise SystemExit(main())
