"""The mission log: every message the ground base saw, in order, replayable.

A file of records, each a 4-byte little-endian length and a msgpack array
``[unix_time_received, key, payload]``. Appending never rewrites what is there, and a
record cut short by a crash is ignored on reading (the rest of the file stays usable).

A write error (a full disk, a pulled USB stick) never stops the mission: the log logs one
warning, stops writing (what is on disk stays readable: at most its last record is cut
short) and counts every record it could not keep (``lost``, ``error``), so the ground base
can say what the recording lacks.
"""

from __future__ import annotations

import logging
import struct
import threading
from collections.abc import Iterator
from pathlib import Path

import msgspec

log = logging.getLogger("fmon.groundbase")
_HEADER = struct.Struct("<I")
_encoder = msgspec.msgpack.Encoder()
_decoder = msgspec.msgpack.Decoder(tuple[float, str, bytes])


class MissionLog:
    """Append-only writer; ``write`` is thread-safe (Zenoh calls it on its threads)."""

    def __init__(self, path: str | Path, mode: str = "ab") -> None:
        """``mode``: "ab" appends, "xb" refuses an existing file (``FileExistsError``),
        "wb" replaces it."""
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = open(self.path, mode)  # noqa: SIM115 - closed by close()
        self._lock = threading.Lock()
        self.records = 0  #: records handed to the file
        self.lost = 0  #: records not kept after a write error
        self.error: str | None = None  #: the write error, once there was one
        self._buffered = 0  #: records written since the last successful flush

    def write(self, t: float, key: str, payload: bytes) -> None:
        body = _encoder.encode((t, key, payload))
        with self._lock:
            if self.error is not None:
                self.lost += 1
                return
            if self._file.closed:
                return
            try:
                self._file.write(_HEADER.pack(len(body)) + body)
            except OSError as err:
                self._fail(err, 1)
                return
            self.records += 1
            self._buffered += 1

    def flush(self) -> None:
        with self._lock:
            if self.error is None and not self._file.closed:
                try:
                    self._file.flush()
                    self._buffered = 0
                except OSError as err:
                    self._fail(err, 0)

    def _fail(self, err: OSError, not_written: int) -> None:
        """Stop writing for good; what was buffered and not flushed counts as lost."""
        self.error = err.strerror or str(err)
        self.lost += not_written + self._buffered
        self.records -= self._buffered
        log.warning("mission log %s: %s; recording stops here, the mission flies on",
                    self.path, self.error)  # fmt: skip

    def close(self) -> None:
        with self._lock:
            try:
                self._file.close()
            except OSError as err:
                if self.error is None:
                    self._fail(err, 0)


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
