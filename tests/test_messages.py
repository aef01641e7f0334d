"""Wire types: round trip, and strict rejection of malformed or hostile payloads."""

from __future__ import annotations

import zlib

import msgspec
import pytest
from hypothesis import given
from hypothesis import strategies as st

from fmon.core import messages
from fmon.core.messages import (
    MAX_EXPANDED,
    FireDelta,
    MapSnapshot,
    MessageError,
    UavState,
    bits_digest,
    decode,
    encode,
)


@given(
    uav=st.integers(0, 255), seq=st.integers(0, 2**40), t=st.floats(0, 1e6),
    on=st.lists(st.integers(0, 250_000 - 1), max_size=50),
    off=st.lists(st.integers(0, 250_000 - 1), max_size=5),
)  # fmt: skip
def test_fire_delta_round_trip(uav, seq, t, on, off) -> None:
    msg = FireDelta(uav=uav, seq=seq, t=t, on=on, off=off)
    assert decode(encode(msg), FireDelta) == msg


def test_state_round_trip() -> None:
    s = UavState(uav=3, seq=9, t=1.5, east_m=1, north_m=2, alt_m=300, yaw_rad=0.1,
                 speed_m_s=20, vel_east_m_s=19, vel_north_m_s=2, va_east_m=5, va_north_m=6,
                 phase_rad=1.0)  # fmt: skip
    assert decode(encode(s), UavState) == s


@pytest.mark.parametrize(
    "payload",
    [
        b"",
        b"\xff\xff\xff",
        encode(FireDelta(uav=1, seq=1, t=0.0))[:-3],  # truncated
        msgspec.msgpack.encode({"schema": 2, "uav": 1, "seq": 1, "t": 0.0}),  # future schema
        msgspec.msgpack.encode({"uav": 1, "seq": 1, "t": 0.0, "on": [-5]}),  # negative cell
        msgspec.msgpack.encode({"uav": 999, "seq": 1, "t": 0.0}),  # uav out of range
        msgspec.msgpack.encode({"uav": 1, "seq": 1, "t": 0.0, "evil": 1}),  # unknown field
        msgspec.msgpack.encode({"uav": 1, "seq": 1, "t": float("nan")}),  # NaN time
        msgspec.msgpack.encode([1, 2, 3]),
    ],
)
def test_bad_payloads_are_rejected_with_one_line(payload: bytes) -> None:
    with pytest.raises(MessageError) as info:
        decode(payload, FireDelta)
    assert "\n" not in str(info.value)


@given(
    n=st.integers(1, 300), seed=st.integers(0, 10_000), density=st.floats(0.0, 1.0),
    padding=st.integers(0, 255),
)  # fmt: skip
def test_cells_only_in_matches_unpacking_whole_maps(n, seed, density, padding) -> None:
    """The byte-wise difference of two packed maps is the set difference of the unpacked
    maps, whatever a hostile sender put in the padding bits."""
    import numpy as np

    from fmon.core.messages import cells_only_in, pack_map, unpack_map

    rng = np.random.default_rng(seed)
    peer, ours = rng.random((2, n)) < density
    bits = bytearray(pack_map(peer))
    if n % 8:
        bits[-1] |= padding & ((1 << (8 - n % 8)) - 1)  # the bits past cell n
    expected = np.flatnonzero(unpack_map(bytes(bits), (1, n))[0] & ~ours)
    got = cells_only_in(bytes(bits), pack_map(ours), n)
    assert got.tolist() == expected.tolist()
    with pytest.raises(MessageError, match="does not hold"):
        cells_only_in(bytes(bits) + b"\0", pack_map(ours), n)


def _snapshot(bits: bytes) -> MapSnapshot:
    from fmon.core.messages import bits_digest

    return MapSnapshot(uav=3, seq=7, t=12.5, bits=bits, cells=5, digest=bits_digest(bits))


def test_whole_map_messages_travel_compressed_and_decode_either_way() -> None:
    """A 500 x 500 snapshot: 31 KB of bits, a small fraction of that on the wire."""
    import numpy as np

    from fmon.core.messages import pack_map

    fire = np.zeros((500, 500), dtype=bool)
    fire[200:260, 180:300] = True
    snap = _snapshot(pack_map(fire))
    wire = encode(snap)
    assert wire[:1] == b"Z"
    assert len(wire) < len(snap.bits) / 10
    assert decode(wire, MapSnapshot) == snap
    assert decode(msgspec.msgpack.encode(snap), MapSnapshot) == snap  # uncompressed: old logs
    delta = FireDelta(uav=1, seq=1, t=0.0, on=[1, 2], off=[])
    assert encode(delta)[:1] != b"Z"  # small messages stay plain


@pytest.mark.parametrize(
    "payload",
    [
        b"Z" + zlib.compress(b"\0" * (MAX_EXPANDED + 1), 9),  # a bomb: tiny, expands past limit
        b"Z" + b"not zlib at all",
        b"Z" + zlib.compress(b"x" * 1000)[:-6],  # truncated
        b"Z" + zlib.compress(b"\x81\xa3uav\x01"),  # inflates to a bad message
    ],
    ids=["bomb", "not-zlib", "truncated", "bad-inside"],
)
def test_hostile_compressed_payloads_are_rejected_with_one_line(payload: bytes) -> None:
    with pytest.raises(MessageError) as info:
        decode(payload, MapSnapshot)
    assert "\n" not in str(info.value)


@given(st.lists(st.sampled_from([b"", b"\x00" * 8, b"\x01" + b"\x00" * 7, b"\xff"]), max_size=12))
def test_bits_digest_keeps_only_a_right_answer(sequence: list[bytes]) -> None:
    """The digest's one-entry memo never answers for other bits than its own."""
    import hashlib

    for bits in sequence:
        assert bits_digest(bits) == hashlib.blake2b(bits, digest_size=16).hexdigest()


def test_a_peers_delta_is_taken_apart_once_for_the_whole_team() -> None:
    """Every brain of the engine reads the same delta objects: their ids become arrays once
    a message (read-only: shared), equal to the message's lists; another message with the
    same ids is its own; a memo full to its bound still answers right."""
    d = FireDelta(uav=1, seq=1, t=0.0, on=[5, 3, 9], off=[4])
    on, off = messages.delta_ids(d)
    assert (on.tolist(), off.tolist()) == ([5, 3, 9], [4])
    again = messages.delta_ids(d)
    assert again[0] is on
    assert again[1] is off
    with pytest.raises(ValueError, match="read-only"):
        on[0] = 7
    twin = FireDelta(uav=1, seq=1, t=0.0, on=[5, 3, 9], off=[4])
    assert messages.delta_ids(twin)[0] is not on
    for k in range(messages._DELTA_IDS_KEPT + 10):
        other = FireDelta(uav=2, seq=k, t=0.0, on=[k], off=[])
        assert messages.delta_ids(other)[0].tolist() == [k]
    assert len(messages._DELTA_IDS) <= messages._DELTA_IDS_KEPT
    assert messages.delta_ids(d)[0].tolist() == [5, 3, 9]
