"""Malformed, unknown and duplicate messages are dropped, counted, and never reach the update."""

import math

import numpy as np

from ssrl_ros.core.robot import puma560
from ssrl_ros.nodes.messages import key_to_stamp
from ssrl_ros.nodes.topics import QOS


def pose(key, xyz=(0.3, -0.1, 0.4), quat=(0.0, 0.0, 0.0, 1.0)):
    from geometry_msgs.msg import PoseStamped

    m = PoseStamped()
    m.header.stamp = key_to_stamp(key)
    m.header.frame_id = "base_link"
    m.pose.position.x, m.pose.position.y, m.pose.position.z = map(float, xyz)
    o = m.pose.orientation
    o.x, o.y, o.z, o.w = map(float, quat)
    return m


def joints(key, names, values):
    from sensor_msgs.msg import JointState

    m = JointState()
    m.header.stamp = key_to_stamp(key)
    m.name = list(names)
    m.position = [float(v) for v in values]
    return m


def test_bad_messages_are_dropped_and_counted(launch, probe):
    from geometry_msgs.msg import PoseStamped
    from sensor_msgs.msg import JointState

    launch("learner", "6x6", diagnostics_period_s=0.2)
    launch("reward", "6x6", diagnostics_period_s=0.2, match_timeout_s=0.3)
    n = probe.node
    pub_target = n.create_publisher(PoseStamped, "target", QOS)
    pub_tj = n.create_publisher(JointState, "target_joints", QOS)
    pub_action = n.create_publisher(JointState, "action", QOS)
    pub_reward = n.create_publisher(JointState, "reward", QOS)
    actions = []  # the learner's (the probe hears its own bad ones too: all zeros or short)
    n.create_subscription(JointState, "action",
                          lambda m: actions.append(m) if len(m.position) == 6 and any(m.position)
                          else None, QOS)
    probe.spin_until(lambda: pub_target.get_subscription_count() and
                     pub_action.get_subscription_count() and
                     probe.get("learner", "rule") and probe.get("reward", "scored"), 30,
                     "nodes up")
    names = puma560().joint_names
    key = 1_000_000_000_000
    probe.continue_learner(key)  # the probe is the trial clock

    # the learner: bad poses and rewards with no pending action
    pub_target.publish(pose(key, xyz=(math.nan, 0, 0)))
    pub_target.publish(pose(key, quat=(0, 0, 0, 2.0)))
    pub_target.publish(pose(key, xyz=(math.inf, 0, 0)))
    pub_reward.publish(joints(key, ["reward"], [0.5]))
    # the reward node: wrong names, wrong length, NaN, an action nobody targeted
    pub_action.publish(joints(key, names[::-1], np.zeros(6)))
    pub_action.publish(joints(key, names, np.zeros(5)))
    pub_tj.publish(joints(key, names, [math.nan] * 6))
    pub_action.publish(joints(key + 7, names, np.zeros(6)))

    def dropped(who, counter):
        return int(probe.get(who, f"dropped_{counter}", 0))

    probe.spin_until(lambda: dropped("learner", "target_non_finite") == 2
                     and dropped("learner", "target_out_of_range") == 1
                     and dropped("learner", "reward_unmatched") == 1
                     and dropped("reward", "action_wrong_names") == 1
                     and dropped("reward", "action_wrong_length") == 1
                     and dropped("reward", "target_joints_non_finite") == 1
                     and dropped("reward", "action_unknown_stamp") == 1, 30, "drop counters")
    assert probe.get("learner", "updates") == "0" and not actions
    assert probe.get("reward", "scored") == "0"

    # a good trial: one action; a bad reward and a reward for another stamp do not update
    pub_target.publish(pose(key))
    probe.spin_until(lambda: len(actions) == 1, 20, "an action")
    assert list(actions[0].name) == list(names)
    pub_reward.publish(joints(key, ["reward"], [math.nan]))
    pub_reward.publish(joints(key, ["reward"], [1.7]))
    pub_reward.publish(joints(key + 1, ["reward"], [0.5]))
    pub_target.publish(pose(key))  # a re-sent target: the same action, no new sample
    probe.spin_until(lambda: len(actions) == 2, 20, "the repeated action")
    assert list(actions[1].position) == list(actions[0].position)
    probe.spin_until(lambda: dropped("learner", "reward_out_of_range") == 2
                     and dropped("learner", "reward_unmatched") == 2, 20, "reward drops")
    assert probe.get("learner", "updates") == "0"

    # the matching reward is applied once; its duplicate is dropped
    pub_reward.publish(joints(key, ["reward"], [0.8]))
    pub_reward.publish(joints(key, ["reward"], [0.8]))
    probe.spin_until(lambda: probe.get("learner", "updates") == "1"
                     and dropped("learner", "reward_unmatched") == 3, 20, "one update")
    probe.spin_for(0.5)
    assert probe.get("learner", "updates") == "1"
