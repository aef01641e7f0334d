"""Mission files: every bundled one loads; every class of defect is one clear line, exit 2."""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import pytest

from fmon import mission
from tests.conftest import run_fmon

EXPERIMENTS = {  # table 2: uavs, initial cells, p_spread, collision avoidance, sync
    "exp1": (4, 460, 0.01, True, True),
    "exp2": (4, 2600, 0.01, True, True),
    "exp2_1": (8, 2600, 0.01, True, True),
    "exp3": (4, 1000, 0.025, True, True),
    "exp3_1": (8, 1000, 0.025, True, True),
    "exp4": (8, 2600, 0.01, False, True),
    "exp5": (8, 2600, 0.01, True, False),
}


def test_every_bundled_mission_loads() -> None:
    names = mission.bundled_names()
    assert set(EXPERIMENTS) | {"small"} <= set(names)
    for name in names:
        m = mission.load(name)
        assert m.name == name
        assert m.r_cov_m > m.uav.loiter_radius_m


@pytest.mark.parametrize("name", sorted(EXPERIMENTS))
def test_experiments_carry_tables_1_and_2(name: str) -> None:
    m = mission.load(name)
    uavs, initial, p, ca, sync = EXPERIMENTS[name]
    assert (m.team.uavs, m.fire.initial_cells, m.fire.p_spread) == (uavs, initial, p)
    assert (m.modules.collision_avoidance, m.modules.synchronisation) == (ca, sync)
    # table 1 and sec. 6.1
    assert (m.area.cell_m, m.area.rows, m.area.cols) == (10.0, 500, 500)
    assert (m.uav.alt_m, m.uav.loiter_radius_m, m.uav.vel_max_m_s) == (300.0, 150.0, 25.0)
    assert (m.uav.safety_radius_m, m.uav.neighbour_radius_m) == (30.0, 500.0)
    assert m.monitoring.distance_m == 350.0
    assert (m.mission.duration_s, m.mission.fire_updates) == (1200.0, 190)
    # the paper's footprint geometry (sec. 3.2)
    assert m.width_fov_m == pytest.approx(305.65, abs=0.01)
    assert m.r_cov_m == pytest.approx(302.8, abs=0.05)


def test_mission_is_frozen(exp1: mission.Mission) -> None:
    with pytest.raises(AttributeError):
        exp1.team.uavs = 9  # type: ignore[misc]


def test_origin_and_ignition(exp1: mission.Mission) -> None:
    assert exp1.origin.lat_deg == pytest.approx(38.10)
    assert exp1.ignition_m == (2500.0, 2500.0)  # centre of the area by default


def _exp1_text() -> str:
    return (mission.bundled_dir() / "exp1.toml").read_text()


def _mission_file(folder: Path, text: str, name: str = "bad.toml") -> Path:
    """Write a mission next to a copy of the bundled constants it refers to."""
    (folder / "constants").mkdir(exist_ok=True)
    for f in (mission.bundled_dir() / "constants").glob("*.toml"):
        (folder / "constants" / f.name).write_text(f.read_text())
    path = folder / name
    path.write_text(text)
    return path


def _replace(text: str, old: str, new: str) -> str:
    assert old in text, old
    return text.replace(old, new, 1)


BAD = {
    "unknown key": (("rows = 500", "rows = 500\nrowz = 3"), "[area] rowz", "unknown key"),
    "unknown section": (("[modules]", "[modulez]\nx = 1\n[modules]"), "[modulez]", "unknown"),
    "wrong type": (("rows = 500", 'rows = "many"'), "[area] rows", "Expected `int`"),
    "bool for number": (("p_spread = 0.01", "p_spread = true"), "[fire] p_spread", "`float`"),
    "out of range": (("p_spread = 0.01", "p_spread = 1.5"), "[fire] p_spread", "<= 1"),
    "negative": (("uavs = 4", "uavs = 0"), "[team] uavs", ">= 1"),
    "missing section": (("[team]\n", "[fire2]\n"), "[", "section"),
    "missing key": (("uavs = 4", ""), "[team] uavs", "missing key"),
    "no first fire": (("initial_cells = 460", ""), "fire.initial_cells", "at least 1"),
    "bad enum": (('law = "uniform"', 'law = "magic"'), "[fire] law", "Invalid enum value 'magic'"),
    "not toml": (("[area]", "[area"), "", "not valid TOML"),
    "loiter too wide": (
        ("loiter_radius_m = 150.0", "loiter_radius_m = 200.0"), "uav.loiter_radius_m", "eq. 2",
    ),
    "arrival too fast": (
        ("step_s = 1.0", "step_s = 1.0\narrival_speed_m_s = 20.0"),
        "formation.arrival_speed_m_s 20", "must not exceed plane.v_min_m_s",
    ),
    "base in fire area": (
        ("base_north_m = 400.0", "base_north_m = 2400.0", "base_east_m = 400.0",
         "base_east_m = 2000.0"), "team.base", "outside the monitoring",
    ),
}  # fmt: skip


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_file_is_one_line_naming_file_and_key(case: str, tmp_path: Path) -> None:
    edits, where, why = BAD[case]
    text = _exp1_text()
    for old, new in zip(edits[::2], edits[1::2], strict=True):
        text = _replace(text, old, new)
    path = _mission_file(tmp_path, text)
    with pytest.raises(mission.MissionError) as info:
        mission.load(path)
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith(str(path))
    assert where in message
    assert why in message


def test_missing_file_and_unknown_name(tmp_path: Path) -> None:
    with pytest.raises(mission.MissionError, match="no such mission file"):
        mission.load(tmp_path / "absent.toml")
    with pytest.raises(mission.MissionError, match="no such mission"):
        mission.load("exp99")


def test_not_utf8(tmp_path: Path) -> None:
    path = tmp_path / "bin.toml"
    path.write_bytes(b"\xff\xfe\x00garbage")
    with pytest.raises(mission.MissionError, match="cannot read"):
        mission.load(path)


def test_cli_bad_mission_exits_2_with_one_line(tmp_path: Path) -> None:
    path = _mission_file(tmp_path, _replace(_exp1_text(), "rows = 500", "rows = -5"))
    result = run_fmon(["fire", "preview", "--mission", str(path), "--json"])
    assert result.returncode == 2
    assert result.stdout == ""
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert "[area] rows" in lines[0]
    assert "Traceback" not in result.stderr


def test_defaults_fill_optional_sections(tmp_path: Path) -> None:
    text = """
[mission]
[area]
origin_lat_deg = 10.0
origin_lon_deg = 20.0
[fire]
initial_cells = 100
p_spread = 0.02
[team]
uavs = 2
base_east_m = 300.0
base_north_m = 300.0
"""
    m = mission.parse(text, str(tmp_path / "mini.toml"))
    assert m.name == "mini"
    assert m.uav.alt_m == 300.0
    assert m.modules.synchronisation
    assert m.r_cov_m == pytest.approx(150.0 + 300.0 * math.tan(0.94231 / 2))


def test_formation_constants_from_a_file(tmp_path: Path) -> None:
    (tmp_path / "k").mkdir()
    (tmp_path / "k" / "tuned.toml").write_text("[formation]\nc1 = 3.5\nc3 = 7.0\n")
    text = _replace(
        _exp1_text(), 'constants = "constants/tuned.toml"', 'constants = "k/tuned.toml"\nc3 = 18.0'
    )
    path = tmp_path / "m.toml"
    path.write_text(text)
    m = mission.load(path)
    assert m.formation.c1 == 3.5  # taken from the file ...
    assert m.formation.c3 == 18.0  # ... unless the mission says otherwise
    assert m.formation.c2 == mission.Formation().c2  # not in either: the default
    assert m.formation.constants == "k/tuned.toml"


@pytest.mark.parametrize(
    ("content", "why"),
    [
        (None, "cannot read"),
        ("[formation\n", "not valid TOML"),
        ("[formation]\nzz = 1\n", "unknown key"),
    ],
)
def test_bad_constants_file_is_one_line(tmp_path: Path, content: str | None, why: str) -> None:
    if content is not None:
        (tmp_path / "c.toml").write_text(content)
    text = _replace(_exp1_text(), 'constants = "constants/tuned.toml"', 'constants = "c.toml"')
    path = tmp_path / "m.toml"
    path.write_text(text)
    with pytest.raises(mission.MissionError, match=why) as info:
        mission.load(path)
    assert "\n" not in str(info.value)


def test_experiments_fly_the_shipped_tuned_constants() -> None:
    path = mission.bundled_dir() / "constants" / "tuned.toml"
    text = path.read_text()
    assert text.startswith("# fmon tune: GA of sec. 5.2.6, population 50, 200 generations")
    table = tomllib.loads(text)["formation"]
    assert set(table) == set(mission.GENES)
    assert all(0.0 < v < 20.0 for v in table.values())
    for name in EXPERIMENTS:
        f = mission.load(name).formation
        assert f.constants == "constants/tuned.toml"
        assert [getattr(f, g) for g in mission.GENES] == [table[g] for g in mission.GENES]
