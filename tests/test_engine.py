"""Offline engine: short scenario runs with physical assertions, determinism, CLI output."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from fmon import mission
from fmon.core import metrics
from fmon.core.run_result import METRIC_NAMES
from fmon.ports.memory_bus import Faults
from fmon.sim.engine import Engine
from tests.conftest import run_fmon


@pytest.fixture(scope="module")
def small_run():
    m = mission.load("small")
    return m, Engine(m, seed=1).run()


SMALL_AIRFRAME_MIN = mission.load("small").plane_params.airframe_min_m_s


def test_small_mission_covers_the_fire_safely(small_run) -> None:
    m, r = small_run
    assert r.series[0]["va_coverage"] == 0.0  # the team starts outside the monitoring area
    assert r.series[0]["uav_coverage"] == 0.0
    final = r.final
    assert final["va_coverage"] >= 0.9
    assert final["uav_coverage"] >= 0.9
    assert final["collisions"] == 0
    assert r.stats["min_separation_m"] > 2 * m.uav.safety_radius_m
    assert final["fire_inaccuracy"] <= 0.05 * r.series[-1]["fire_cells"]
    for row in r.series:
        for key in ("va_coverage", "uav_coverage", "uav_coverage_efficiency"):
            assert 0.0 <= row[key] <= 1.0
    alt = r.tracks["alt"]
    assert alt.min() > m.uav.alt_m - 10.0  # holds altitude, climbs only to clear heat
    assert alt.max() < m.uav.alt_m + m.guidance.heat_climb_m + 20.0
    # no UAV loiters over fire; its VA keeps out of the true augmentation map but for the
    # seconds its fire map lags a growing fire (0-7 s over seeds 0-5)
    assert r.stats["uav_over_fire_s"] <= 2.0
    assert r.stats["va_in_augmentation_s"] <= 0.05 * r.sim_seconds


def test_same_seed_same_run_other_seed_other_run() -> None:
    m = mission.load("small")
    a = Engine(m, seed=4, duration_s=60).run()
    b = Engine(m, seed=4, duration_s=60).run()
    c = Engine(m, seed=5, duration_s=60).run()
    assert a.series == b.series
    assert a.series != c.series


def test_lossy_mesh_still_converges() -> None:
    """Fire deltas lost, duplicated and reordered: maps stay close to the truth. The
    inaccuracy the engine keeps from the changes equals a recount at every sample."""
    m = mission.load("small")
    engine = Engine(m, seed=2, faults=Faults(drop=0.2, duplicate=0.2, jitter_s=1.0))
    recounts, sample = [], engine._sample

    def checked(t: float, vas: np.ndarray | None = None) -> dict[str, float]:
        row = sample(t, vas)
        maps = [b.maps.fire for b in engine.brains]
        recounts.append((row["fire_inaccuracy"], metrics.inaccuracy(engine.world.on_fire, maps)))
        return row

    engine._sample = checked  # type: ignore[method-assign]
    r = engine.run()
    assert r.final["va_coverage"] >= 0.8
    assert r.final["collisions"] == 0
    assert len(recounts) == len(r.series)
    assert all(kept == recount for kept, recount in recounts)
    assert max(kept for kept, _ in recounts) > 0  # the maps did disagree at times


@pytest.mark.parametrize("name", mission.bundled_names())
def test_every_mission_runs(name: str) -> None:
    m = mission.load(name)
    r = Engine(m, seed=0, duration_s=20).run()
    assert len(r.series) == 21
    assert set(METRIC_NAMES) <= set(r.series[-1])
    assert r.tracks["uav"].shape == (20, m.team.uavs, 2)


def test_uavs_override_team_size() -> None:
    m = mission.load("small")
    r = Engine(m, uavs=2, duration_s=10).run()
    assert r.uavs == 2
    assert r.tracks["va"].shape[1] == 2


def test_sim_json_csv_and_figures(tmp_path: Path) -> None:
    out = tmp_path / "run"
    result = run_fmon(["sim", "--mission", "small", "--uavs", "3", "--duration", "30",
                       "--seed", "2", "--out", str(out), "--json"])  # fmt: skip
    assert result.returncode == 0, result.stderr
    record = json.loads(result.stdout)
    assert set(record) == {"mission", "profile", "uavs", "seed", "engine", "sim_seconds", "stats",
                           "wall_seconds", "lost", "metrics", "series", "trajectory",
                           "manifest"}  # fmt: skip
    assert (record["mission"], record["uavs"], record["seed"]) == ("small", 3, 2)
    assert record["profile"] == "fmon"
    assert record["stats"]["below_min_airspeed_s"] == 0.0  # the safety figures ride along
    assert record["stats"]["min_airspeed_station_m_s"] >= SMALL_AIRFRAME_MIN
    assert record["engine"] == "offline"
    assert record["sim_seconds"] == pytest.approx(30.0)
    assert set(record["metrics"]) == set(METRIC_NAMES)
    with Path(record["series"]).open() as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 31
    assert float(rows[-1]["va_coverage"]) == pytest.approx(record["metrics"]["va_coverage"])
    assert len(list(out.glob("*.png"))) == 2
    # the trajectory table: a row per UAV per second, WGS84 beside the local metres
    with Path(record["trajectory"]).open() as f:
        track = list(csv.DictReader(f))
    assert len(track) == 30 * 3
    assert {r["uav"] for r in track} == {"0", "1", "2"}
    assert {r["mode"] for r in track} <= {"formation", "patrol", "reserve"}
    m = mission.load("small")
    last = track[-1]
    lat, lon = m.origin.to_geo(float(last["east_m"]), float(last["north_m"]))
    assert float(last["lat_deg"]) == pytest.approx(lat, abs=1e-7)  # ~1 cm
    assert float(last["lon_deg"]) == pytest.approx(lon, abs=1e-7)
    # the manifest: what produced it
    manifest = json.loads(Path(record["manifest"]).read_text())
    import fmon

    assert manifest["fmon_version"] == fmon.__version__
    assert manifest["command"][1:4] == ["sim", "--mission", "small"]
    assert manifest["mission"]["name"] == "small"
    assert manifest["mission"]["file"].endswith("small.toml")
    assert len(manifest["mission"]["file_sha256"]) == 64
    assert (manifest["engine"], manifest["seed"], manifest["duration_s"]) == ("offline", 2, 30.0)


def test_sim_bad_arguments_are_one_line() -> None:
    result = run_fmon(["sim", "--mission", "nope"])
    assert result.returncode == 2
    assert "no such mission" in result.stderr
    result = run_fmon(["sim", "--uavs", "0"])
    assert result.returncode == 2
    assert "Traceback" not in result.stderr


def test_exp2_1_full_mission_is_safe_and_covers_the_fire() -> None:
    """The paper's 8-UAV experiment, 20 minutes (seed 0: VA coverage 0.925 when written)."""
    m = mission.load("exp2_1")
    r = Engine(m, seed=0).run()
    assert r.final["collisions"] == 0
    assert r.stats["uav_over_fire_s"] == 0
    assert r.stats["min_separation_m"] > 2 * m.uav.safety_radius_m
    assert r.final["va_coverage"] >= 0.85
    assert r.final["uav_coverage_efficiency"] >= 0.95
    assert r.final["fire_inaccuracy"] <= 0.02 * r.series[-1]["fire_cells"]


@pytest.mark.parametrize("sense_hz", [1.0, 0.1, 10.0])
def test_every_uav_snapshots_once_per_map_period_whatever_the_camera_rate(sense_hz) -> None:
    """Snapshots go out half-way between camera frames, within the snapshot period: a
    slow camera must not push them past it (none would ever go out)."""
    import itertools

    import msgspec

    from fmon.core.cadence import MAP_PERIOD_S

    m = mission.load("small")
    m = msgspec.structs.replace(m, guidance=msgspec.structs.replace(m.guidance, sense_hz=sense_hz))
    engine = Engine(m, duration_s=30.0)
    sent: list[tuple[float, int]] = []
    publish = engine.bus.publish_map

    def record(t, snap) -> None:
        sent.append((t, snap.uav))
        publish(t, snap)

    engine.bus.publish_map = record
    engine.run()
    assert len(sent) == int(30.0 / MAP_PERIOD_S) * engine.n
    for uav in range(engine.n):
        times = [t for t, u in sent if u == uav]
        assert all(b - a == pytest.approx(MAP_PERIOD_S) for a, b in itertools.pairwise(times))


def test_a_lost_uav_leaves_every_metric_and_the_rest_close_the_gap() -> None:
    """UAV 1 of 4 leaves at 100 s, once the formation has settled (beyond the paper). The
    metrics see its disc go; the three left re-spread (lattice forces, refinement) towards
    the coverage of a team that started with three. Judged on the mean of seeds 0-5: one
    seed's 140 s after the loss is a coin toss of the formation's dynamics (seeds 0-5
    when written: 0.84 just after the loss, 0.90 at the end, 0.92 for three from the start)."""
    m = mission.load("small")
    after, final, three = [], [], []
    for seed in range(6):
        engine = Engine(m, seed=seed, lost={1: 100.0})
        r = engine.run()
        va = [row["va_coverage"] for row in r.series]  # one row per second, from t = 0
        assert va[101] < va[99] - 0.05  # its disc is gone from the VA coverage at once
        assert r.final["collisions"] == 0
        assert r.stats["uavs_lost"] == 1
        after.append(va[101])
        final.append(r.final["va_coverage"])
        three.append(Engine(m, uavs=3, seed=seed).run().final["va_coverage"])
    assert np.mean(final) > np.mean(after) + 0.03  # the rest spread into its arc
    assert np.mean(final) >= np.mean(three) - 0.04
    assert engine.footprints[1].size == 0  # its camera counts no more
    uav = r.tracks["uav"]  # sampled at t = 1, 2, ... s
    assert np.isfinite(uav[98, 1]).all()  # its track ends where it left
    assert np.isnan(uav[100:, 1]).all()
    assert np.isfinite(uav[:, [0, 2, 3]]).all()
    others = [b for i, b in enumerate(engine.brains) if i != 1]
    assert all(1 not in b.neighbours and len(b.neighbours) == 2 for b in others)  # silent


def test_lost_uavs_must_be_in_the_team() -> None:
    with pytest.raises(ValueError, match=r"not all in 0\.\.3"):
        Engine(mission.load("small"), lost={4: 10.0})


def test_sim_lose_option(tmp_path: Path) -> None:
    out = ["--duration", "30", "--out", str(tmp_path), "--json"]
    result = run_fmon(["sim", "-m", "small", "--lose", "1@10", *out])
    assert result.returncode == 0, result.stderr
    lost = json.loads(result.stdout)
    assert lost["uavs"] == 4
    assert lost["lost"] == {"1": 10.0}  # the JSON says a UAV was lost, and when
    # the baseline run beside it keeps its own outputs: no name is shared
    whole = json.loads(run_fmon(["sim", "-m", "small", *out]).stdout)
    assert whole["lost"] == {}
    for key in ("series", "trajectory", "manifest"):
        assert lost[key] != whole[key]
        assert Path(lost[key]).exists()
    assert json.loads(Path(lost["manifest"]).read_text())["lost"] == {"1": 10.0}
    with Path(lost["trajectory"]).open() as f:
        assert {
            r["mode"] for r in csv.DictReader(f) if r["uav"] == "1" and float(r["t_s"]) > 11
        } == {"lost"}
    for bad in ("9@10", "x", "1@-1"):
        result = run_fmon(["sim", "-m", "small", "--lose", bad])
        assert result.returncode == 2
        assert result.stderr.count("\n") == 1
        assert "--lose" in result.stderr


def test_a_lost_uavs_plane_in_hold_loiters_where_it_was_and_counts_for_separation() -> None:
    """``lost_plane="hold"``: the agent is gone, its plane flies on in the autopilot's Hold (PX4 on
    offboard loss): a circle of r_l about where it was, no longer part of the team but in
    the separations (the hazard this mode exists to measure)."""
    m = mission.load("small")
    engine = Engine(m, seed=1, lost={1: 150.0}, lost_plane="hold")
    r = engine.run()
    uav, va = r.tracks["uav"], r.tracks["va"]
    r_l = m.uav.loiter_radius_m
    at = uav[149, 1]  # the sample at t = 150 s, as it left: the Hold circle's centre
    off = np.hypot(*(uav[170:, 1] - at).T)
    assert 0.8 * r_l <= off.min()
    assert off.max() <= 1.25 * r_l
    assert np.ptp(uav[170:, 1, 0]) > 1.5 * r_l  # ... and around it, not parked
    assert np.isnan(va[150:, 1]).all()  # no VA: it is out of the formation
    others = [b for i, b in enumerate(engine.brains) if i != 1]
    assert all(1 not in b.neighbours for b in others)  # and silent: the rest fly as if it
    left = Engine(m, seed=1, lost={1: 150.0}).run()  # had gone (nothing tells them)
    assert np.array_equal(uav[:, [0, 2, 3]], left.tracks["uav"][:, [0, 2, 3]])
    planes = engine.planes  # yet it is in the sky: put it 5 m from UAV 0
    planes.east_m[1], planes.north_m[1] = planes.east_m[0] + 5.0, planes.north_m[0]
    planes.alt_m[1] = planes.alt_m[0]
    before = engine.collisions.count
    engine._safety()
    assert engine.collisions.count == before + 1
    assert engine.min_separation_m == pytest.approx(5.0)


def test_a_lost_uavs_plane_on_fmons_failsafe_climbs_out_and_goes_home() -> None:
    """``lost_plane="return"``: the autopilot's Return at the UAV's own altitude above the
    formation's layer (core/failsafe.py): it leaves the layer and loiters over its home."""
    from fmon.core.failsafe import return_altitude

    m = mission.load("small")
    engine = Engine(m, seed=1, lost={1: 150.0}, lost_plane="return", duration_s=420.0)
    r = engine.run()
    alt, uav = r.tracks["alt"], r.tracks["uav"]
    target = return_altitude(1, m.failsafe_rules(engine.n))
    assert alt[-1, 1] == pytest.approx(target, abs=3.0)
    assert alt[-1, 1] > m.uav.alt_m + m.guidance.heat_climb_m + 2 * m.uav.safety_radius_m
    home = np.array(m.start_line(engine.n)[1][:2])
    assert np.hypot(*(uav[-60:, 1] - home).T).max() < 1.3 * m.uav.loiter_radius_m
    assert np.isnan(r.tracks["va"][150:, 1]).all()  # out of the formation


def test_collisions_are_judged_in_three_dimensions() -> None:
    m = mission.load("small")
    engine = Engine(m, seed=1, duration_s=2.0)
    engine.run()
    p = engine.planes
    p.east_m[1], p.north_m[1] = p.east_m[0] + 5.0, p.north_m[0]
    p.alt_m[1] = p.alt_m[0] + 3.0 * m.uav.safety_radius_m  # right above it: clear
    before = engine.collisions.count
    engine._safety()
    assert engine.collisions.count == before
    p.alt_m[1] = p.alt_m[0] + 1.0
    engine._safety()
    assert engine.collisions.count == before + 1


def test_an_unknown_lost_plane_behaviour_is_one_line() -> None:
    result = run_fmon(["sim", "-m", "small", "--lose", "1@10", "--lost-plane", "fly"])
    assert result.returncode == 2
    assert result.stderr.count("\n") == 1
    assert "--lost-plane 'fly': one of vanish, hold, return" in result.stderr
