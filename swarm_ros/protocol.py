"""Wire format of the emulation's internal topics (pure: bytes and numpy, no rclpy).

Every internal message is a ``std_msgs/msg/UInt8MultiArray`` whose ``data`` is a 32-byte
header followed by a payload of little-endian float64 arrays (and packed bits)::

    magic "SWD1" | run_id u32 | step i64 | stage i32 | group i32 | kind i32 | count i32

``run_id`` is drawn by the launcher for each run; a message with another run id (a stray
publisher in the same ROS domain) is rejected, as is one whose length does not match
its kind and count, or whose numbers are not finite.

=================  ======================  ==============================================
kind               direction               payload
=================  ======================  ==============================================
``UP``             agent group -> network  (count, 4) x, y, vx, vy of the group's agents
                                           at (step, stage); stage 0 is the grid state
``TABLES``         network -> all groups   r(t - tau) (N, 2) and r(t) (N, 2) at the stage
                                           time: the two versions of every sender; then
                                           N bytes: 1 = sender still delivered (0 once
                                           dropped by ``lost_agent_policy="drop"``)
``DOWN_BITS``      network -> group        the branches h_ij (count, N) packed 8 per byte
                                           (sharp H: 1 = delivered delayed)
``DOWN_WEIGHTS``   network -> group        h_ij (count, N) float64 (smooth H)
``DOWN_POSITIONS`` network -> group        x_ij (count, N, 2): the delivered positions
                                           themselves
``DOWN_SUMS``      network -> group        (count, 4): the coupling sums A_i, P_i of the
                                           group's receivers, computed by the network
                                           with the run's kernel (O(N) per stage for the
                                           whole swarm; no TABLES needed)
``STATE``          network -> monitor      (N, 4) grid state at ``step``, the fraction of
                                           pairs delivered delayed, then the N-byte mask
                                           of agents still in the run
``NETSTATS``       network -> monitor      3 float64: delayed fraction, mean delay, loss
                                           rate of ``step`` (network models only; sent
                                           just before that step's STATE)
``ACK``            monitor -> network      none: the monitor has the states up to step
``STOP``           network -> all          none: the run is over (``stage`` = exit code)
``BUNDLE``         network -> group(s)     ``count`` whole messages of the kinds above
                                           (TABLES, DOWN_*), each preceded by its length
                                           (u32): what one group (or, on the tables
                                           topic, every group) gets for several stages
=================  ======================  ==============================================

UP messages of stage s may carry, after the (count, 4) state, the positions (count, 2) of
the next stages s+1 .. s+k whose positions do not depend on a delivery not yet absorbed
(:func:`stages_ahead`; heun: stage 1's position is r + dt v, known at stage 0). The
network then delivers stages s .. s+k in one BUNDLE: one round trip per step for heun
instead of two, two for rk4 instead of four, the same numbers.

With few agent groups (:func:`embeds_tables`) each group's BUNDLE carries the TABLES
itself (one message per group and stage round instead of two); with many, TABLES go out
once on the broadcast topic and each agent process subscribes once for all its nodes.

TABLES (broadcast once per stage) with DOWN_BITS/DOWN_WEIGHTS (one per group) carry, for
each receiver i and sender j, which version of j's position the network delivers:
x_ij = h_ij r_j(t - tau) + (1 - h_ij) r_j(t). It is an exact encoding of the delivered
positions, 13 times smaller than DOWN_POSITIONS for N = 150 in one group, and with one
node per agent it keeps a stage at ~N (32 + N/8) bytes instead of 32 N^2 (which overran
Fast DDS's shared-memory segments at N = 150). The receiving agent evaluates x_ij and
nothing else; r(t) also serves the (never delayed) short-range repulsion.
"""
from __future__ import annotations

import struct
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

MAGIC = b"SWD1"
HEADER = struct.Struct("<4sIqiiii")
HEADER_SIZE = HEADER.size  # 32

UP, DOWN_BITS, DOWN_WEIGHTS, DOWN_POSITIONS, STATE, ACK, STOP, TABLES = 1, 2, 3, 4, 5, 6, 7, 8
NETSTATS = 9
DOWN_SUMS = 10
BUNDLE = 11
KIND_NAMES = {UP: "UP", DOWN_BITS: "DOWN_BITS", DOWN_WEIGHTS: "DOWN_WEIGHTS",
              DOWN_POSITIONS: "DOWN_POSITIONS", STATE: "STATE", ACK: "ACK", STOP: "STOP",
              TABLES: "TABLES", NETSTATS: "NETSTATS", DOWN_SUMS: "DOWN_SUMS", BUNDLE: "BUNDLE"}

#: At most this many agent groups get the sender tables inside their own delivery (one
#: copy per group); more share one broadcast (33 N bytes per stage whatever the count).
EMBED_TABLES_MAX_GROUPS = 8


def embeds_tables(n_groups: int) -> bool:
    """Whether the network puts the sender tables into each group's delivery bundle."""
    return n_groups <= EMBED_TABLES_MAX_GROUPS


def tables_mode(delivery: str, per_pair_model: bool, n_groups: int) -> str:
    """How the sender tables travel: "none" (delivery "sums", unless a per-pair network
    model delivers positions), "embedded" in each group's bundle, or "broadcast"."""
    if delivery == "sums" and not per_pair_model:
        return "none"
    return "embedded" if embeds_tables(n_groups) else "broadcast"


@lru_cache(maxsize=64)
def stages_ahead(a, s0: int) -> int:
    """Last stage whose position an agent can compute at stage ``s0`` of a step of the
    explicit method with Butcher matrix ``a`` (a tuple of tuples; the deliveries of
    stages < s0 absorbed).

    Stage s's position is ``r + dt sum_l a_sl v_l`` and ``v_l = v + dt sum_k a_lk f_k``
    needs the accelerations f_k, i.e. the deliveries of stages k: so s is computable when
    every l with ``a_sl != 0`` has ``a_lk = 0`` for all k >= s0.
    """
    last = s0
    for s in range(s0 + 1, len(a)):
        ok = all(all(c == 0.0 or k < s0 for k, c in enumerate(a[l]))
                 for l, coef in enumerate(a[s]) if coef != 0.0)
        if not ok:
            break
        last = s
    return last


class ProtocolError(ValueError):
    """A message that is not a valid message of this run (reason in the text)."""


@dataclass(frozen=True)
class Header:
    run_id: int
    step: int
    stage: int
    group: int
    kind: int
    count: int


def _header(run_id, step, stage, group, kind, count) -> bytes:
    return HEADER.pack(MAGIC, run_id, step, stage, group, kind, count)


def _f64(*arrays: np.ndarray) -> bytes:
    return b"".join(np.ascontiguousarray(a, dtype="<f8").tobytes() for a in arrays)


def encode_up(run_id: int, step: int, stage: int, group: int, r: np.ndarray, v: np.ndarray,
              ahead=()) -> bytes:
    """UP of stage ``stage``: the (G, 4) state, then the positions (G, 2) of the following
    stages listed in ``ahead`` (see :func:`stages_ahead`)."""
    state = np.concatenate([r, v], axis=1)  # (G, 4)
    return _header(run_id, step, stage, group, UP, len(r)) + _f64(state, *ahead)


def encode_bundle(run_id: int, step: int, stage: int, group: int, parts) -> bytes:
    """One message carrying whole messages ``parts`` (bytes), in order."""
    body = b"".join(struct.pack("<I", len(p)) + p for p in parts)
    return _header(run_id, step, stage, group, BUNDLE, len(parts)) + body


def decode_bundle(data, h: Header) -> list:
    """The parts (memoryviews) of a BUNDLE; a part may not be a bundle itself."""
    buf = memoryview(data)[HEADER_SIZE:]
    parts, pos = [], 0
    for _ in range(h.count):
        if pos + 4 > len(buf):
            raise ProtocolError(f"BUNDLE of {h.count} parts ends after {len(parts)}")
        n, = struct.unpack_from("<I", buf, pos)
        if pos + 4 + n > len(buf):
            raise ProtocolError(f"BUNDLE part of {n} bytes exceeds the message")
        part = buf[pos + 4:pos + 4 + n]
        if len(part) >= HEADER_SIZE and HEADER.unpack_from(part)[5] == BUNDLE:
            raise ProtocolError("BUNDLE inside a BUNDLE")
        parts.append(part)
        pos += 4 + n
    if pos != len(buf):
        raise ProtocolError(f"BUNDLE with {len(buf) - pos} bytes after its {h.count} parts")
    return parts


def _mask(active: np.ndarray | None, n: int) -> bytes:
    return (np.ones(n, np.uint8) if active is None else np.asarray(active, dtype=np.uint8)).tobytes()


def encode_tables(run_id: int, step: int, stage: int, r_delayed: np.ndarray,
                  r_now: np.ndarray, active: np.ndarray | None = None) -> bytes:
    n = len(r_now)
    return _header(run_id, step, stage, -1, TABLES, n) + _f64(r_delayed, r_now) + _mask(active, n)


def encode_down(run_id: int, step: int, stage: int, group: int, h: np.ndarray, sharp: bool) -> bytes:
    g = h.shape[0]
    if sharp:
        return _header(run_id, step, stage, group, DOWN_BITS, g) + np.packbits(h > 0.0).tobytes()
    return _header(run_id, step, stage, group, DOWN_WEIGHTS, g) + _f64(h)


def encode_down_positions(run_id: int, step: int, stage: int, group: int, x: np.ndarray) -> bytes:
    return _header(run_id, step, stage, group, DOWN_POSITIONS, x.shape[0]) + _f64(x)


def encode_down_sums(run_id: int, step: int, stage: int, group: int, attr: np.ndarray,
                     rep: np.ndarray) -> bytes:
    return _header(run_id, step, stage, group, DOWN_SUMS, attr.shape[0]) + _f64(
        np.concatenate([attr, rep], axis=1))


def encode_state(run_id: int, step: int, r: np.ndarray, v: np.ndarray, delayed_fraction: float,
                 active: np.ndarray | None = None) -> bytes:
    return (_header(run_id, step, 0, -1, STATE, len(r))
            + _f64(np.concatenate([r, v], axis=1), np.array([delayed_fraction])) + _mask(active, len(r)))


def encode_netstats(run_id: int, step: int, delayed_fraction: float, mean_delay: float,
                    loss_rate: float) -> bytes:
    return (_header(run_id, step, 0, -1, NETSTATS, 0)
            + _f64(np.array([delayed_fraction, mean_delay, loss_rate])))


def encode_control(run_id: int, kind: int, step: int, stage: int = 0, group: int = -1) -> bytes:
    return _header(run_id, step, stage, group, kind, 0)


def decode_header(data, run_id: int | None = None) -> Header:
    """Parse and check the header of ``data`` (bytes-like)."""
    buf = memoryview(data)
    if len(buf) < HEADER_SIZE:
        raise ProtocolError(f"message of {len(buf)} bytes is shorter than the {HEADER_SIZE}-byte header")
    magic, rid, step, stage, group, kind, count = HEADER.unpack_from(buf)
    if magic != MAGIC:
        raise ProtocolError(f"bad magic {magic!r}: not a swarmdelay message")
    if run_id is not None and rid != run_id:
        raise ProtocolError(f"run id {rid} is not this run's ({run_id})")
    if kind not in KIND_NAMES:
        raise ProtocolError(f"unknown message kind {kind}")
    if count < 0:
        raise ProtocolError(f"negative count {count}")
    return Header(rid, step, stage, group, kind, count)


def _payload(data, h: Header, expected: int) -> np.ndarray:
    buf = memoryview(data)[HEADER_SIZE:]
    if len(buf) != expected:
        raise ProtocolError(f"{KIND_NAMES[h.kind]} from group {h.group} with count {h.count}: "
                            f"payload of {len(buf)} bytes, expected {expected}")
    return np.frombuffer(buf, dtype=np.uint8)


def _finite(a: np.ndarray, what: str) -> np.ndarray:
    if not np.isfinite(a).all():
        raise ProtocolError(f"{what} holds NaN or inf")
    return a


def decode_up(data, h: Header, ahead: int = 0):
    """(r, v), each (count, 2), of an UP message; with ``ahead`` = k > 0, (r, v, positions
    (k, count, 2) of the next k stages)."""
    raw = _payload(data, h, (32 + 16 * ahead) * h.count)
    f = _finite(raw.view("<f8"), f"UP from group {h.group}")
    state = f[:4 * h.count].reshape(h.count, 4)
    if not ahead:
        return state[:, :2], state[:, 2:]
    return state[:, :2], state[:, 2:], f[4 * h.count:].reshape(ahead, h.count, 2)


def _decode_mask(raw: np.ndarray) -> np.ndarray:
    if raw.size and raw.max() > 1:
        raise ProtocolError("sender mask holds values other than 0 and 1")
    return raw


def decode_tables(data, h: Header, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(r_delayed (N, 2), r_now (N, 2), active (N,) uint8) of a TABLES message."""
    if h.count != n:
        raise ProtocolError(f"TABLES for {h.count} senders, the run has {n}")
    raw = _payload(data, h, 33 * n)
    t = raw[:32 * n].view("<f8")
    return (_finite(t[:2 * n].reshape(n, 2), "delayed positions"),
            _finite(t[2 * n:].reshape(n, 2), "positions"), _decode_mask(raw[32 * n:]))


def decode_down(data, h: Header, n: int):
    """Delivery for ``h.count`` receivers from ``n`` senders.

    Returns ``("branches", h (count, N))``, ``("positions", x (count, N, 2))`` or
    ``("sums", attr (count, 2), rep (count, 2))``.
    """
    g = h.count
    if h.kind == DOWN_SUMS:
        s = _finite(_payload(data, h, 32 * g).view("<f8").reshape(g, 4), "coupling sums")
        return ("sums", s[:, :2], s[:, 2:])
    if h.kind == DOWN_POSITIONS:
        x = _payload(data, h, 16 * g * n).view("<f8").reshape(g, n, 2)
        return ("positions", _finite(x, "delivered positions"))
    if h.kind == DOWN_BITS:
        raw = _payload(data, h, (g * n + 7) // 8)
        return ("branches", np.unpackbits(raw, count=g * n).reshape(g, n).astype(np.float64))
    if h.kind == DOWN_WEIGHTS:
        hb = _payload(data, h, 8 * g * n).view("<f8").reshape(g, n)
        return ("branches", _finite(hb, "branches"))
    raise ProtocolError(f"{KIND_NAMES[h.kind]} is not a delivery")


def decode_state(data, h: Header):
    """(r, v, delayed_fraction, active mask) of a STATE message."""
    n = h.count
    raw = _payload(data, h, 33 * n + 8)
    f = raw[:32 * n + 8].view("<f8")
    state = _finite(f[:4 * n].reshape(n, 4), "STATE")
    return state[:, :2], state[:, 2:], float(f[-1]), _decode_mask(raw[32 * n + 8:])


def decode_netstats(data, h: Header) -> tuple[float, float, float]:
    """(delayed fraction, mean delay, loss rate) of a NETSTATS message (the mean delay is
    NaN when every message of the step was lost)."""
    f = _payload(data, h, 24).view("<f8")
    if not (np.isfinite(f[0]) and np.isfinite(f[2])):
        raise ProtocolError("NETSTATS holds NaN or inf fractions")
    return float(f[0]), float(f[1]), float(f[2])


# ---- the std_msgs/msg/UInt8MultiArray envelope ------------------------------------------
# CDR (little endian): encapsulation 00 01 00 00, layout.dim length 0 (u32),
# layout.data_offset 0 (u32), data length (u32), data bytes. Building it by hand lets nodes
# publish pre-serialized bytes and read raw subscriptions without a message object.
_CDR_PREFIX = b"\x00\x01\x00\x00" + b"\x00\x00\x00\x00" + b"\x00\x00\x00\x00"
CDR_OVERHEAD = 16


def wrap_cdr(payload: bytes) -> bytes:
    """Serialized UInt8MultiArray (empty layout) carrying ``payload``."""
    return _CDR_PREFIX + struct.pack("<I", len(payload)) + payload


def unwrap_cdr(raw) -> memoryview:
    """The ``data`` of a serialized UInt8MultiArray (raises ProtocolError if it is not one
    with an empty layout, as every swarmdelay message is)."""
    buf = memoryview(raw)
    if len(buf) < CDR_OVERHEAD or bytes(buf[:4]) not in (b"\x00\x01\x00\x00", b"\x00\x01\x00\x01"):
        raise ProtocolError("not a little-endian CDR UInt8MultiArray")
    n_dim, = struct.unpack_from("<I", buf, 4)
    if n_dim != 0:
        raise ProtocolError(f"UInt8MultiArray with {n_dim} layout dims is not a swarmdelay message")
    length, = struct.unpack_from("<I", buf, 12)
    if CDR_OVERHEAD + length > len(buf):
        raise ProtocolError(f"CDR data length {length} exceeds the message ({len(buf)} bytes)")
    return buf[CDR_OVERHEAD:CDR_OVERHEAD + length]
