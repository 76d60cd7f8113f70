"""learner: one network of the core, turning targets into JointState actions.

On a new `target` it encodes the pose exactly as the batch engine does, samples an action, and
publishes it on `action` (radians, header.stamp = the target's). On the `reward` of that stamp it
learns. A re-sent target of the pending trial or of one of the last `ANSWERED` learned trials is
answered with the same action (no new sample, no second update); a reward that matches no
pending action is dropped and counted. A newer target while the pending action's reward has
not come means that reward is lost on the way to us: the learner sends the action again, which
the reward node answers with the same reward, until it comes; only when the clock goes on
without our rewards (an open loop, replay --rate) is the action given up after `reward_wait_s`.
`rule`, the rates, lambda, c_sigma and the discount can be changed at run time: the change
takes effect from the next trial and keeps V, W, Sigma and r_hat.

A start (fresh, or resumed from `checkpoint_path`) is announced on the latched
`learner/resumed`: the last trial its state has learned. Until the trial clock answers on
`learner/continue_at` with the stamp of the trial to learn next and that target has come, the
learner learns no new trial: targets sent before the clock heard of the restart are held back
and dropped, so a restart changes no result (docs/spec.md §4).
"""

from __future__ import annotations

import contextlib
import os
import time
from collections import OrderedDict

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from sensor_msgs.msg import JointState, TimeReference
from std_msgs.msg import Header

from ..core.datasets import Encoder
from ..core.hyper import HyperParameters, specs
from ..core.network import Network
from ..core.rules import DEFAULT_RULE, get_rule, rule_names
from ..core.task import from_unit
from ..errors import SsrlError
from ..io.cdr import decode_joint_state
from .diagnostics import status_array
from .messages import (
    BadMessage,
    DropCounter,
    joint_codec,
    key_to_stamp,
    parse_pose,
    parse_reward,
    stamp_key,
)
from .parameters import declare, declare_phase_parameters, declare_robot, declare_run_parameters
from .spin import run_node
from .topics import (
    PUBLISHER_EVENTS,
    QOS,
    READY_QOS,
    SUBSCRIPTION_EVENTS,
    TOPIC_ACTION,
    TOPIC_CONTINUE_AT,
    TOPIC_DIAGNOSTICS,
    TOPIC_LEARNER_RESUMED,
    TOPIC_REWARD,
    TOPIC_TARGET,
)

# learned trials whose actions are kept (and checkpointed) to answer their re-sent targets; a
# resumed target publisher re-sends the last trial it saw rewarded, which may be one before ours
ANSWERED = 4
REASK_S = 0.05  # a newer target held this long: ask for the pending action's reward again
EARLY_TARGETS = 8  # new targets kept while the trial clock has not answered a start


class Learner(Node):
    def __init__(self, **node_options) -> None:
        """`node_options`: rclpy Node's keyword arguments (context, namespace, ...)."""
        super().__init__("learner", **node_options)
        defaults = HyperParameters()
        rule = declare(self, "rule", DEFAULT_RULE, "Update rule (Table I); may be changed at "
                       "run time", constraints="one of " + ", ".join(rule_names()))
        kind, seed, run = declare_run_parameters(self)
        hidden = declare(self, "hidden_units", 0, "Hidden units H; 0 = n + 1 (the paper)",
                         read_only=True, int_range=(0, 10000))
        values = {spec.name: declare(self, spec.name, getattr(defaults, field),
                                     spec.doc[0].upper() + spec.doc[1:] + "; from the next "
                                     "trial", **({"constraints": "one of " + spec.values_text()}
                                                 if spec.option else
                                                 {"float_range": (spec.low, spec.high)}))
                  for field, spec in specs()}
        self.diag_every = declare(self, "diagnostics_every", 100,
                                  "Publish learner state on /diagnostics every N trials",
                                  int_range=(1, 10**9))
        self.diag_period = declare(self, "diagnostics_period_s", 1.0,
                                   "Also publish the state on /diagnostics this often",
                                   float_range=(0.01, 3600.0), read_only=True)
        self.checkpoint_path = declare(self, "checkpoint_path", "",
                                       "Checkpoint file (.npz): resumed from when it exists, "
                                       "written every checkpoint_every trials and on shutdown",
                                       read_only=True)
        self.checkpoint_every = declare(self, "checkpoint_every", 0,
                                        "Trials between checkpoints (0: only on shutdown)",
                                        int_range=(0, 10**9))
        self.reward_wait = declare(self, "reward_wait_s", 0.5,
                                   "How long a newer target waits for the pending action's "
                                   "reward before that action is abandoned (only when the "
                                   "trial clock does not wait for rewards: an open loop)",
                                   float_range=(0.001, 3600.0))
        layout = declare_phase_parameters(self)

        hyper = HyperParameters.from_public(values)
        get_rule(rule)
        self.kind = kind
        robot = declare_robot(self, kind)
        self.encoder = Encoder(kind, layout, robot)
        self.joint_names = list(robot.joint_names[: kind.n_joints])
        self.lower = robot.lower[: kind.n_joints].copy()
        self.upper = robot.upper[: kind.n_joints].copy()
        self.resumed_from = ""
        if self.checkpoint_path and os.path.exists(self.checkpoint_path):
            self.net = Network.load(self.checkpoint_path)
            self.resumed_from = self.checkpoint_path
            if (self.net.n_inputs, self.net.n_outputs) != (kind.n_inputs, kind.n_joints):
                raise SsrlError(f"checkpoint {self.checkpoint_path} is for a "
                                f"{self.net.n_inputs}x{self.net.n_outputs} network, "
                                f"not {kind.name}")
            self.get_logger().info(f"resumed from {self.checkpoint_path} at trial "
                                   f"{self.net.trials}")
        else:
            self.net = Network(kind.n_inputs, kind.n_joints, rule=rule, hyper=hyper, seed=seed,
                               run=run, hidden_units=hidden or None)
        self.hyper_values = dict(values)
        self.staged: dict[str, object] = {}
        self.rule_since = 0
        # actions are kept serialized (io/cdr.py): a re-send publishes the very same bytes
        self.codec = joint_codec(self.joint_names)
        self.pending_key: int | None = None
        self.pending_msg: bytes | None = None
        self.answered: OrderedDict[int, bytes] = OrderedDict()  # learned trials, oldest first
        self.held = None  # a newer target waiting for the pending action's reward
        # a target newer than the held one has come: the clock does not wait for rewards (an
        # open loop), so from then on a pending action may be given up. A lockstep clock never
        # does that, and moves on only with the pending action's reward in hand: the learner
        # asks for it until it comes (a reward node restarted meanwhile scores it once the
        # clock's re-send brings it the trial's target_joints).
        self.open_loop = False
        self.held_since = 0.0
        self.answered_resends = 0
        self.reward_requests = 0
        self.dropped = DropCounter(self.get_logger())
        self._q = np.empty(kind.n_joints)
        self._restore_protocol_state()
        # until the trial clock has answered this start: the stamp it continues at (None: no
        # answer yet) and the new targets that came before the answer
        self.started = self.get_clock().now().to_msg()
        self.continue_at: int | None = None
        self.early: OrderedDict[int, tuple] = OrderedDict()

        self._warm_up()
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.pub_action = self.create_publisher(JointState, TOPIC_ACTION, QOS,
                                                event_callbacks=PUBLISHER_EVENTS)
        self.pub_diag = self.create_publisher(DiagnosticArray, TOPIC_DIAGNOSTICS, 10,
                                             event_callbacks=PUBLISHER_EVENTS)
        self.create_subscription(PoseStamped, TOPIC_TARGET, self._on_target, QOS, raw=True,
                                 event_callbacks=SUBSCRIPTION_EVENTS)
        self.create_subscription(JointState, TOPIC_REWARD, self._on_reward, QOS, raw=True,
                                 event_callbacks=SUBSCRIPTION_EVENTS)
        self.create_subscription(TimeReference, TOPIC_CONTINUE_AT, self._on_continue_at,
                                 READY_QOS, event_callbacks=SUBSCRIPTION_EVENTS)
        self._announce()
        self.create_timer(0.05, self._on_timer)
        self.create_timer(self.diag_period, self._publish_diagnostics)
        self.get_logger().info(f"{kind.name}: {kind.n_inputs} inputs, {self.net.hidden_units} "
                               f"hidden, {kind.n_joints} outputs, rule {self.net.rule}")

    def _warm_up(self) -> None:
        """Compile the kernels now, on a throw-away network of the same rule and options (a
        kernel is compiled for those), so trial 0 is answered at once."""
        scratch = Network(self.kind.n_inputs, self.kind.n_joints, rule=self.net.rule,
                          hyper=self.net.hyper, hidden_units=self.net.hidden_units)
        o = scratch.act(self.encoder.encode(np.zeros(3), np.array([0.0, 0.0, 0.0, 1.0])))
        scratch.learn(0.5)
        from_unit(o, self.lower, self.upper, self._q)

    # -- parameters: validated here, applied at the start of the next trial ------------------
    def _on_set_parameters(self, params) -> SetParametersResult:
        staged = dict(self.staged)
        values = dict(self.hyper_values)
        for p in params:
            if p.name == "rule":
                try:
                    staged["rule"] = get_rule(p.value).name
                except SsrlError as exc:
                    return SetParametersResult(successful=False, reason=str(exc))
            elif p.name in values:
                values[p.name] = p.value
        try:
            hyper = HyperParameters.from_public(values)
        except SsrlError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        if values != self.hyper_values:
            staged["hyper"] = hyper
        self.staged, self.hyper_values = staged, values
        return SetParametersResult(successful=True)

    def _apply_staged(self) -> None:
        if not self.staged:
            return
        if "rule" in self.staged and self.staged["rule"] != self.net.rule:
            self.get_logger().info(f"trial {self.net.trials}: rule {self.net.rule} -> "
                                   f"{self.staged['rule']}")
            self.net.rule = self.staged["rule"]
            self.rule_since = self.net.trials
        if "hyper" in self.staged:
            self.net.hyper = self.staged["hyper"]
            self.get_logger().info(f"trial {self.net.trials}: hyper-parameters "
                                   f"{self.net.hyper.public()}")
        self.staged = {}
        self._publish_diagnostics()

    # -- the trial --------------------------------------------------------------------------
    def _on_target(self, data: bytes) -> None:
        try:
            key, pos, quat = parse_pose(data)
        except BadMessage as exc:
            self.dropped.drop("target_" + exc.counter, str(exc))
            return
        if self.early is not None:
            self._early_target(key)
        if key == self.pending_key:
            self.answered_resends += 1
            self.pub_action.publish(self.pending_msg)  # the same action: no new sample
            return
        if key in self.answered:
            self.answered_resends += 1
            self.pub_action.publish(self.answered[key])  # its reward was lost on the way back
            return
        if self.answered and key < next(reversed(self.answered)):
            self.dropped.drop("target_stale", f"stamp {key} is older than the last trial")
            return
        if self.early is not None:  # not yet answered: perhaps sent before the restart was known
            self._keep_early(key, (pos, quat))
            return
        self._on_new_target(key, pos, quat)

    def _on_new_target(self, key: int, pos: np.ndarray, quat: np.ndarray) -> None:
        if self.pending_key is not None:
            # The publisher only moves on after our reward was sent, so it is on its way (the
            # two topics are not ordered with each other): hold the new trial until it lands.
            if self.held is None:
                self.held_since = time.monotonic()
            elif key != self.held[0]:
                self.open_loop = True  # the clock goes on without our rewards
            self.held = (key, pos, quat)
            return
        self._act(key, pos, quat)

    # -- a start: announced, answered by the trial clock ----------------------------------------
    def _announce(self) -> None:
        """Say on learner/resumed which trial this start's state has learned last."""
        last = next(reversed(self.answered)) if self.answered else 0
        source = (f"checkpoint {self.resumed_from} ({self.net.trials} trials)"
                  if self.resumed_from else "initial state")
        self.pub_resumed = self.create_publisher(TimeReference, TOPIC_LEARNER_RESUMED,
                                                 READY_QOS, event_callbacks=PUBLISHER_EVENTS)
        self.pub_resumed.publish(TimeReference(header=Header(stamp=self.started),
                                               time_ref=key_to_stamp(last), source=source))

    def _on_continue_at(self, msg: TimeReference) -> None:
        if self.early is None or msg.header.stamp != self.started:
            return  # continued already, or the answer to another start
        self.continue_at = stamp_key(msg.time_ref)
        if self.continue_at in self.early:  # it came before the answer
            pose = self.early[self.continue_at]
            self._continue(self.continue_at)
            if pose is not None:
                self._on_new_target(self.continue_at, *pose)

    def _early_target(self, key: int) -> None:
        """Any target before this start is continued: the one the trial clock continues at
        ends the wait (the targets after it in the topic's order were sent after the clock's
        answer); before the answer, each stamp seen is remembered (None: answered from the
        kept actions), since it may be that one."""
        if key == self.continue_at:
            self._continue(key)
        elif self.continue_at is None and (key == self.pending_key or key in self.answered):
            self._keep_early(key, None)

    def _keep_early(self, key: int, pose: tuple | None) -> None:
        """A target before the trial clock's answer is kept; after the answer, a new one that is
        not the trial it names was sent before the clock knew of this start."""
        if self.continue_at is not None:
            self._drop_early(key)
            return
        self.early[key] = pose
        if len(self.early) > EARLY_TARGETS:
            key, pose = self.early.popitem(last=False)
            if pose is not None:
                self._drop_early(key)

    def _continue(self, key: int) -> None:
        """The trial clock's target `key` has come: every later target was sent after it had
        heard of this start."""
        for other, pose in self.early.items():
            if other != key and pose is not None:
                self._drop_early(other)
        self.early = None
        self.get_logger().info(f"trial {self.net.trials}: continuing at stamp {key}")

    def _drop_early(self, key: int) -> None:
        self.dropped.drop("target_before_continue", f"stamp {key} was sent before the trial "
                          "clock knew of this learner's start")

    def _act(self, key: int, pos: np.ndarray, quat: np.ndarray) -> None:
        self._apply_staged()
        o = self.net.act(self.encoder.encode(pos, quat))
        from_unit(o, self.lower, self.upper, self._q)
        out = self.codec.encode(key, self._q.tolist())
        self.pending_key, self.pending_msg = key, out
        self.pub_action.publish(out)

    def _on_reward(self, data: bytes) -> None:
        try:
            key, r = parse_reward(data)
        except BadMessage as exc:
            self.dropped.drop("reward_" + exc.counter, str(exc))
            return
        if key != self.pending_key:
            self.dropped.drop("reward_unmatched", f"no pending action has stamp {key}")
            return
        self.net.learn(r)
        self.answered[self.pending_key] = self.pending_msg
        if len(self.answered) > ANSWERED:
            self.answered.popitem(last=False)
        self.pending_key = self.pending_msg = None
        t = self.net.trials
        if t % self.diag_every == 0:
            self._publish_diagnostics()
        if self.checkpoint_every and t % self.checkpoint_every == 0:
            self.save_checkpoint()
        self._release_held()

    def _release_held(self) -> None:
        if self.held is not None:
            held, self.held = self.held, None
            self._act(*held)

    def _on_timer(self) -> None:
        if self.held is None:
            return
        waited = time.monotonic() - self.held_since
        if waited > self.reward_wait and self.open_loop:
            self.dropped.drop("abandoned_action", "no reward came for the pending action before "
                              "a newer trial had waited reward_wait_s")
            self.pending_key = self.pending_msg = None
            self._release_held()
        elif waited >= REASK_S:
            # The target publisher has its reward, we do not (lost, or sent by a restarted
            # reward node before its publisher had matched us): the same action again makes
            # the reward node send the same reward again.
            self.reward_requests += 1
            self.pub_action.publish(self.pending_msg)

    def _publish_diagnostics(self) -> None:
        values = {"started": stamp_key(self.started), "trial": self.net.trials,
                  "updates": self.net.trials,
                  "rule": self.net.rule, "rule_since_trial": self.rule_since,
                  "r_hat": self.net.r_hat, "mean_sigma": float(self.net.params.S.mean()),
                  "answered_resends": self.answered_resends,
                  "reward_requests": self.reward_requests}
        values.update(self.dropped.as_values())
        values.update(self.net.hyper.public())
        self.pub_diag.publish(status_array(self, "learner", f"rule {self.net.rule}", values))

    def save_checkpoint(self) -> None:
        if self.checkpoint_path:
            # the protocol state too: a resumed learner answers a re-sent target of its pending
            # or last trial with the same action instead of learning that trial again
            self.net.extra = {
                "pending": _action_record(self.pending_key, self.pending_msg)
                if self.net.pending else None,
                "answered": [_action_record(k, m) for k, m in self.answered.items()]}
            self.net.save(self.checkpoint_path)

    def _restore_protocol_state(self) -> None:
        extra = self.net.extra
        # "last": one learned trial, as checkpoints of an earlier version kept it
        for record in extra.get("answered", [extra.get("last")]):
            if record:
                self.answered[int(record["key"])] = self._action_msg(record)
        if self.net.pending and extra.get("pending"):
            self.pending_key = int(extra["pending"]["key"])
            self.pending_msg = self._action_msg(extra["pending"])

    def _action_msg(self, record: dict) -> bytes:
        return self.codec.encode(int(record["key"]), [float(v) for v in record["position"]])

    def close(self) -> None:
        self.save_checkpoint()
        with contextlib.suppress(Exception):  # the context may already be shut down
            self._publish_diagnostics()


def _action_record(key: int | None, msg: bytes | None) -> dict | None:
    if key is None or msg is None:
        return None
    return {"key": int(key), "position": [float(v) for v in decode_joint_state(msg).position]}


def main(args: list[str] | None = None) -> int:
    return run_node(Learner, args)


if __name__ == "__main__":
    raise SystemExit(main())
