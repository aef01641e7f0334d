"""The mission log is MCAP (groundbase/log.py, docs/mission-log.md): read back by the mcap
library's own reader, with a schema per kind, Foxglove's channels for its map, a tail cut
short by a crash still readable, a resumed log one file, and fmon 0.1's logs converted."""

from __future__ import annotations

import json
import struct
from pathlib import Path

import msgspec
import pytest
from mcap.reader import make_reader

from fmon import mission
from fmon.core import messages
from fmon.groundbase import foxglove
from fmon.groundbase import log as mission_log
from fmon.groundbase.base import announcement
from tests.conftest import run_fmon

SMALL = mission.load("small")


def _state(uav: int, t: float, east: float = 100.0, north: float = 200.0) -> bytes:
    return messages.encode(messages.UavState(
        uav=uav, seq=int(t) + 1, t=t, east_m=east, north_m=north, alt_m=150.0, yaw_rad=0.0,
        speed_m_s=16.0, vel_east_m_s=16.0, vel_north_m_s=0.0, va_east_m=300.0,
        va_north_m=300.0, phase_rad=0.0,
    ))  # fmt: skip


def _write(path: Path, mode: str = "xb", states: range = range(3)) -> messages.MissionAnnounce:
    announce = announcement(SMALL, "m1", 1, 2, 1.0)
    first = messages.unpack_map(announce.fire_bits, SMALL.grid.shape)
    view = foxglove.derive_for(SMALL, first, announce.start_unix_s, 1.0)
    log = mission_log.MissionLog(path, mode, view)
    log.write(announce.start_unix_s, "fmon/m1/mission", messages.encode(announce))
    for t in states:
        log.write(announce.start_unix_s + t, "fmon/m1/state/0", _state(0, float(t)))
    log.write(announce.start_unix_s + 9, "fmon/m1/state/1", b"junk", view=False)  # refused
    log.close()
    return announce


def test_the_log_opens_in_the_mcap_reader_with_a_schema_per_kind_and_foxglove_channels(
    tmp_path,
) -> None:
    path = tmp_path / "m1.mcap"
    announce = _write(path)
    with path.open("rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        schemas = {s.id: s for s in summary.schemas.values()}
        channels = {c.topic: c for c in summary.channels.values()}
        assert set(channels) == {"fmon/m1/mission", "fmon/m1/state/0", "fmon/m1/state/1",
                                 "/uav/0/location"}  # fmt: skip
        wire = channels["fmon/m1/state/0"]
        assert (wire.message_encoding, wire.metadata["kind"]) == ("msgpack", "state")
        schema = schemas[wire.schema_id]
        assert (schema.name, schema.encoding) == ("fmon.UavState", "jsonschema")
        assert json.loads(schema.data) == msgspec.json.schema(messages.UavState)
        assert channels["fmon/m1/mission"].message_encoding == "msgpack+fmon-zlib"
        fixes = [(s, m) for s, c, m in reader.iter_messages(topics=["/uav/0/location"])]
    assert len(fixes) == 3
    schema, msg = fixes[0]
    assert (schema.name, schema.encoding) == ("foxglove.LocationFix", "jsonschema")
    fix = json.loads(msg.data)
    lat, lon = SMALL.origin.to_geo(100.0, 200.0)
    assert (fix["latitude"], fix["longitude"]) == pytest.approx((lat, lon))
    assert fix["timestamp"]["sec"] == int(announce.start_unix_s)
    # fmon's own reading: the wire records only, as received, times kept
    records = list(mission_log.read(path))
    assert [k for _, k, _ in records] == ["fmon/m1/mission", *["fmon/m1/state/0"] * 3,
                                          "fmon/m1/state/1"]  # fmt: skip
    assert records[1][2] == _state(0, 0.0)
    assert records[2][0] == pytest.approx(announce.start_unix_s + 1, abs=1e-6)


def test_a_log_cut_short_by_a_crash_keeps_what_came_before(tmp_path) -> None:
    path = tmp_path / "m1.mcap"
    _write(path, states=range(20))
    whole = list(mission_log.read(path))
    data = path.read_bytes()
    for cut in (len(data) // 2, len(data) - 3):  # no summary, a record cut mid-way
        short = tmp_path / f"cut{cut}.mcap"
        short.write_bytes(data[:cut])
        got = list(mission_log.read(short))
        assert 0 < len(got) <= len(whole)
        assert got == whole[: len(got)]


def test_a_resumed_log_is_one_file_with_the_old_records_first(tmp_path) -> None:
    path = tmp_path / "m1.mcap"
    _write(path, states=range(3))
    log = mission_log.MissionLog(path, "ab")
    log.write(1e9, "fmon/m1/state/0", _state(0, 50.0))
    log.close()
    keys = [k for _, k, _ in mission_log.read(path)]
    assert len(keys) == 6
    assert keys[-1] == "fmon/m1/state/0"
    with path.open("rb") as f:
        assert make_reader(f).get_summary().statistics.message_count == 6 + 3  # + the fixes
    assert not list(tmp_path.glob("*.resume"))


def test_an_old_log_converts_and_replays_the_same(tmp_path) -> None:
    """fmon 0.1's format: records of a 4-byte length and a msgpack [time, key, payload]."""
    new = tmp_path / "written.mcap"
    _write(new, states=range(30))
    old = tmp_path / "m1.fmonlog"
    with old.open("wb") as f:
        for record in mission_log.read(new):
            body = msgspec.msgpack.encode(record)
            f.write(struct.pack("<I", len(body)) + body)
    assert list(mission_log.read(old)) == list(mission_log.read(new))  # read either way
    r = run_fmon(["log", "convert", str(old)])
    assert r.returncode == 0, r.stderr
    converted = old.with_suffix(".mcap")  # the default name: the old one's
    assert list(mission_log.read(converted)) == list(mission_log.read(new))
    replays = [run_fmon(["replay", str(p), "--duration", "20", "--json",
                         "--out", str(tmp_path / f"out-{p.suffix[1:]}")])
               for p in (old, converted)]  # fmt: skip
    metrics = [json.loads(r.stdout)["metrics"] for r in replays]
    assert metrics[0] == metrics[1]
    # refused: an existing output, a file that is not a log
    r = run_fmon(["log", "convert", str(old), str(converted)])
    assert r.returncode == 2
    assert "exists" in r.stderr
    junk = tmp_path / "junk.fmonlog"
    junk.write_bytes(b"\x05\x00\x00\x00hello")
    r = run_fmon(["log", "convert", str(junk), str(tmp_path / "j.mcap")])
    assert r.returncode == 2
    assert r.stderr.count("\n") == 1
