"""The mission log: every message the ground base saw, in order, replayable.

A file of records, each a 4-byte little-endian length and a msgpack array
``[unix_time_received, key, payload]``. Appending never rewrites what is there, and a
record cut short by a crash is ignored on reading (the rest of the file stays usable).
"""

from __future__ import annotations

import struct
import threading
from collections.abc import Iterator
from pathlib import Path

import msgspec

_HEADER = struct.Struct("<I")
_encoder = msgspec.msgpack.Encoder()
_decoder = msgspec.msgpack.Decoder(tuple[float, str, bytes])


class MissionLog:
    """Append-only writer; ``write`` is thread-safe (Zenoh calls it on its threads)."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = open(self.path, "ab")  # noqa: SIM115 - closed by close()
        self._lock = threading.Lock()
        self.records = 0

    def write(self, t: float, key: str, payload: bytes) -> None:
        body = _encoder.encode((t, key, payload))
        with self._lock:
            if self._file.closed:
                return
            self._file.write(_HEADER.pack(len(body)) + body)
            self.records += 1

    def flush(self) -> None:
        with self._lock:
            if not self._file.closed:
                self._file.flush()

    def close(self) -> None:
        with self._lock:
            self._file.close()


def read(path: str | Path) -> Iterator[tuple[float, str, bytes]]:
    """The records of a mission log, oldest first; stops at a truncated or corrupt tail."""
    data = Path(path).read_bytes()
    at = 0
    while at + _HEADER.size <= len(data):
        (size,) = _HEADER.unpack_from(data, at)
        body = data[at + _HEADER.size : at + _HEADER.size + size]
        if len(body) < size:
            return
        try:
            yield _decoder.decode(body)
        except (msgspec.DecodeError, msgspec.ValidationError):
            return
        at += _HEADER.size + size
