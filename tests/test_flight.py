"""Plane model, VA following, synchronisation and collision avoidance (sec. 3.1, 5.3)."""

from __future__ import annotations

import math

import msgspec
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fmon import mission
from fmon.core import aircraft, guidance
from fmon.core.avoidance import FireGrid
from fmon.core.brain import Brain, Observation, Pose

# VAs pinned where a test puts them: no re-initialisation however far the UAV is (sec. 5.2),
# and none held inside the area (the tests fly about the frame's origin).
_EXP1 = mission.load("exp1")
M = msgspec.structs.replace(
    _EXP1,
    formation=msgspec.structs.replace(_EXP1.formation, reinit_distance_m=1e6, keep_inside=False),
)
CFG = M.brain_config()
P = CFG.limits
NO_FIRE = np.zeros(M.grid.shape, dtype=bool)


def _planes(poses: list[Pose]) -> aircraft.PlaneStates:
    return aircraft.PlaneStates(
        east_m=np.array([p.east_m for p in poses]), north_m=np.array([p.north_m for p in poses]),
        alt_m=np.array([p.alt_m for p in poses]), yaw_rad=np.array([p.yaw_rad for p in poses]),
        speed_m_s=np.array([p.speed_m_s for p in poses]),
    )  # fmt: skip


def _pose(s: aircraft.PlaneStates, i: int) -> Pose:
    return Pose(float(s.east_m[i]), float(s.north_m[i]), float(s.alt_m[i]), float(s.yaw_rad[i]),
                float(s.speed_m_s[i]))  # fmt: skip


def test_turn_rate_is_g_tan_roll_over_v() -> None:
    s = _planes([Pose(0, 0, 300, 0, 20.0)])
    roll = math.radians(20)
    for _ in range(50):  # let the attitude loop settle
        aircraft.step(
            s, np.array([roll]), np.zeros(1), np.array([P.thrust_for_speed(20.0)]), P, 0.1
        )
    yaw0 = float(s.yaw_rad[0])
    aircraft.step(s, np.array([roll]), np.zeros(1), np.array([P.thrust_for_speed(20.0)]), P, 1.0)
    rate = guidance.wrap(float(s.yaw_rad[0]) - yaw0)
    assert rate == pytest.approx(-9.81 * math.tan(roll) / 20.0, rel=0.01)  # right bank: clockwise


def test_speed_follows_thrust_between_limits() -> None:
    s = _planes([Pose(0, 0, 300, 0, 20.0)] * 3)
    for _ in range(400):
        aircraft.step(s, np.zeros(3), np.zeros(3), np.array([0.0, 0.7, 1.0]), P, 0.1)
    assert s.speed_m_s == pytest.approx([P.v_min_m_s, P.steady_speed(0.7), P.v_max_m_s], rel=1e-3)


@pytest.mark.parametrize("start", [(0, 0, 0.0), (-900, 300, 2.0), (50, -20, -1.0), (400, 400, 3.0)])
def test_va_following_ends_in_an_anticlockwise_circle_of_r_l(start) -> None:
    x, y, yaw = start
    brain = Brain(0, CFG, NO_FIRE, Pose(x, y, 300, yaw, 21.0))
    brain.va = np.array([0.0, 0.0])
    s = _planes([Pose(x, y, 300, yaw, 21.0)])
    radii, turn = [], 0.0
    for k in range(3000):
        out = brain.step(Observation(t=k * 0.1, pose=_pose(s, 0)))
        c = out.command
        before = math.atan2(s.north_m[0], s.east_m[0])
        aircraft.step(
            s, np.array([c.roll_rad]), np.array([c.pitch_rad]), np.array([c.thrust]), P, 0.1
        )
        if k >= 2000:
            radii.append(math.hypot(s.east_m[0], s.north_m[0]))
            turn += guidance.wrap(math.atan2(s.north_m[0], s.east_m[0]) - before)
    assert np.mean(radii) == pytest.approx(M.uav.loiter_radius_m, rel=0.05)
    assert np.ptp(radii) < 0.1 * M.uav.loiter_radius_m
    assert turn > 2 * math.pi  # anticlockwise, more than a full turn in 100 s
    assert abs(s.alt_m[0] - 300) < 5


def test_sync_thrust_slows_the_leader_and_speeds_the_laggard() -> None:
    assert (
        guidance.sync_thrust(0.5, [0.0])
        < guidance.THRUST_NOMINAL
        < guidance.sync_thrust(-0.5, [0.0])
    )
    assert guidance.sync_thrust(0.0, [0.0, 0.0]) == pytest.approx(0.7)
    assert 0.4 <= guidance.sync_thrust(3.0, [-3.0]) <= 1.0
    # angles are averaged as angles: across the +-pi cut the mean is pi, not 0
    assert (
        abs(guidance.wrap(guidance.circular_mean([math.pi - 0.1, -math.pi + 0.1]) - math.pi)) < 1e-9
    )


def _fly_pair(
    first: Pose, second: Pose, vas: list[tuple[float, float]], m: mission.Mission, steps: int
):
    cfg = m.brain_config()
    brains = [Brain(i, cfg, NO_FIRE, p) for i, p in enumerate((first, second))]
    for b, va in zip(brains, vas, strict=True):
        b.va = np.array(va, dtype=float)
    s = _planes([first, second])
    gaps, phases = [], []
    for k in range(steps):
        t = k * 0.1
        states = [b.state(t, _pose(s, i)) for i, b in enumerate(brains)]
        cmds = [b.step(Observation(t=t, pose=_pose(s, i), states=[states[1 - i]]))
                for i, b in enumerate(brains)]  # fmt: skip
        aircraft.step(s, np.array([c.command.roll_rad for c in cmds]),
                        np.array([c.command.pitch_rad for c in cmds]),
                        np.array([c.command.thrust for c in cmds]), cfg.limits, 0.1)  # fmt: skip
        gaps.append(math.hypot(s.east_m[0] - s.east_m[1], s.north_m[0] - s.north_m[1]))
        phases.append([states[i].phase_rad for i in range(2)])
    return np.array(gaps), np.array(phases)


OFFSETS = range(-140, 141, 20)  # lateral offsets of the second plane, m


def _head_on(m: mission.Mission, offset: float) -> float:
    a = Pose(1000, 2500, 300, 0.0, 21.0)
    b = Pose(3000, 2500 + offset, 300, math.pi, 21.0)
    # each VA a hair to its UAV's left, so eq. 14 holds and both fly (nearly) straight
    gaps, _ = _fly_pair(a, b, [(6000, 2501), (-2000, 2499 + offset)], m, 700)
    return float(gaps.min())


def test_two_planes_head_on_with_avoidance_never_collide() -> None:
    closest = [_head_on(M, o) for o in OFFSETS]
    assert min(closest) > 2 * M.uav.safety_radius_m, closest


def test_head_on_without_avoidance_does_collide() -> None:
    """The check above can fail: with avoidance off some of the same encounters collide."""
    m = msgspec.structs.replace(
        M, modules=msgspec.structs.replace(M.modules, collision_avoidance=False)
    )
    closest = [_head_on(m, o) for o in OFFSETS]
    assert min(closest) < 2 * M.uav.safety_radius_m, closest


def test_synchronisation_brings_loiter_phases_together() -> None:
    a = Pose(2150, 2000, 300, math.pi / 2, 21.0)  # phase 0
    b = Pose(2250, 2300, 300, -math.pi / 2, 21.0)  # phase pi, VAs 400 m apart (< d_n)
    vas = [(2000, 2000), (2400, 2000 + 300)]
    _, phases = _fly_pair(a, b, vas, M, 3000)
    late = np.abs([guidance.wrap(p0 - p1) for p0, p1 in phases[-300:]])
    assert late.max() < 0.2
    m = msgspec.structs.replace(
        M, modules=msgspec.structs.replace(M.modules, synchronisation=False)
    )
    _, phases = _fly_pair(a, b, vas, m, 3000)
    late = np.abs([guidance.wrap(p0 - p1) for p0, p1 in phases[-300:]])
    assert late.mean() > 1.0  # started half a turn apart and stays so


def _closest_by_brute_force(east, north, yaw, speed, omega, neighbours, horizon) -> float:
    from conftest import eq1_arc

    t = np.linspace(0.5, horizon, max(2, int(2 * horizon)))
    e, n = eq1_arc(east, north, yaw, speed, omega, t)
    gaps = []
    for nb_e, nb_n, nb_ve, nb_vn, nb_rate in neighbours.tolist():
        nb_yaw, nb_v = math.atan2(nb_vn, nb_ve), math.hypot(nb_ve, nb_vn)
        ne, nn = eq1_arc(nb_e, nb_n, nb_yaw, nb_v, nb_rate, t)
        gaps.append(float(np.hypot(e - ne, n - nn).min()))
    return min(gaps)


def _fire_hits_by_brute_force(east, north, yaw, speed, omega, fire, cell_m) -> int:
    """Look-ahead points of a constant-rate turn (eq. 1, closed form) on a fire cell."""
    from fmon.core.avoidance import FIRE_LOOKAHEAD_S

    hits = 0
    for t in FIRE_LOOKAHEAD_S:
        if abs(omega) < 1e-6:
            e, n = east + speed * math.cos(yaw) * t, north + speed * math.sin(yaw) * t
        else:
            rad = speed / omega
            e = east + rad * (math.sin(yaw + omega * t) - math.sin(yaw))
            n = north - rad * (math.cos(yaw + omega * t) - math.cos(yaw))
        r, c = math.floor(n / cell_m), math.floor(e / cell_m)
        hits += bool(0 <= r < fire.shape[0] and 0 <= c < fire.shape[1] and fire[r, c])
    return hits


@settings(max_examples=300, deadline=None)
@given(
    yaw=st.floats(-math.pi, math.pi), omega_des=st.floats(-0.4, 0.4),
    hold=st.one_of(st.none(), st.floats(-0.4, 0.4)), seed=st.integers(0, 10_000),
    count=st.integers(1, 9), with_fire=st.booleans(),
)  # fmt: skip
def test_turn_resolution_keeps_the_nearest_safe_turn_rate(
    yaw, omega_des, hold, seed, count, with_fire
):
    """``resolve_turn`` against its definition, candidate by candidate: the desired turn
    rate if safe, else the held one if safe (and, given a fire map, off the fire), else of
    the safe candidates those crossing the fewest fire cells, of them the one nearest the
    desired rate, else the candidate with the largest clearance."""
    from fmon.core.avoidance import resolve_turn

    rng = np.random.default_rng(seed)
    # (M, 5): east, north, velocity east, north, turn rate
    neighbours = np.array([
        (*rng.uniform(100.0, 900.0, 2), *rng.uniform(-25.0, 25.0, 2), rng.uniform(-0.3, 0.3))
        for _ in range(count)
    ])  # fmt: skip
    fire = rng.random((100, 100)) < 0.3 if with_fire else None
    args = (500.0, 500.0, yaw, 20.0)
    omega_max, clearance, horizon = 0.4, 66.0, 12.0
    grid = None if fire is None else FireGrid(fire, 10.0)
    choice = resolve_turn(
        Pose(args[0], args[1], 300.0, *args[2:]), omega_des, omega_max,
        neighbours, clearance, horizon, hold, grid,
    )  # fmt: skip

    def gap(w: float) -> float:
        return _closest_by_brute_force(*args, w, neighbours, horizon)

    def hits(w: float) -> int:
        return 0 if fire is None else _fire_hits_by_brute_force(*args, w, fire, 10.0)

    assert choice.clearance_m == pytest.approx(gap(choice.omega), abs=1e-9)
    if gap(omega_des) >= clearance:
        assert choice.omega == omega_des
        return
    if hold is not None and gap(hold) >= clearance and hits(hold) == 0:
        assert choice.omega == hold
        return
    steps = [float(w) for w in np.linspace(-1.0, 1.0, 21) * omega_max]
    tried = [omega_des, *([] if hold is None else [hold]), *steps]
    safe = [w for w in tried if gap(w) >= clearance]
    if safe:
        least = min(hits(w) for w in safe)
        best = min(abs(w - omega_des) for w in safe if hits(w) == least)
        assert choice.omega in safe
        assert hits(choice.omega) == least
        assert abs(choice.omega - omega_des) <= best + 1e-9
    else:
        assert choice.clearance_m == pytest.approx(max(gap(w) for w in tried), abs=1e-9)


def test_holding_a_manoeuvre_after_the_neighbour_has_gone_flies_on() -> None:
    """A conflict starts the hold; the neighbour then leaves d_n (or falls silent) while the
    hold lasts: the step must fly the desired turn, not fail on an empty neighbourhood."""
    from fmon.core.avoidance import resolve_turn
    from fmon.core.messages import UavState

    assert (
        resolve_turn(
            Pose(0.0, 0.0, 300.0, 0.0, 20.0), 0.1, 0.4, np.empty((0, 5)), 66.0, 12.0, 0.2
        ).omega
        == 0.1
    )
    brain = Brain(0, CFG, NO_FIRE, Pose(2000.0, 2000.0, 300.0, 0.0, 20.0))
    head_on = UavState(uav=1, seq=1, t=0.0, east_m=2100.0, north_m=2000.0, alt_m=300.0,
                       yaw_rad=3.14159, speed_m_s=20.0, vel_east_m_s=-20.0, vel_north_m_s=0.0,
                       va_east_m=2100.0, va_north_m=2150.0, phase_rad=0.0)  # fmt: skip
    out = brain.step(Observation(t=0.0, pose=Pose(2000.0, 2000.0, 300.0, 0.0, 20.0),
                                 states=[head_on]))  # fmt: skip
    assert out.conflicts == (1,)
    far = Pose(9000.0, 9000.0, 300.0, 0.0, 20.0)  # the neighbour is now beyond d_n
    out = brain.step(Observation(t=0.5, pose=far))
    assert out.conflicts == ()
    assert math.isfinite(out.command.roll_rad)


def test_neighbour_turn_rate_from_its_last_two_states_and_a_clock_going_back() -> None:
    """Dead reckoning turns a neighbour at the rate its last two states show; a state whose
    time went back (an older sample under a newer seq) changes nothing: states are taken by
    their time, so the two a rate comes from are always apart in time."""
    from fmon.core.messages import UavState

    def state(seq: int, t: float, yaw: float) -> UavState:
        return UavState(uav=1, seq=seq, t=t, east_m=2100.0, north_m=2000.0, alt_m=300.0,
                        yaw_rad=yaw, speed_m_s=20.0, vel_east_m_s=20.0, vel_north_m_s=0.0,
                        va_east_m=2100.0, va_north_m=2150.0, phase_rad=0.0)  # fmt: skip

    brain = Brain(0, CFG, NO_FIRE, Pose(2000.0, 2000.0, 300.0, 0.0, 20.0))
    pose = Pose(2000.0, 2000.0, 300.0, 0.0, 20.0)

    def rate() -> float:  # what dead reckoning turns it at
        ids, rows, _ = brain._nearby.near(2000.0, 2000.0, 1e9, 0.0, 0.0)
        assert ids.tolist() == [1]
        return float(rows[0, 4])

    for seq, t, yaw in ((1, 0.0, 3.1), (2, 0.5, -3.1)):  # across +-pi: 0.0832 rad in 0.5 s
        brain.step(Observation(t=t, pose=pose, states=[state(seq, t, yaw)]))
    assert rate() == pytest.approx((2 * math.pi - 6.2) / 0.5)
    brain.step(Observation(t=0.6, pose=pose, states=[state(3, 0.0, 0.0)]))  # clock went back
    assert rate() == pytest.approx((2 * math.pi - 6.2) / 0.5)  # as it was
    assert brain.neighbours[1].seq == 2
    # its agent restarted: sequence numbers from 1 again, a newer time: taken, and the rate
    # comes from it and the state before
    brain.step(Observation(t=1.0, pose=pose, states=[state(1, 0.9, -3.0)]))
    assert rate() == pytest.approx(0.1 / 0.4)
