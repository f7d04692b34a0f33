"""A minimal CDR (XCDR1, little endian) writer and reader for the swarm's fixed message layouts.

ROS 2 Jazzy with Fast DDS serializes messages as plain CDR: a 4-byte encapsulation header
``00 01 00 00`` (CDR_LE), then the fields in declaration order, each primitive aligned to
its own size (8 for float64) counted from the end of the encapsulation header; strings as
uint32 length (including the terminating NUL), the bytes and the NUL; sequences as a uint32
count followed by the elements; fixed arrays without a count.

This module knows nothing about ROS (no rclpy): the recorder uses it to build messages
straight from numpy buffers and the reader to decode them without a type system. The
results are checked against ``rclpy.serialization`` and the independent ``mcap_ros2``
decoder in the tests.
"""
from __future__ import annotations

import struct

import numpy as np

from ..errors import DataError

#: encapsulation header of plain little-endian CDR (what rmw_fastrtps writes)
CDR_LE = b"\x00\x01\x00\x00"

_U32 = struct.Struct("<I")
_I32 = struct.Struct("<i")
_F64 = struct.Struct("<d")


class CdrWriter:
    """Appends CDR-encoded fields to a buffer; ``bytes()`` returns the message."""

    __slots__ = ("buf",)

    def __init__(self) -> None:
        self.buf = bytearray(CDR_LE)

    def align(self, n: int) -> None:
        pad = (-(len(self.buf) - 4)) % n
        if pad:
            self.buf += b"\x00" * pad

    def u8(self, v: int) -> None:
        self.buf.append(v & 0xFF)

    def boolean(self, v: bool) -> None:
        self.buf.append(1 if v else 0)

    def u32(self, v: int) -> None:
        self.align(4)
        self.buf += _U32.pack(v)

    def i32(self, v: int) -> None:
        self.align(4)
        self.buf += _I32.pack(v)

    def f64(self, v: float) -> None:
        self.align(8)
        self.buf += _F64.pack(v)

    def f64_array(self, values: np.ndarray) -> None:
        """A fixed-size float64 array (no count), e.g. a covariance or a run of doubles."""
        self.align(8)
        self.buf += np.ascontiguousarray(values, dtype="<f8").tobytes()

    def string(self, s: str) -> None:
        raw = s.encode("utf-8")
        self.u32(len(raw) + 1)
        self.buf += raw
        self.buf.append(0)

    def u8_sequence(self, data: bytes) -> None:
        self.u32(len(data))
        self.buf += data

    def time(self, sec: int, nanosec: int) -> None:
        self.i32(sec)
        self.u32(nanosec)

    def header(self, sec: int, nanosec: int, frame_id: str) -> None:
        self.time(sec, nanosec)
        self.string(frame_id)

    def __bytes__(self) -> bytes:
        return bytes(self.buf)


class CdrReader:
    """Reads CDR fields in order from a serialized message (a DataError if it runs out)."""

    __slots__ = ("data", "pos", "what")

    def __init__(self, data: bytes, what: str = "message") -> None:
        if len(data) < 4 or data[0] != 0 or data[1] != 1:
            raise DataError(f"{what}: not little-endian plain CDR "
                            f"(encapsulation {bytes(data[:4]).hex() or 'missing'})")
        self.data = memoryview(data)
        self.pos = 4
        self.what = what

    def _need(self, n: int) -> None:
        if self.pos + n > len(self.data):
            raise DataError(f"{self.what}: truncated CDR ({len(self.data)} bytes, "
                            f"needed {self.pos + n})")

    def align(self, n: int) -> None:
        self.pos += (-(self.pos - 4)) % n

    def u8(self) -> int:
        self._need(1)
        v = self.data[self.pos]
        self.pos += 1
        return v

    def boolean(self) -> bool:
        return self.u8() != 0

    def u32(self) -> int:
        self.align(4)
        self._need(4)
        v = _U32.unpack_from(self.data, self.pos)[0]
        self.pos += 4
        return v

    def i32(self) -> int:
        self.align(4)
        self._need(4)
        v = _I32.unpack_from(self.data, self.pos)[0]
        self.pos += 4
        return v

    def f64(self) -> float:
        self.align(8)
        self._need(8)
        v = _F64.unpack_from(self.data, self.pos)[0]
        self.pos += 8
        return v

    def f64_array(self, n: int) -> np.ndarray:
        self.align(8)
        self._need(8 * n)
        out = np.frombuffer(self.data, dtype="<f8", count=n, offset=self.pos).copy()
        self.pos += 8 * n
        return out

    def string(self) -> str:
        n = self.u32()
        self._need(n)
        raw = bytes(self.data[self.pos:self.pos + max(n - 1, 0)])
        self.pos += n
        return raw.decode("utf-8", errors="replace")

    def u8_sequence(self) -> memoryview:
        n = self.u32()
        self._need(n)
        out = self.data[self.pos:self.pos + n]
        self.pos += n
        return out

    def time(self) -> tuple[int, int]:
        return self.i32(), self.u32()

    def header(self) -> tuple[int, int, str]:
        sec, nsec = self.time()
        return sec, nsec, self.string()
