"""Wire types shared by the offline engine and the distributed stack (DESIGN.md, Messages).

msgspec Structs encoded as msgpack. Every message carries ``schema`` (int), ``uav`` (the
sender), ``seq`` (per sender, monotonic) and ``t`` (sender time, s). ``decode`` validates
types and bounds and raises ``MessageError`` with one line; it never lets a malformed or
hostile payload through. Fire deltas are idempotent, so a delta received twice, late or out
of order leaves a map as it should be.
"""

from __future__ import annotations

from typing import Annotated, Literal, TypeVar

import msgspec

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
    mode: str = "formation"


T = TypeVar("T", bound=msgspec.Struct)
_encoder = msgspec.msgpack.Encoder()
_decoders: dict[type, msgspec.msgpack.Decoder] = {}


def encode(message: msgspec.Struct) -> bytes:
    return _encoder.encode(message)


def decode(payload: bytes, kind: type[T]) -> T:
    """Decode and validate; raise ``MessageError`` (one line) on anything else."""
    decoder = _decoders.get(kind)
    if decoder is None:
        decoder = _decoders[kind] = msgspec.msgpack.Decoder(kind)
    try:
        return decoder.decode(payload)
    except (msgspec.ValidationError, msgspec.DecodeError) as err:
        raise MessageError(f"bad {kind.__name__}: {err}") from None
