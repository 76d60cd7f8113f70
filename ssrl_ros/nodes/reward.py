"""reward: scores each action against the target joints of the same stamp (eq. 12).

Publishes the score on `reward` with the trial's stamp, and reports the end-effector position
error (metres, forward kinematics of action vs target) on /diagnostics. An action that arrives
before its target_joints waits up to `match_timeout_s`; a repeated action (the learner answering
a re-sent target) gets the same reward again; anything malformed is dropped and counted.
"""

from __future__ import annotations

import contextlib
import time
from collections import OrderedDict

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from sensor_msgs.msg import JointState

from ..core import DEFAULT_KIND
from ..core.datasets import get_kind
from ..core.task import reward_of_joints
from .diagnostics import status_array
from .messages import REWARD_CODEC, BadMessage, DropCounter, parse_joints
from .parameters import declare, declare_robot
from .spin import run_node
from .topics import (
    PUBLISHER_EVENTS,
    QOS,
    SUBSCRIPTION_EVENTS,
    TOPIC_ACTION,
    TOPIC_DIAGNOSTICS,
    TOPIC_REWARD,
    TOPIC_TARGET_JOINTS,
)


class RewardNode(Node):
    def __init__(self, **node_options) -> None:
        """`node_options`: rclpy Node's keyword arguments (context, namespace, ...)."""
        super().__init__("reward", **node_options)
        self.kind = get_kind(declare(self, "kind", DEFAULT_KIND, "Data-set kind: fixes the joints "
                                     "scored", read_only=True))
        self.diag_every = declare(self, "diagnostics_every", 100,
                                  "Publish scoring state on /diagnostics every N trials",
                                  int_range=(1, 10**9))
        self.diag_period = declare(self, "diagnostics_period_s", 1.0,
                                   "Also publish the state on /diagnostics this often",
                                   float_range=(0.01, 3600.0), read_only=True)
        self.match_timeout = declare(self, "match_timeout_s", 2.0,
                                     "How long an action waits for target_joints of its stamp",
                                     float_range=(0.001, 3600.0))
        self.history = declare(self, "history", 1000, "Trials remembered for matching and for "
                               "answering repeated actions", int_range=(1, 10**7))
        self.robot = declare_robot(self, self.kind)
        J = self.kind.n_joints
        self.names = list(self.robot.joint_names[:J])
        self.lower = self.robot.lower[:J].copy()
        self.upper = self.robot.upper[:J].copy()
        self.targets: OrderedDict[int, np.ndarray] = OrderedDict()
        self.waiting: OrderedDict[int, tuple[float, np.ndarray]] = OrderedDict()
        self.scored: OrderedDict[int, tuple[np.ndarray, float]] = OrderedDict()
        self.started = self.get_clock().now().nanoseconds  # tells a restart in a recording
        self.count = 0
        self.repeats = 0
        self.dropped = DropCounter(self.get_logger())
        self.err_sum = 0.0
        self.err_recent: list[float] = []
        self.last_err = float("nan")
        self._t = np.empty(J)
        self._s = np.empty(J)
        self._q6 = np.tile(self.robot.rest, (2, 1))  # the joints not moved at their rest

        # compile the kernels before the first action arrives
        reward_of_joints(self.lower, self.lower, self.lower, self.upper, self._t, self._s)
        self.robot.tip_distance(self._q6)
        self.pub_reward = self.create_publisher(JointState, TOPIC_REWARD, QOS,
                                                event_callbacks=PUBLISHER_EVENTS)
        self.pub_diag = self.create_publisher(DiagnosticArray, TOPIC_DIAGNOSTICS, 10,
                                             event_callbacks=PUBLISHER_EVENTS)
        self.create_subscription(JointState, TOPIC_TARGET_JOINTS, self._on_target_joints, QOS,
                                 raw=True, event_callbacks=SUBSCRIPTION_EVENTS)
        self.create_subscription(JointState, TOPIC_ACTION, self._on_action, QOS, raw=True,
                                 event_callbacks=SUBSCRIPTION_EVENTS)
        self.create_timer(0.1, self._expire)
        self.create_timer(self.diag_period, self._publish_diagnostics)

    @staticmethod
    def _remember(table: OrderedDict, key: int, value, limit: int) -> None:
        table[key] = value
        table.move_to_end(key)
        while len(table) > limit:
            table.popitem(last=False)

    def _on_target_joints(self, data: bytes) -> None:
        try:
            key, q = parse_joints(data, self.names)
        except BadMessage as exc:
            self.dropped.drop("target_joints_" + exc.counter, str(exc))
            return
        self._remember(self.targets, key, q, self.history)
        if key in self.waiting:
            _, action = self.waiting.pop(key)
            self._score(key, q, action)

    def _on_action(self, data: bytes) -> None:
        try:
            key, q = parse_joints(data, self.names)
        except BadMessage as exc:
            self.dropped.drop("action_" + exc.counter, str(exc))
            return
        if key in self.scored:
            action, r = self.scored[key]
            if np.array_equal(action, q):
                self.repeats += 1
                self._publish(key, r)  # the learner re-sent it: its reward was lost
            else:
                self.dropped.drop("action_conflicting",
                                  f"a different action for scored stamp {key}")
            return
        target = self.targets.get(key)
        if target is None:
            self._remember(self.waiting, key, (time.monotonic(), q), self.history)
            return
        self._score(key, target, q)

    def _expire(self) -> None:
        now = time.monotonic()
        while self.waiting:
            key, (since, _) = next(iter(self.waiting.items()))
            if now - since < self.match_timeout:
                break
            self.waiting.popitem(last=False)
            self.dropped.drop("action_unknown_stamp", f"no target_joints with stamp {key}")

    def _score(self, key: int, target: np.ndarray, action: np.ndarray) -> None:
        r = float(reward_of_joints(target, action, self.lower, self.upper, self._t, self._s))
        self._remember(self.scored, key, (action, r), self.history)
        self._publish(key, r)
        # end-effector position error; 3-joint kinds keep the wrist at 0
        J = self.kind.n_joints
        self._q6[0, :J], self._q6[1, :J] = target, action
        err = self.robot.tip_distance(self._q6)
        self.last_err = err
        self.err_sum += err
        self.err_recent.append(err)
        self.count += 1
        if self.count % self.diag_every == 0:
            self._publish_diagnostics()

    def _publish(self, key: int, r: float) -> None:
        self.pub_reward.publish(REWARD_CODEC.encode(key, (r,)))  # serialized

    def _publish_diagnostics(self) -> None:
        recent = float(np.mean(self.err_recent)) if self.err_recent else float("nan")
        values = {"started": self.started, "scored": self.count,
                  "repeated_actions": self.repeats,
                  "position_error_m_last": self.last_err,
                  "position_error_m_recent_mean": recent,
                  "position_error_m_mean": self.err_sum / self.count if self.count else
                  float("nan")}
        values.update(self.dropped.as_values())
        self.pub_diag.publish(status_array(self, "reward", "scoring", values))
        self.err_recent = []

    def close(self) -> None:
        with contextlib.suppress(Exception):  # the context may already be shut down
            self._publish_diagnostics()


def main(args: list[str] | None = None) -> int:
    return run_node(RewardNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
