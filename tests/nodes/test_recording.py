"""Recordings of real runs: content, format, signals, replay and reports."""

import io
import os
import re
import signal
import subprocess
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from ssrl_ros.cli.main import main as ssrl_main
from ssrl_ros.core.engine import prepare_run, simulate
from ssrl_ros.io.recording import TruncatedRecording, load_run, read_messages, recording_parts
from ssrl_ros.nodes.topics import QOS
from ssrl_ros.report.recordings import happenings

from .conftest import REPO

TRIALS = 300


def stamp(m):
    return m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec


def record_run(d, recorder_in: str):
    """A bringup run recorded by a recorder in a node's process, in its own, or with every
    node in one process ("compose")."""
    path, rewards = d / "run.mcap", d / "rewards.npz"
    env = dict(os.environ, PYTHONPATH=str(REPO))
    where = ["--compose"] if recorder_in == "compose" else ["--recorder-in", recorder_in]
    proc = subprocess.run([sys.executable, "-m", "ssrl_ros.cli.bringup", "--kind", "21x3",
                           "--rule", "RSin", "--seed", "4", "--trials", str(TRIALS), "--quiet",
                           "--record", str(path), *where,
                           "--rewards-out", str(rewards)], env=env, capture_output=True,
                          text=True, timeout=240)
    assert proc.returncode == 0, proc.stderr
    logs = Path(re.search(r"logs in (\S+)", proc.stderr).group(1))
    process = {"own": "recorder", "compose": "target_publisher+learner+reward+recorder"}.get(
        recorder_in, f"{recorder_in}+recorder")
    log = (logs / f"{process}.log").read_text()
    assert "recording" in log  # it ran where it was told
    return path, np.load(rewards)["rewards"]


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    return record_run(tmp_path_factory.mktemp("rec"), "reward")  # bringup's default


@pytest.mark.parametrize("recorder_in", ["reward", "own", "target_publisher", "compose"])
def test_every_trial_recorded_once_in_protocol_order(recorded, recorder_in, tmp_path):
    path, rewards = recorded if recorder_in == "reward" else record_run(tmp_path, recorder_in)
    reader = make_reader(io.BytesIO(Path(path).read_bytes()), decoder_factories=[DecoderFactory()])
    assert reader.get_summary() is not None  # finished: summary, statistics, index
    seen: dict[str, dict[int, list]] = {t: {} for t in
                                        ("/target", "/target_joints", "/action", "/reward")}
    for _schema, channel, message, msg in reader.iter_decoded_messages():
        if channel.topic in seen:
            seen[channel.topic].setdefault(stamp(msg), []).append(
                (message.publish_time, msg, message.data))
    stamps = sorted(seen["/target"])
    assert len(stamps) == TRIALS, {t: len(v) for t, v in seen.items()}
    for topic, by_stamp in seen.items():
        assert sorted(by_stamp) == stamps, topic  # from trial 0 on, in every layout
        # trial 0 is sent again until the recorder has received each of its messages (a writer
        # can match its reader late): the same bytes each time; every other trial once
        assert len({data for _, _, data in by_stamp[stamps[0]]}) == 1, topic
        assert all(len(v) == 1 for s, v in by_stamp.items() if s != stamps[0]), \
            f"{topic}: a trial twice"
    for topic, by_stamp in seen.items():  # each topic's messages recorded in trial order
        times = [by_stamp[s][0][0] for s in stamps if s in by_stamp]
        assert times == sorted(times), topic
    data = prepare_run("21x3", TRIALS, 4, 0).dataset
    for k, s in enumerate(stamps):
        action = seen["/action"][s][0][1]
        reward = seen["/reward"][s][0][1]
        target = seen["/target"][s][0][1]
        p, o = target.pose.position, target.pose.orientation
        assert [p.x, p.y, p.z] == data.position[k].tolist()
        assert [o.x, o.y, o.z, o.w] == data.quaternion[k].tolist()
        assert target.header.frame_id == "base_link"
        assert list(seen["/target_joints"][s][0][1].position) == data.joints[k, :3].tolist()
        assert list(action.name) == ["waist", "shoulder", "elbow"]
        assert reward.position[0] == rewards[k]


def test_schemas_and_channel_metadata_are_rosbag2s(recorded):
    path, _ = recorded
    summary = make_reader(io.BytesIO(Path(path).read_bytes())).get_summary()
    by_topic = {c.topic: c for c in summary.channels.values()}
    js = summary.schemas[by_topic["/action"].schema_id]
    assert js.name == "sensor_msgs/msg/JointState" and js.encoding == "ros2msg"
    text = js.data.decode()
    assert "\n" + "=" * 80 + "\nMSG: std_msgs/Header\n" in text
    assert "\nMSG: builtin_interfaces/Time\n" in text
    for ch in by_topic.values():
        assert ch.message_encoding == "cdr"
        profiles = yaml.safe_load(ch.metadata["offered_qos_profiles"])
        assert isinstance(profiles, list) and profiles
        assert {"reliability", "durability", "history", "depth", "deadline"} <= set(profiles[0])
        assert ch.metadata["topic_type_hash"].startswith("RIHS01_")
    assert by_topic["/reward"].metadata and yaml.safe_load(
        by_topic["/reward"].metadata["offered_qos_profiles"])[0]["reliability"] == "reliable"


def _decoded(path):
    """(channel, message, decoded) of every message, by mcap-ros2-support."""
    reader = make_reader(io.BytesIO(Path(path).read_bytes()), decoder_factories=[DecoderFactory()])
    return [(c, m, d) for _, c, m, d in reader.iter_decoded_messages()]


def test_the_learner_arm_on_tf_is_the_cores_kinematics_of_the_action(recorded):
    from ssrl_ros.core.robot import puma560
    from ssrl_ros.io.urdf import TOOL_FRAME

    from ..io.test_tf import tip

    path, _ = recorded
    robot = puma560()
    actions, targets, tfs = {}, {}, {}
    for channel, _message, msg in _decoded(path):
        if channel.topic == "/action":
            actions.setdefault(stamp(msg), list(msg.position))
        elif channel.topic == "/target_joints":
            targets.setdefault(stamp(msg), list(msg.position))
        elif channel.topic == "/tf":
            keys = {stamp(tr) for tr in msg.transforms}
            assert len(keys) == 1  # stamped with the trial's stamp
            key = keys.pop()
            assert key not in tfs, "a trial's arms twice"
            tfs[key] = msg
    assert len(tfs) == TRIALS and sorted(tfs) == sorted(actions) == sorted(targets)
    pad = [0.0] * (robot.dof - 3)  # 21x3: the wrist held at 0
    q_action = np.array([actions[k] + pad for k in sorted(tfs)])
    q_target = np.array([targets[k] + pad for k in sorted(tfs)])
    for prefix, q in (("learner/", q_action), ("target/", q_target)):
        pos, rot = robot.forward_kinematics(q)
        for i, k in enumerate(sorted(tfs)):
            pose = tip(tfs[k], prefix)
            np.testing.assert_allclose(pose[:3, 3], pos[i], rtol=0, atol=1e-9)
            np.testing.assert_allclose(pose[:3, :3], rot[i], rtol=0, atol=1e-9)
    frames = {tr.child_frame_id for tr in next(iter(tfs.values())).transforms}
    assert {"target/" + TOOL_FRAME, "learner/" + TOOL_FRAME, "learner/base_link"} <= frames


def test_robot_description_and_bag_metadata(recorded):
    from ssrl_ros.core.robot import puma560
    from ssrl_ros.io.urdf import urdf_xml

    path, _ = recorded
    reader = make_reader(io.BytesIO(Path(path).read_bytes()))
    summary = reader.get_summary()
    by_topic = {c.topic: c for c in summary.channels.values()}
    desc = by_topic["/robot_description"]
    assert summary.schemas[desc.schema_id].name == "std_msgs/msg/String"
    (qos,) = yaml.safe_load(desc.metadata["offered_qos_profiles"])
    assert qos["durability"] == "transient_local" and qos["reliability"] == "reliable"
    assert desc.metadata["topic_type_hash"].startswith("RIHS01_")
    assert summary.schemas[by_topic["/tf"].schema_id].name == "tf2_msgs/msg/TFMessage"
    texts = [d.data for c, _, d in _decoded(path) if c.topic == "/robot_description"]
    assert texts == [urdf_xml(puma560())]
    counts = {summary.channels[cid].topic: n
              for cid, n in summary.statistics.channel_message_counts.items()}
    records = [m for m in reader.iter_metadata() if m.name == "rosbag2"]
    assert len(records) == 2  # at the start, and updated when the file was finished
    meta = yaml.safe_load(records[-1].metadata["serialized_metadata"])
    assert meta["version"] == 9 and meta["ros_distro"] == "jazzy"
    assert meta["message_count"] == summary.statistics.message_count == sum(counts.values())
    assert {t["topic_metadata"]["name"]: t["message_count"]
            for t in meta["topics_with_message_count"]} == counts
    assert counts["/tf"] == TRIALS <= counts["/reward"] and counts["/robot_description"] == 1
    assert meta["starting_time"]["nanoseconds_since_epoch"] == \
        summary.statistics.message_start_time


def test_the_foxglove_layouts_recording_topics_are_in_a_recording(recorded):
    import json

    from ..io.test_layout import LAYOUT, layout_topics

    path, _ = recorded
    summary = make_reader(io.BytesIO(Path(path).read_bytes())).get_summary()
    topics = {c.topic for c in summary.channels.values()}
    wanted = {t for t in layout_topics(json.loads(LAYOUT.read_text()))
              if not t.startswith("/live/")}
    assert wanted and wanted <= topics, wanted - topics
    assert "/tf" in topics  # what moves the 3D panel's two URDFs


def test_rosbags_decodes_every_topic(recorded):
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore

    path, _ = recorded
    store = get_typestore(Stores.ROS2_JAZZY)
    seen: dict[str, int] = {}
    with Reader(path) as reader:
        for connection, _, raw in reader.messages():
            msg = store.deserialize_cdr(raw, connection.msgtype)
            seen[connection.topic] = seen.get(connection.topic, 0) + 1
            if connection.topic == "/tf":
                assert len(msg.transforms) == 16
    assert {"/target", "/target_joints", "/action", "/reward", "/diagnostics", "/tf",
            "/robot_description"} <= set(seen)
    assert seen["/tf"] == TRIALS


def replay(path, out, *mode):
    """Run the replay executable to completion; the per-trial rewards it collected."""
    proc = subprocess.run([sys.executable, "-m", "ssrl_ros.cli.replay", str(path), *mode,
                           "--ros-args", "-p", f"rewards_out:={out}"],
                          env=dict(os.environ, PYTHONPATH=str(REPO)), capture_output=True,
                          text=True, timeout=180)
    assert proc.returncode == 0, proc.stderr + proc.stdout
    return np.load(out)["rewards"]


def test_replay_reproduces_the_recorded_rewards(recorded, launch, tmp_path):
    path, rewards = recorded
    launch("reward", "21x3")
    launch("learner", "21x3", rule="RSin", seed=4)
    replayed = replay(path, tmp_path / "replayed.npz", "--lockstep")
    np.testing.assert_array_equal(replayed, rewards)


def test_replay_with_another_rule_trains_on_the_same_targets(recorded, launch, tmp_path):
    path, rewards = recorded
    launch("reward", "21x3")
    launch("learner", "21x3", rule="SSin", seed=4)
    other = replay(path, tmp_path / "other.npz")
    # the same stream as the batch engine's run 4/0 under SSin
    np.testing.assert_array_equal(other, simulate(prepare_run("21x3", TRIALS, 4, 0),
                                                  "SSin").rewards)
    assert not np.array_equal(other, rewards)


def test_report_on_one_and_two_recordings(recorded, tmp_path, capsys):
    path, rewards = recorded
    assert ssrl_main(["report", str(path), "--out", str(tmp_path / "one")]) == 0
    for name in ("summary.csv", "summary.md", "rewards_run.png", "arms_run.png"):
        assert (tmp_path / "one" / name).stat().st_size > 0
    from PIL import Image

    with Image.open(tmp_path / "one" / "arms_run.png") as im:
        assert im.format == "PNG" and im.size == (1080, 306)
    md = (tmp_path / "one" / "summary.md").read_text()
    assert "21x3" in md and "RSin (0)" in md and "mm" in md
    run = load_run(path)
    assert run.trials == TRIALS and np.array_equal(run.rewards, rewards) and run.kind == "21x3"
    assert run.actions.shape == (TRIALS, 3) and np.isfinite(run.actions).all()
    other = tmp_path / "copy.mcap"
    other.write_bytes(path.read_bytes())
    assert ssrl_main(["report", str(path), str(other), "--out", str(tmp_path / "two")]) == 0
    assert (tmp_path / "two" / "comparison.png").stat().st_size > 0
    assert ssrl_main(["report", str(path), "--out", str(tmp_path / "two")]) == 1  # exists


def test_report_and_replay_on_bad_files(tmp_path, capsys):
    bad = tmp_path / "bad.mcap"
    bad.write_text("not mcap")
    assert ssrl_main(["report", str(bad), "--out", str(tmp_path / "o")]) == 1
    err = capsys.readouterr().err
    assert "not an MCAP file" in err and len(err.strip().splitlines()) == 1
    proc = subprocess.run([sys.executable, "-m", "ssrl_ros.cli.replay", str(bad)],
                          env=dict(os.environ, PYTHONPATH=str(REPO)), capture_output=True,
                          text=True, timeout=60)
    assert proc.returncode == 2 and "not an MCAP file" in proc.stderr
    assert "Traceback" not in proc.stderr


def _record_while_publishing(launch, probe, tmp_path, seconds, stop_signal):
    from sensor_msgs.msg import JointState

    path = tmp_path / "sig.mcap"
    rec = launch("recorder", topics="[reward]", output=str(path), flush_period_s=0.5)
    pub = probe.node.create_publisher(JointState, "reward", QOS)
    probe.spin_until(lambda: pub.get_subscription_count() > 0, 30, "the recorder")
    probe.spin_for(0.5)
    sent = 0
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        m = JointState(name=["reward"], position=[0.5])
        m.header.stamp.sec = sent
        pub.publish(m)
        sent += 1
        probe.spin_for(0.01)
    probe.spin_for(0.2)
    rec.proc.send_signal(stop_signal)
    code = rec.proc.wait(20)
    if stop_signal != signal.SIGKILL:
        assert code == 0, rec.text()  # finished the file and shut down without a crash
    return path, sent


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_sigint_and_sigterm_finish_the_file(launch, probe, tmp_path, sig):
    path, sent = _record_while_publishing(launch, probe, tmp_path, 1.5, sig)
    summary = make_reader(io.BytesIO(Path(path).read_bytes())).get_summary()
    assert summary is not None
    reward = next(c.id for c in summary.channels.values() if c.topic == "/reward")
    assert summary.statistics.channel_message_counts[reward] == sent


def test_sigkill_loses_at_most_about_the_last_second(launch, probe, tmp_path):
    path, sent = _record_while_publishing(launch, probe, tmp_path, 3.0, signal.SIGKILL)
    with warnings.catch_warnings(record=True):
        warnings.simplefilter("always", TruncatedRecording)
        got = list(read_messages(path, topics={"/reward"}))
    rate = sent / 3.0
    assert len(got) >= sent - 1.2 * rate, (len(got), sent)
    assert [m.header.stamp.sec for _, _, m in got] == list(range(len(got)))


def test_recorder_never_overwrites(launch, tmp_path):
    path = tmp_path / "keep.mcap"
    path.write_bytes(b"keep me")
    rec = launch("recorder", output=str(path))
    assert rec.wait(60) != 0 and "never overwritten" in rec.text()
    assert path.read_bytes() == b"keep me"


def test_recorder_killed_mid_chunk_continues_into_a_new_part(launch, probe, tmp_path):
    """SIGKILL of a recorder with a chunk open, mid-run, then the same command again: the cut
    file stays readable up to its last flushed chunk, the new part says which one it
    continues, the trials while no recorder ran are counted as lost, and the report says so."""
    trials, kind = 4000, "3x3"
    path, out = tmp_path / "cut.mcap", tmp_path / "rewards.npz"
    rec = launch("recorder", kind, output=str(path), flush_period_s=0.5)
    launch("reward", kind)
    launch("learner", kind)
    tp = launch("target_publisher", kind, trials=trials, rewards_out=str(out),
                wait_for_recorder=True, max_rate_hz=400.0, progress_period_s=0.05)
    probe.spin_until(lambda: int(probe.get("target_publisher", "trial", 0)) >= 700, 60, "700")
    rec.proc.send_signal(signal.SIGKILL)
    rec.proc.wait(10)
    killed = time.time_ns()  # the trials stamped before this were all the cut file could hold
    again = launch("recorder", kind, output=str(path), flush_period_s=0.5)
    # receiving once the writers have discovered its readers (seconds: docs/benchmarks.md)
    probe.spin_until(lambda: "receiving" in again.text(), 60, "the new recorder receiving")
    assert tp.wait(120) == 0, tp.text()
    assert again.stop() == 0
    part = tmp_path / "cut.1.mcap"
    assert recording_parts(path) == [path, part]
    assert f"{path} was cut short: continuing in {part}" in again.text()
    reader = make_reader(io.BytesIO(part.read_bytes()))
    assert reader.get_summary() is not None  # the new part is finished
    assert {"continues": "cut.mcap"} in [m.metadata for m in reader.iter_metadata()]
    stamps = np.load(out)["stamps"].tolist()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", TruncatedRecording)
        # one per stamp: trial 0 is sent again until the recorder receives
        first = list(dict.fromkeys(stamp(m) for _, _, m in read_messages(path, topics={"/target"})))
        run = load_run(path)
    assert any("cut.mcap: truncated" in str(w.message) for w in caught)
    sent = sum(1 for s in stamps if s < killed)  # the probe saw trial 700 a little late
    # up to its last flushed chunk (0.5 s: ~200 trials), the open chunk lost
    assert first == stamps[:len(first)] and 400 < len(first) <= sent, (len(first), sent)
    later = run.stamps[len(first):].tolist()
    assert later == stamps[stamps.index(later[0]):]  # from its restart on, every trial
    lost = stamps.index(later[0]) - len(first)
    assert lost > 0 and run.parts[0].cut and not run.parts[1].cut
    said = happenings(run)
    assert f"{lost} of {trials} trials not recorded" in said, said
    assert any(x.startswith("cut.mcap was cut short") for x in said), said
