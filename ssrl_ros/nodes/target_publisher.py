"""target_publisher: the trial clock. Streams the IK targets of one run of the data set.

Publishes trial k as `target_joints` (the true joints, for the reward node) then `target`
(PoseStamped, for the learner), both stamped with trial k's stamp; publishes trial k + 1 only
after the reward for trial k; re-sends trial k with the same stamp after `reward_timeout_s`.
Exits 0 when every trial has been rewarded. With `progress_path` it logs every trial's stamp
(before sending) and reward, and a restarted publisher resumes the run from the log
(io/progress_log.py).

A learner's start (`learner/resumed`: the last trial its state has learned) is answered on
`learner/continue_at` with the stamp of the trial after it, and the clock goes back there: the
trials since are sent again with their stamps, and the run stays the one it would have been
(docs/spec.md §4). Restarts, rewinds and resumes are events on /diagnostics.
"""

from __future__ import annotations

import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PoseStamped
from rcl_interfaces.msg import SetParametersResult
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.task import Future
from sensor_msgs.msg import JointState, TimeReference
from std_msgs.msg import Bool, Header

from ..core import DEFAULT_TRIALS
from ..core.datasets import generate_dataset
from ..core.seeding import generator, run_seeds
from ..errors import SsrlError
from ..io.cdr import encode_pose_stamped
from ..io.progress_log import ProgressLog
from .diagnostics import status_array
from .messages import BadMessage, DropCounter, joint_codec, key_to_stamp, parse_reward, stamp_key
from .parameters import declare, declare_phase_parameters, declare_robot, declare_run_parameters
from .spin import run_node
from .topics import (
    PUBLISHER_EVENTS,
    QOS,
    READY_QOS,
    SUBSCRIPTION_EVENTS,
    TOPIC_CONTINUE_AT,
    TOPIC_DIAGNOSTICS,
    TOPIC_LEARNER_RESUMED,
    TOPIC_RECORDER_READY,
    TOPIC_RECORDER_RECEIVING,
    TOPIC_REWARD,
    TOPIC_TARGET,
    TOPIC_TARGET_JOINTS,
)

RECORDER_RESEND_S = 0.1  # trial 0 again this often while the recorder lacks some of it


class TargetPublisher(Node):
    """`data`: a prepared trial sequence (replay); by default the run's data set is generated.
    `open_loop_hz` > 0: publish at that rate without waiting for rewards (replay --rate).
    `node_options`: rclpy Node's keyword arguments (context, namespace, ...)."""

    def __init__(self, node_name: str = "target_publisher", data=None,
                 open_loop_hz: float = 0.0, **node_options) -> None:
        super().__init__(node_name, **node_options)
        kind, seed, run, trials, layout = self._declare_run(data)
        progress_path = self._declare_protocol()
        self.add_on_set_parameters_callback(self._on_set_parameters)

        self.kind, self.seed, self.run = kind, seed, run
        replay = data is not None
        self.data = self._trial_data(data, trials, layout)
        self.open_loop_hz = float(open_loop_hz)
        self._init_trials(min(trials, self.data.trials))
        if progress_path:
            self._open_progress_log(progress_path, layout, replay)
        self._create_publishers()
        if self.last_answer is not None:  # it may not have gone out before a kill
            self._publish_answer(*self.last_answer)
        self._create_subscriptions()
        self.timer = self.create_timer(0.005, self._on_timer)
        self.get_logger().info(
            f"{kind.name}, seed {seed} run {run}: {self.trials} trials, phases "
            f"{layout.describe()}, change at {self.data.change}")

    # -- setting up -------------------------------------------------------------------------
    def _declare_run(self, data):
        """The run's read-only parameters (a replay's `data` gives their defaults) -> (Kind,
        seed, run, trials, PhaseLayout)."""
        kind, seed, run = declare_run_parameters(self, data.kind.name if data is not None
                                                 else None)
        self.robot = declare_robot(self, kind)
        trials = declare(self, "trials", data.trials if data is not None else DEFAULT_TRIALS,
                         "Trials of the run (phase B from trials // 2)", read_only=True,
                         int_range=(2, 10**9))
        return kind, seed, run, trials, declare_phase_parameters(self)

    def _declare_protocol(self) -> str:
        """The protocol's parameters, kept on the node; returns progress_path."""
        self.timeout = declare(self, "reward_timeout_s", 1.0,
                               "Re-send the current trial when no reward came in this time",
                               float_range=(0.001, 3600.0))
        self.max_rate = declare(self, "max_rate_hz", 0.0,
                                "Upper bound on trials per second; 0 = as fast as the protocol "
                                "allows", float_range=(0.0, 1e6))
        self.wait_for_peers = declare(self, "wait_for_subscribers", True,
                                      "Hold trial 0 until a learner, a reward node and their "
                                      "topics are matched")
        self.min_subscribers = declare(self, "min_subscribers", 1,
                                       "Subscribers of target and target_joints to wait for "
                                       "(with wait_for_recorder, plus the recorder's)",
                                       int_range=(0, 1000))
        self.rewards_out = declare(self, "rewards_out", "",
                                   "When the run completes, write its per-trial rewards (.npz)",
                                   read_only=True)
        self.progress_period = declare(self, "progress_period_s", 0.5,
                                       "Period of the progress status on /diagnostics",
                                       float_range=(0.01, 3600.0))
        self.wait_for_recorder = declare(self, "wait_for_recorder", False,
                                         "Also hold trial 0 until a recorder says on "
                                         "recorder/ready that it has matched every protocol "
                                         "topic, and until target and target_joints have "
                                         "matched its readers; then send trial 0 again until "
                                         "it says on recorder/receiving that it has received "
                                         "each of its messages", read_only=True)
        return declare(self, "progress_path", "",
                       "Log every trial's stamp and reward here; started with an existing log "
                       "of the same run, resume it (after a crash)", read_only=True)

    def _trial_data(self, data, trials: int, layout):
        """A replay's `data`, or else the run's data set, generated from its seed."""
        if data is not None:
            return data
        return generate_dataset(self.kind, trials,
                                generator(run_seeds(self.seed, self.run).data), layout,
                                self.robot)

    def _init_trials(self, trials: int) -> None:
        """The trial clock's state before trial 0."""
        self.sent: dict[int, int] = {}  # stamp -> trial (open loop)
        self.joint_names = list(self.robot.joint_names[: self.kind.n_joints])
        self.trials = trials
        self.rewards = np.full(trials, np.nan)
        self.stamps = np.zeros(trials, dtype=np.int64)
        self.k = 0
        self.waiting = False  # a trial is out, its reward not yet in
        self.started = False
        self.sent_at = 0.0
        self.first_sent_at = 0.0
        self.next_allowed = 0.0
        self.resends = 0
        self.dropped = DropCounter(self.get_logger())
        self._last_progress = 0.0
        self._last_progress_k = 0
        self.done = Future()
        self.log = None
        self.resumed_at = None
        self.starts: set[int] = set()  # the learner starts answered (learner/resumed stamps)
        self.deferred_start: TimeReference | None = None  # one to answer a few trials on
        self.last_answer: tuple[int, int] | None = None  # (start, stamp) last answered
        self.events: list[dict] = []  # restarts, rewinds: each also a status on /diagnostics
        self._events_published = 0
        self.rewound = 0  # trials sent again after rewinds
        self.recorder_ready = not self.wait_for_recorder
        self.recorder_receiving = not self.wait_for_recorder
        self.sent_for_recorder = 0  # trial 0 sent again until the recorder received it all
        self._waiting_said = time.monotonic()

    def _open_progress_log(self, path: str, layout, replay: bool) -> None:
        """Log every trial at `path`; a log of this run already there is resumed."""
        if self.open_loop_hz > 0:
            raise SsrlError("progress_path needs the lockstep protocol (not open loop)")
        header = {"kind": self.kind.name, "seed": self.seed, "run": self.run,
                  "trials": self.trials, **layout.to_dict(), "replay": replay}
        self.log, progress = ProgressLog.open(path, header, self.trials)
        if progress is not None:
            self._resume(progress, path)

    def _resume(self, progress, path: str) -> None:
        """Continue from the progress log's next trial."""
        self.stamps[:], self.rewards[:] = progress.stamps, progress.rewards
        self.starts = set(progress.starts)
        if progress.last_start is not None:
            k, start = progress.last_start
            self.last_answer = (start, int(self.stamps[k]))
        self.k = self.resumed_at = progress.next_trial
        self.events = list(progress.events)  # the earlier processes', published again
        self.get_logger().info(f"resuming from {path} at trial {self.k}")
        self._event("resumed", f"target_publisher restarted at trial {self.k} and resumed from "
                    f"its progress log", node="target_publisher", at_trial=self.k)
        if 0 < self.k < self.trials:
            # A learner stopped with it can have missed that reward (still pending) or be one
            # trial ahead of the log: re-sent first, it re-synchronises both.
            self.k -= 1

    def _create_publishers(self) -> None:
        self.pub_joints = self.create_publisher(JointState, TOPIC_TARGET_JOINTS, QOS,
                                                event_callbacks=PUBLISHER_EVENTS)
        self.pub_target = self.create_publisher(PoseStamped, TOPIC_TARGET, QOS,
                                                event_callbacks=PUBLISHER_EVENTS)
        self.pub_diag = self.create_publisher(DiagnosticArray, TOPIC_DIAGNOSTICS, 10,
                                              event_callbacks=PUBLISHER_EVENTS)
        self.pub_continue = self.create_publisher(TimeReference, TOPIC_CONTINUE_AT, READY_QOS,
                                                  event_callbacks=PUBLISHER_EVENTS)
        self.joints_codec = joint_codec(self.joint_names)  # targets go out serialized

    def _create_subscriptions(self) -> None:
        """The rewards; with wait_for_recorder, the recorder's ready message too."""
        self.reward_sub = self.create_subscription(JointState, TOPIC_REWARD, self._on_reward,
                                                   QOS, raw=True,
                                                   event_callbacks=SUBSCRIPTION_EVENTS)
        self._ready_sub = self.create_subscription(
            Bool, TOPIC_RECORDER_READY, self._on_recorder_ready, READY_QOS,
            event_callbacks=SUBSCRIPTION_EVENTS) if self.wait_for_recorder else None
        self._receiving_sub = self.create_subscription(
            Bool, TOPIC_RECORDER_RECEIVING, self._on_recorder_receiving, READY_QOS,
            event_callbacks=SUBSCRIPTION_EVENTS) if self.wait_for_recorder else None
        self.create_subscription(TimeReference, TOPIC_LEARNER_RESUMED, self._on_learner_start,
                                 READY_QOS, event_callbacks=SUBSCRIPTION_EVENTS)

    # -- parameters -------------------------------------------------------------------------
    def _on_set_parameters(self, params) -> SetParametersResult:
        for p in params:
            if p.name == "reward_timeout_s":
                self.timeout = float(p.value)
            elif p.name == "max_rate_hz":
                self.max_rate = float(p.value)
            elif p.name == "progress_period_s":
                self.progress_period = float(p.value)
        return SetParametersResult(successful=True)

    # -- the protocol -----------------------------------------------------------------------
    def _on_recorder_ready(self, msg: Bool) -> None:
        if msg.data and not self.recorder_ready:
            self.recorder_ready = True
            self.destroy_subscription(self._ready_sub)  # not needed any more
            self._ready_sub = None

    def _on_recorder_receiving(self, msg: Bool) -> None:
        if msg.data and not self.recorder_receiving:
            self.recorder_receiving = True
            self.destroy_subscription(self._receiving_sub)
            self._receiving_sub = None

    def _held_for_recorder(self) -> bool:
        """Trial 0 is rewarded, but the recorder has not received each of its messages (a
        writer that had not yet matched the recorder's reader sent it nothing): sent again,
        answered with the same action and reward, until it has. Later trials then reach it."""
        return self.k == 0 and not self.recorder_receiving

    def _subscribers_needed(self) -> int:
        return self.min_subscribers + (1 if self.wait_for_recorder else 0)

    def _waiting_for(self) -> list[str]:
        """What trial 0 still waits for (nothing: it can go)."""
        needed = self._subscribers_needed()
        missing = [f"{pub.topic_name}: {pub.get_subscription_count()} of {needed} subscribers"
                   for pub in (self.pub_target, self.pub_joints)
                   if pub.get_subscription_count() < needed]
        if self.reward_sub.get_publisher_count() == 0:  # also when remapped
            missing.append(f"{self.reward_sub.topic_name}: no publisher")
        if not self.recorder_ready:
            missing.append(f"a recorder's ready message on {TOPIC_RECORDER_READY}")
        return missing

    def _peers_ready(self) -> bool:
        return not self._waiting_for()

    def _say_what_is_missing(self, missing: list[str]) -> None:
        """Every 5 s while trial 0 waits: what for."""
        now = time.monotonic()
        if now - self._waiting_said < 5.0:
            return
        self._waiting_said = now
        self.get_logger().info(f"trial {self.k} waits for {'; '.join(missing)}")

    def _stamp(self, k: int) -> int:
        """Trial k's stamp, given (and logged) the first time it is needed."""
        key = int(self.stamps[k])
        if not key:
            key = max(self.get_clock().now().nanoseconds, 1)  # 0 means "never sent" in logs
            if k > 0 and key <= self.stamps[k - 1]:
                key = int(self.stamps[k - 1]) + 1  # stamps strictly increase
            self.stamps[k] = key
            if self.log is not None:
                self.log.sent(k, key)  # before it goes out: a restart re-sends this stamp
        return key

    def _send(self, resend: bool) -> None:
        k = self.k
        now = time.monotonic()
        key = self._stamp(k)
        if resend and k > 0 and self.open_loop_hz <= 0:
            self._publish_joints(k - 1, int(self.stamps[k - 1]))
        self._publish_joints(k, key)
        self.pub_target.publish(encode_pose_stamped(
            key, self.robot.base_frame, self.data.position[k].tolist(),
            self.data.quaternion[k].tolist()))
        self.sent_at = now
        self.waiting = True
        if resend:
            self.resends += 1

    def _publish_joints(self, k: int, key: int) -> None:
        """Trial k's target_joints. A re-send of trial k repeats trial k - 1's too: its reward
        may have reached this clock but not the learner (a reward node killed between the two
        deliveries), and the learner then asks for it again with the same action, which a
        restarted reward node can score only once it has that trial's target."""
        self.pub_joints.publish(self.joints_codec.encode(
            key, self.data.joints[k, : self.kind.n_joints].tolist()))

    def _on_reward(self, data: bytes) -> None:
        try:
            key, r = parse_reward(data)
        except BadMessage as exc:
            self.dropped.drop(exc.counter)
            return
        if self.open_loop_hz > 0:
            trial = self.sent.get(key)
            if trial is None or not np.isnan(self.rewards[trial]):
                self.dropped.drop("stale_reward")
                return
            self.rewards[trial] = r
            if not np.isnan(self.rewards).any():
                self._finish()
            return
        if not self.waiting or key != int(self.stamps[self.k]):
            self.dropped.drop("stale_reward")  # a duplicate or a reward for an earlier trial
            return
        before = self.rewards[self.k]
        if before == before and r != before:  # rewarded before a restart or a rewind
            self.get_logger().warn(
                f"trial {self.k} sent again got reward {r!r}, it had {before!r}: a node did not "
                "resume from the state that answered it; the run is not the same any more")
        self.rewards[self.k] = r
        self.waiting = False
        if self._held_for_recorder():
            return  # the timer sends it again, or goes on once the recorder has it all
        self._advance()

    def _advance(self) -> None:
        """Trial k is rewarded: logged, and on to the next one."""
        if self.log is not None:
            self.log.rewarded(self.k, float(self.rewards[self.k]))
        if self.sent_for_recorder and self.k == 0:
            self.get_logger().info(f"the recorder has received trial 0 (sent again "
                                   f"{self.sent_for_recorder} times for it): going on")
        self.k += 1
        if self.deferred_start is not None:
            self._on_learner_start(self.deferred_start)
        tenth = self.trials // 10
        if tenth and self.k % tenth == 0 and self.k < self.trials:
            self.get_logger().info(f"trial {self.k}/{self.trials}, mean reward of the last "
                                   f"{tenth}: {np.mean(self.rewards[self.k - tenth:self.k]):.4f}")
        if self.k == self.trials:
            self._finish()
            return
        if self.max_rate > 0:
            self.next_allowed = self.sent_at + 1.0 / self.max_rate
            if time.monotonic() < self.next_allowed:
                return  # the timer sends it
        self._send_next()

    def _send_next(self) -> None:
        self._send(resend=False)

    # -- a learner's start ----------------------------------------------------------------
    def _on_learner_start(self, msg: TimeReference) -> None:
        """Answer a learner's start with the trial after the last one its state has learned,
        and go back there (once per start: a latched start already answered is not again)."""
        start, last = stamp_key(msg.header.stamp), stamp_key(msg.time_ref)
        if start in self.starts or self.done.done():
            return
        if self.open_loop_hz > 0:  # the open loop goes on: the learner joins it
            self._answer(start, min(self.k, self.trials - 1))
            return
        after = np.flatnonzero(self.stamps == last) if last else np.array([-1])
        k = int(after[0]) + 1 if after.size else -1
        if 0 <= k - 1 < self.trials and k > self.k + 1:
            # it learned a trial this clock sent but has not seen rewarded yet (a clock resumed
            # a trial back): answered once the re-sent trials' rewards have brought it there
            self.deferred_start = msg
            return
        if not 0 <= k <= min(self.k + 1, self.trials - 1):
            self.get_logger().error(f"a learner resumed after stamp {last}, which is not a trial "
                                    f"of this run up to trial {self.k}: not answered")
            self.dropped.drop("learner_start_unknown")
            return
        self.deferred_start = None
        # k = self.k + 1: it has learned the trial we wait for (its reward reached it only)
        at = self.k
        self._answer(start, k)
        if at == k == 0:
            return  # the run's first learner
        back = max(0, at - k)
        self.rewound += back
        self._event("rewound", f"learner restarted at trial {at} and resumed from {msg.source} "
                    f"at trial {k}; the protocol rewound {back} trials", node="learner",
                    at_trial=at, resumed_at=k, rewound=back, source=msg.source)
        if k <= at:
            self.k = k
            if self.started:
                self._send_next()  # at once: no re-send timeout to wait for

    def _answer(self, start: int, k: int) -> None:
        """Say on learner/continue_at that the learner of `start` goes on at trial k (logged
        before it goes out)."""
        key = self._stamp(k)
        if self.log is not None:
            self.log.continued(k, start)
        self.starts.add(start)
        self._publish_answer(start, key)

    def _publish_answer(self, start: int, key: int) -> None:
        self.last_answer = (start, key)
        self.pub_continue.publish(TimeReference(header=Header(stamp=key_to_stamp(start)),
                                                time_ref=key_to_stamp(key),
                                                source="target_publisher"))

    def _event(self, event: str, text: str, **values) -> None:
        """A restart, a resume or a rewind: logged, and a status of its own on /diagnostics
        (level WARN, the text as its message) once the run has started."""
        self.get_logger().warn(text)
        # numbered: two restarts at the same trial (one killed before it served any) are two
        # events, and a reader tells them apart from the same event published again
        self.events.append(dict(values, event=event, text=text, n=len(self.events)))
        if self.log is not None:  # before it goes out: a restarted clock still knows it
            self.log.event(self.k, self.events[-1])
        if self.started:
            self._publish_events()

    def _publish_events(self) -> None:
        """The events not yet published, one status each, in one message: a burst of
        messages could outrun the publisher's history (depth 10) before a slow reader has them."""
        pending = self.events[self._events_published:]
        if pending:
            arrays = [status_array(self, "target_publisher", values["text"], values,
                                   DiagnosticStatus.WARN) for values in pending]
            arrays[0].status = [a.status[0] for a in arrays]
            self.pub_diag.publish(arrays[0])
        self._events_published = len(self.events)

    def _on_timer(self) -> None:
        now = time.monotonic()
        if not self.started:
            if self.k == self.trials:  # no peers needed to finish a completed run
                self.started = True
                self.first_sent_at = now
                self.get_logger().info("the progress log says the run is complete")
                self._finish()
                return
            missing = self._waiting_for() if self.wait_for_peers else []
            if missing:
                self._say_what_is_missing(missing)
                return
            self.started = True
            self.first_sent_at = now
            self.get_logger().info(f"peers matched: starting trial {self.k}")
            self._send_next()
            return
        if self.done.done():
            return
        if self.open_loop_hz > 0:
            if self.k < self.trials and now >= self.next_allowed:
                self._send(resend=False)
                self.sent[int(self.stamps[self.k])] = self.k
                self.k += 1
                self.next_allowed = now + 1.0 / self.open_loop_hz
            elif self.k == self.trials and now - self.sent_at > self.timeout:
                self.get_logger().warn("open loop: no more rewards coming; finishing")
                self._finish()
        elif not self.waiting and self.k == 0 and self.rewards[0] == self.rewards[0]:
            if not self._held_for_recorder():
                self._advance()
            elif now - self.sent_at > RECORDER_RESEND_S:
                if now - self._waiting_said >= 5.0:  # every 5 s while it lasts
                    self._waiting_said = now
                    self.get_logger().info(
                        f"trial 0 is rewarded; sent again ({self.sent_for_recorder} times so "
                        f"far) until the recorder says on {TOPIC_RECORDER_RECEIVING} that it "
                        "has received each of its messages")
                self.sent_for_recorder += 1
                self._send(resend=False)
        elif self.waiting and now - self.sent_at > self.timeout:
            self.get_logger().warn(f"no reward for trial {self.k} in {self.timeout:g} s: "
                                   "re-sending it")
            self._send(resend=True)
        elif not self.waiting and now >= self.next_allowed:
            self._send_next()
        if now - self._last_progress >= self.progress_period:
            self._publish_progress(now)

    def _publish_progress(self, now: float) -> None:
        self._publish_events()
        done = self.rewards[: self.k]
        recent = self.rewards[self._last_progress_k: self.k]
        values = {"kind": self.kind.name, "trial": self.k, "trials": self.trials,
                  "change": self.data.change,
                  "phase": "A" if self.k < self.data.change else "B",
                  "mean_reward": float(np.nanmean(done)) if done.size else float("nan"),
                  "recent_mean_reward": float(np.nanmean(recent)) if recent.size else
                  float("nan"), "resends": self.resends, "elapsed_s": now - self.first_sent_at,
                  "learner_starts": len(self.starts), "rewound_trials": self.rewound,
                  "events": len(self.events)}
        values.update(self.dropped.as_values())
        self.pub_diag.publish(status_array(self, "target_publisher",
                                           "done" if self.k == self.trials else "running",
                                           values))
        self._last_progress, self._last_progress_k = now, self.k

    def _finish(self) -> None:
        if self.done.done():
            return
        wall = max(time.monotonic() - self.first_sent_at, 1e-9)
        self._events_published = 0  # every event again: a recorder may have been down at one
        self._publish_progress(time.monotonic())
        # delivered before the process exits (a reader's acknowledgement, or at most 2 s)
        self.pub_diag.wait_for_all_acked(Duration(seconds=2))
        first = self.resumed_at or 0  # trials run by this process: first..trials-1
        if self.rewards_out:
            np.savez(self.rewards_out, rewards=self.rewards, stamps=self.stamps,
                     wall_time_s=wall, resends=self.resends, kind=self.kind.name,
                     seed=self.seed, run=self.run, change=self.data.change,
                     resumed_at=first, rewound=self.rewound, events=len(self.events))
        c = self.data.change
        resumed = f" (resumed at trial {first})" if self.resumed_at is not None else ""
        self.get_logger().info(
            f"run complete{resumed}: {self.trials - first} trials in {wall:.2f} s "
            f"({(self.trials - first) / wall:.0f} trials/s), mean reward "
            f"{np.nanmean(self.rewards):.4f} (phase A "
            f"{np.nanmean(self.rewards[:c]):.4f}, B {np.nanmean(self.rewards[c:]):.4f}), "
            f"{self.resends} re-sends, {self.rewound} trials sent again after rewinds, "
            f"{int(np.isnan(self.rewards).sum())} unrewarded")
        if self.log is not None:
            self.log.close()
        self.timer.cancel()
        self.done.set_result(0)


def main(args: list[str] | None = None) -> int:
    return run_node(TargetPublisher, args)


if __name__ == "__main__":
    raise SystemExit(main())
