"""A rosbag2-style MCAP writer, by composition over `ChunkedWriter` (the `mcap` library's
records, with a fast path for messages; the file is the one the library's Writer would write).

Profile `ros2`; one `ros2msg` schema per type with the full definition text; `cdr` channels
with `offered_qos_profiles` (rosbag2 QoS YAML) and `topic_type_hash` metadata; chunked, zstd
compressed. `flush()` closes the open chunk so a killed process loses only what came after.
As `ros2 bag record` does, a `rosbag2` Metadata record holds the bag's metadata (BagMetadata
version 9 as YAML: distro, topics with their message counts, times), written when the file is
started and again, complete, when it is finished (rosbag2 reads the last one).

    with McapRecorder("run.mcap") as rec:
        ch = rec.add_channel("reward", "sensor_msgs/msg/JointState", qos_yaml, type_hash)
        rec.write(ch, cdr_bytes, log_time_ns, publish_time_ns)
"""

from __future__ import annotations

import contextlib
import os
from pathlib import Path

import yaml

from .. import __version__
from ..errors import OutputExistsError
from .mcap_writer import ChunkedWriter
from .msgdefs import full_definition

PROFILE = "ros2"
BAG_METADATA_VERSION = 9  # rosbag2's BagMetadata of Jazzy


def ros_distro() -> str:
    """The ROS 2 distribution: $ROS_DISTRO (a sourced install sets it), else jazzy (the
    distribution these wheels are)."""
    return os.environ.get("ROS_DISTRO") or "jazzy"


def bag_metadata_yaml(file_name: str, topics: list[dict], start_ns: int, end_ns: int) -> str:
    """rosbag2's serialized BagMetadata (version 9) of one MCAP file; `topics`: dicts with name,
    type, offered_qos_profiles (the channel's YAML text), type_description_hash and
    message_count."""
    total = sum(int(t["message_count"]) for t in topics)
    duration = {"nanoseconds": max(0, int(end_ns) - int(start_ns))}
    starting = {"nanoseconds_since_epoch": int(start_ns)}
    meta = {
        "version": BAG_METADATA_VERSION, "storage_identifier": "mcap", "duration": duration,
        "starting_time": starting, "message_count": total,
        "topics_with_message_count": [
            {"topic_metadata": {"name": t["name"], "type": t["type"],
                                "serialization_format": "cdr",
                                "offered_qos_profiles": yaml.safe_load(
                                    t["offered_qos_profiles"] or "[]") or [],
                                "type_description_hash": t["type_description_hash"]},
             "message_count": int(t["message_count"])} for t in topics],
        "compression_format": "", "compression_mode": "",
        "relative_file_paths": [file_name],
        "files": [{"path": file_name, "starting_time": starting, "duration": duration,
                   "message_count": total}],
        "custom_data": {}, "ros_distro": ros_distro()}
    return yaml.safe_dump(meta, sort_keys=False, default_flow_style=False)


def qos_yaml(profiles: list[dict]) -> str:
    """rosbag2's offered_qos_profiles YAML for a list of QoS dicts (see `qos_to_dict`)."""
    lines = []
    for p in profiles:
        first = True
        for key in ("history", "depth", "reliability", "durability", "deadline", "lifespan",
                    "liveliness", "liveliness_lease_duration",
                    "avoid_ros_namespace_conventions"):
            v = p[key]
            lead = "- " if first else "  "
            first = False
            if isinstance(v, tuple):
                lines.append(f"{lead}{key}:")
                lines.append(f"    sec: {v[0]}")
                lines.append(f"    nsec: {v[1]}")
            elif isinstance(v, bool):
                lines.append(f"{lead}{key}: {'true' if v else 'false'}")
            else:
                lines.append(f"{lead}{key}: {v}")
    return "\n".join(lines) + ("\n" if lines else "")


class McapRecorder:
    """Write ROS 2 messages (already CDR-serialised) to a new MCAP file."""

    def __init__(self, path: str | os.PathLike, chunk_size: int = 512 * 1024):
        self.path = Path(path)
        self._chunk_size = chunk_size
        self._file = None
        self._writer: ChunkedWriter | None = None
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._topics: dict[int, dict] = {}  # channel -> what the bag metadata says of it
        self._seq: dict[int, int] = {}
        self.messages = 0

    # -- life cycle -------------------------------------------------------------------------
    def start(self) -> McapRecorder:
        try:
            self._file = open(self.path, "xb")  # noqa: SIM115 - until finish(); x: no overwrite
        except FileExistsError:
            raise OutputExistsError(f"{self.path} exists; recordings are never overwritten") \
                from None
        self._writer = ChunkedWriter(self._file, chunk_size=self._chunk_size)
        self._writer.start(profile=PROFILE, library=f"ssrl_ros {__version__} recorder")
        self._write_bag_metadata(self._writer, 0, 0)
        self._file.flush()  # a kill from here on leaves a file known as a recording
        return self

    def _write_bag_metadata(self, writer: ChunkedWriter, start_ns: int, end_ns: int) -> None:
        topics = [dict(t, message_count=self._seq[cid]) for cid, t in self._topics.items()]
        writer.add_metadata("rosbag2", {"serialized_metadata": bag_metadata_yaml(
            self.path.name, topics, start_ns, end_ns)})

    def finish(self) -> None:
        """Write the summary, statistics and index, and close the file (idempotent)."""
        if self._writer is not None:
            writer, self._writer = self._writer, None
            try:
                writer.flush()  # every message is in a closed chunk: times and counts known
                self._write_bag_metadata(writer, *writer.message_time_range)
                writer.finish()
            finally:
                self._file.close()

    def abort(self) -> None:
        """Stop after a write error: close the file as it is (readable up to its last whole
        chunk), without a summary; errors while closing are ignored."""
        self._writer = None
        if self._file is not None:
            with contextlib.suppress(OSError):
                self._file.close()

    def __enter__(self) -> McapRecorder:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.finish()

    @property
    def active(self) -> bool:
        return self._writer is not None

    # -- content ----------------------------------------------------------------------------
    def add_channel(self, topic: str, type_name: str, offered_qos: str = "",
                    type_hash: str = "") -> int:
        if topic in self._channels:
            return self._channels[topic]
        schema = self._schemas.get(type_name)
        if schema is None:
            schema = self._writer.register_schema(type_name, "ros2msg",
                                                  full_definition(type_name).encode())
            self._schemas[type_name] = schema
        meta = {"offered_qos_profiles": offered_qos}
        if type_hash:
            meta["topic_type_hash"] = type_hash
        cid = self._writer.register_channel(topic, "cdr", schema, meta)
        self._channels[topic] = cid
        self._topics[cid] = {"name": topic, "type": type_name,
                             "offered_qos_profiles": offered_qos,
                             "type_description_hash": type_hash}
        self._seq[cid] = 0
        return cid

    def write(self, channel: int, data: bytes, log_time: int, publish_time: int) -> None:
        # MCAP's sequence is 32 bits: it wraps after 2^32 messages of a channel
        self._writer.add_message(channel, log_time=log_time, data=data,
                                 publish_time=publish_time,
                                 sequence=self._seq[channel] & 0xFFFFFFFF)
        self._seq[channel] += 1
        self.messages += 1

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        """A Metadata record of the file's own (besides rosbag2's)."""
        self._writer.add_metadata(name, data)

    def flush(self) -> None:
        """Close the open chunk and push everything to the OS."""
        if self._writer is not None:
            self._writer.flush()
