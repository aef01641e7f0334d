"""The ground base's mission log across restarts: one mission per log, a restarted ground
base resumes its mission's announcement and clock, and an existing log is never appended to
by another mission. Real Zenoh sessions on loopback (an open mesh), real files."""

from __future__ import annotations

import time

import pytest
from conftest import run_fmon

from fmon import mission
from fmon.groundbase import log as mission_log
from fmon.groundbase.base import GroundBase, ResumeError, resumable
from fmon.ports.zenoh_mesh import Mesh, kind_of, wait_for_mission
from fmon.sim.full import free_tcp_port

SMALL = mission.load("small")


def _joiner_sees(zenoh: str, mission_id: str):
    """The announcement a UAV joining now gets from the ground base."""
    with Mesh(mission_id, [zenoh]) as member:
        return wait_for_mission(member, 10.0, lambda: False)[0]


def test_a_restarted_ground_base_resumes_the_same_mission_and_clock(tmp_path):
    zenoh, log_path = f"tcp/127.0.0.1:{free_tcp_port()}", tmp_path / "m.mcap"
    with GroundBase(SMALL, "m", 7, 3, zenoh, log_path, time_scale=2.0) as first:
        before = _joiner_sees(zenoh, "m")
    assert before == first.announce
    time.sleep(0.5)  # the ground base is down; the mission clock runs on
    announce, m = resumable(log_path)
    assert announce == first.announce
    assert m == first.m
    with GroundBase(m, "m", 0, 1, zenoh, log_path, resume=announce) as second:
        after = _joiner_sees(zenoh, "m")
        assert second.mission_time() > 1.0  # the old clock (2x), not a new start
    assert after == before  # same start time, scale, team, seed and first fire
    records = list(mission_log.read(log_path))
    kinds = [kind_of(key) for _, key, _ in records]
    assert kinds[0] == "mission"
    assert {payload for _, key, payload in records if kind_of(key) == "mission"} == {first.payload}


@pytest.mark.parametrize("up_s", [0.0, 0.5])
def test_the_log_starts_with_the_announcement_once_however_soon_the_base_stops(
    tmp_path, up_s
) -> None:
    """Stopped at once (the mesh has not handed its own announcement back yet) or after
    the mesh has: the log holds the announcement, first, once."""
    zenoh, log_path = f"tcp/127.0.0.1:{free_tcp_port()}", tmp_path / "m.mcap"
    with GroundBase(SMALL, "m", 1, 1, zenoh, log_path) as base:
        time.sleep(up_s)
    records = list(mission_log.read(log_path))
    assert kind_of(records[0][1]) == "mission"
    assert [p for _, k, p in records if kind_of(k) == "mission"] == [base.payload]


def test_a_mission_that_ended_or_a_log_without_one_cannot_be_resumed(tmp_path):
    zenoh, log_path = f"tcp/127.0.0.1:{free_tcp_port()}", tmp_path / "short.mcap"
    with GroundBase(SMALL, "short", 1, 1, zenoh, log_path, time_scale=50.0, duration_s=1.0):
        pass
    time.sleep(0.1)  # 5 mission seconds at 50x: past the end
    with pytest.raises(ResumeError, match=r"mission 'short' ended \d+ s ago; nothing to resume"):
        resumable(log_path)
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"\x05\x00\x00\x00hello")
    with pytest.raises(ResumeError, match="no mission announcement to resume"):
        resumable(junk)


def test_an_existing_log_is_refused_unless_resumed_or_replaced(tmp_path):
    log_path = tmp_path / "kept.mcap"
    log_path.write_bytes(b"a previous mission")
    base = ["groundbase", "start", "--mission", "small", "--insecure", "--quiet",
            "--duration", "1", "--listen", f"tcp/127.0.0.1:{free_tcp_port()}"]  # fmt: skip
    r = run_fmon([*base, "--log", str(log_path)])
    assert r.returncode == 2
    assert r.stderr.strip().splitlines() == [
        f"fmon: error: the mission log {log_path} exists: --resume continues its mission, "
        "--force replaces it, or choose another --log"
    ]
    assert log_path.read_bytes() == b"a previous mission"  # untouched
    r = run_fmon([*base, "--log", str(log_path), "--resume"])
    assert r.returncode == 2
    assert r.stderr.strip() == f"fmon: error: {log_path}: no mission announcement to resume"
    r = run_fmon([*base, "--log", str(log_path), "--force"], timeout=60)
    assert r.returncode == 0, r.stderr
    first = next(mission_log.read(log_path))
    assert kind_of(first[1]) == "mission"  # replaced: the new mission's log from its start
    r = run_fmon([*base, "--log", str(log_path), "--resume"])  # its 1 s mission is over
    assert r.returncode == 2
    assert r.stderr.strip().startswith(f"fmon: error: {log_path}: mission 'small' ended ")


def test_the_ground_base_announces_the_fire_it_is_given(tmp_path):
    """``--fire FILE``: the first fire is the perimeter as it is known now, in place of the
    mission's; a perimeter the area cannot hold is one line."""
    from fmon.core import messages
    from fmon.groundbase.base import announced

    log_path = tmp_path / "f.mcap"
    fire = mission.files.bundled_dir() / "fires" / "ridge.geojson"
    base = ["groundbase", "start", "--mission", "exp2_1", "--insecure", "--quiet",
            "--duration", "1", "--listen", f"tcp/127.0.0.1:{free_tcp_port()}"]  # fmt: skip
    r = run_fmon([*base, "--log", str(log_path), "--fire", str(fire)], timeout=60)
    assert r.returncode == 0, r.stderr
    announce, m = announced(mission_log.read(log_path))
    assert m.fire.perimeter_polygons == mission.load("ridge").fire.perimeter_polygons
    first = messages.unpack_map(announce.fire_bits, m.grid.shape)
    assert first.sum() == m.fire_masks[0].sum()  # the perimeter's cells, on exp2_1's grid
    river = mission.files.bundled_dir() / "fires" / "ridge_unburnable.geojson"
    r = run_fmon([*base, "--log", str(tmp_path / "g.mcap"), "--fire", str(river)])
    assert r.returncode == 2
    assert r.stderr.strip().splitlines() == [
        f"fmon: error: --fire {river}: fire.perimeter lies (partly) outside the area"
    ]


def test_a_fire_that_cannot_grow_is_one_line_before_any_work(tmp_path):
    text = (mission.files.bundled_dir() / "small.toml").read_text()
    assert "p_spread = 0.025" in text
    path = tmp_path / "still.toml"
    path.write_text(text.replace("p_spread = 0.025", "p_spread = 0.0"))
    log_path = tmp_path / "s.mcap"
    listen = f"tcp/127.0.0.1:{free_tcp_port()}"
    for args in (["sim", "--mission", str(path), "--out", str(tmp_path)],
                 ["groundbase", "start", "--mission", str(path), "--insecure", "--quiet",
                  "--listen", listen, "--log", str(log_path)]):  # fmt: skip
        r = run_fmon(args, timeout=60)
        assert r.returncode == 2, r.stderr
        lines = r.stderr.strip().splitlines()
        assert len(lines) == 1, r.stderr
        assert "the fire could not be grown to" in lines[0]
    assert not log_path.exists()  # refused before the ground base opened anything
