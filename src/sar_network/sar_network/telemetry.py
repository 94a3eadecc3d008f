"""The stand-in video/telemetry stream: its schedule in sim time and its payload (pure, no rclpy).

Frame ``seq`` is stamped ``seq * period`` of sim time, so the ground can count what it should
have received in any span from the rate alone. Payload: little-endian uint64 ``seq``, int64
stamp (ns), then zeros up to the configured size.
"""

from __future__ import annotations

import math
import struct

from sar_core.errors import ConfigError

TOPIC = "telemetry"
"""Topic of the stream at the ground (std_msgs/UInt8MultiArray, best effort)."""
HEADER = struct.Struct("<Qq")
NS_PER_S = 1_000_000_000


def encode_frame(seq: int, stamp_ns: int, size_bytes: int) -> bytes:
    if size_bytes < HEADER.size:
        raise ConfigError("telemetry_size_bytes", size_bytes, f"at least {HEADER.size} bytes")
    return HEADER.pack(seq, stamp_ns) + bytes(size_bytes - HEADER.size)


def decode_frame(data: bytes) -> tuple[int, int]:
    """(seq, stamp_ns) of a frame; ConfigError when it is too short to carry them."""
    if len(data) < HEADER.size:
        raise ConfigError("telemetry.data", f"{len(data)} bytes", f"at least {HEADER.size} bytes")
    seq, stamp_ns = HEADER.unpack_from(bytes(data[:HEADER.size]))
    return int(seq), int(stamp_ns)


# A serialized std_msgs/UInt8MultiArray with an empty layout (as ``encode_frame``'s messages are):
# the CDR encapsulation (little endian), the layout (0 dimensions, data_offset), the data's length,
# then the data.
SERIALIZED_HEADER = struct.Struct("<4sIII")
CDR_LITTLE_ENDIAN = b"\x00\x01\x00\x00"


def decode_serialized_frame(data: bytes) -> tuple[int, int]:
    """(seq, stamp_ns) straight from a serialized frame message, without deserializing its bytes
    (a ground station counting hundreds a second); ConfigError for anything else."""
    if len(data) < SERIALIZED_HEADER.size + HEADER.size:
        raise ConfigError("telemetry", f"{len(data)} bytes", "a serialized frame message")
    encapsulation, dims, _offset, length = SERIALIZED_HEADER.unpack_from(data)
    if encapsulation != CDR_LITTLE_ENDIAN or dims != 0 or length < HEADER.size:
        raise ConfigError("telemetry", data[:SERIALIZED_HEADER.size].hex(),
                          "a little-endian CDR UInt8MultiArray with an empty layout and a frame")
    return decode_frame(data[SERIALIZED_HEADER.size:SERIALIZED_HEADER.size + HEADER.size])


def period_ns(rate_hz: float) -> int:
    return round(NS_PER_S / rate_hz)


class TelemetrySchedule:
    """Which frames are due by a sim time: one per ``period_ns``, from the first call on."""

    def __init__(self, rate_hz: float) -> None:
        self.period_ns = period_ns(rate_hz) if rate_hz > 0.0 else 0
        self._next_seq: int | None = None

    def restart(self) -> None:
        """The clock went back (the simulator restarted): the next call starts over at its time."""
        self._next_seq = None

    def due(self, now_ns: int) -> list[tuple[int, int]]:
        """(seq, stamp_ns) of the frames stamped up to ``now_ns`` not given yet, each once (a time
        before the last one given yields none)."""
        if self.period_ns == 0:
            return []
        if self._next_seq is None:
            self._next_seq = math.ceil(now_ns / self.period_ns)
        last = now_ns // self.period_ns
        frames = [(seq, seq * self.period_ns) for seq in range(self._next_seq, last + 1)]
        self._next_seq = max(self._next_seq, last + 1)
        return frames
