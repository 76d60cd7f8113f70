"""The protocol's topics and their QoS (docs/spec.md §4).

The target publisher is the trial clock; trial k's header stamp identifies it in every message
(`target`, `target_joints`, `action`, `reward`). `reward` is a sensor_msgs/JointState (one entry
named "reward", position = [r], header.stamp = the trial's stamp) rather than a bare
std_msgs/Float64: a Float64 cannot say which trial it scores, so a delayed or duplicated reward
would be applied to the wrong action and would advance the lockstep clock twice; with the stamp,
every node can drop it.
"""

from __future__ import annotations

from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

TOPIC_TARGET = "target"
TOPIC_TARGET_JOINTS = "target_joints"
TOPIC_ACTION = "action"
TOPIC_REWARD = "reward"
TOPIC_DIAGNOSTICS = "/diagnostics"
TOPIC_RECORDER_READY = "recorder/ready"
# Latched std_msgs/Bool, true once the recorder has written a message of every protocol topic:
# matched is not receiving (a writer matches a reader on its own, up to seconds after the
# reader has matched it), so the trial clock sends trial 0 again until then (docs/spec.md §5).
TOPIC_RECORDER_RECEIVING = "recorder/receiving"
# A learner's start and the trial clock's answer (docs/spec.md §4, a crash changes no result):
# both sensor_msgs/TimeReference, latched. `learner/resumed`: header.stamp = when this learner
# started (it names the start), time_ref = the stamp of the last trial its state has learned
# (0: none), source = what it resumed from. `learner/continue_at`: header.stamp = the start
# answered, time_ref = the stamp of the trial the learner learns next.
TOPIC_LEARNER_RESUMED = "learner/resumed"
TOPIC_CONTINUE_AT = "learner/continue_at"
REWARD_NAME = "reward"

# Reliable, volatile. The lockstep protocol keeps only a few messages in flight, but a reliable
# writer keeps just `depth` samples for a slow reader: a recorder that stalls for a moment (a
# chunk being compressed, a busy CPU) must not lose any, so the queue holds ~1 s of trials.
QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE,
                 history=HistoryPolicy.KEEP_LAST, depth=1000)
# Latched (transient local): a node that starts after the message was sent still gets it (a
# target publisher the recorder's ready message, a learner the trial clock's answer).
READY_QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.TRANSIENT_LOCAL, depth=1)


# No default QoS event handlers: two or three per publisher and subscription that the nodes
# never need (with rclpy's SingleThreadedExecutor each is added to the wait set at every wake-up,
# docs/benchmarks.md). A QoS mismatch then shows as peers that never match (the target
# publisher says what it waits for) instead of a warning.
PUBLISHER_EVENTS = PublisherEventCallbacks(use_default_callbacks=False)
SUBSCRIPTION_EVENTS = SubscriptionEventCallbacks(use_default_callbacks=False)
