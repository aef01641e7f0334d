"""The mission log: every message the ground base saw, in order, replayable -- an MCAP file.

MCAP (https://mcap.dev) is opened by Foxglove, the ``mcap`` CLI and its libraries in many
languages. The layout (``docs/mission-log.md``):

* one channel per Zenoh key (``fmon/<mission>/<kind>[/<uav>]``), metadata ``{"fmon":
  "wire", "kind": <kind>}``; its schema is the message type's JSON schema (``jsonschema``
  encoding, named ``fmon.<Type>``), one per kind; message encoding ``msgpack`` -- the
  payload exactly as it came off the mesh, whole maps (``mission``, ``map``, ``truth``) as
  a ``Z`` byte and zlib'd msgpack (message encoding ``msgpack+fmon-zlib``);
* log and publish time: the wall time it was received (ns since the Unix epoch);
* beside them, channels Foxglove shows on its map (``foxglove`` hook, the ground base's):
  ``/uav/<k>/location`` (``foxglove.LocationFix``) and ``/fire`` (``foxglove.GeoJSON``).

Records are written unchunked, so what ``flush`` has handed to the disk is there to read
after a crash (the summary at the end is then missing; ``read`` needs none). Appending
(a restarted ground base's ``--resume``) writes the old records and the new into a new file
that replaces the old at once. Old logs of fmon 0.1 (length-prefixed msgpack records,
``.fmonlog``) are read as well, and ``convert`` turns one into MCAP.

A write error (a full disk, a pulled USB stick) never stops the mission: the log logs one
warning, stops writing (what is on disk stays readable: at most its last record is cut
short) and counts every record it could not keep (``lost``, ``error``), so the ground base
can say what the recording lacks.
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import struct
import threading
from collections.abc import Callable, Iterator
from pathlib import Path

import msgspec
from mcap.exceptions import McapError
from mcap.records import Channel, Message, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer

from fmon.core import messages
from fmon.ports.zenoh_mesh import kind_of

log = logging.getLogger("fmon.groundbase")
MAGIC = b"\x89MCAP0\r\n"
_LEGACY_HEADER = struct.Struct("<I")
_legacy = msgspec.msgpack.Decoder(tuple[float, str, bytes])

#: the message type of each key kind, for its channel's schema
TYPES: dict[str, type[msgspec.Struct]] = {
    "mission": messages.MissionAnnounce, "fire": messages.FireDelta,
    "state": messages.UavState, "map": messages.MapSnapshot, "sense": messages.Sense,
    "truth": messages.Truth,
}  # fmt: skip
ZLIB_KINDS = frozenset({"mission", "map", "truth"})  #: sent compressed (``messages``)
#: derived records for viewers: (topic, schema name, JSON schema, message) per wire record
Derive = Callable[[str, bytes], list[tuple[str, str, dict, dict]]]


class MissionLog:
    """Writer; ``write`` is thread-safe (Zenoh calls it on its threads)."""

    def __init__(self, path: str | Path, mode: str = "ab", derive: Derive | None = None) -> None:
        """``mode``: "ab" appends (``read``'s records first, into a new file), "xb" refuses
        an existing file (``FileExistsError``), "wb" replaces it. ``derive``: the viewer
        channels' records of each wire record (the module docstring)."""
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._lock = threading.Lock()
        self.records = 0  #: records handed to the file
        self.lost = 0  #: records not kept after a write error
        self.error: str | None = None  #: the write error, once there was one
        self._buffered = 0  #: records written since the last successful flush
        self._derive = derive
        self._channels: dict[str, int] = {}
        self._schemas: dict[str, int] = {}
        self._wire: set[int] = set()  #: the channels of wire records
        resume = mode == "ab" and _is_log(self.path)
        if resume:  # MCAP has its summary at the end: the old records go into a new file
            tmp = self.path.with_name(self.path.name + ".resume")
            self._file = open(tmp, "wb")  # noqa: SIM115 - closed by close()
        else:
            self._file = open(self.path, "wb" if mode == "ab" else mode)  # noqa: SIM115
        self._writer = Writer(self._file, use_chunking=False,
                              compression=CompressionType.NONE)  # fmt: skip
        self._writer.start(profile="fmon", library="fmon")
        if resume:
            self.records = self._copy(self.path)
            self._file.flush()
            os.fsync(self._file.fileno())
            os.replace(tmp, self.path)  # the open file is the log from here on

    def _copy(self, old: Path) -> int:
        """Every record of the log at ``old`` into this one, its viewer channels too (an
        fmon 0.1 log: its records, with no views); how many wire records."""
        with old.open("rb") as f:
            mcap = f.read(len(MAGIC)) == MAGIC
        if not mcap:
            n = 0
            for t, key, payload in read(old):
                self._add(t, key, payload)
                n += 1
            return n
        schemas: dict[int, int] = {0: 0}
        channels: dict[int, int] = {}
        wire = 0
        with old.open("rb") as f:
            for record in _records(f):
                if isinstance(record, Schema):
                    schemas[record.id] = self._schema_bytes(record.name, record.encoding,
                                                            record.data)  # fmt: skip
                elif isinstance(record, Channel):
                    channels[record.id] = self._channel(
                        record.topic, record.message_encoding, schemas.get(record.schema_id, 0),
                        dict(record.metadata),
                    )  # fmt: skip
                    if record.metadata.get("fmon") == "wire":
                        self._wire.add(channels[record.id])
                elif isinstance(record, Message) and record.channel_id in channels:
                    target = channels[record.channel_id]
                    self._writer.add_message(target, record.log_time, record.data,
                                             record.publish_time)  # fmt: skip
                    wire += target in self._wire
        return wire

    def _schema(self, name: str, schema: dict) -> int:
        return self._schema_bytes(name, "jsonschema", json.dumps(schema).encode())

    def _schema_bytes(self, name: str, encoding: str, data: bytes) -> int:
        if name not in self._schemas:
            self._schemas[name] = self._writer.register_schema(name, encoding, data)
        return self._schemas[name]

    def _channel(self, topic: str, encoding: str, schema_id: int, meta: dict[str, str]) -> int:
        if topic not in self._channels:
            self._channels[topic] = self._writer.register_channel(
                topic, encoding, schema_id, meta
            )  # fmt: skip
        return self._channels[topic]

    def _add(self, t: float, key: str, payload: bytes, view: bool = False) -> None:
        kind = kind_of(key)
        if key not in self._channels:
            kind_type = TYPES.get(kind)
            schema = 0 if kind_type is None else self._schema(
                f"fmon.{kind_type.__name__}", msgspec.json.schema(kind_type)
            )  # fmt: skip
            encoding = "msgpack+fmon-zlib" if kind in ZLIB_KINDS else "msgpack"
            self._wire.add(self._channel(key, encoding, schema, {"fmon": "wire", "kind": kind}))
        ns = int(t * 1e9)
        self._writer.add_message(self._channels[key], ns, payload, ns)
        derived = self._derive(key, payload) if view and self._derive is not None else ()
        for topic, name, schema, body in derived:
            channel = self._channel(topic, "json", self._schema(name, schema), {"fmon": "view"})
            self._writer.add_message(channel, ns, json.dumps(body).encode(), ns)

    def write(self, t: float, key: str, payload: bytes, view: bool = True) -> None:
        """Record one message received at unix time ``t``; ``view``: derive its viewer
        records too (the ground base says so only for what its checks admitted)."""
        with self._lock:
            if self.error is not None:
                self.lost += 1
                return
            if self._file.closed:
                return
            try:
                self._add(t, key, payload, view)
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
            if self._file.closed:
                return
            try:
                if self.error is None:
                    self._writer.finish()  # the summary: indexes for seeking readers
                self._file.close()
            except OSError as err:
                if self.error is None:
                    self._fail(err, 0)
                with contextlib.suppress(OSError):
                    self._file.close()


def _is_log(path: Path) -> bool:
    return path.is_file() and path.stat().st_size > 0


def read(path: str | Path) -> Iterator[tuple[float, str, bytes]]:
    """The wire records of a mission log (MCAP, or fmon 0.1's), oldest first; stops at a
    truncated or corrupt tail."""
    path = Path(path)
    with path.open("rb") as f:
        head = f.read(len(MAGIC))
    if head == MAGIC:
        yield from _read_mcap(path)
    else:
        yield from _read_legacy(path)


def _records(f) -> Iterator[object]:
    """The records of an MCAP stream, up to a tail cut short (a crash: what came before
    stands)."""
    try:
        yield from StreamReader(f, skip_magic=False).records
    except (McapError, EOFError, struct.error, ValueError):
        return


def _read_mcap(path: Path) -> Iterator[tuple[float, str, bytes]]:
    wire: dict[int, str] = {}
    with path.open("rb") as f:
        for record in _records(f):
            if isinstance(record, Channel) and record.metadata.get("fmon") == "wire":
                wire[record.id] = record.topic
            elif isinstance(record, Message) and record.channel_id in wire:
                yield record.log_time / 1e9, wire[record.channel_id], record.data


def _read_legacy(path: Path) -> Iterator[tuple[float, str, bytes]]:
    data = path.read_bytes()
    at = 0
    while at + _LEGACY_HEADER.size <= len(data):
        (size,) = _LEGACY_HEADER.unpack_from(data, at)
        body = data[at + _LEGACY_HEADER.size : at + _LEGACY_HEADER.size + size]
        if len(body) < size:
            return
        try:
            yield _legacy.decode(body)
        except (msgspec.DecodeError, msgspec.ValidationError):
            return
        at += _LEGACY_HEADER.size + size


def convert(old: str | Path, new: str | Path, derive: Derive | None = None) -> int:
    """A log of any fmon version -> an MCAP log at ``new`` (refused if it exists); the
    records written."""
    out = MissionLog(new, "xb", derive)
    try:
        for t, key, payload in read(old):
            out.write(t, key, payload)
    finally:
        out.close()
    if out.error is not None:
        raise OSError(f"{new}: {out.error}")
    return out.records
