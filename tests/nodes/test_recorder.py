"""A composed recorder reads what its peers read through their subscriptions (in-process)."""

from __future__ import annotations

import time

import rclpy
from mcap.reader import make_reader
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState

from ssrl_ros.nodes.common import QOS, no_events
from ssrl_ros.nodes.executor import LeanExecutor
from ssrl_ros.nodes.recorder import Handover, Recorder


def spin_until(executor, condition, timeout=10.0):
    end = time.monotonic() + timeout
    while not condition() and time.monotonic() < end:
        executor.spin_once(timeout_sec=0.05)
    return condition()


def recorder(ctx, path, peers):
    return Recorder(peers=peers, context=ctx, namespace="/taps", parameter_overrides=[
        Parameter("output", value=str(path)),
        Parameter("topics", value=["action", "reward", "target"])])


def test_a_peers_subscription_is_shared_and_every_message_recorded_once(ctx, tmp_path):
    peer = rclpy.create_node("tap_peer", context=ctx, namespace="/taps")
    got: list[bytes] = []
    action_sub = peer.create_subscription(JointState, "action", got.append, QOS, raw=True,
                                          **no_events())
    # a reader with another QoS (or not raw) may not get what the recorder's would: not shared
    peer.create_subscription(JointState, "reward", lambda d: None, QoSProfile(depth=3),
                             raw=True, **no_events())
    peer.create_subscription(JointState, "target", lambda m: None, QOS, **no_events())
    rec = recorder(ctx, tmp_path / "taps.mcap", [peer])
    assert set(rec.tapped) == {"/taps/action"}
    assert rec.dds_topics() == ["/taps/reward", "/taps/target"]
    assert "/taps/action" not in [s.topic_name for s in rec.subscriptions]

    talker = rclpy.create_node("tap_talker", context=ctx, namespace="/taps")
    pub = talker.create_publisher(JointState, "action", QOS, **no_events())
    ex = LeanExecutor(context=ctx)
    for node in (peer, rec, talker):
        ex.add_node(node)
    assert spin_until(ex, lambda: pub.get_subscription_count() == 1)  # the peer's reader only
    sent = [serialize_message(JointState(name=["waist"], position=[float(i)]))
            for i in range(30)]
    for data in sent:
        pub.publish(data)
    assert spin_until(ex, lambda: len(got) == 30 and rec.rec.messages >= 30)
    assert got == sent  # the peer's callback still gets every message, in order
    rec.close()
    assert action_sub.callback == got.append  # given back as it was
    for node in (talker, rec, peer):
        ex.remove_node(node)
        node.destroy_node()
    ex.shutdown()

    reader = make_reader(open(tmp_path / "taps.mcap", "rb"))
    records = [(c.topic, m) for _, c, m in reader.iter_messages()]
    action = [m for t, m in records if t == "/taps/action"]
    assert [m.data for m in action] == got  # each once, in order
    assert all(0 < m.publish_time <= m.log_time for m in action)


def test_a_subscription_its_peer_destroys_is_replaced_by_a_reader_of_its_own(ctx, tmp_path):
    peer = rclpy.create_node("tap_peer2", context=ctx, namespace="/taps")
    sub = peer.create_subscription(JointState, "action", lambda d: None, QOS, raw=True,
                                   **no_events())
    rec = recorder(ctx, tmp_path / "taps2.mcap", [peer])
    assert set(rec.tapped) == {"/taps/action"}
    peer.destroy_subscription(sub)
    rec._discover()  # its discovery timer's work
    assert rec.tapped == {}
    assert "/taps/action" in rec.dds_topics()
    assert "/taps/action" in [s.topic_name for s in rec.subscriptions]
    rec.close()
    rec.destroy_node()
    peer.destroy_node()


def reward_bytes(i: int) -> bytes:
    return serialize_message(JointState(name=["reward"], position=[float(i)]))


def test_a_peers_publisher_is_recorded_as_it_publishes_and_handed_over_to_a_reader(
        ctx, tmp_path):
    """Until a publisher outside the peers appears; then a reader of its own takes over, and
    every message, the peer's and the other's, is recorded exactly once."""
    peer = rclpy.create_node("tap_pub_peer", context=ctx, namespace="/taps")
    pub = peer.create_publisher(JointState, "reward", QOS, **no_events())
    rec = recorder(ctx, tmp_path / "taps3.mcap", [peer])
    assert set(rec.tapped) == {"/taps/reward"}
    assert "/taps/reward" not in rec.dds_topics()
    sent = [reward_bytes(i) for i in range(10)]
    for data in sent:
        pub.publish(data)
    assert rec.rec.messages == 10  # recorded as published, no delivery needed

    outsider = rclpy.create_node("tap_outsider", context=ctx, namespace="/taps")
    other = outsider.create_publisher(JointState, "reward", QOS, **no_events())
    ex = LeanExecutor(context=ctx)
    for node in (peer, rec, outsider):
        ex.add_node(node)
    # the discovery timer notices the other publisher and starts the handover
    assert spin_until(ex, lambda: "/taps/reward" in rec.dds_topics())
    for i in range(10, 20):  # during the handover: both the tap and the reader see these
        sent.append(reward_bytes(i))
        pub.publish(sent[-1])
        sent.append(reward_bytes(100 + i))
        other.publish(sent[-1])
    sent.append(sent[-2])  # a re-send: the same bytes again, recorded again
    pub.publish(sent[-1])
    assert spin_until(ex, lambda: "/taps/reward" not in rec.tapped)  # the reader has both
    for i in [*range(20, 30), 19]:  # 19: a re-send of one the tap recorded
        sent.append(reward_bytes(i))
        pub.publish(sent[-1])
    assert spin_until(ex, lambda: rec.rec.messages >= len(sent))
    end = time.monotonic() + 0.3  # anything recorded twice would have arrived by now
    while time.monotonic() < end:
        ex.spin_once(timeout_sec=0.05)
    rec.close()
    assert "publish" not in vars(pub)  # the peer's publisher as it was
    for node in (outsider, rec, peer):
        ex.remove_node(node)
        node.destroy_node()
    ex.shutdown()

    reader = make_reader(open(tmp_path / "taps3.mcap", "rb"))
    recorded = [m.data for _, c, m in reader.iter_messages() if c.topic == "/taps/reward"]
    assert sorted(recorded) == sorted(sent)


def test_a_handover_skips_only_what_the_tap_recorded_before_it_was_removed():
    h = Handover()
    h.recorded.update([b"a", b"a", b"b"])
    assert h.skips(b"a", {"source_timestamp": 5}) and h.skips(b"a", {"source_timestamp": 6})
    assert not h.skips(b"a", {"source_timestamp": 7})  # counted twice, delivered a third time
    assert not h.skips(b"c", {"source_timestamp": 7})
    h.cut_ns = 10
    assert not h.skips(b"b", {"source_timestamp": 11})  # sent after the cut: a new message
    assert h.skips(b"b", {"source_timestamp": 9})
    assert not h.recorded  # nothing left behind
