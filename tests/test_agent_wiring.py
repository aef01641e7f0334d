"""The agent's wiring in process: its flight procedures and control loop on the in-memory
ports (a fake autopilot, the offline engine's bus, a manual clock): no MAVSDK, no Zenoh, no
wall time."""

from __future__ import annotations

import asyncio
import itertools

import msgspec
import pytest

from fmon import mission
from fmon.agent.flight import (
    LINK_TIMEOUT_S,
    OFFBOARD_FROM_M,
    FlightError,
    TakeoffTimeouts,
    take_off,
)
from fmon.agent.runtime import Agent, AgentError
from fmon.core.brain import Pose
from fmon.groundbase.base import announcement
from fmon.ports.fakes import FakeAutopilot, ManualClock
from fmon.ports.memory_bus import MemoryBus
from fmon.ports.protocols import OFFBOARD, AutopilotError

SMALL = mission.load("small")


def _never() -> bool:
    return False


def test_the_manual_clock_wakes_concurrent_sleepers_in_the_order_of_their_times() -> None:
    clock, woke = ManualClock(), []

    async def sleeper(name: str, period: float, times: int) -> None:
        for _ in range(times):
            await clock.sleep(period)
            woke.append((round(clock.now(), 9), name))

    async def both() -> None:
        await asyncio.gather(sleeper("a", 0.3, 4), sleeper("b", 0.2, 5))

    asyncio.run(both())
    assert woke == sorted(woke)  # time never goes back, and each woke at its own time
    assert [t for t, name in woke if name == "a"] == [0.3, 0.6, 0.9, 1.2]
    assert [t for t, name in woke if name == "b"] == [0.2, 0.4, 0.6, 0.8, 1.0]


def test_takeoff_arms_climbs_and_hands_over_past_the_climb_out() -> None:
    clock = ManualClock()
    ap = FakeAutopilot(clock, climb_m_s=2.0)
    armed = asyncio.run(take_off(ap, clock, 300.0, _never))
    assert armed
    assert ap.log == ["trim", "arm", "takeoff 40"]
    assert ap.status.pose is not None
    assert ap.status.pose.alt_m > 10.0
    assert 5.0 < clock.now() < 7.0  # 10 m at 2 m/s, polled every 0.05 s


def test_takeoff_takes_over_a_plane_already_flying_without_arming() -> None:
    clock = ManualClock()
    ap = FakeAutopilot(clock, in_air=True)
    assert asyncio.run(take_off(ap, clock, 300.0, _never))
    assert "arm" not in ap.log
    assert not any(c.startswith("takeoff") for c in ap.log)


@pytest.mark.parametrize(
    ("knobs", "stage", "after_s"),
    [({"armable": False}, "armable", 60.0), ({"climb_m_s": 0.05}, "climb-out", 120.0)],
)
def test_each_takeoff_stage_times_out_with_one_line(knobs, stage, after_s) -> None:
    clock = ManualClock()
    ap = FakeAutopilot(clock, **knobs)
    with pytest.raises(FlightError, match=f"^{stage} not reached within {after_s:g} s$"):
        asyncio.run(take_off(ap, clock, 300.0, _never, TakeoffTimeouts()))
    assert after_s <= clock.now() < after_s + 10.0  # the climb-out starts a few s late


def test_a_refused_arm_is_one_line_and_offboard_is_retried_before_giving_up() -> None:
    clock = ManualClock()
    with pytest.raises(FlightError, match=r"^takeoff refused: arm refused: DENIED$"):
        asyncio.run(take_off(FakeAutopilot(clock, refuse_arm=True), clock, 300.0, _never))
    ap = FakeAutopilot(clock, refuse_offboard=3)
    asyncio.run(ap.start_offboard())
    assert ap.log.count("offboard") == 4
    assert ap.status.mode == OFFBOARD
    with pytest.raises(AutopilotError):
        asyncio.run(FakeAutopilot(clock, refuse_offboard=99).start_offboard())


def _agent(duration_s: float, ap_knobs: dict | None = None, script=()) -> tuple:
    m = msgspec.structs.replace(
        SMALL, mission=msgspec.structs.replace(SMALL.mission, duration_s=duration_s)
    )
    announce = announcement(m, "test", 0, 2, 1.0, start_unix_s=0.0)
    clock = ManualClock()
    e, n, yaw = m.start_line(2)[0]
    ap = FakeAutopilot(clock, home=Pose(e, n, 0.0, yaw, 0.0), script=list(script),
                       **(ap_knobs or {}))  # fmt: skip
    bus = MemoryBus(2)
    agent = Agent(0, m, announce, ap, bus.endpoint(0, clock), clock, asyncio.Event())
    return agent, ap, bus.endpoint(1, clock), clock


def test_the_agent_flies_the_cadence_of_the_offline_engine() -> None:
    agent, ap, peer, clock = _agent(30.0)
    asyncio.run(agent.fly())
    m, cadence = agent.m, agent.cadence
    assert clock.now() >= m.mission.duration_s
    steps = agent.steps
    assert steps == len(ap.setpoints)
    assert 0.9 * 24.0 / cadence.dt_s < steps <= 30.0 / cadence.dt_s  # takeoff took ~5 s
    box = peer.drain()
    formation = [s for s in box.states if s.mode == "formation"]
    assert len(formation) == pytest.approx(steps / cadence.state_every, abs=1)
    assert len(box.maps) == pytest.approx(steps / cadence.map_every, abs=1)
    assert {s.mode for s in box.states} == {"takeoff", "formation"}  # test below
    assert {s.battery_pct for s in box.states} == {100.0}  # what the autopilot reports
    assert all(0.0 <= c.thrust <= 1.0 for c in ap.setpoints)


def test_a_plane_climbing_out_is_announced_until_its_formation_states_follow() -> None:
    """From arming to offboard the autopilot flies the plane, and its states say so (mode
    "takeoff", where the plane is): a teammate already in offboard must count it as an
    obstacle. Then the formation's states, with no gap between; sequence numbers rise."""
    agent, _, peer, _ = _agent(20.0)
    asyncio.run(agent.fly())
    states = peer.drain().states
    modes = [s.mode for s in states]
    first_formation = modes.index("formation")
    assert set(modes[:first_formation]) == {"takeoff"}
    assert set(modes[first_formation:]) == {"formation"}
    times = [s.t for s in states]
    period = agent.cadence.dt_s * agent.cadence.state_every
    assert times[0] <= 1.0  # from the start of the climb
    assert max(b - a for a, b in itertools.pairwise(times)) <= 2.5 * period
    climb = [s.alt_m for s in states[:first_formation]]
    assert min(climb) < 1.0  # the climb-out itself, to within a state of its end
    assert max(climb) > OFFBOARD_FROM_M - 1.0
    seqs = [s.seq for s in states]
    assert all(b > a for a, b in itertools.pairwise(seqs))


def test_offboard_lost_is_asked_for_again_and_the_states_say_so() -> None:
    # the link drops for 1.2 s, too briefly to call it lost (LINK_TIMEOUT_S), long enough
    # for the autopilot's offboard-loss action (COM_OF_LOSS_T, 1 s): it holds
    script = [
        (14.0, FakeAutopilot.lose_link), (15.0, lambda ap: ap.leave_offboard("HOLD")),
        (15.2, FakeAutopilot.restore_link),
    ]  # fmt: skip
    agent, ap, peer, _ = _agent(30.0, script=script)
    asyncio.run(agent.fly())
    assert agent.link.losses == 0
    assert agent.takeover.takeovers == 0  # the autopilot's own action on the lost setpoints
    assert agent.offboard.requests == 1
    assert ap.status.mode == OFFBOARD
    modes = [(s.t, s.mode) for s in peer.drain().states]
    autopilot = [t for t, mode in modes if mode == "autopilot"]
    assert autopilot
    assert min(autopilot) >= 15.0
    assert max(autopilot) <= 17.5
    assert modes[-1][1] == "formation"


@pytest.mark.parametrize("mode", ["RETURN_TO_LAUNCH", "HOLD", "LAND"])
def test_a_ground_station_taking_the_plane_takes_it_out_of_the_formation(mode, caplog) -> None:
    """A mode change while the setpoints flow is someone else's command: the agent stands
    back for good (no setpoint, no offboard request, no relaunch after a landing), its
    states say "operator" so its peers re-spread, until the plane is back in offboard."""
    caplog.set_level("WARNING", "fmon.agent")
    script = [(15.0, lambda ap: ap.leave_offboard(mode))]
    landed = mode == "LAND"
    if landed:  # and then it is on the ground, and stays there
        script.append((20.0, lambda ap: setattr(ap.status, "in_air", False)))
    else:
        script.append((25.0, lambda ap: ap.leave_offboard(OFFBOARD)))  # handed back
    agent, ap, peer, _ = _agent(35.0, script=script)
    setpoints_at = []
    real_set = ap.set_attitude

    async def set_attitude(c):
        setpoints_at.append(agent.clock.now())
        await real_set(c)

    ap.set_attitude = set_attitude
    asyncio.run(agent.fly())
    assert agent.takeover.takeovers == 1
    assert agent.offboard.requests == 0
    assert agent.relaunch.attempts == 0
    back = 35.0 if landed else 25.0
    assert not [t for t in setpoints_at if 15.3 < t < back]
    modes = [(s.t, s.mode) for s in peer.drain().states]
    operator = [t for t, m in modes if m == "operator"]
    assert min(operator) < 15.5
    assert max(operator) > back - 0.5
    assert not [t for t, m in modes if m != "operator" and 15.5 < t < back]
    assert f"the plane was put in {mode}" in caplog.text
    if landed:
        assert ap.status.mode == "LAND"
        assert agent.takeover.active
    else:
        assert max(operator) < 25.1
        assert modes[-1][1] == "formation"  # rejoined
        assert "back in offboard: rejoining" in caplog.text


def test_a_lost_autopilot_link_pauses_the_brain_until_it_is_back() -> None:
    script = [(12.0, FakeAutopilot.lose_link), (16.0, FakeAutopilot.restore_link)]
    agent, _ap, peer, _ = _agent(30.0, script=script)
    asyncio.run(agent.fly())
    assert agent.link.losses == 1
    assert agent.link.lost_at is None
    times = [s.t for s in peer.drain().states]
    # the link is judged lost once no position came for LINK_TIMEOUT_S: from then until it
    # is back, no state (no step, no setpoint)
    assert not [t for t in times if 12.0 + LINK_TIMEOUT_S + 0.2 < t < 16.0]
    assert [t for t in times if 12.0 < t < 12.0 + LINK_TIMEOUT_S]
    assert times[-1] > 25.0  # and control came back


def test_missed_heartbeats_with_telemetry_flowing_are_not_a_lost_link() -> None:
    script = [(12.0, FakeAutopilot.miss_heartbeats), (16.0, FakeAutopilot.restore_link)]
    agent, _ap, peer, _ = _agent(30.0, script=script)
    asyncio.run(agent.fly())
    assert agent.link.losses == 0
    times = [s.t for s in peer.drain().states]
    gap = max(b - a for a, b in itertools.pairwise(times))
    assert gap <= 0.5  # states (steps, setpoints) all along


def test_a_rebooted_autopilot_is_relaunched_and_the_states_say_so(caplog) -> None:
    caplog.set_level("WARNING", "fmon.agent")
    agent, ap, peer, _ = _agent(60.0, script=[(20.0, FakeAutopilot.reboot)])
    asyncio.run(agent.fly())
    assert ap.log.count("arm") == 2
    assert [e for e in ap.log if e.startswith("takeoff")] == ["takeoff 40", "takeoff 40"]
    assert ap.params == agent.failsafe.params()  # set again after the reboot lost them
    assert agent.relaunch.done == 1
    assert ap.status.mode == OFFBOARD
    modes = [(s.t, s.mode) for s in peer.drain().states]
    grounded = [t for t, mode in modes if mode == "ground"]
    climbing = [t for t, mode in modes if mode == "takeoff" and t > 20.0]  # the relaunch's
    assert min(grounded) >= 20.0
    assert max(grounded) < min(climbing)
    assert not [t for t, mode in modes if mode == "formation" and 20.0 < t < max(climbing)]
    assert modes[-1][1] == "formation"
    said = caplog.text
    assert "on the ground" in said
    assert "relaunching (1 of 3)" in said
    assert "relaunched" in said


def test_a_relaunch_that_fails_is_retried_then_the_plane_stays_down(caplog) -> None:
    caplog.set_level("WARNING", "fmon.agent")

    def flat_battery(ap: FakeAutopilot) -> None:
        ap.reboot()
        ap.status.armable = False

    agent, ap, peer, _ = _agent(600.0, script=[(20.0, flat_battery)])
    asyncio.run(agent.fly())
    assert ap.log.count("arm") == 1  # never armed again
    assert agent.relaunch.attempts == 3
    assert agent.relaunch.done == 0
    assert caplog.text.count("relaunch failed: armable not reached") == 3
    assert "the plane stays on the ground" in caplog.text
    late = [s.mode for s in peer.drain().states if s.t > 30.0]
    assert late
    assert set(late) == {"ground"}


def test_the_agent_flies_the_airframes_airspeeds() -> None:
    """PX4's SIH airplane's limits (stall 7, min 10, trim 15 m/s) replace the mission's."""
    sih = {"FW_AIRSPD_STALL": 7.0, "FW_AIRSPD_MIN": 10.0, "FW_AIRSPD_TRIM": 15.0,
           "FW_AIRSPD_MAX": 20.0, "FW_THR_TRIM": 0.55}  # fmt: skip
    agent, _, _, _ = _agent(10.0, {"params": dict(sih)})
    asyncio.run(agent.fly())
    limits = agent.cfg.limits
    assert (limits.airframe_min_m_s, limits.v_max_m_s, limits.v_stall_m_s) == (10.0, 20.0, 7.0)
    assert agent.brain is not None
    assert agent.brain.cfg.limits == limits
    bad, ap, _, _ = _agent(10.0, {"params": {**sih, "FW_AIRSPD_MAX": 9.0}})
    with pytest.raises(AgentError, match=r"^uav 0: the autopilot's airspeeds stall 7, min 10 "):
        asyncio.run(bad.fly())
    assert "arm" not in ap.log  # refused before arming


def test_an_agent_that_cannot_take_off_ends_with_one_line() -> None:
    agent, _, _, _ = _agent(30.0, {"armable": False})
    with pytest.raises(AgentError, match=r"^uav 0: armable not reached within 60 s$"):
        asyncio.run(agent.fly())


def test_telemetry_becomes_the_brains_pose_in_the_paper_frame() -> None:
    """``pose_of``: local metres of the mission origin, the course as yaw in flight, the
    attitude's heading when slow (PX4's heading is clockwise from north)."""
    from fmon.core.geo import GeoOrigin
    from fmon.ports.mavsdk_autopilot import pose_of

    origin = GeoOrigin(47.0, 8.0)
    lat, lon = origin.to_geo(300.0, 400.0)
    flying = pose_of(origin, lat, lon, 120.0, 10.0, 10.0, 270.0)  # north-east at 14 m/s
    assert flying.east_m == pytest.approx(300.0, abs=0.01)
    assert flying.north_m == pytest.approx(400.0, abs=0.01)
    assert flying.alt_m == 120.0
    assert flying.speed_m_s == pytest.approx(14.142, abs=1e-3)
    assert flying.yaw_rad == pytest.approx(0.25 * 3.141592653589793)  # the course, not 270
    slow = pose_of(origin, lat, lon, 0.0, 0.5, 0.0, 90.0)  # heading east, barely moving
    assert slow.yaw_rad == pytest.approx(0.0, abs=1e-9)
    unknown = pose_of(origin, lat, lon, 0.0, 0.0, 1.0, None)  # no attitude yet: the course
    assert unknown.yaw_rad == pytest.approx(0.0, abs=1e-9)


def test_the_failsafe_is_set_before_arming_and_before_taking_over() -> None:
    from fmon.core.failsafe import RETURN, failsafe_of

    rules = SMALL.failsafe_rules(4)
    fs = failsafe_of(2, rules)
    clock = ManualClock()
    ap = FakeAutopilot(clock, climb_m_s=2.0)
    asyncio.run(take_off(ap, clock, 300.0, _never, failsafe=fs))
    assert ap.params == {"COM_OBL_RC_ACT": RETURN, "COM_OF_LOSS_T": 1.0,
                         "RTL_RETURN_ALT": fs.return_alt_m}  # fmt: skip
    assert ap.log.index("param COM_OBL_RC_ACT 3") < ap.log.index("arm")
    flying = FakeAutopilot(ManualClock(), in_air=True)
    asyncio.run(take_off(flying, flying.clock, 300.0, _never, failsafe=fs))
    assert flying.params["COM_OBL_RC_ACT"] == RETURN  # a plane taken over gets it too
    stubborn = FakeAutopilot(ManualClock(), refuse_params=frozenset({"COM_OBL_RC_ACT"}))
    with pytest.raises(FlightError, match=r"did not take fmon's failsafe .*Return at"):
        asyncio.run(take_off(stubborn, stubborn.clock, 300.0, _never, failsafe=fs))
    assert "arm" not in stubborn.log  # it never flies without one


def test_return_altitudes_clear_the_formation_and_stack_overlapping_homes() -> None:
    from fmon.core.failsafe import return_altitude

    for name in ("small", "exp2_1"):
        m = mission.load(name)
        n = m.team.uavs
        rules = m.failsafe_rules(n)
        alts = [return_altitude(k, rules) for k in range(n)]
        top = m.uav.alt_m + m.guidance.heat_climb_m
        assert min(alts) >= top + 2 * m.uav.safety_radius_m
        homes = m.start_line(n)
        reach = 2 * (m.uav.loiter_radius_m + m.uav.safety_radius_m)
        for i, j in itertools.combinations(range(n), 2):
            d = ((homes[i][0] - homes[j][0]) ** 2 + (homes[i][1] - homes[j][1]) ** 2) ** 0.5
            if d < reach:  # their circles at home could touch: stacked apart
                assert abs(alts[i] - alts[j]) >= 2 * m.uav.safety_radius_m


def test_a_plane_far_from_its_start_point_is_not_armed() -> None:
    from fmon.agent.flight import StartPoint

    clock = ManualClock()
    ap = FakeAutopilot(clock)  # at (0, 0)
    far = StartPoint(1_550_000.0, 0.0, 500.0, "UAV 0 of small")
    with pytest.raises(FlightError, match=r"1550\.0 km from the start point of UAV 0 of small"):
        asyncio.run(take_off(ap, clock, 300.0, _never, start=far))
    assert "arm" not in ap.log
    near = StartPoint(300.0, 0.0, 500.0, "UAV 0 of small")
    assert asyncio.run(take_off(ap, clock, 300.0, _never, start=near))
