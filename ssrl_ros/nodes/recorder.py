"""recorder: the run's topics, written to rosbag2-compatible MCAP through subscriptions of its
own.

Message data are the CDR bytes as received (raw subscriptions); log_time and publish_time are
the time the recorder takes the message (rclpy's EventsExecutor cannot hand over the source
time, see spin.make_executor; rosbag2 too wrote the receive time into both before it recorded
send times). Chunks are closed and flushed every `flush_period_s`, so a killed
recorder loses at most about that much; SIGINT/SIGTERM finish the file (summary, statistics,
index). An existing file is never overwritten: a recorder started again on a recording that a
kill cut short continues into its next part (`run.1.mcap`, ...; io/recording.py), whose
`ssrl_ros` metadata names the part it continues; what was sent while no recorder ran is not
recorded (the readers count the trials missing). A write error (e.g. a full disk) stops the
recording with one error line and leaves what was written readable; the node keeps running so
the run itself is unaffected.

Once every protocol topic's reader has matched a publisher, it publishes `true` on
`recorder/ready` (std_msgs/Bool, transient local, so a late subscriber gets it too): a target
publisher with `wait_for_recorder` holds trial 0 until then, and until its own topics have
matched the recorder's readers. Matched is not receiving: another process's writer can match
the recorder's reader later than the reader matched it, and send it nothing until then. So
once a message of every protocol topic is written it publishes `true` on `recorder/receiving`
(latched too), and until then that target publisher sends trial 0 again (answered with the same
action and reward): even a short run is recorded from its first message. It runs
in a process of its own or composed with other nodes (nodes/container.py); either way it reads
through its own subscriptions.

With `arms` (the default) a viewer can draw the run: the recording also holds the arm's URDF
on `/robot_description` (std_msgs/String, transient local, once at the start) and both arms of
every trial on `/tf` (io/tf.py), the true one (`target_joints`) under `target/` and the
learner's (`action`) under `learner/`, stamped with the trial's stamp. The /tf messages are
made in batches when a chunk is flushed, off the per-message path.
"""

from __future__ import annotations

import functools
import importlib
import os
import time

from rclpy.node import Node
from rclpy.qos import QoSProfile
from rclpy.subscription import Subscription
from std_msgs.msg import Bool

from ..io import cdr
from ..io.mcap_recorder import McapRecorder, qos_yaml
from ..io.msgdefs import type_hash
from ..io.recording import next_part
from .parameters import declare, declare_robot
from .spin import run_node
from .topics import (
    PUBLISHER_EVENTS,
    QOS,
    READY_QOS,
    SUBSCRIPTION_EVENTS,
    TOPIC_ACTION,
    TOPIC_CONTINUE_AT,
    TOPIC_LEARNER_RESUMED,
    TOPIC_RECORDER_READY,
    TOPIC_RECORDER_RECEIVING,
    TOPIC_TARGET_JOINTS,
)

DEFAULT_TOPICS = ["target", "target_joints", "action", "reward", "/diagnostics",
                  "/parameter_events", TOPIC_LEARNER_RESUMED, TOPIC_CONTINUE_AT]
PROTOCOL_TOPICS = ("target", "target_joints", "action", "reward")

# Types of the run's own topics: subscribed at once, before any publisher is discovered.
KNOWN_TYPES = {"target": "geometry_msgs/msg/PoseStamped",
               "target_joints": "sensor_msgs/msg/JointState",
               "action": "sensor_msgs/msg/JointState", "reward": "sensor_msgs/msg/JointState",
               "/diagnostics": "diagnostic_msgs/msg/DiagnosticArray",
               "/parameter_events": "rcl_interfaces/msg/ParameterEvent",
               TOPIC_LEARNER_RESUMED: "sensor_msgs/msg/TimeReference",
               TOPIC_CONTINUE_AT: "sensor_msgs/msg/TimeReference"}
TOPIC_TF, TOPIC_ROBOT_DESCRIPTION = "/tf", "/robot_description"
FOREIGN_QOS = QoSProfile(depth=1000)  # rclpy's defaults otherwise: reliable, volatile
# what the recording says was offered on its own two topics: tf2_ros's broadcaster QoS, and
# robot_state_publisher's latched description
TF_QOS = {"history": "keep_last", "depth": 100, "reliability": "reliable",
          "durability": "volatile"}
DESCRIPTION_QOS = {"history": "keep_last", "depth": 1, "reliability": "reliable",
                   "durability": "transient_local"}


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


def _offered(profile: dict) -> str:
    """rosbag2's QoS YAML of one offered profile (the rest as rclpy's defaults)."""
    return qos_yaml([dict(qos_to_dict(QoSProfile(depth=1)), **profile)])


class Recorder(Node):
    def __init__(self, **node_options) -> None:
        """`node_options`: rclpy Node's keyword arguments (context, namespace, ...)."""
        super().__init__("recorder", **node_options)
        self.output = declare(self, "output", "", "The .mcap file to write (must not exist; "
                              "default runs/recording_<time>.mcap)", read_only=True)
        self.topics = declare(self, "topics", DEFAULT_TOPICS, "Topics to record",
                              read_only=True)
        period = declare(self, "flush_period_s", 0.5, "Close and flush the open chunk this "
                         "often", float_range=(0.05, 60.0), read_only=True)
        arms = declare(self, "arms", True, "Also record the arm's URDF on /robot_description "
                       "and both arms of every trial on /tf, for viewers", read_only=True)
        self.robot = declare_robot(self)
        if not self.output:
            self.output = time.strftime("runs/recording_%Y%m%d_%H%M%S.mcap")
        os.makedirs(os.path.dirname(os.path.abspath(self.output)), exist_ok=True)
        self.output, continues = (str(p) if p else None for p in next_part(self.output))
        self.rec = McapRecorder(self.output).start()
        if continues:
            self.rec.add_metadata("ssrl_ros", {"continues": os.path.basename(continues)})
            self.get_logger().warn(f"{continues} was cut short: continuing in {self.output}")
        self.track = None
        self.arm_topics: dict[str, int] = {}
        if arms:
            self._start_arms()
        self.failed = False
        self.closed = False
        self.channels: dict[str, int] = {}
        self.readers: dict[str, Subscription] = {}
        # the protocol topics it was asked to record: the ones it waits for
        self.protocol_names = ({self.resolve_topic_name(t) for t in PROTOCOL_TOPICS}
                               & {self.resolve_topic_name(t) for t in self.topics})
        self.pub_ready = self.create_publisher(Bool, TOPIC_RECORDER_READY, READY_QOS,
                                               event_callbacks=PUBLISHER_EVENTS)
        self.pub_receiving = self.create_publisher(Bool, TOPIC_RECORDER_RECEIVING, READY_QOS,
                                                   event_callbacks=PUBLISHER_EVENTS)
        self.is_ready = False
        # a message of every protocol topic written (at once if it records none)
        self.receiving = not self.protocol_names
        self.last_message = time.time_ns()
        self.pub_ready.publish(Bool(data=False))
        self.pub_receiving.publish(Bool(data=self.receiving))
        self.create_timer(period, self._flush)
        self.create_timer(0.1, self._discover)
        self._discover()
        self.get_logger().info(f"recording {', '.join(self.topics)} to {self.output}")

    def _start_arms(self) -> None:
        from ..io.tf import TF_TYPE, ArmTrack
        from ..io.urdf import urdf_xml

        robot = self.robot
        self.track = ArmTrack(robot)
        self.arm_topics = {self.resolve_topic_name(TOPIC_TARGET_JOINTS): 0,
                           self.resolve_topic_name(TOPIC_ACTION): 1}
        self.tf_channel = self.rec.add_channel(TOPIC_TF, TF_TYPE, _offered(TF_QOS),
                                               type_hash(TF_TYPE))
        description = self.rec.add_channel(TOPIC_ROBOT_DESCRIPTION, "std_msgs/msg/String",
                                           _offered(DESCRIPTION_QOS),
                                           type_hash("std_msgs/msg/String"))
        now = time.time_ns()
        self.rec.write(description, cdr.encode_string(urdf_xml(robot)), log_time=now,
                       publish_time=now)

    def _write_arms(self) -> None:
        """The /tf of every trial whose two arms have come in since the last time."""
        for t, data in self.track.take():
            self.rec.write(self.tf_channel, data, log_time=t, publish_time=t)

    def _discover(self) -> None:
        """Subscribe to each wanted topic once its type is known (the run's own at once, others
        from the graph), and say when every protocol topic's reader has matched."""
        if len(self.readers) < len(self.topics):
            known = {self.resolve_topic_name(t): [ty] for t, ty in KNOWN_TYPES.items()}
            known.update(dict(self.get_topic_names_and_types()))
            for topic in self.topics:
                name = self.resolve_topic_name(topic)
                if name not in self.readers and name in known:
                    self._subscribe(name, known[name][0])
        if not self.is_ready and self.ready():
            self.is_ready = True
            self.pub_ready.publish(Bool(data=True))
            self.get_logger().info("ready: every protocol topic it records has matched")

    def _subscribe(self, name: str, type_name: str) -> None:
        qos = {self.resolve_topic_name(t): q for t, q in (
            (TOPIC_LEARNER_RESUMED, READY_QOS), (TOPIC_CONTINUE_AT, READY_QOS),
            ("/diagnostics", FOREIGN_QOS), ("/parameter_events", FOREIGN_QOS))}.get(name, QOS)
        arm = self.arm_topics.get(name)
        callback = (functools.partial(self._on_message, name, type_name) if arm is None
                    else functools.partial(self._on_arm, name, type_name, arm))
        self.readers[name] = self.create_subscription(
            message_class(type_name), name, callback, qos, raw=True,
            event_callbacks=SUBSCRIPTION_EVENTS)  # no message info: make_executor

    def ready(self) -> bool:
        """Every protocol topic's reader has matched a publisher: from now on nothing of a
        trial is missed."""
        return all(name in self.readers and self.readers[name].get_publisher_count() > 0
                   for name in self.protocol_names)

    def _channel(self, topic: str, type_name: str) -> int:
        cid = self.channels.get(topic)
        if cid is None:
            infos = self.get_publishers_info_by_topic(topic)
            profiles = [qos_to_dict(i.qos_profile) for i in infos]
            type_hash = str(infos[0].topic_type_hash) if infos else ""
            cid = self.rec.add_channel(topic, type_name, qos_yaml(profiles), type_hash)
            self.channels[topic] = cid
        return cid

    def _on_message(self, topic: str, type_name: str, data: bytes) -> None:
        if self.failed or self.closed:
            return
        now = self.last_message = time.time_ns()  # the receive time, as this node takes it
        try:
            self.rec.write(self._channel(topic, type_name), data, log_time=now,
                           publish_time=now)
        except OSError as exc:
            self._fail(exc)
            return
        if not self.receiving:
            self._check_receiving()

    def _on_arm(self, topic: str, type_name: str, arm: int, data: bytes) -> None:
        """As _on_message, and the message is kept for the arm's /tf (made at _flush)."""
        if self.failed or self.closed:
            return
        now = self.last_message = time.time_ns()
        try:
            self.rec.write(self._channel(topic, type_name), data, log_time=now,
                           publish_time=now)
        except OSError as exc:
            self._fail(exc)
            return
        self.track.add(arm, data, now)
        if not self.receiving:
            self._check_receiving()

    def _check_receiving(self) -> None:
        """Say once a message of every protocol topic is written: matched is not receiving (a
        writer matches a new reader on its own, later), and the trial clock sends trial 0 again
        until then."""
        if self.protocol_names <= self.channels.keys():
            self.receiving = True
            self.pub_receiving.publish(Bool(data=True))
            self.get_logger().info("receiving: a message of every protocol topic written")

    def _flush(self) -> None:
        if self.failed:
            return
        try:
            if self.track is not None:
                self._write_arms()
            self.rec.flush()
        except OSError as exc:
            self._fail(exc)

    def _fail(self, exc: OSError) -> None:
        self.failed = True
        self.rec.abort()
        if not self.receiving:  # nothing more will be written: the trial clock goes on
            self.receiving = True
            self.pub_receiving.publish(Bool(data=True))
        self.get_logger().error(f"recording stopped: cannot write {self.output} "
                                f"({exc.strerror or exc}); {self.rec.messages} messages before "
                                "the error are readable")

    def idle_s(self) -> float:
        """Seconds since the last message (spin.drain_in_flight)."""
        return (time.time_ns() - self.last_message) / 1e9

    def close(self) -> None:
        if self.failed or self.closed:
            return
        self.closed = True
        try:
            if self.track is not None:
                self._write_arms()
                if self.track.dropped:
                    self.get_logger().warn(f"{self.track.dropped} joint messages of no arm "
                                           "(not the robot's joints): no /tf for them")
            self.rec.finish()
            self.get_logger().info(f"wrote {self.output}: {self.rec.messages} messages")
        except OSError as exc:
            self._fail(exc)


def main(args: list[str] | None = None) -> int:
    return run_node(Recorder, args, drain=True)


if __name__ == "__main__":
    raise SystemExit(main())
