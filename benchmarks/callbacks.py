"""The nodes' own work per trial, without the middleware: the three protocol nodes in one
process, their callbacks called directly with the serialized messages one trial passes
between them, each publisher replaced by a sink that keeps the last message.

    python callbacks.py [TRIALS]      # prints µs per trial: target_publisher learner reward

In the running graph this work costs more than here (three processes and their DDS threads
share two cores and their caches), but it is the part of a trial that the nodes add to the
middleware's (benchmarks/skeleton.py).
"""

import sys
import time

import rclpy

from ssrl_ros.nodes.learner import Learner
from ssrl_ros.nodes.reward import RewardNode
from ssrl_ros.nodes.target_publisher import TargetPublisher


class Sink:
    """Stands in for a publisher: keeps the last message."""

    def __init__(self) -> None:
        self.last = None

    def publish(self, msg) -> None:
        self.last = msg


def per_trial(trials: int) -> dict[str, float]:
    """Seconds per trial in each node's callbacks, over `trials` trials of the lockstep loop."""
    rclpy.init(args=["--ros-args", "-p", f"trials:={trials + 1}"])
    try:
        tp, learner, reward = TargetPublisher(), Learner(), RewardNode()
        tp.pub_target, tp.pub_joints = Sink(), Sink()
        learner.pub_action, reward.pub_reward = Sink(), Sink()
        tp.started = True
        tp._send_next()  # trial 0 goes out as the timer would send it
        spent = dict.fromkeys(("target_publisher", "learner", "reward"), 0.0)
        clock = time.perf_counter
        for _ in range(trials):
            t0 = clock()
            learner._on_target(tp.pub_target.last)
            t1 = clock()
            reward._on_target_joints(tp.pub_joints.last)
            reward._on_action(learner.pub_action.last)
            t2 = clock()
            learner._on_reward(reward.pub_reward.last)
            t3 = clock()
            tp._on_reward(reward.pub_reward.last)  # scores trial k and sends trial k + 1
            t4 = clock()
            spent["learner"] += (t1 - t0) + (t3 - t2)
            spent["reward"] += t2 - t1
            spent["target_publisher"] += t4 - t3
        if learner.net.trials != trials or tp.k != trials:
            raise RuntimeError(f"the loop ran {learner.net.trials} updates and {tp.k} trials, "
                               f"not {trials}")
        for node in (tp, learner, reward):
            node.destroy_node()
        return {name: s / trials for name, s in spent.items()}
    finally:
        rclpy.try_shutdown()


def main() -> int:
    trials = int(sys.argv[1]) if len(sys.argv) > 1 else 20000
    costs = per_trial(trials)
    print(" ".join(f"{costs[n] * 1e6:.2f}" for n in ("target_publisher", "learner", "reward")))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
