"""A rosbag2-compatible MCAP writer that takes pre-serialized CDR messages.

What rosbag2 (Jazzy, ``rosbag2_storage_mcap``) writes, and so what this writes:

* header profile ``ros2``;
* one schema per message type: name ``pkg/msg/Type``, encoding ``ros2msg``, data the
  complete definition (:func:`swarmdelay.recording.rosidl.ros2msg_schema`);
* one channel per topic: the fully qualified topic name, message encoding ``cdr``, metadata
  ``offered_qos_profiles`` (YAML list of the publishers' QoS, string enums as rosbag2
  metadata version 9 writes them) and ``topic_type_hash`` (RIHS01);
* messages with ``log_time`` = the message stamp (simulated time, ns) and ``publish_time``
  = when it was sent (the same stamp unless the caller knows better);
* chunked, zstd-compressed (rosbag2's defaults), summary and statistics on ``finish()``.

Crash safety: the file is written in place (a killed run must leave its bag under the name
the user gave) through an unbuffered stream, so each chunk is handed to the operating system
as soon as it is complete. A process killed mid-run therefore leaves every completed chunk
readable (:mod:`swarmdelay.recording.bagread` scans such a file). Chunks are small
(``chunk_size``, 256 KiB by default) and a chunk is also closed when it has been open for
``flush_interval`` seconds of wall time, so a slow run loses at most that much.

Metadata records ``swarm_params`` and ``swarm_run`` (:mod:`swarmdelay.recording.topics`) say how
the bag was made; :func:`encode_metadata` stores each value as JSON text. On ``finish()`` the
writer adds rosbag2's own record as ``rosbag2_storage_mcap`` writes it: name ``rosbag2``, key
``serialized_metadata`` holding the YAML of rosbag2's bag metadata (version 9, the mapping
that ``metadata.yaml`` holds under ``rosbag2_bagfile_information``).

Two forms, as ``ros2 bag record -s mcap`` has them: a single file (``run.mcap``), or a bag
directory (a path ending in ``/`` or an existing directory, ``run/``) holding
``run/run_0.mcap`` and ``run/metadata.yaml`` (written on ``finish()``; a killed run leaves
the ``.mcap`` alone, which the reader finds anyway). :func:`bag_target` maps the one to the
other.
"""
from __future__ import annotations

import json
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

from ..errors import DataError, SwarmError

from . import rosidl

#: rmw's "infinite" duration, as Fast DDS reports unset deadline/lifespan/lease
DURATION_INFINITE = (9223372036, 854775807)
HISTORIES = ("keep_last", "keep_all", "system_default", "unknown")
RELIABILITIES = ("reliable", "best_effort", "system_default", "unknown", "best_available")
DURABILITIES = ("volatile", "transient_local", "system_default", "unknown", "best_available")
LIVELINESSES = ("automatic", "manual_by_topic", "system_default", "unknown", "best_available")
# the numeric enums of metadata version <= 8 (rmw_qos_*_policy_e)
_OLD_HISTORY = {0: "system_default", 1: "keep_last", 2: "keep_all", 3: "unknown"}
_OLD_RELIABILITY = {0: "system_default", 1: "reliable", 2: "best_effort", 3: "unknown", 4: "best_available"}
_OLD_DURABILITY = {0: "system_default", 1: "transient_local", 2: "volatile", 3: "unknown", 4: "best_available"}
_OLD_LIVELINESS = {0: "system_default", 1: "automatic", 3: "manual_by_topic", 4: "unknown", 5: "best_available"}

DEFAULT_CHUNK_SIZE = 256 * 1024
ROS2_PROFILE = "ros2"
#: rosbag2's metadata version of Jazzy (string QoS enums), its metadata record and file
ROSBAG2_VERSION = 9
ROSBAG2_RECORD = "rosbag2"
ROSBAG2_RECORD_KEY = "serialized_metadata"
METADATA_FILE = "metadata.yaml"
ROS_DISTRO = "jazzy"


def is_bag_directory(path: str | Path) -> bool:
    """Whether ``path`` names the directory form (ends in ``/`` or is an existing directory)."""
    return str(path).endswith(("/", os.sep)) or Path(path).is_dir()


def bag_target(path: str | Path) -> tuple[Path, Path | None]:
    """``(the .mcap file to write, the bag directory or None)`` for an output path.

    ``run.mcap`` -> ``(run.mcap, None)``; ``run/`` -> ``(run/run_0.mcap, run)``, the names
    ``ros2 bag record -s mcap -o run`` uses.
    """
    if not is_bag_directory(path):
        return Path(path), None
    directory = Path(path)
    return directory / f"{directory.resolve().name}_0.mcap", directory


@dataclass(frozen=True)
class QosProfile:
    """The QoS a publisher offered, as rosbag2 stores it (rmw names, durations (sec, nsec))."""

    history: str = "keep_last"
    depth: int = 10
    reliability: str = "reliable"
    durability: str = "volatile"
    deadline: tuple[int, int] = DURATION_INFINITE
    lifespan: tuple[int, int] = DURATION_INFINITE
    liveliness: str = "automatic"
    liveliness_lease_duration: tuple[int, int] = DURATION_INFINITE
    avoid_ros_namespace_conventions: bool = False

    def __post_init__(self) -> None:
        for name, allowed in (("history", HISTORIES), ("reliability", RELIABILITIES),
                              ("durability", DURABILITIES), ("liveliness", LIVELINESSES)):
            if getattr(self, name) not in allowed:
                raise ValueError(f"invalid QoS {name}={getattr(self, name)!r}: "
                                 f"must be one of {', '.join(allowed)}")
        if not isinstance(self.depth, int) or self.depth < 0:
            raise ValueError(f"invalid QoS depth={self.depth!r}: must be an integer >= 0")

    @classmethod
    def from_rclpy(cls, qos) -> "QosProfile":
        """From an ``rclpy.qos.QoSProfile`` (duck-typed: no rclpy import here), e.g. the
        profile a node created its publisher with; unset durations become infinite."""
        def dur(d) -> tuple[int, int]:
            ns = int(getattr(d, "nanoseconds", 0))
            return DURATION_INFINITE if ns <= 0 else divmod(ns, 1_000_000_000)

        def name(policy) -> str:
            return policy.name.lower()
        return cls(history=name(qos.history), depth=int(qos.depth),
                   reliability=name(qos.reliability), durability=name(qos.durability),
                   deadline=dur(qos.deadline), lifespan=dur(qos.lifespan),
                   liveliness=name(qos.liveliness),
                   liveliness_lease_duration=dur(qos.liveliness_lease_duration),
                   avoid_ros_namespace_conventions=bool(qos.avoid_ros_namespace_conventions))

    def yaml_lines(self) -> list[str]:
        def dur(name: str, d: tuple[int, int]) -> list[str]:
            return [f"{name}:", f"  sec: {int(d[0])}", f"  nsec: {int(d[1])}"]
        return ([f"history: {self.history}", f"depth: {self.depth}",
                 f"reliability: {self.reliability}", f"durability: {self.durability}"]
                + dur("deadline", self.deadline) + dur("lifespan", self.lifespan)
                + [f"liveliness: {self.liveliness}"]
                + dur("liveliness_lease_duration", self.liveliness_lease_duration)
                + [f"avoid_ros_namespace_conventions: {'true' if self.avoid_ros_namespace_conventions else 'false'}"])


#: QoS of every recorded topic: reliable, volatile, keep last 10 (what the swarm's nodes offer)
DEFAULT_QOS = QosProfile()


def qos_yaml(profiles: list[QosProfile]) -> str:
    """``offered_qos_profiles`` text: a YAML block sequence as yaml-cpp's Dump writes it."""
    out = []
    for p in profiles:
        lines = p.yaml_lines()
        out.append("- " + lines[0])
        out += ["  " + line for line in lines[1:]]
    return "\n".join(out)


def parse_qos_yaml(text: str) -> list[QosProfile]:
    """Read ``offered_qos_profiles`` (string enums, or the numeric ones of older bags)."""
    import yaml
    if not text.strip():
        return []
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise DataError(f"offered_qos_profiles: not YAML ({exc})".replace("\n", " ")) from None
    if not isinstance(data, list):
        raise DataError("offered_qos_profiles: expected a YAML list of profiles")

    def enum(val: Any, old: dict[int, str]) -> str:
        return old.get(val, "unknown") if isinstance(val, int) else str(val)

    def dur(val: Any) -> tuple[int, int]:
        if isinstance(val, Mapping):
            return int(val.get("sec", 0)), int(val.get("nsec", 0))
        return DURATION_INFINITE

    out = []
    for p in data:
        if not isinstance(p, Mapping):
            raise DataError("offered_qos_profiles: a profile is not a mapping")
        out.append(QosProfile(
            history=enum(p.get("history", "keep_last"), _OLD_HISTORY),
            depth=int(p.get("depth", 10)),
            reliability=enum(p.get("reliability", "reliable"), _OLD_RELIABILITY),
            durability=enum(p.get("durability", "volatile"), _OLD_DURABILITY),
            deadline=dur(p.get("deadline")), lifespan=dur(p.get("lifespan")),
            liveliness=enum(p.get("liveliness", "automatic"), _OLD_LIVELINESS),
            liveliness_lease_duration=dur(p.get("liveliness_lease_duration")),
            avoid_ros_namespace_conventions=bool(p.get("avoid_ros_namespace_conventions", False))))
    return out


def encode_metadata(values: Mapping[str, Any]) -> dict[str, str]:
    """A mapping -> MCAP metadata (str -> str), each value as JSON text."""
    from ..jsonable import to_jsonable
    return {str(k): json.dumps(to_jsonable(v)) for k, v in values.items()}


def decode_metadata(record: Mapping[str, str]) -> dict[str, Any]:
    """Inverse of :func:`encode_metadata` (a value that is not JSON stays text)."""
    out: dict[str, Any] = {}
    for k, v in record.items():
        try:
            out[k] = json.loads(v)
        except ValueError:
            out[k] = v
    return out


class _UnbufferedFile:
    """A file whose every write reaches the OS at once (survives SIGKILL of the writer).

    The mcap Writer buffers a chunk in memory and writes it whole, so this costs a few
    system calls per chunk. Deliberately not an ``io.RawIOBase``: the Writer would wrap
    that in a BufferedWriter, which is what must not hold a finished chunk back.
    """

    def __init__(self, path: Path):
        self._fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        self._pos = 0

    def write(self, data) -> int:  # type: ignore[override]
        view = memoryview(data)
        while view:
            n = os.write(self._fd, view)
            view = view[n:]
            self._pos += n
        return len(data)

    def tell(self) -> int:
        return self._pos

    def flush(self) -> None:
        pass

    def fsync(self) -> None:
        if self._fd >= 0:
            os.fsync(self._fd)

    def close(self) -> None:
        if self._fd >= 0:
            os.close(self._fd)
            self._fd = -1


class BagWriter:
    """Write a rosbag2-style MCAP file from pre-serialized CDR messages.

    Parameters
    ----------
    path : the ``.mcap`` file (created or truncated; written in place, see module doc)
    chunk_size : bytes of uncompressed messages per chunk
    compression : ``"zstd"`` (rosbag2's default), ``"lz4"`` or ``"none"``
    flush_interval : wall seconds after which an open chunk is closed anyway (0: never)

    Use as a context manager, or call :meth:`finish` (safe to call twice)::

        with BagWriter("run.mcap") as bag:
            bag.add_topic("/swarm/com", "nav_msgs/msg/Odometry")
            bag.write("/swarm/com", cdr_bytes, log_time_ns)
    """

    def __init__(self, path: str | Path, *, chunk_size: int = DEFAULT_CHUNK_SIZE,
                 compression: str = "zstd", flush_interval: float = 1.0,
                 library: str | None = None):
        from mcap.writer import CompressionType, Writer
        from .. import __version__
        kinds = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4,
                 "none": CompressionType.NONE}
        if compression not in kinds:
            raise ValueError(f"invalid compression={compression!r}: must be one of {', '.join(kinds)}")
        if chunk_size < 1024:
            raise ValueError(f"invalid chunk_size={chunk_size!r}: must be >= 1024 bytes")
        self.path, self.directory = bag_target(path)
        try:
            if self.directory is not None:
                self.directory.mkdir(parents=False, exist_ok=True)
            self._file = _UnbufferedFile(self.path)
        except OSError as exc:
            raise DataError(f"bag {str(self.path)!r}: cannot write ({exc.strerror})") from None
        self._writer = Writer(self._file, chunk_size=chunk_size,
                              compression=kinds[compression])
        self._writer.start(profile=ROS2_PROFILE, library=library or f"swarmdelay {__version__}")
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._types: dict[str, str] = {}
        self._seq: dict[int, int] = {}
        self._qos: dict[str, list[QosProfile]] = {}
        self._time_range: list[int] | None = None  # [first, last] log time, ns
        self._flush_interval = float(flush_interval)
        self._chunk_opened: float | None = None
        self.message_count = 0
        self.bytes_written = 0
        self._finished = False

    # ---- set-up ---------------------------------------------------------------
    def add_topic(self, topic: str, type_name: str,
                  qos: QosProfile | list[QosProfile] | None = None) -> int:
        """Register a topic (and its type's schema once); returns the channel id.

        ``qos`` is what the topic's publisher(s) offer (default :data:`DEFAULT_QOS`).
        """
        self._check_open()
        if topic in self._channels:
            if self._types[topic] != type_name:
                raise SwarmError(f"topic {topic!r} already recorded as {self._types[topic]}, "
                                 f"not {type_name}")
            return self._channels[topic]
        if not topic.startswith("/"):
            raise ValueError(f"topic {topic!r}: must be fully qualified (start with '/')")
        pkg, ns, name = rosidl.split_type(type_name)
        full = f"{pkg}/{ns}/{name}"
        if full not in self._schemas:
            self._schemas[full] = self._writer.register_schema(
                name=full, encoding="ros2msg", data=rosidl.ros2msg_schema(full).encode("utf-8"))
        profiles = qos if isinstance(qos, list) else [qos or DEFAULT_QOS]
        cid = self._writer.register_channel(
            topic=topic, message_encoding="cdr", schema_id=self._schemas[full],
            metadata={"offered_qos_profiles": qos_yaml(profiles),
                      "topic_type_hash": rosidl.type_hash(full)})
        self._channels[topic] = cid
        self._types[topic] = full
        self._qos[topic] = profiles
        self._seq[cid] = 0
        return cid

    def add_metadata(self, name: str, values: Mapping[str, Any]) -> None:
        """An MCAP metadata record (values JSON-encoded, see :func:`encode_metadata`)."""
        self._check_open()
        self._writer.add_metadata(name, encode_metadata(values))

    # ---- data -----------------------------------------------------------------
    def write(self, topic: str, data: bytes, log_time_ns: int,
              publish_time_ns: int | None = None) -> None:
        """Append one serialized message of a registered topic.

        Parameters
        ----------
        data : CDR bytes (``rclpy.serialization.serialize_message`` or
            :mod:`swarmdelay.recording.messages` ``encode_*``)
        log_time_ns : the message stamp (simulated time) in ns
        publish_time_ns : when it was sent (default: the stamp)
        """
        self._check_open()
        cid = self._channels.get(topic)
        if cid is None:
            raise SwarmError(f"topic {topic!r} was not added to the bag (add_topic first)")
        seq = self._seq[cid] = self._seq[cid] + 1
        self._writer.add_message(channel_id=cid, log_time=int(log_time_ns), data=data,
                                 publish_time=int(log_time_ns if publish_time_ns is None
                                                  else publish_time_ns), sequence=seq)
        self.message_count += 1
        self.bytes_written += len(data)
        stamp = int(log_time_ns)
        if self._time_range is None:
            self._time_range = [stamp, stamp]
        else:
            self._time_range[0] = min(self._time_range[0], stamp)
            self._time_range[1] = max(self._time_range[1], stamp)
        if self._flush_interval > 0:
            now = time.monotonic()
            if self._chunk_opened is None:
                self._chunk_opened = now
            elif now - self._chunk_opened > self._flush_interval:
                self.flush()

    def flush(self) -> None:
        """Close the chunk in progress so it is on disk (compression works per chunk)."""
        self._check_open()
        self._writer.flush()
        self._chunk_opened = None

    # ---- end ------------------------------------------------------------------
    def finish(self) -> None:
        """Write rosbag2's metadata record, the last chunk, the summary and the footer, and
        close; in the directory form then ``metadata.yaml``. Idempotent."""
        if self._finished:
            return
        self._finished = True
        import yaml
        info = self.rosbag2_metadata()
        try:
            self._writer.add_metadata(ROSBAG2_RECORD, {ROSBAG2_RECORD_KEY: yaml.safe_dump(
                info, sort_keys=False, default_flow_style=False)})
            self._writer.finish()
        finally:
            self._file.close()
        if self.directory is not None:
            tmp = self.directory / (METADATA_FILE + ".tmp")
            tmp.write_text(yaml.safe_dump({"rosbag2_bagfile_information": info},
                                          sort_keys=False, default_flow_style=False))
            tmp.replace(self.directory / METADATA_FILE)

    def rosbag2_metadata(self) -> dict[str, Any]:
        """rosbag2's bag metadata (version 9) of what was written so far, as a mapping."""
        import yaml
        start, end = self._time_range or (0, 0)
        counts = {topic: self._seq[cid] for topic, cid in self._channels.items()}
        def span() -> dict[str, Any]:  # fresh dicts each time: no YAML anchors
            return {"starting_time": {"nanoseconds_since_epoch": start},
                    "duration": {"nanoseconds": end - start}}
        return {
            "version": ROSBAG2_VERSION, "storage_identifier": "mcap",
            "duration": span()["duration"], "starting_time": span()["starting_time"],
            "message_count": self.message_count,
            "topics_with_message_count": [
                {"topic_metadata": {"name": topic, "type": self._types[topic],
                                    "serialization_format": "cdr",
                                    "offered_qos_profiles": yaml.safe_load(qos_yaml(self._qos[topic])),
                                    "type_description_hash": rosidl.type_hash(self._types[topic])},
                 "message_count": counts[topic]} for topic in self._channels],
            "compression_format": "", "compression_mode": "",
            "relative_file_paths": [self.path.name],
            "files": [{"path": self.path.name, **span(), "message_count": self.message_count}],
            "custom_data": {}, "ros_distro": ROS_DISTRO,
        }

    close = finish

    @property
    def finished(self) -> bool:
        return self._finished

    @property
    def topics(self) -> dict[str, str]:
        """topic -> type of every registered channel."""
        return dict(self._types)

    def _check_open(self) -> None:
        if self._finished:
            raise SwarmError(f"bag {str(self.path)!r} is already finished")

    def __enter__(self) -> "BagWriter":
        return self

    def __exit__(self, *exc) -> None:
        self.finish()
