"""bringup: three node processes, a progress bar, a summary; clean stops on crash, Ctrl-C
and SIGTERM."""

import contextlib
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from .conftest import REPO


def bringup(*args, sigint_ignored: bool = False, **kw):
    env = dict(os.environ, PYTHONPATH=str(REPO), PYTHONUNBUFFERED="1")
    cmd = [sys.executable, "-m", "ssrl_ros.cli.bringup", *args]
    if sigint_ignored:  # as a shell starts a background job; exec keeps the pid
        cmd = ["sh", "-c", 'trap "" INT; exec "$@"', "sh", *cmd]
    return subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, **kw)


def node_processes():
    """The node processes of this DDS domain: others on the machine run in domains of their
    own, and may start and stop theirs at any time."""
    import psutil

    out = subprocess.run(["pgrep", "-f", "ssrl_ros.nodes."], capture_output=True, text=True)
    pids = []
    for pid in map(int, out.stdout.split()):
        try:
            domain = psutil.Process(pid).environ().get("ROS_DOMAIN_ID")
        except psutil.Error:  # gone meanwhile, or not ours to read
            continue
        if domain == os.environ["ROS_DOMAIN_ID"]:
            pids.append(pid)
    return pids


def test_bringup_runs_to_completion_and_summarises(tmp_path):
    before = set(node_processes())
    p = bringup("--kind", "3x3", "--rule", "SSnn", "--trials", "400", "--seed", "2",
                "--rewards-out", str(tmp_path / "r.npz"))
    out, err = p.communicate(timeout=180)
    assert p.returncode == 0, err
    assert "died of" not in err, err
    assert "run complete: 400 trials (3x3, seed 2)" in out
    assert "post_change_last10" in out and "trials/s" in out
    assert "trials" in err  # the progress bar
    assert err.startswith("bringup: 3x3, rule SSnn, logs in "), err  # a line before the bar
    import numpy as np

    from ssrl_ros.core.engine import prepare_run, simulate

    np.testing.assert_array_equal(np.load(tmp_path / "r.npz")["rewards"],
                                  simulate(prepare_run("3x3", 400, 2, 0), "SSnn").rewards)
    assert set(node_processes()) <= before  # nothing left running


def test_composed_graph_in_one_process_gives_the_same_run_and_recording(tmp_path):
    """--compose: every node (and the recorder) in one process; the same rewards as the batch
    engine, every trial recorded once."""
    import re

    import numpy as np

    from ssrl_ros.core.engine import prepare_run, simulate
    from ssrl_ros.io.recording import read_messages

    p = bringup("--kind", "3x3", "--rule", "SSnn", "--trials", "400", "--seed", "2", "--quiet",
                "--compose", "--record", str(tmp_path / "run.mcap"),
                "--rewards-out", str(tmp_path / "r.npz"))
    out, err = p.communicate(timeout=180)
    assert p.returncode == 0, err
    np.testing.assert_array_equal(np.load(tmp_path / "r.npz")["rewards"],
                                  simulate(prepare_run("3x3", 400, 2, 0), "SSnn").rewards)
    logs = sorted(f.name for f in Path(re.search(r"logs in (\S+)", err).group(1)).iterdir()
                  if f.suffix == ".log")
    assert logs == ["target_publisher+learner+reward+recorder.log"]
    stamps: dict[str, list[int]] = {}
    for topic, _, msg in read_messages(tmp_path / "run.mcap"):
        if topic in ("/target", "/target_joints", "/action", "/reward"):
            stamps.setdefault(topic, []).append(msg.header.stamp.sec * 10**9
                                                + msg.header.stamp.nanosec)
    for topic, got in stamps.items():  # every trial; trial 0 maybe more than once (the hold
        first = min(got)                # until the recorder receives, docs/spec.md §5)
        assert len(set(got)) == 400 and len(got) - got.count(first) == 399, topic
    assert len(stamps) == 4


def test_bringup_stops_everything_when_a_node_crashes():
    before = set(node_processes())
    p = bringup("--kind", "6x6", "--trials", "1000", "--quiet", "--set", "learner.kind=7x7")
    out, err = p.communicate(timeout=120)
    assert p.returncode == 1
    assert "learner exited with code 2" in err and "unknown kind '7x7'" in err
    time.sleep(0.5)
    assert set(node_processes()) <= before


@pytest.mark.parametrize("sig, quiet", [(signal.SIGINT, True), (signal.SIGTERM, False)],
                         ids=["SIGINT", "SIGTERM-with-progress-bar"])
def test_bringup_ctrl_c_and_sigterm_stop_cleanly(sig, quiet):
    """Started as a shell starts a background job (SIGINT ignored), bringup still stops on
    SIGINT; on SIGTERM too (here with its progress listener, an rclpy node), and either way
    every node exits by itself and none is left running."""
    before = set(node_processes())
    p = bringup("--kind", "6x6", "--trials", "200000", *(["--quiet"] if quiet else []),
                sigint_ignored=True)
    try:
        time.sleep(6)
        assert p.poll() is None
        p.send_signal(sig)
        out, err = p.communicate(timeout=60)
        assert p.returncode == 128 + sig and f"interrupted ({sig.name})" in err, err
        assert "died of" not in err, err  # no node crashed on the way out
        time.sleep(0.5)
        assert set(node_processes()) <= before
    finally:  # a failure here must not leave a 200 000-trial graph running into other tests
        if p.poll() is None:
            p.kill()
            p.wait()
        for pid in set(node_processes()) - before:
            with contextlib.suppress(ProcessLookupError):
                os.kill(pid, signal.SIGKILL)


def test_bringup_rejects_bad_arguments():
    for args, needle in ((["--kind", "9x9"], "unknown kind"), (["--rule", "XXnn"], "unknown rule"),
                         (["--set", "planner.x=1"], "unknown node 'planner'"),
                         (["--set", "recorder.batch_period_s=0.01"], "need --record"),
                         (["--record", "--set", "recorder.output=x.mcap"], "--record FILE"),
                         (["--recorder-in", "own"], "--recorder-in needs --record"),
                         (["--record", "--recorder-in", "planner"], "invalid choice")):
        p = bringup(*args)
        out, err = p.communicate(timeout=60)
        assert p.returncode == 2 and needle in err and "Traceback" not in err
