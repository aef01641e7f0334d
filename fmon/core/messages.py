"""Wire types shared by the offline engine and the distributed stack (docs/architecture.md,
"Zenoh key space and messages").

msgspec Structs encoded as msgpack. Every message carries ``schema`` (int), ``uav`` (the
sender), ``seq`` (per sender, monotonic) and ``t`` (sender time, s). ``decode`` validates
types and bounds and raises ``MessageError`` with one line; it never lets a malformed or
hostile payload through. Fire deltas are idempotent, so a delta received twice, late or out
of order leaves a map as it should be.

The messages that carry a whole map (``MapSnapshot``, ``Truth``, ``MissionAnnounce``) are
sent zlib-compressed: every UAV sends its map to every peer every few seconds, and a
fire map's bits compress by well over an order of magnitude. A compressed payload
starts with ``Z`` (never the first byte of a msgpack map); ``decode`` takes both forms and
refuses one that would expand past ``MAX_EXPANDED`` bytes.
"""

from __future__ import annotations

import hashlib
import zlib
from typing import Annotated, Literal, TypeVar

import msgspec
import numpy as np
import numpy.typing as npt

SCHEMA = 1
MAX_CELLS = 4000 * 4000  #: largest grid a mission allows
MAX_DELTA = 1 << 20  #: cells in one delta message

UavId = Annotated[int, msgspec.Meta(ge=0, le=255)]
Seq = Annotated[int, msgspec.Meta(ge=0)]
CellIds = Annotated[
    list[Annotated[int, msgspec.Meta(ge=0, lt=MAX_CELLS)]], msgspec.Meta(max_length=MAX_DELTA)
]
Finite = Annotated[float, msgspec.Meta(ge=-1e9, le=1e9)]


class MessageError(ValueError):
    """A payload that is not a valid message of the expected type."""


class _Message(msgspec.Struct, frozen=True, forbid_unknown_fields=True, kw_only=True):
    schema: Literal[1] = SCHEMA
    uav: UavId
    seq: Seq
    t: Finite


class FireDelta(_Message, frozen=True, kw_only=True):
    """Cells the sender saw newly on fire, and cells it corrected back to not on fire."""

    on: CellIds = []
    off: CellIds = []


def activity(mode: str, patrolling: bool, reserve: bool) -> str:
    """What a UAV is doing, for the people watching: its mode, or within the formation
    whether it patrols the fire's edge or is held in reserve."""
    if mode == "formation" and (reserve or patrolling):
        return "reserve" if reserve else "patrol"
    return mode


#: ``delta_ids``' arrays by message: (the message, on, off), the newest ``_DELTA_IDS_KEPT``
_DELTA_IDS: dict[int, tuple[FireDelta, npt.NDArray[np.int64], npt.NDArray[np.int64]]] = {}
_DELTA_IDS_KEPT = 4096


def delta_ids(d: FireDelta) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64]]:
    """A peer's delta's cells on and off as (read-only) int64 arrays, made once a message:
    the offline engine hands every brain of its team the same message objects, each of
    which would take the lists of ids apart anew. A memo by the message's identity (it
    holds the message, so the id is no other's); the oldest let go past
    ``_DELTA_IDS_KEPT``."""
    held = _DELTA_IDS.get(id(d))
    if held is not None and held[0] is d:
        return held[1], held[2]
    on, off = np.array(d.on, dtype=np.int64), np.array(d.off, dtype=np.int64)
    on.flags.writeable = off.flags.writeable = False
    if len(_DELTA_IDS) >= _DELTA_IDS_KEPT:
        del _DELTA_IDS[next(iter(_DELTA_IDS))]
    _DELTA_IDS[id(d)] = (d, on, off)
    return on, off


class UavState(_Message, frozen=True, kw_only=True):
    """A UAV's pose, velocity and VA: what neighbours need for formation, sync, avoidance."""

    east_m: Finite
    north_m: Finite
    alt_m: Finite
    yaw_rad: Finite  #: paper yaw, counter-clockwise from east
    speed_m_s: Finite
    vel_east_m_s: Finite
    vel_north_m_s: Finite
    va_east_m: Finite
    va_north_m: Finite
    phase_rad: Finite  #: polar angle of the UAV around its VA
    mode: Annotated[str, msgspec.Meta(max_length=32)] = "formation"
    thrust: Annotated[float, msgspec.Meta(ge=0, le=1)] = 0.0
    conflicts: Annotated[list[UavId], msgspec.Meta(max_length=256)] = []  #: RVO conflicts now
    #: circling the fire along its edge with its VA (``core/placement.py``), not loitering
    patrolling: bool = False
    #: held in reserve at a stand-off, the ring round the fire full (``core/standoff.py``)
    reserve: bool = False
    #: what its autopilot reports, for the people watching (None: not reported)
    airspeed_m_s: Annotated[float, msgspec.Meta(ge=0, le=500)] | None = None
    battery_pct: Annotated[float, msgspec.Meta(ge=0, le=100)] | None = None

    @property
    def activity(self) -> str:
        """What the people watching read (``activity``)."""
        return activity(self.mode, self.patrolling, self.reserve)


Bits = Annotated[bytes, msgspec.Meta(max_length=MAX_CELLS // 8 + 1)]
Digest = Annotated[str, msgspec.Meta(max_length=64)]
WORLD = 255  #: ``uav`` of messages from the world sim
BASE = 254  #: ``uav`` of messages from the ground base


class MapSnapshot(_Message, frozen=True, kw_only=True):
    """A UAV's whole fire map, slowly: repairs lost deltas, feeds the inaccuracy metric."""

    bits: Bits  #: ``pack_map`` of the fire map
    cells: Annotated[int, msgspec.Meta(ge=0, le=MAX_CELLS)]
    digest: Digest


class Sense(_Message, frozen=True, kw_only=True):
    """One camera frame for ``uav``, from the world sim (what an on-board detector gives)."""

    ids: CellIds  #: cells in the footprint
    fire: CellIds  #: those of them the detector calls on fire
    heat_c: Finite  #: thermometer reading


class Truth(_Message, frozen=True, kw_only=True):
    """The true fire and the true separation of the planes, from the world sim (metrics)."""

    bits: Bits
    fire_updates: Annotated[int, msgspec.Meta(ge=0)]
    collisions: Annotated[int, msgspec.Meta(ge=0)]  #: episodes so far (distance < 2 r_s)
    min_separation_m: Annotated[float, msgspec.Meta(ge=0)]


class MissionAnnounce(_Message, frozen=True, kw_only=True):
    """What the ground base issues: the mission, the team, the clock and the first fire map.

    Mission time is ``(unix time - start_unix_s) * time_scale`` on every process.
    """

    mission_id: Annotated[str, msgspec.Meta(min_length=1, max_length=64, pattern=r"^[\w.-]+$")]
    mission: Annotated[bytes, msgspec.Meta(max_length=1 << 20)]  #: msgpack of mission.Mission
    seed: Annotated[int, msgspec.Meta(ge=0)]
    uavs: Annotated[int, msgspec.Meta(ge=1, le=256)]
    start_unix_s: Annotated[float, msgspec.Meta(ge=0, le=1e11)]
    time_scale: Annotated[float, msgspec.Meta(gt=0, le=100)]
    fire_bits: Bits
    digest: Digest


T = TypeVar("T", bound=msgspec.Struct)
_encoder = msgspec.msgpack.Encoder()
_decoders: dict[type, msgspec.msgpack.Decoder] = {}
_COMPRESSED = (MapSnapshot, Truth, MissionAnnounce)  #: whole-map messages, sent compressed
_ZLIB = b"Z"  #: first byte of a compressed payload
MAX_EXPANDED = MAX_CELLS // 8 + (1 << 20)  #: largest payload a compressed one may expand to


def encode(message: msgspec.Struct) -> bytes:
    raw = _encoder.encode(message)
    if isinstance(message, _COMPRESSED):
        return _ZLIB + zlib.compress(raw, 1)
    return raw


def _expand(payload: bytes) -> bytes:
    inflate = zlib.decompressobj()
    try:
        raw = inflate.decompress(payload[1:], MAX_EXPANDED)
    except zlib.error as err:
        raise MessageError(f"bad compressed payload: {err}") from None
    if inflate.unconsumed_tail:
        raise MessageError(f"compressed payload expands past {MAX_EXPANDED} bytes")
    if not inflate.eof:
        raise MessageError("truncated compressed payload")
    return raw


def decode(payload: bytes, kind: type[T]) -> T:
    """Decode and validate; raise ``MessageError`` (one line) on anything else."""
    decoder = _decoders.get(kind)
    if decoder is None:
        decoder = _decoders[kind] = msgspec.msgpack.Decoder(kind)
    if payload[:1] == _ZLIB:
        payload = _expand(payload)
    try:
        return decoder.decode(payload)
    except (msgspec.ValidationError, msgspec.DecodeError) as err:
        raise MessageError(f"bad {kind.__name__}: {err}") from None


def pack_map(fire: npt.NDArray[np.bool_]) -> bytes:
    """A boolean map as bits (row-major)."""
    return np.packbits(fire.reshape(-1)).tobytes()


def unpack_map(bits: bytes, shape: tuple[int, int]) -> npt.NDArray[np.bool_]:
    """Inverse of ``pack_map``; ``MessageError`` when the size does not fit ``shape``."""
    n = shape[0] * shape[1]
    if len(bits) != (n + 7) // 8:
        raise MessageError(f"map of {len(bits)} bytes does not fit a {shape[0]}x{shape[1]} grid")
    return np.unpackbits(np.frombuffer(bits, dtype=np.uint8), count=n).astype(bool).reshape(shape)


def cells_only_in(bits: bytes, other: bytes, n: int) -> npt.NDArray[np.int64]:
    """Ids (ascending) of the cells set in ``bits`` and not in ``other``, both ``pack_map``
    of ``n`` cells; ``MessageError`` when ``bits`` does not hold ``n`` cells.

    Byte-wise on the packed maps: only the bytes that differ are unpacked (a peer's map
    differs from ours in a few cells; unpacking a million-cell map costs a millisecond).
    Padding bits past ``n`` are ignored, whatever a sender put there.
    """
    if len(bits) != (n + 7) // 8 or len(other) != len(bits):
        raise MessageError(f"map of {len(bits)} bytes does not hold {n} cells")
    new = np.frombuffer(bits, dtype=np.uint8) & ~np.frombuffer(other, dtype=np.uint8)
    at = np.flatnonzero(new)
    byte, bit = np.nonzero(np.unpackbits(new[at]).reshape(-1, 8))  # bit 0 is the first cell
    ids = at[byte] * 8 + bit
    return ids[ids < n]


def map_digest(fire: npt.NDArray[np.bool_]) -> str:
    """A short digest of a fire map, to compare maps without sending them."""
    return bits_digest(pack_map(fire))


def bits_digest(bits: bytes) -> str:
    """``map_digest`` of a map already packed with ``pack_map``.

    The last answer is kept: a team's maps usually agree, and comparing a map's bits with
    the last ones costs a small fraction of hashing them again."""
    global _last_digest
    last_bits, digest = _last_digest  # one read: another thread may replace the pair
    if bits != last_bits:
        digest = hashlib.blake2b(bits, digest_size=16).hexdigest()
        _last_digest = (bits, digest)
    return digest


_last_digest = (b"", hashlib.blake2b(b"", digest_size=16).hexdigest())
