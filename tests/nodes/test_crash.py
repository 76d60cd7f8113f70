"""A crash changes no result: every node process of a recorded run SIGKILLed and restarted with
the same arguments at random trials, the run's rewards still the batch engine's bit for bit."""

import random
import re
import signal
import warnings

import numpy as np

from ssrl_ros.core.engine import prepare_run, simulate
from ssrl_ros.io.recording import TruncatedRecording, load_run
from ssrl_ros.report.recordings import happenings

NODES = ("target_publisher", "learner", "reward", "recorder")
# what each node's log says once it is up (the reward node's: its status's new start)
UP = {"target_publisher": "peers matched", "learner": "continuing at stamp",
      "recorder": "receiving: a message of every protocol topic", "reward": "\0"}


def test_every_node_killed_and_restarted_at_random_trials(launch, probe, tmp_path):
    trials, kind, seed = 20_000, "3x3", 3
    out, rec = tmp_path / "rewards.npz", tmp_path / "run.mcap"
    args = {"target_publisher": dict(trials=trials, seed=seed, rewards_out=str(out),
                                     progress_path=str(tmp_path / "progress.log"),
                                     reward_timeout_s=0.3, progress_period_s=0.05,
                                     wait_for_recorder=True, max_rate_hz=400.0),
            "learner": dict(seed=seed, checkpoint_path=str(tmp_path / "learner.npz"),
                            checkpoint_every=100, diagnostics_period_s=0.2),
            "reward": dict(diagnostics_period_s=0.2),
            "recorder": dict(output=str(rec))}
    procs = {n: launch(n, kind, **args[n]) for n in ("recorder", "reward", "learner",
                                                     "target_publisher")}
    rng = random.Random(27)
    victims = [n for n in NODES for _ in range(5)]
    rng.shuffle(victims)
    # the last kill leaves the run 3 000 trials, at most 400 a second (unpaced, the graph runs
    # ~900 here): >= 7.5 s, more than a restarted recorder takes to receive once the writers
    # have discovered its readers (2-5 s here, docs/benchmarks.md)
    schedule = list(zip(sorted(rng.sample(range(300, trials - 3000), len(victims))), victims,
                        strict=True))
    killed = []
    for trial, node in schedule:
        probe.spin_until(lambda t=trial: int(probe.get("target_publisher", "trial", 0)) >= t,
                         180, f"trial {trial}")
        killed.append((int(probe.get("target_publisher", "trial")), node))
        before = probe.get("reward", "started")
        procs[node].proc.send_signal(signal.SIGKILL)
        procs[node].proc.wait(10)
        procs[node] = launch(node, kind, **args[node])
        # up again before the next kill (a kill while it starts is another test's)
        probe.spin_until(lambda n=node, p=procs[node], b=before: UP[n] in p.text()
                         or (n == "reward" and probe.get("reward", "started") != b), 120,
                         f"{node} up again")
    assert procs["target_publisher"].wait(300) == 0, procs["target_publisher"].text()
    result = np.load(out)
    engine = simulate(prepare_run(kind, trials, seed, 0), "SSin").rewards
    np.testing.assert_array_equal(result["rewards"], engine, err_msg=str(killed))
    # each trial learned once along the checkpoints the learner resumed from
    probe.spin_until(lambda: probe.get("learner", "updates") == str(trials), 20, "updates")
    assert procs["recorder"].stop() == 0

    with warnings.catch_warnings(record=True):
        warnings.simplefilter("always", TruncatedRecording)
        run = load_run(rec)
    assert len(run.parts) == 6 and all(p.cut for p in run.parts[:-1])  # 5 restarts
    index = {int(s): k for k, s in enumerate(result["stamps"])}
    recorded = [index[int(s)] for s in run.stamps]  # every recorded stamp is a trial's
    assert recorded == sorted(recorded) and recorded[-1] == trials - 1  # recorded to the end
    got = run.rewards[np.isfinite(run.rewards)]
    assert np.array_equal(got, engine[np.array(recorded)[np.isfinite(run.rewards)]])
    said = "\n".join(happenings(run))
    assert said.count("learner restarted at trial") == 5, said
    assert said.count("target_publisher restarted at trial") == 5, said
    assert "the recorder restarted 5 times: 6 files" in said
    # a node's starts are counted from its recorded statuses: a reward node that lived only
    # while a restarted recorder was being discovered is not seen (the learner's start is
    # latched, the trial clock's events are logged: those are all there)
    starts = re.search(r"reward started (\d+) times", said)
    assert starts and 2 <= int(starts.group(1)) <= 6, said
    assert f"{trials - len(recorded)} of {trials} trials not recorded" in said
