"""Fault injection on real processes: a learner killed and resumed from its checkpoint."""

import signal
import time
from pathlib import Path

import numpy as np
import pytest

from ssrl_ros.core.engine import prepare_run
from ssrl_ros.core.network import Network

# a paced target publisher with a short re-send timeout and frequent progress
PACED = dict(max_rate_hz=300.0, reward_timeout_s=0.3, progress_period_s=0.05)


def kill_at(probe, proc, trial):
    """SIGKILL the process `proc` once the target publisher reports `trial`."""
    probe.spin_until(lambda: int(probe.get("target_publisher", "trial", 0)) >= trial, 60,
                     f"trial {trial}")
    proc.send_signal(signal.SIGKILL)
    proc.wait(10)


def interrupt_and_restart(launch, probe, nodes, kind, tp_args, learner_args, remap=None):
    """Ctrl-C on `nodes`, then reward node, learner and target publisher started again: the
    run completes from where it was (trial >= 250) with the batch engine's rewards bit for bit
    and one update per trial. Returns the restarted target publisher."""
    from ssrl_ros.core.engine import simulate

    for n in nodes:
        n.proc.send_signal(signal.SIGINT)
    for n in nodes:
        n.proc.wait(20)
    out, trials, seed = Path(tp_args["rewards_out"]), tp_args["trials"], tp_args["seed"]
    assert not out.exists()
    launch("reward", kind, remap=remap)
    launch("learner", kind, remap=remap, **learner_args)
    tp = launch("target_publisher", kind, remap=remap, **tp_args)
    assert tp.wait(120) == 0, tp.text()
    assert 250 <= int(np.load(out)["resumed_at"]) < trials
    np.testing.assert_array_equal(np.load(out)["rewards"],
                                  simulate(prepare_run(kind, trials, seed, 0), "SSin").rewards)
    probe.spin_until(lambda: probe.get("learner", "updates") == str(trials), 20, "updates")
    return tp


def test_learner_killed_and_resumed_from_its_checkpoint(launch, probe, tmp_path):
    """SIGKILL between two checkpoints, then restarted with the same arguments: the trial clock
    goes back to the checkpoint's trial, and the run is the uninterrupted one, bit for bit."""
    from ssrl_ros.core.engine import simulate

    trials, kind, seed = 1200, "3x3", 7
    ck = tmp_path / "learner.npz"
    out = tmp_path / "rewards.npz"
    learner_args = dict(seed=seed, checkpoint_path=str(ck), checkpoint_every=100,
                        diagnostics_period_s=0.2)
    launch("reward", kind)
    learner = launch("learner", kind, **learner_args)
    tp = launch("target_publisher", kind, trials=trials, seed=seed, rewards_out=str(out),
                **dict(PACED, reward_timeout_s=0.5))
    kill_at(probe, learner.proc, 350)
    at_kill = Network.load(ck).trials  # the last checkpoint before the kill (atomic)
    assert 300 <= at_kill <= trials - 500 and at_kill % 100 == 0  # killed mid-run
    resumed = launch("learner", kind, **learner_args)
    assert tp.wait(120) == 0, tp.text()
    assert f"resumed from {ck} at trial {at_kill}" in resumed.text()
    assert f"resumed from checkpoint {ck} ({at_kill} trials) at trial {at_kill}" in tp.text()
    result = np.load(out)
    assert int(result["rewound"]) >= 1  # it did go back
    np.testing.assert_array_equal(result["rewards"],
                                  simulate(prepare_run(kind, trials, seed, 0), "SSin").rewards)
    # no double update: the resumed learner learned each trial after its checkpoint once
    probe.spin_until(lambda: probe.get("learner", "updates") == str(trials), 20, "updates")


def test_lossy_middleware_every_trial_learned_once(launch, probe, tmp_path):
    """5 % each of drops, duplicates, delays and reorderings on every protocol topic."""
    import os
    import subprocess
    import sys

    from ssrl_ros.core.engine import simulate

    from .conftest import REPO

    trials, kind, seed = 2000, "6x6", 2
    out = tmp_path / "rewards.npz"
    relay_log = tmp_path / "relay.log"
    with open(relay_log, "w") as relay_out:  # the relay keeps its own descriptor of it
        relay = subprocess.Popen(
            [sys.executable, str(REPO / "tests/nodes/lossy_relay.py"), "0.05", "1",
             "target:geometry_msgs/msg/PoseStamped", "target_joints:sensor_msgs/msg/JointState",
             "action:sensor_msgs/msg/JointState", "reward:sensor_msgs/msg/JointState"],
            stdout=relay_out, stderr=subprocess.STDOUT, env=dict(os.environ))
    try:
        # every publisher writes to raw/<topic>; the relay forwards to <topic>
        launch("reward", kind, remap={"reward": "raw/reward"}, diagnostics_period_s=0.2)
        launch("learner", kind, remap={"action": "raw/action"}, seed=seed,
               diagnostics_period_s=0.2)
        tp = launch("target_publisher", kind, trials=trials, seed=seed, rewards_out=str(out),
                    reward_timeout_s=0.05,
                    remap={"target": "raw/target", "target_joints": "raw/target_joints"})
        assert tp.wait(300) == 0, tp.text()
    finally:
        relay.send_signal(signal.SIGINT)
        relay.wait(10)
    counts = relay_log.read_text()
    rewards = np.load(out)["rewards"]
    assert np.all(np.isfinite(rewards))
    probe.spin_until(lambda: probe.get("learner", "updates") == str(trials), 20, "updates")
    assert int(probe.get("learner", "dropped_abandoned_action", 0)) == 0
    np.testing.assert_array_equal(rewards, simulate(prepare_run(kind, trials, seed, 0),
                                                    "SSin").rewards)
    assert "'dropped': 0" not in counts and "'duplicated': 0" not in counts, counts


def test_recorder_on_a_full_disk(launch, probe, tmp_path):
    """A 128 KiB tmpfs fills up: one clear error, a readable file, the node and run go on."""
    import subprocess
    import time
    import warnings

    import pytest
    from sensor_msgs.msg import JointState

    from ssrl_ros.io.recording import TruncatedRecording, read_messages
    from ssrl_ros.nodes.topics import QOS

    disk = tmp_path / "small"
    disk.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=128k", "tmpfs", str(disk)],
                      capture_output=True).returncode != 0:
        pytest.skip("cannot mount a tmpfs here (needs root)")
    try:
        path = disk / "run.mcap"
        rec = launch("recorder", topics="[reward]", output=str(path), flush_period_s=0.1)
        pub = probe.node.create_publisher(JointState, "reward", QOS)
        probe.spin_until(lambda: pub.get_subscription_count() > 0, 30, "the recorder")
        rng = np.random.default_rng(0)
        for i in range(400):  # ~3 MB of incompressible data into 128 KiB
            m = JointState(name=["reward"], position=rng.uniform(size=1000).tolist())
            m.header.stamp.sec = i
            pub.publish(m)
            if i < 5 or i % 20 == 0:  # a few chunks land before the flood
                time.sleep(0.15 if i < 5 else 0.02)
        probe.spin_for(1.5)
        text = rec.text()
        assert text.count("recording stopped: cannot write") == 1, text
        assert "No space left on device" in text
        assert rec.proc.poll() is None  # still running: the run is not affected
        assert rec.stop() == 0
        assert "Traceback" not in rec.text()
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", TruncatedRecording)
            got = list(read_messages(path, topics={"/reward"}))
        assert len(got) >= 1 and [m.header.stamp.sec for _, _, m in got] == list(
            range(len(got)))
        assert caught  # and it says that the file is incomplete
    finally:
        subprocess.run(["umount", "-l", str(disk)])


def test_reward_node_killed_and_restarted(launch, probe, tmp_path):
    """The target publisher's re-send covers the gap; every trial is learned exactly once, so
    the run equals the batch engine's."""
    from ssrl_ros.core.engine import simulate

    trials, kind, seed = 700, "3x3", 5
    out = tmp_path / "rewards.npz"
    reward = launch("reward", kind)
    launch("learner", kind, seed=seed, diagnostics_period_s=0.2)
    tp = launch("target_publisher", kind, trials=trials, seed=seed, rewards_out=str(out),
                **PACED)
    kill_at(probe, reward.proc, 250)
    probe.spin_for(0.5)
    launch("reward", kind)
    assert tp.wait(120) == 0, tp.text()
    rewards = np.load(out)["rewards"]
    assert int(np.load(out)["resends"]) >= 1
    np.testing.assert_array_equal(rewards, simulate(prepare_run(kind, trials, seed, 0),
                                                    "SSin").rewards)
    probe.spin_until(lambda: probe.get("learner", "updates") == str(trials), 20, "updates")


@pytest.mark.parametrize("misses", ["learner", "target_publisher"])
def test_whole_graph_interrupted_when_a_reward_reached_one_side(launch, probe, tmp_path, misses):
    """The race of a Ctrl-C on the whole graph, made deterministic: the last reward reached
    only one of the learner (its checkpoint then still has that trial pending) and the target
    publisher (its log is then a trial behind the learner). Restarted, the run completes as if
    never interrupted."""
    import os
    import subprocess
    import sys

    from .conftest import REPO

    trials, kind, seed = 1000, "6x6", 11
    out = tmp_path / "rewards.npz"
    # slower than PACED: trial 250 must be seen (and the relay killed) well before the end
    tp_args = dict(trials=trials, seed=seed, rewards_out=str(out),
                   progress_path=str(tmp_path / "progress.log"), **dict(PACED, max_rate_hz=150.0))
    learner_args = dict(seed=seed, checkpoint_path=str(tmp_path / "learner.npz"),
                        diagnostics_period_s=0.2)
    # private topic names: nothing else on the domain may carry this graph's messages
    ns = f"iso{os.getpid()}{misses}"
    topics = {t: f"{ns}/{t}" for t in ("target", "target_joints", "action", "reward")}
    # the reward node writes raw/<ns>/reward; one side reads it directly, the other through a
    # relay (to <ns>/reward) that is killed mid-run
    relay_log = tmp_path / "relay.log"
    with open(relay_log, "w") as relay_out:  # the relay keeps its own descriptor of it
        relay = subprocess.Popen(
            [sys.executable, str(REPO / "tests/nodes/lossy_relay.py"), "0", "1",
             f"{ns}/reward:sensor_msgs/msg/JointState"],
            stdout=relay_out, stderr=subprocess.STDOUT, env=dict(os.environ))
    direct = dict(topics, reward=f"raw/{ns}/reward")
    nodes = [launch("reward", kind, remap=direct),
             launch("learner", kind, remap=direct if misses != "learner" else topics,
                    reward_wait_s=600.0, **learner_args)]
    # the relay must carry the very first reward: start the trial clock once it has matched
    # the reward node and (if the learner reads through it) the learner, as the relay sees it
    needed = ["matched subscriptions"] + (["matched publishers"] if misses == "learner" else [])
    probe.spin_until(lambda: all(n in relay_log.read_text() for n in needed), 30, "relay")
    probe.spin_for(0.5)
    nodes.append(launch("target_publisher", kind,
                        remap=direct if misses == "learner" else topics, **tp_args))
    kill_at(probe, relay, 250)
    # stuck: the side behind the dead relay never gets the reward, the publisher re-sends
    probe.spin_until(lambda: int(probe.get("target_publisher", "resends", 0)) >= 2, 30,
                     "re-sends")
    assert int(probe.get("target_publisher", "trial")) < trials
    # every reward reached the learner once: an unmatched one is the reward of an action it
    # sent again, for a re-sent target or to ask again for a reward slow to come (the relay
    # under load can take longer than REASK_S)
    asked_again = (int(probe.get("learner", "answered_resends", 0))
                   + int(probe.get("learner", "reward_requests", 0)))
    assert int(probe.get("learner", "dropped_reward_unmatched", 0)) <= asked_again
    tp = interrupt_and_restart(launch, probe, nodes, kind, tp_args, learner_args, topics)
    assert int(probe.get("learner", "dropped_abandoned_action", 0)) == 0
    assert "re-sent on resume got reward" not in tp.text()


def test_reward_node_killed_when_its_last_reward_reached_only_the_clock(launch, probe, tmp_path):
    """A reward reached the trial clock but not the learner, and then the reward node was
    killed: the clock has moved on, the learner holds the next target and asks again for the
    pending action's reward, which only a restarted reward node can give once the clock's
    re-send brings it that trial's target_joints. The learner does not give the action up, so
    the run equals the batch engine's bit for bit."""
    import os
    import subprocess
    import sys

    from ssrl_ros.core.engine import simulate

    from .conftest import REPO

    trials, kind, seed = 700, "3x3", 13
    out = tmp_path / "rewards.npz"
    ns = f"last{os.getpid()}"  # private topic names: nothing else may carry these messages
    topics = {t: f"{ns}/{t}" for t in ("target", "target_joints", "action", "reward")}
    direct = dict(topics, reward=f"raw/{ns}/reward")  # the learner reads through a relay

    def relay(log: Path) -> subprocess.Popen:
        with open(log, "w") as relay_out:  # the relay keeps its own descriptor of it
            return subprocess.Popen(
                [sys.executable, str(REPO / "tests/nodes/lossy_relay.py"), "0", "1",
                 f"{ns}/reward:sensor_msgs/msg/JointState"],
                stdout=relay_out, stderr=subprocess.STDOUT, env=dict(os.environ))

    def matched(log: Path) -> None:
        probe.spin_until(lambda: all(n in log.read_text() for n in (
            "matched subscriptions", "matched publishers")), 30, "relay")

    first = relay(tmp_path / "relay.log")
    second = None
    try:
        reward = launch("reward", kind, remap=direct)
        launch("learner", kind, remap=topics, seed=seed, diagnostics_period_s=0.2)
        matched(tmp_path / "relay.log")
        tp = launch("target_publisher", kind, remap=direct, trials=trials, seed=seed,
                    rewards_out=str(out), **dict(PACED, max_rate_hz=150.0))
        kill_at(probe, first, 250)
        # the clock has the reward, the learner not: it waits on the next trial's
        probe.spin_until(lambda: int(probe.get("target_publisher", "resends", 0)) >= 2, 30,
                         "re-sends")
        reward.proc.send_signal(signal.SIGKILL)
        reward.proc.wait(10)
        second = relay(tmp_path / "relay2.log")
        launch("reward", kind, remap=direct)
        assert tp.wait(120) == 0, tp.text()
    finally:
        for r in (first, second):
            if r is not None and r.poll() is None:
                r.send_signal(signal.SIGINT)
                r.wait(10)
    np.testing.assert_array_equal(np.load(out)["rewards"],
                                  simulate(prepare_run(kind, trials, seed, 0), "SSin").rewards)
    probe.spin_until(lambda: probe.get("learner", "updates") == str(trials), 20, "updates")
    assert int(probe.get("learner", "dropped_abandoned_action", 0)) == 0


def test_target_publisher_killed_and_restarted(launch, probe, tmp_path):
    """The restarted trial clock resumes from its progress log: the run completes, no trial is
    learned twice or skipped (the rewards equal the batch engine's bit for bit), and the
    learner's update count equals the number of trials."""
    from ssrl_ros.core.engine import simulate

    trials, kind, seed = 700, "6x3", 8
    out = tmp_path / "rewards.npz"
    log = tmp_path / "progress.log"
    tp_args = dict(trials=trials, seed=seed, rewards_out=str(out), progress_path=str(log),
                   **PACED)
    launch("reward", kind)
    launch("learner", kind, seed=seed, diagnostics_period_s=0.2)
    tp = launch("target_publisher", kind, **tp_args)
    kill_at(probe, tp.proc, 250)
    assert not out.exists()
    probe.spin_for(0.3)
    restarted = launch("target_publisher", kind, **tp_args)
    assert restarted.wait(120) == 0, restarted.text()
    resumed_at = int(np.load(out)["resumed_at"])
    assert 250 <= resumed_at < trials - 100, resumed_at  # it did not start over
    assert f"resuming from {log} at trial {resumed_at}" in restarted.text()
    rewards = np.load(out)["rewards"]
    np.testing.assert_array_equal(rewards, simulate(prepare_run(kind, trials, seed, 0),
                                                    "SSin").rewards)
    probe.spin_until(lambda: probe.get("learner", "updates") == str(trials), 20, "updates")


def test_target_publisher_refuses_a_progress_log_of_another_run(launch, tmp_path):
    log = tmp_path / "progress.log"
    log.write_text('# ssrl_ros progress 1 {"kind": "3x3"}\n')
    tp = launch("target_publisher", "6x6", progress_path=str(log))
    assert tp.wait(60) == 2
    text = tp.text()
    assert "error:" in text and "another run" in text and "Traceback" not in text


def test_target_publisher_finishes_a_completed_log_without_peers(launch, tmp_path):
    """Killed after logging the last reward but before writing its results: restarted, it
    writes them at once, with no learner or reward node running."""
    import time

    log, out = tmp_path / "progress.log", tmp_path / "rewards.npz"
    args = dict(trials=2, progress_path=str(log), rewards_out=str(out))
    first = launch("target_publisher", "3x3", **args)  # writes the header, waits for peers
    deadline = time.monotonic() + 30
    while not (log.exists() and log.read_text().endswith("\n")) and time.monotonic() < deadline:
        time.sleep(0.1)
    first.proc.send_signal(signal.SIGKILL)
    first.proc.wait(10)
    with open(log, "a") as f:
        f.write("s 0 5\nr 0 0.25\ns 1 9\nr 1 0.75\n")
    again = launch("target_publisher", "3x3", **args)
    assert again.wait(60) == 0, again.text()
    assert "the progress log says the run is complete" in again.text()
    assert np.load(out)["rewards"].tolist() == [0.25, 0.75]


def test_whole_graph_interrupted_and_restarted(launch, probe, tmp_path):
    """Ctrl-C on all three nodes mid-run (the learner checkpoints on shutdown, the publisher
    has its progress log), then all three started again: the run completes as if never
    interrupted, every trial learned exactly once."""

    trials, kind, seed = 700, "6x6", 9
    out = tmp_path / "rewards.npz"
    tp_args = dict(trials=trials, seed=seed, rewards_out=str(out),
                   progress_path=str(tmp_path / "progress.log"), **PACED)
    learner_args = dict(seed=seed, checkpoint_path=str(tmp_path / "learner.npz"),
                        diagnostics_period_s=0.2)
    nodes = [launch("reward", kind), launch("learner", kind, **learner_args),
             launch("target_publisher", kind, **tp_args)]
    probe.spin_until(lambda: int(probe.get("target_publisher", "trial", 0)) >= 250, 60,
                     "trial 250")
    interrupt_and_restart(launch, probe, nodes, kind, tp_args, learner_args)


def test_a_crash_in_native_code_leaves_the_python_stacks_in_the_log(launch, monkeypatch):
    """A node that dies of SIGSEGV (as rclpy can, on shutdown) says where it was."""
    monkeypatch.delenv("PYTHONFAULTHANDLER", raising=False)  # the node must enable it itself
    node = launch("learner", "3x3", crash_expected=True)
    deadline = time.monotonic() + 60
    while "3 inputs" not in node.text():
        assert node.proc.poll() is None and time.monotonic() < deadline, node.text()
        time.sleep(0.1)
    node.proc.send_signal(signal.SIGSEGV)
    assert node.wait(20) == -signal.SIGSEGV
    text = node.text()
    assert "Fatal Python error: Segmentation fault" in text, text
    assert "ssrl_ros/nodes/spin.py" in text, text  # the main thread's stack, in run_nodes


def test_a_target_publisher_without_peers_says_what_trial_0_waits_for(launch):
    """Waiting is not silent: every 5 s the log names what is missing."""
    tp = launch("target_publisher", "3x3", trials=10, wait_for_recorder=True, min_subscribers=2)
    deadline = time.monotonic() + 30
    while "trial 0 waits for" not in tp.text():
        assert tp.proc.poll() is None and time.monotonic() < deadline, tp.text()
        time.sleep(0.2)
    line = next(x for x in tp.text().splitlines() if "trial 0 waits for" in x)
    # two subscribers each, and the recorder's reader
    for missing in ("/target: 0 of 3 subscribers", "/target_joints: 0 of 3 subscribers",
                    "/reward: no publisher", "a recorder's ready message on recorder/ready"):
        assert missing in line, line
