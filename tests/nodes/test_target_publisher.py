"""The target publisher's wait for its peers and for a recorder's own readers (in-process)."""

from __future__ import annotations

import time

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState

from ssrl_ros.nodes.common import QOS, no_events, status_array
from ssrl_ros.nodes.target_publisher import TargetPublisher


def wait_until(condition, timeout=10.0) -> bool:
    end = time.monotonic() + timeout
    while not condition() and time.monotonic() < end:
        time.sleep(0.02)
    return condition()


def recorder_status(node, **values) -> DiagnosticArray:
    return status_array(node, "recorder", "recording", values)


def test_trial_0_waits_for_the_peers_and_the_recorders_own_readers(ctx):
    tp = TargetPublisher("wait_tp", context=ctx, namespace="/wait", parameter_overrides=[
        Parameter("kind", value="3x3"), Parameter("trials", value=10),
        Parameter("wait_for_recorder", value=True)])
    peer = rclpy.create_node("wait_peer", context=ctx, namespace="/wait")
    try:
        peer.create_subscription(PoseStamped, "target", lambda m: None, QOS, **no_events())
        peer.create_subscription(JointState, "target_joints", lambda m: None, QOS,
                                 **no_events())
        peer.create_publisher(JointState, "reward", QOS, **no_events())
        assert wait_until(lambda: tp.pub_target.get_subscription_count() == 1
                          and tp.pub_joints.get_subscription_count() == 1
                          and tp.reward_sub.get_publisher_count() == 1)
        assert not tp._peers_ready()  # no recorder has said it is ready

        # statuses that do not count: another node's, a recorder not ready yet
        other = status_array(peer, "learner", "ok", {"ready": "true"})
        tp._on_diagnostics(other)
        tp._on_diagnostics(recorder_status(peer, ready="false", dds_topics="/wait/target"))
        assert not tp.recorder_ready and not tp._peers_ready()

        # a recorder that reads /wait/target with a reader of its own (and shares
        # target_joints with a peer): target needs one subscriber more, target_joints none
        tp._on_diagnostics(recorder_status(peer, ready="true", dds_topics="/wait/target"))
        assert tp.recorder_ready
        assert tp._subscribers_needed(tp.pub_target) == 2
        assert tp._subscribers_needed(tp.pub_joints) == 1
        assert not tp._peers_ready()  # the recorder's reader of target has not matched

        peer.create_subscription(PoseStamped, "target", lambda m: None, QOS, **no_events())
        assert wait_until(lambda: tp.pub_target.get_subscription_count() == 2)
        assert tp._peers_ready()
    finally:
        peer.destroy_node()
        tp.destroy_node()


def test_a_recorder_without_readers_of_its_own_adds_nothing(ctx):
    tp = TargetPublisher("wait_tp2", context=ctx, namespace="/wait2", parameter_overrides=[
        Parameter("kind", value="3x3"), Parameter("trials", value=10),
        Parameter("wait_for_recorder", value=True), Parameter("min_subscribers", value=2)])
    try:
        tp._on_diagnostics(recorder_status(tp, ready="true", dds_topics=""))
        assert tp.recorder_ready and tp.recorder_readers == set()
        assert tp._subscribers_needed(tp.pub_target) == 2
        assert tp._subscribers_needed(tp.pub_joints) == 2
    finally:
        tp.destroy_node()
