"""Reading recordings (ROS-free: mcap + mcap-ros2-support, no rclpy).

`read_messages` decodes a file sequentially, so a truncated recording (killed recorder, full
disk, cut copy) is read up to its last complete record, with one warning saying how much;
a file that is not MCAP is one DataFileError. A recorder restarted after a kill continues into
the next part, `run.1.mcap`, `run.2.mcap`, ... (`next_part`); the readers take a recording
with its parts (`recording_parts`). `load_run` turns a recording into per-trial arrays in
protocol order, one message per trial stamp (a trial sent again after a restart is counted).
"""

from __future__ import annotations

import os
import warnings
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from mcap.writer import MCAP0_MAGIC

from ..errors import DataFileError, OutputExistsError


class TruncatedRecording(UserWarning):
    pass


def _check(path: Path, not_mcap: Exception | None = None) -> None:
    try:
        with open(path, "rb") as f:
            head = f.read(len(MCAP0_MAGIC))
    except FileNotFoundError:
        raise DataFileError(f"{path}: no such file") from None
    except OSError as exc:
        raise DataFileError(f"{path}: cannot read ({exc.strerror})") from None
    if head != MCAP0_MAGIC:
        raise not_mcap or DataFileError(f"{path}: not an MCAP file")


def part_path(path: Path, n: int) -> Path:
    """Part n of the recording `path` (0: the file itself)."""
    return path if n == 0 else path.with_name(f"{path.stem}.{n}{path.suffix}")


def recording_parts(path: str | os.PathLike) -> list[Path]:
    """The recording's files: `path`, then each continuation part that exists."""
    path = Path(path)
    parts = [path]
    while part_path(path, len(parts)).exists():
        parts.append(part_path(path, len(parts)))
    return parts


def _started(path: Path) -> bool:
    """Shorter than MCAP's magic and the start of it: a file whose writer died at once."""
    data = path.read_bytes()[: len(MCAP0_MAGIC)]
    return len(data) < len(MCAP0_MAGIC) and MCAP0_MAGIC.startswith(data)


def finished(path: Path) -> bool:
    """The file ends with MCAP's closing magic: its writer finished it."""
    with open(path, "rb") as f:
        head = f.read(len(MCAP0_MAGIC))
        f.seek(0, os.SEEK_END)
        if f.tell() < 2 * len(MCAP0_MAGIC):
            return False
        f.seek(-len(MCAP0_MAGIC), os.SEEK_END)
        return head == MCAP0_MAGIC and f.read() == MCAP0_MAGIC


def next_part(path: str | os.PathLike) -> tuple[Path, Path | None]:
    """Where a recorder asked for `path` writes: `path` itself if it does not exist, else the
    next part after a last part cut short (a killed recorder's), with that part.
    OutputExistsError for a finished recording or a file that is not MCAP: never overwritten
    nor appended to."""
    parts = recording_parts(path)
    last = parts[-1]
    if not last.exists():
        return last, None
    if not _started(last):
        _check(last, OutputExistsError(f"{last} exists and is not a recording; never "
                                       "overwritten"))
    if finished(last):
        raise OutputExistsError(f"{last} exists (a finished recording); recordings are never "
                                "overwritten")
    return part_path(Path(path), len(parts)), last


@dataclass
class Part:
    """One file of a recording, as read: its messages and, if cut short, the bytes not read."""

    path: Path
    messages: int = 0
    size: int = 0
    cut: bool = False  # it ends before its summary: its recorder was killed (or the disk full)
    unread: int = 0  # bytes past the last whole record


def read_messages(path: str | os.PathLike, topics: set[str] | None = None,
                  part: Part | None = None) -> Iterator[tuple[str, int, object]]:
    """(topic, log_time ns, decoded message) in file order, record by record; `part` is filled
    in as the file is read."""
    from mcap.records import Channel, Message, Schema
    from mcap.stream_reader import StreamReader
    from mcap_ros2.decoder import DecoderFactory

    path = Path(path)
    _check(path)
    part = part or Part(path)
    part.size = size = path.stat().st_size
    factory = DecoderFactory()
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    decoders: dict[int, object] = {}
    with open(path, "rb") as f:
        try:
            for record in StreamReader(f, skip_magic=False).records:
                if isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Channel):
                    channels[record.id] = record
                elif isinstance(record, Message):
                    channel = channels[record.channel_id]
                    if topics is not None and channel.topic not in topics:
                        continue
                    decode = decoders.get(channel.id)
                    if decode is None:
                        decode = factory.decoder_for(channel.message_encoding,
                                                     schemas[channel.schema_id])
                        decoders[channel.id] = decode
                    msg = decode(record.data)
                    part.messages += 1
                    yield channel.topic, record.log_time, msg
        except Exception as exc:  # noqa: BLE001 - anything past the last whole record
            part.cut, part.unread = True, size - f.tell()
            warnings.warn(f"{path}: truncated or damaged: read {part.messages} messages, up to "
                          f"byte {f.tell()} of {size} ({type(exc).__name__})",
                          TruncatedRecording, stacklevel=2)


def read_recording(path: str | os.PathLike, parts: list[Part] | None = None
                   ) -> Iterator[tuple[str, int, object]]:
    """read_messages over the recording's parts in order; `parts` gets one Part per file."""
    for n, file in enumerate(recording_parts(path)):
        part = Part(file)
        if parts is not None:
            parts.append(part)
        if n and _started(file):  # a part whose recorder was killed before its first bytes
            part.size = part.unread = file.stat().st_size
            part.cut = True
            warnings.warn(f"{file}: empty (its recorder was killed at once)", TruncatedRecording,
                          stacklevel=2)
            continue
        yield from read_messages(file, part=part)


def stamp_ns(msg) -> int:
    return int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)


@dataclass
class RecordedRun:
    """One recorded run, trials in protocol order (first appearance of each target stamp)."""

    path: Path
    stamps: np.ndarray  # (T,) ns
    position: np.ndarray  # (T, 3)
    quaternion: np.ndarray  # (T, 4)
    joints: np.ndarray  # (T, J) target joints
    actions: np.ndarray  # (T, J) the learner's joints (its first action of the trial), NaN: none
    rewards: np.ndarray  # (T,) NaN where no reward was recorded
    kind: str | None
    change: int
    swaps: list[tuple[int, str]] = field(default_factory=list)  # (first trial, rule)
    position_error_m: float = float("nan")
    counts: dict[str, int] = field(default_factory=dict)
    urdf: str | None = None  # the recorded /robot_description: the arm the run moved
    # what happened: the target publisher's events (restarts, rewinds), the messages of a
    # trial stamp beyond the first per topic, the starts of each node, the files read, the
    # trial clock's last progress status (trials, re-sends, drops)
    events: list[dict] = field(default_factory=list)
    repeats: dict[str, int] = field(default_factory=dict)
    starts: dict[str, int] = field(default_factory=dict)
    parts: list[Part] = field(default_factory=list)
    progress: dict[str, str] = field(default_factory=dict)

    @property
    def trials(self) -> int:
        return int(self.stamps.size)


class _Trials:
    """Per topic, the first message of each trial stamp; the others are counted."""

    def __init__(self) -> None:
        self.first: dict[str, dict[int, object]] = {}
        self.repeats: dict[str, int] = {}

    def add(self, topic: str, key: int, value) -> None:
        seen = self.first.setdefault(topic, {})
        if key in seen:
            self.repeats[topic] = self.repeats.get(topic, 0) + 1
        else:
            seen[key] = value

    def of(self, topic: str) -> dict[int, object]:
        return self.first.get(topic, {})


PROTOCOL = ("target", "target_joints", "action", "reward")


def _protocol_topic(topic: str) -> str | None:
    """`target`, `target_joints`, `action` or `reward` for the protocol topic of that name
    (absolute or namespaced), else None."""
    last = topic.rsplit("/", 1)[-1]
    return last if last in PROTOCOL else None


class _Diagnostics:
    """What the nodes' statuses say of the run: kind, change, rule swaps, the position error,
    the trial clock's events and last progress, and each node's starts."""

    def __init__(self) -> None:
        self.kind, self.change, self.err = None, None, float("nan")
        self.rules: list[tuple[int, str]] = []
        self.events: list[dict] = []
        self.progress: dict[str, str] = {}
        self.started: dict[str, set[str]] = {}

    def add(self, msg) -> None:
        for st in msg.status:
            v = {kv.key: kv.value for kv in st.values}
            who = st.name.removeprefix("ssrl_ros/")
            if "started" in v:
                self.started.setdefault(who, set()).add(v["started"])
            if who == "target_publisher":
                self._clock(v)
            elif who == "learner" and "rule" in v:
                entry = (int(v.get("rule_since_trial", 0)), v["rule"])
                if not self.rules or self.rules[-1] != entry:
                    self.rules.append(entry)
            elif who == "reward" and v.get("position_error_m_mean", "nan") != "nan":
                self.err = float(v["position_error_m_mean"])

    def _clock(self, v: dict[str, str]) -> None:
        self.kind = v.get("kind", self.kind)
        self.change = int(v["change"]) if "change" in v else self.change
        if "event" in v:
            if v not in self.events:
                self.events.append(v)
        else:
            self.progress = v


def load_run(path: str | os.PathLike) -> RecordedRun:
    """The run of a recording and its parts."""
    path = Path(path)
    trials = _Trials()
    counts: dict[str, int] = {}
    diag = _Diagnostics()
    urdf, learner_starts = None, set()
    parts: list[Part] = []
    for topic, _, msg in read_recording(path, parts):
        counts[topic] = counts.get(topic, 0) + 1
        name = _protocol_topic(topic)
        if name == "target":
            p, o = msg.pose.position, msg.pose.orientation
            trials.add(name, stamp_ns(msg), ((p.x, p.y, p.z), (o.x, o.y, o.z, o.w)))
        elif name is not None:
            trials.add(name, stamp_ns(msg), list(msg.position))
        elif topic == "/robot_description":
            urdf = urdf or msg.data
        elif topic.endswith("learner/resumed"):
            learner_starts.add(stamp_ns(msg))
        elif topic == "/diagnostics":
            diag.add(msg)
    targets = trials.of("target")
    if not targets:
        raise DataFileError(f"{path}: holds no 'target' messages (is it an ssrl_ros run?)")
    keys = sorted(targets)
    swaps = []
    for trial, rule in diag.rules:
        if not swaps or swaps[-1][1] != rule:
            swaps.append((trial, rule))
    n = len(keys)
    joints, actions, rewards = trials.of("target_joints"), trials.of("action"), trials.of("reward")
    jt = [joints.get(k) for k in keys]
    ja = [actions.get(k) for k in keys]
    width = max((len(j) for j in jt + ja if j is not None), default=0)
    starts = {who: len(s) for who, s in diag.started.items()}
    if learner_starts:
        starts["learner"] = len(learner_starts)
    return RecordedRun(
        path=path, stamps=np.array(keys, dtype=np.int64),
        position=np.array([targets[k][0] for k in keys]),
        quaternion=np.array([targets[k][1] for k in keys]),
        joints=np.array([j if j is not None else [np.nan] * width for j in jt]),
        actions=np.array([j if j is not None and len(j) == width else [np.nan] * width
                          for j in ja]),
        rewards=np.array([rewards[k][0] if k in rewards else np.nan for k in keys]),
        kind=diag.kind, change=diag.change if diag.change is not None else n // 2,
        swaps=swaps, position_error_m=diag.err, counts=counts, urdf=urdf, events=diag.events,
        repeats=trials.repeats, starts=starts, parts=parts, progress=diag.progress)
