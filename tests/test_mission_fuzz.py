"""Mission files that cannot hurt: the bundled missions mutated (hypothesis), and the hostile
files found by fuzzing, each end in a mission or one ``MissionError`` line, quickly.

A mutation changes one key of one section to a hostile value (infinities, NaN, huge or
negative numbers, wrong types, long or path-like strings), drops a key or adds an unknown
one. Whatever survives validation must resolve into every configuration the core reads.
"""

from __future__ import annotations

import dataclasses
import math
import os
import time
import tomllib

import numpy as np
import pytest
from conftest import run_fmon
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from fmon import mission
from fmon.core import fire_spread
from fmon.mission import MissionError, bundled_dir, bundled_names, parse

#: examples per property (``FMON_FUZZ_EXAMPLES`` for a longer search than CI's)
EXAMPLES = int(os.environ.get("FMON_FUZZ_EXAMPLES", "300"))
HOSTILE = [
    math.inf, -math.inf, math.nan, 1e308, -1e308, 1e-308, 1e-4, 1e-3, 0.01, 0, -1, 0.0, 10**18,
    -(10**18),
    2**64, 1, 0.5, True, "", "x" * 5000, "../../etc/passwd", "/dev/zero", [1, 2], [[[]]],
]  # fmt: skip


def _value(v) -> str:
    """One TOML value (the subset the missions use, plus what the mutations add)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, int):
        return str(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    return "[" + ", ".join(_value(x) for x in v) + "]"


def dump(raw: dict) -> str:
    lines = []
    for section, table in raw.items():
        lines.append(f"[{section}]")
        lines += [f"{k} = {_value(v)}" for k, v in table.items()]
    return "\n".join(lines) + "\n"


def _raw(name: str) -> dict:
    return tomllib.loads((bundled_dir() / f"{name}.toml").read_text())


@st.composite
def mutated(draw) -> tuple[str, str]:
    name = draw(st.sampled_from(bundled_names()))
    raw = _raw(name)
    section = draw(st.sampled_from(sorted(raw)))
    table = raw[section]
    how = draw(st.sampled_from(["replace", "replace", "replace", "drop", "unknown"]))
    if how == "unknown" or not table:
        table[draw(st.sampled_from(["bogus", "x1"]))] = 1
    else:
        key = draw(st.sampled_from(sorted(table)))
        if how == "drop":
            del table[key]
        else:
            table[key] = draw(st.sampled_from(HOSTILE))
    return name, dump(raw)


def _resolved(m: mission.Mission) -> None:
    """Everything the core and the ports read from a mission, computed."""
    m.brain_config(m.team.uavs)
    m.plane_params  # noqa: B018 - a property that validates as it resolves
    m.admission(m.team.uavs)
    m.fire_start  # noqa: B018
    m.cadence  # noqa: B018
    m.start_line(m.team.uavs)
    m.map_radii  # noqa: B018


@settings(max_examples=EXAMPLES, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(case=mutated())
def test_a_mutated_bundled_mission_is_a_mission_or_one_line(case) -> None:
    name, text = case
    t0 = time.monotonic()
    source = str(bundled_dir() / f"{name}.toml")  # its constants file resolves next to it
    m, error = None, ""
    try:
        m = parse(text, source)
    except MissionError as err:
        error = str(err)
    if m is None:
        assert "\n" not in error
        assert error.startswith(source)
    else:
        _resolved(m)
        for v in (m.mission.duration_s, m.area.cell_m, m.uav.loiter_radius_m, m.plane.v_max_m_s):
            assert math.isfinite(v)
    assert time.monotonic() - t0 < 2.0


def _with(section: str, key: str, value) -> str:
    raw = _raw("small")
    raw.setdefault(section, {})[key] = value
    return dump(raw)


@pytest.mark.parametrize(
    ("text", "says"),
    [
        (
            dump(_raw("small")) + "[deep]\nx = " + "[" * 5000 + "]" * 5000 + "\n",
            "nested too deeply",
        ),
        (dump(_raw("small")).replace("seed = ", "seed = " + "9" * 100_000 + " #"), "digits"),
        (_with("mission", "duration_s", 0.5), "duration_s"),
        (_with("plane", "v_max_m_s", math.inf), "v_max_m_s"),
        (_with("uav", "loiter_radius_m", 1e308), "loiter_radius_m"),
        (_with("mission", "name", "../../etc/passwd"), "name"),
        (_with("mission", "fire_updates", 10**9), "fire_updates"),
        (_with("fire", "p_spread", math.nan), "p_spread"),
    ],
    ids=[
        "deep",
        "huge-int",
        "sub-second",
        "inf-speed",
        "huge-radius",
        "path-name",
        "fire-updates",
        "nan",
    ],
)
def test_hostile_mission_files_end_in_one_line_and_exit_2(tmp_path, text, says) -> None:
    path = tmp_path / "hostile.toml"
    path.write_text(text)
    t0 = time.monotonic()
    r = run_fmon(["fire", "preview", "-m", str(path), "--out", str(tmp_path / "p.png")])
    assert time.monotonic() - t0 < 30
    assert r.returncode == 2, r.stderr[-500:]
    lines = [x for x in r.stderr.splitlines() if x.strip()]
    assert len(lines) == 1, r.stderr[-2000:]
    assert says in lines[0]


def test_a_constants_file_that_is_a_device_is_refused(tmp_path) -> None:
    text = (bundled_dir() / "small.toml").read_text()
    raw = tomllib.loads(text)
    raw.setdefault("formation", {})["constants"] = "/dev/zero"
    t0 = time.monotonic()
    with pytest.raises(MissionError, match="not a regular file"):
        parse(dump(raw), str(tmp_path / "m.toml"))
    assert time.monotonic() - t0 < 2.0


def test_a_fire_that_cannot_spread_stops_growing_at_once(small) -> None:
    start = small.fire_start
    crawl = dataclasses.replace(start, law=dataclasses.replace(start.law, p_spread=1e-9))
    t0 = time.monotonic()
    with pytest.raises(RuntimeError, match="could not be grown"):
        fire_spread.initial_fire(small.grid, crawl, np.random.default_rng(0))
    assert time.monotonic() - t0 < 10.0


@st.composite
def mutated_small(draw) -> str:
    raw = _raw("small")
    section = draw(st.sampled_from(sorted(set(raw) | {"plane", "guidance", "uav", "formation"})))
    table = raw.setdefault(section, {})
    keys = sorted(table) or ["x"]
    key = draw(st.sampled_from(keys))
    table[key] = draw(st.sampled_from([1e5, 1e6, 1e-6, 0.001, 1, 2, 1000, 999_999]))
    return dump(raw)


@settings(
    max_examples=max(1, EXAMPLES // 8), deadline=None, suppress_health_check=[HealthCheck.too_slow]
)
@given(text=mutated_small())
def test_a_mutated_mission_that_validates_flies_a_few_seconds_finitely(text) -> None:
    """Whatever the bounds let through flies: a short offline run, finite, quickly."""
    from fmon.sim.engine import Engine

    try:
        m = parse(text, str(bundled_dir() / "small.toml"))
    except MissionError:
        return
    t0 = time.monotonic()
    failure = ""
    try:
        result = Engine(m, duration_s=5.0).run()
    except RuntimeError as err:  # a fire the mission cannot grow: one clear line
        failure = str(err)
    assert "\n" not in failure
    assert time.monotonic() - t0 < 30.0
    if failure:
        return
    assert all(math.isfinite(v) for v in result.final.values()), result.final
