"""Airspeed: what a climb costs the plane model, the command that pays for it and keeps the
plane above its airframe's minimum, the airframe's own limits read from the autopilot, and
the lowest airspeed per phase that every run reports."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fmon import mission
from fmon.core import aircraft, guidance
from fmon.core.aircraft import G, Pose
from fmon.core.brain import Brain, Observation
from fmon.sim.engine import Engine

SMALL = mission.load("small")  # the SIH-like plane: 10-16 m/s
P = SMALL.plane_params
#: PX4's SIH airplane as flown (docs/px4-fixedwing-mavlink.md): stall 7, min 10, trim 15
SIH = {"FW_AIRSPD_STALL": 7.0, "FW_AIRSPD_MIN": 10.0, "FW_AIRSPD_TRIM": 15.0,
       "FW_AIRSPD_MAX": 20.0, "FW_THR_TRIM": 0.55}  # fmt: skip


def _one(pose: Pose) -> aircraft.PlaneStates:
    return aircraft.PlaneStates(*(np.array([v], dtype=float) for v in pose))


def _fly(s: aircraft.PlaneStates, roll: float, pitch: float, thrust: float, seconds: float):
    for _ in range(round(seconds / 0.1)):
        aircraft.step(s, np.array([roll]), np.array([pitch]), np.array([thrust]), P, 0.1)


def test_a_climb_costs_speed_and_a_descent_gives_it_back() -> None:
    thrust = 0.85
    level = _one(Pose(0, 0, 300, 0, P.steady_speed(thrust)))
    climbing = _one(Pose(0, 0, 300, 0, P.steady_speed(thrust)))
    diving = _one(Pose(0, 0, 300, 0, P.steady_speed(thrust)))
    pitch = math.radians(8)
    _fly(level, 0.0, 0.0, thrust, 60)
    _fly(climbing, 0.0, pitch, thrust, 60)
    _fly(diving, 0.0, -pitch, thrust, 60)
    v_level, v_up = float(level.speed_m_s[0]), float(climbing.speed_m_s[0])
    assert v_level == pytest.approx(P.steady_speed(thrust), rel=1e-6)
    # steady: v = v_thrust - tau g sin(pitch) (the climb's energy out of the speed)
    assert v_up == pytest.approx(v_level - P.speed_tau_s * G * math.sin(pitch), rel=0.03)
    assert float(climbing.alt_m[0]) > 300 + 60 * v_up * math.sin(pitch) * 0.9
    assert float(diving.speed_m_s[0]) == pytest.approx(P.v_max_m_s)  # faster, up to v_max


def test_a_steep_climb_at_low_thrust_falls_to_the_stall_floor() -> None:
    s = _one(Pose(0, 0, 300, 0, P.v_min_m_s))
    _fly(s, 0.0, P.max_pitch_rad, P.thrust_at_v_min, 60)
    assert float(s.speed_m_s[0]) == pytest.approx(P.v_stall_m_s)
    assert P.v_stall_m_s < P.airframe_min_m_s < P.v_min_m_s


def _unguarded(pose: Pose, target_alt: float, thrust: float) -> guidance.AttitudeCommand:
    """The command as it was: pitch for the climb the altitude error asks, thrust as asked."""
    climb = max(-P.max_climb_m_s, min(P.max_climb_m_s, 0.3 * (target_alt - pose.alt_m)))
    pitch = min(P.max_pitch_rad, math.asin(min(1.0, climb / pose.speed_m_s)))
    return guidance.AttitudeCommand(0.0, pitch, 0.0, thrust)


def _climb(start_alt: float, target_alt: float, thrust: float, guard: bool):
    """One plane climbing from ``start_alt`` to ``target_alt`` (as the agent's brain after
    PX4's takeoff), asking for ``thrust``; the lowest airspeed and the seconds it took."""
    s = _one(Pose(0, 0, start_alt, 0, P.v_min_m_s + 1.0))
    lowest, t = math.inf, 0.0
    while float(s.alt_m[0]) < target_alt - 1.0 and t < 600:
        pose = Pose(*(float(a[0]) for a in (s.east_m, s.north_m, s.alt_m, s.yaw_rad,
                                             s.speed_m_s)))  # fmt: skip
        if guard:
            c = guidance.attitude_command(0.0, pose, target_alt, 0.0, thrust, P, 0.3)
        else:
            c = _unguarded(pose, target_alt, thrust)
        aircraft.step(s, np.array([c.roll_rad]), np.array([c.pitch_rad]), np.array([c.thrust]),
                      P, 0.1)  # fmt: skip
        lowest, t = min(lowest, float(s.speed_m_s[0])), t + 0.1
    return lowest, t


def test_the_command_pays_for_the_climb_and_keeps_the_margin() -> None:
    """The climb after PX4's takeoff (40 m to the mission's 150 m) with synchronisation's
    lowest thrust: as it was, the plane sank under the airframe's minimum; now the climb
    is paid for in thrust and gives way near v_min, and still completes."""
    low = 0.4 * guidance.THRUST_MAX
    guarded, took = _climb(40.0, SMALL.uav.alt_m, low, True)
    assert guarded >= P.v_min_m_s - 0.2  # above FW_AIRSPD_MIN with (nearly all) the margin
    assert took < 120.0
    unguarded, _ = _climb(40.0, SMALL.uav.alt_m, low, False)
    assert unguarded < P.airframe_min_m_s  # what the guard is for


def test_a_plane_below_v_min_flies_level_at_full_thrust() -> None:
    pose = Pose(0, 0, 100, 0, P.v_min_m_s - 1.0)
    c = guidance.attitude_command(0.0, pose, 200.0, 0.0, 0.5, P, 0.3)
    assert c.pitch_rad == 0.0
    assert c.thrust == guidance.THRUST_MAX
    # a descent is allowed (it gains speed); the airspeed, not the ground speed, decides
    windy = guidance.attitude_command(0.0, pose._replace(speed_m_s=20.0), 200.0, 0.0, 0.5, P,
                                      0.3, airspeed_m_s=P.v_min_m_s - 1.0)  # fmt: skip
    assert windy.pitch_rad == 0.0


def test_the_airframes_limits_replace_the_missions() -> None:
    out = P.with_airframe(SIH)
    margin = P.airspeed_margin_m_s
    assert (out.v_stall_m_s, out.airframe_min_m_s, out.v_max_m_s) == (7.0, 10.0, 20.0)
    assert out.v_min_m_s == 10.0 + margin
    assert out.steady_speed(0.55) == pytest.approx(15.0)  # trim thrust -> trim airspeed
    assert out.steady_speed(1.0) == pytest.approx(20.0)
    assert P.with_airframe({k: None for k in SIH}) == P  # none read: the mission's
    with pytest.raises(ValueError, match="not in order"):
        P.with_airframe({**SIH, "FW_AIRSPD_MIN": 25.0})
    with pytest.raises(ValueError, match="trim airspeed"):
        P.with_airframe({**SIH, "FW_THR_TRIM": 1.5})


def test_every_run_reports_its_lowest_airspeed_per_phase() -> None:
    """The small mission climbs away from the fire's heat: every phase it flew is reported,
    none below the airframe's minimum."""
    r = Engine(SMALL, seed=1, lost={2: 120.0}, lost_plane="return").run()
    lowest = {k: v for k, v in r.stats.items() if k.startswith("min_airspeed_")}
    assert {"min_airspeed_station_m_s", "min_airspeed_failsafe_m_s"} <= set(lowest)
    assert all(v >= P.airframe_min_m_s for v in lowest.values()), lowest
    assert r.stats["below_min_airspeed_s"] == 0.0
    brain = Brain(0, SMALL.brain_config(4), np.zeros(SMALL.grid.shape, bool),
                  Pose(0, 0, 40.0, 0, 12.0))  # fmt: skip
    brain.step(Observation(t=0.0, pose=Pose(0, 0, 40.0, 0, 12.0)))
    assert brain.phase == "climb"


def test_the_experiments_summary_takes_the_lowest_airspeed_of_its_runs(tmp_path) -> None:
    """Runs report the phases they flew; the summary gives every experiment every column
    (NaN where none of its runs flew that phase), the lowest airspeed of its runs."""
    import csv

    from fmon.core.run_result import METRIC_NAMES
    from fmon.sim.experiments import RunSummary, summary_rows, write_csv

    metrics = dict.fromkeys(METRIC_NAMES, 1.0)

    def run(exp: str, seed: int, stats: dict[str, float]) -> RunSummary:
        return RunSummary(exp, seed, metrics, metrics, stats, np.empty((0, 0)), 1.0)

    rows = summary_rows([
        run("a", 0, {"min_separation_m": 80.0, "min_airspeed_station_m_s": 16.4}),
        run("a", 1, {"min_separation_m": 60.0, "min_airspeed_station_m_s": 16.2,
                     "min_airspeed_heat_climb_m_s": 17.5}),
        run("b", 0, {"min_separation_m": 90.0, "min_airspeed_station_m_s": 16.3}),
    ])  # fmt: skip
    a, b = rows
    assert a["min_separation_m"] == 70.0  # a mean, as before
    assert a["min_airspeed_station_m_s"] == 16.2  # the lowest
    assert a["min_airspeed_heat_climb_m_s"] == 17.5
    assert math.isnan(b["min_airspeed_heat_climb_m_s"])
    assert list(a) == list(b)
    with write_csv(rows, tmp_path / "s.csv").open() as f:
        assert len(list(csv.DictReader(f))) == 2
