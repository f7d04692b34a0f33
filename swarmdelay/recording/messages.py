"""Core arrays <-> the standard messages of the topic contract (:mod:`swarmdelay.recording.topics`).

Two families, one per side of the wire (message objects built with the ROS interface
packages are in :mod:`swarm_monitor.rosmsgs`):

* ``encode_*``  numpy arrays -> serialized CDR bytes, built straight from numpy buffers
  without rclpy. This is the recorder's fast path (a PoseArray of 150 poses costs ~10 us
  instead of ~8 ms through message objects) and what ``Publisher.publish(bytes)`` accepts.
* ``decode_*``  serialized CDR bytes -> numpy arrays, without rclpy; ``*_from_msg`` does the
  same from any decoded message object with the standard field names (``mcap_ros2``'s
  dynamic messages, or rclpy's).

Stamps
------
A simulated time ``t`` (time units, float) becomes ``builtin_interfaces/Time`` through its
integer nanoseconds ``ns = round(t * 1e9)`` (round half to even; exact for |t| < 9e6 where
``t * 1e9`` is an integer-representable double), ``sec, nanosec = divmod(ns, 10**9)``, so
nanosec is always in [0, 1e9) and negative times keep a negative ``sec``. The inverse is
``t = ns * 1e-9``; :func:`snap_times` puts times back on the step grid ``k * dt``.

Layouts (see :mod:`swarmdelay.recording.topics`)
-----------------------------------------
``/swarm/states`` PointCloud2, height 1, width N, one 48-byte point per agent with float64
x, y, z=0, vx, vy and uint32 id; ``/swarm/com`` Odometry with R in pose.pose.position,
R' in twist.twist.linear and the delayed fraction in ``pose.covariance[0]``;
``/swarm/poses`` PoseArray (heading = velocity direction, a rotation about z);
``/swarm/poincare`` PointStamped (the CoM velocity at a section crossing);
``/swarm/status`` DiagnosticArray with one status whose key/values carry an
:func:`~swarmdelay.analysis.analyze_run` summary, each value JSON-encoded.
"""
from __future__ import annotations

import json
import math
from typing import Any, Mapping

import numpy as np

from ..errors import DataError
from ..jsonable import to_jsonable

from .cdr import CdrReader, CdrWriter
from .topics import FRAME_ID, STATE_FIELDS, STATE_POINT_STEP

NS_PER_S = 1_000_000_000

#: numpy dtype of one /swarm/states point, from the topic contract's field table
_PF_NUMPY = {1: "i1", 2: "u1", 3: "<i2", 4: "<u2", 5: "<i4", 6: "<u4", 7: "<f4", 8: "<f8"}
STATE_DTYPE = np.dtype({
    "names": [f[0] for f in STATE_FIELDS],
    "formats": [_PF_NUMPY[f[2]] for f in STATE_FIELDS],
    "offsets": [f[1] for f in STATE_FIELDS],
    "itemsize": STATE_POINT_STEP,
})

STATUS_NAME = "swarm_state"
STATUS_HARDWARE_ID = "swarmdelay"
DIAG_OK, DIAG_WARN = 0, 1


# ---- time -------------------------------------------------------------------------

def time_to_ns(t: float) -> int:
    """Simulated time (time units) -> integer nanoseconds, ``round(t * 1e9)``."""
    t = float(t)
    if not math.isfinite(t):
        raise ValueError(f"stamp time {t!r} is not finite")
    return int(round(t * 1e9))


def stamp_parts(t: float) -> tuple[int, int]:
    """``(sec, nanosec)`` of ``builtin_interfaces/Time`` for simulated time ``t``."""
    return divmod(time_to_ns(t), NS_PER_S)


def ns_to_time(ns: int | np.ndarray) -> float | np.ndarray:
    """Integer nanoseconds -> time units (float)."""
    return np.asarray(ns, dtype=np.int64) * 1e-9 if isinstance(ns, np.ndarray) else ns * 1e-9


def snap_times(ns: np.ndarray, dt: float, tol: float = 1e-6,
               fallback: np.ndarray | None = None) -> np.ndarray:
    """Stamps (ns) -> times on the grid ``k * dt`` when within ``tol`` of it.

    Parameters
    ----------
    ns : (M,) int64 stamps in nanoseconds
    dt : grid step (time units): the run's dt, or dt times a recording interval
    fallback : (M,) times for stamps off the grid (default ``ns * 1e-9``)

    Returns
    -------
    (M,) float times
    """
    t = np.asarray(ns, dtype=np.int64) * 1e-9
    grid = np.rint(t / dt) * dt
    return np.where(np.abs(grid - t) <= tol, grid, t if fallback is None else fallback)


def _header_stamp_ns(sec: int, nsec: int) -> int:
    return sec * NS_PER_S + nsec


# ---- encoders: arrays -> CDR bytes (no rclpy) ------------------------------------

def encode_clock(t: float) -> bytes:
    """``rosgraph_msgs/msg/Clock`` at simulated time ``t``."""
    w = CdrWriter()
    w.time(*stamp_parts(t))
    return bytes(w)


def state_points(positions: np.ndarray, velocities: np.ndarray,
                 ids: np.ndarray | None = None) -> np.ndarray:
    """(N,) structured array of /swarm/states points (padding bytes zeroed)."""
    r = np.asarray(positions, dtype=float)
    v = np.asarray(velocities, dtype=float)
    if r.ndim != 2 or r.shape[1] != 2 or v.shape != r.shape:
        raise ValueError(f"positions and velocities must both be (N, 2), got {r.shape} and {v.shape}")
    n = r.shape[0]
    pts = np.zeros(n, dtype=STATE_DTYPE)
    pts["x"], pts["y"] = r[:, 0], r[:, 1]
    pts["vx"], pts["vy"] = v[:, 0], v[:, 1]
    pts["id"] = np.arange(n, dtype=np.uint32) if ids is None else np.asarray(ids, dtype=np.uint32)
    return pts


def _write_state_cloud(w: CdrWriter, t: float, pts: np.ndarray) -> None:
    w.header(*stamp_parts(t), FRAME_ID)
    n = len(pts)
    w.u32(1)                      # height
    w.u32(n)                      # width
    w.u32(len(STATE_FIELDS))
    for name, offset, datatype, count in STATE_FIELDS:
        w.string(name)
        w.u32(offset)
        w.u8(datatype)
        w.u32(count)
    w.boolean(False)              # is_bigendian
    w.u32(STATE_POINT_STEP)
    w.u32(STATE_POINT_STEP * n)   # row_step
    w.u8_sequence(pts.tobytes())
    w.boolean(True)               # is_dense


def encode_states(t: float, positions: np.ndarray, velocities: np.ndarray,
                  ids: np.ndarray | None = None) -> bytes:
    """``sensor_msgs/msg/PointCloud2`` of the whole swarm.

    Parameters
    ----------
    t : simulated time (time units)
    positions, velocities : (N, 2)
    ids : (N,) agent indices (default 0..N-1)
    """
    w = CdrWriter()
    _write_state_cloud(w, t, state_points(positions, velocities, ids))
    return bytes(w)


def encode_com(t: float, com: np.ndarray, com_velocity: np.ndarray,
               delayed_fraction: float = float("nan")) -> bytes:
    """``nav_msgs/msg/Odometry`` of the centre of mass R (2,), its velocity R' (2,) and
    the fraction of pairs delivered delayed (``pose.covariance[0]``)."""
    w = CdrWriter()
    w.header(*stamp_parts(t), FRAME_ID)
    w.string("")                  # child_frame_id
    cov = np.zeros(36)
    cov[0] = delayed_fraction
    w.f64_array(np.array([com[0], com[1], 0.0, 0.0, 0.0, 0.0, 1.0]))
    w.f64_array(cov)
    w.f64_array(np.array([com_velocity[0], com_velocity[1], 0.0, 0.0, 0.0, 0.0]))
    w.f64_array(np.zeros(36))
    return bytes(w)


def encode_point(t: float, point: np.ndarray) -> bytes:
    """``geometry_msgs/msg/PointStamped`` of a 2-D (or 3-D) point at time ``t``."""
    p = np.zeros(3)
    p[:len(point)] = point
    w = CdrWriter()
    w.header(*stamp_parts(t), FRAME_ID)
    w.f64_array(p)
    return bytes(w)


def encode_network(t: float, delayed_fraction: float, mean_delay: float, loss_rate: float) -> bytes:
    """``geometry_msgs/msg/Vector3Stamped`` of what the network did at time ``t`` (the CDR
    layout is PointStamped's: header and three doubles); read back with :func:`decode_point`."""
    return encode_point(t, np.array([delayed_fraction, mean_delay, loss_rate], dtype=float))


def pose_rows(positions: np.ndarray, velocities: np.ndarray) -> np.ndarray:
    """(N, 7) poses ``x, y, z, qx, qy, qz, qw`` with heading = velocity direction."""
    r = np.asarray(positions, dtype=float)
    v = np.asarray(velocities, dtype=float)
    half = 0.5 * np.arctan2(v[:, 1], v[:, 0])
    out = np.zeros((len(r), 7))
    out[:, 0:2] = r
    out[:, 5] = np.sin(half)
    out[:, 6] = np.cos(half)
    return out


def encode_poses(t: float, positions: np.ndarray, velocities: np.ndarray) -> bytes:
    """``geometry_msgs/msg/PoseArray`` of the agents (for Foxglove)."""
    rows = pose_rows(positions, velocities)
    w = CdrWriter()
    w.header(*stamp_parts(t), FRAME_ID)
    w.u32(len(rows))
    w.f64_array(rows)
    return bytes(w)


def summary_key_values(summary: Mapping[str, Any]) -> list[tuple[str, str]]:
    """Flatten an :func:`~swarmdelay.analysis.analyze_run` summary to (key, JSON value)
    pairs: top-level scalars by name, ``metrics`` entries by their own name,
    ``thresholds`` entries as ``threshold/<name>``."""
    pairs: list[tuple[str, str]] = []
    for key, val in summary.items():
        if key == "metrics":
            pairs += [(k, json.dumps(to_jsonable(x))) for k, x in val.items()]
        elif key == "thresholds":
            pairs += [(f"threshold/{k}", json.dumps(to_jsonable(x))) for k, x in val.items()]
        elif key in ("state", "dynamics", "lock_period", "transient"):
            pairs.append((key, json.dumps(to_jsonable(val))))
    return pairs


def summary_from_key_values(pairs: list[tuple[str, str]]) -> dict[str, Any]:
    """Inverse of :func:`summary_key_values`."""
    out: dict[str, Any] = {"metrics": {}, "thresholds": {}}
    for key, raw in pairs:
        try:
            val = json.loads(raw)
        except ValueError:
            val = raw
        if key in ("state", "dynamics", "lock_period", "transient"):
            out[key] = val
        elif key.startswith("threshold/"):
            out["thresholds"][key[len("threshold/"):]] = val
        else:
            out["metrics"][key] = val
    return out


def _status_message(summary: Mapping[str, Any]) -> tuple[int, str]:
    level = DIAG_WARN if summary.get("dynamics") in ("unresolved", None) else DIAG_OK
    return level, f"{summary.get('state')} / {summary.get('dynamics')}"


def encode_status(t: float, summary: Mapping[str, Any]) -> bytes:
    """``diagnostic_msgs/msg/DiagnosticArray`` with one status carrying ``summary``."""
    level, text = _status_message(summary)
    w = CdrWriter()
    w.header(*stamp_parts(t), FRAME_ID)
    w.u32(1)
    w.u8(level)
    w.string(STATUS_NAME)
    w.string(text)
    w.string(STATUS_HARDWARE_ID)
    pairs = summary_key_values(summary)
    w.u32(len(pairs))
    for k, v in pairs:
        w.string(k)
        w.string(v)
    return bytes(w)


def encode_event(t: float, text: str, values: Mapping[str, Any], level: int = DIAG_WARN) -> bytes:
    """``diagnostic_msgs/msg/DiagnosticArray`` with one status announcing an event of the
    run (e.g. agents dropped); ``values`` become JSON key/values."""
    w = CdrWriter()
    w.header(*stamp_parts(t), FRAME_ID)
    w.u32(1)
    w.u8(level)
    w.string("swarm_event")
    w.string(text)
    w.string(STATUS_HARDWARE_ID)
    w.u32(len(values))
    for k, v in values.items():
        w.string(str(k))
        w.string(json.dumps(to_jsonable(v)))
    return bytes(w)


# ---- decoders: CDR bytes -> arrays (no rclpy) ------------------------------------

def decode_stamp_ns(data: bytes, what: str = "message") -> int:
    """Stamp (ns) of any message that starts with a Header or a Time (Clock)."""
    sec, nsec = CdrReader(data, what).time()
    return _header_stamp_ns(sec, nsec)


def decode_clock(data: bytes) -> int:
    """``Clock`` -> ns."""
    return decode_stamp_ns(data, "/clock")


def _points_to_arrays(raw, fields: list[tuple[str, int, int, int]], point_step: int,
                      n: int, bigendian: bool, what: str):
    names = {f[0]: f for f in fields}
    missing = [k for k in ("x", "y", "vx", "vy") if k not in names]
    if missing:
        raise DataError(f"{what}: PointCloud2 has no field(s) {', '.join(missing)}")
    order = ">" if bigendian else "<"
    sel = [k for k in ("x", "y", "vx", "vy", "id") if k in names]
    dt = np.dtype({"names": sel,
                   "formats": [order + _PF_NUMPY[names[k][2]].lstrip("<") for k in sel],
                   "offsets": [names[k][1] for k in sel], "itemsize": point_step})
    if len(raw) < n * point_step:
        raise DataError(f"{what}: PointCloud2 data has {len(raw)} bytes, expected {n * point_step}")
    pts = np.frombuffer(raw, dtype=dt, count=n)
    pos = np.stack([pts["x"], pts["y"]], axis=1).astype(float)
    vel = np.stack([pts["vx"], pts["vy"]], axis=1).astype(float)
    ids = pts["id"].astype(np.int64) if "id" in sel else np.arange(n)
    return pos, vel, ids


def decode_states(data: bytes):
    """``/swarm/states`` PointCloud2 -> (stamp ns, positions (N, 2), velocities (N, 2),
    ids (N,)). Reads the field table, so any point layout with x, y, vx, vy works."""
    r = CdrReader(data, "/swarm/states")
    sec, nsec, _ = r.header()
    height, width = r.u32(), r.u32()
    fields = []
    for _ in range(r.u32()):
        name = r.string()
        fields.append((name, r.u32(), r.u8(), r.u32()))
    bigendian = r.boolean()
    point_step = r.u32()
    r.u32()  # row_step
    raw = r.u8_sequence()
    pos, vel, ids = _points_to_arrays(raw, fields, point_step, height * width, bigendian,
                                      "/swarm/states")
    return _header_stamp_ns(sec, nsec), pos, vel, ids


def decode_com(data: bytes):
    """``/swarm/com`` Odometry -> (stamp ns, R (2,), R' (2,), delayed fraction)."""
    r = CdrReader(data, "/swarm/com")
    sec, nsec, _ = r.header()
    r.string()  # child_frame_id
    pose = r.f64_array(7)
    cov = r.f64_array(36)
    twist = r.f64_array(6)
    return _header_stamp_ns(sec, nsec), pose[:2], twist[:2], float(cov[0])


def decode_point(data: bytes):
    """PointStamped -> (stamp ns, point (3,))."""
    r = CdrReader(data, "/swarm/poincare")
    sec, nsec, _ = r.header()
    return _header_stamp_ns(sec, nsec), r.f64_array(3)


def decode_poses(data: bytes):
    """PoseArray -> (stamp ns, (N, 7) rows x, y, z, qx, qy, qz, qw)."""
    r = CdrReader(data, "/swarm/poses")
    sec, nsec, _ = r.header()
    n = r.u32()
    return _header_stamp_ns(sec, nsec), r.f64_array(7 * n).reshape(n, 7)


def decode_status(data: bytes):
    """DiagnosticArray -> (stamp ns, [dict(level, name, message, hardware_id, values)])."""
    r = CdrReader(data, "/swarm/status")
    sec, nsec, _ = r.header()
    out = []
    for _ in range(r.u32()):
        level = r.u8()
        name, message, hw = r.string(), r.string(), r.string()
        values = [(r.string(), r.string()) for _ in range(r.u32())]
        out.append({"level": level, "name": name, "message": message,
                    "hardware_id": hw, "values": values})
    return _header_stamp_ns(sec, nsec), out


# ---- decoders from message objects (mcap_ros2 dynamic messages or rclpy) ----------

def stamp_ns_from_msg(msg) -> int:
    st = msg.clock if hasattr(msg, "clock") else msg.header.stamp
    return _header_stamp_ns(int(st.sec), int(st.nanosec))


def states_from_msg(msg):
    """Decoded PointCloud2 object -> (stamp ns, positions, velocities, ids)."""
    fields = [(f.name, int(f.offset), int(f.datatype), int(f.count)) for f in msg.fields]
    raw = bytes(msg.data) if not isinstance(msg.data, (bytes, bytearray)) else msg.data
    pos, vel, ids = _points_to_arrays(raw, fields, int(msg.point_step),
                                      int(msg.height) * int(msg.width), bool(msg.is_bigendian),
                                      "PointCloud2")
    return stamp_ns_from_msg(msg), pos, vel, ids


def com_from_msg(msg):
    """Decoded Odometry object -> (stamp ns, R (2,), R' (2,), delayed fraction)."""
    p, v = msg.pose.pose.position, msg.twist.twist.linear
    return (stamp_ns_from_msg(msg), np.array([p.x, p.y]), np.array([v.x, v.y]),
            float(msg.pose.covariance[0]))


def status_from_msg(msg):
    """Decoded DiagnosticArray object -> (stamp ns, list of status dicts)."""
    out = []
    for s in msg.status:
        level = s.level[0] if isinstance(s.level, (bytes, bytearray)) else int(s.level)
        out.append({"level": level, "name": s.name, "message": s.message,
                    "hardware_id": s.hardware_id,
                    "values": [(kv.key, kv.value) for kv in s.values]})
    return stamp_ns_from_msg(msg), out
