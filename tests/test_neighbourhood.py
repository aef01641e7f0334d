"""A brain's table of its neighbours against the plain record it replaces: the newest
state of each peer by its time, in the order first heard, turn rates from the last two
states, silence after the time-out, whether the states come in lists or in blocks."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fmon import mission
from fmon.core import guidance
from fmon.core.brain import Brain, Pose
from fmon.core.messages import UavState
from fmon.core.neighbourhood import (
    MAX_AGE_S,
    OUT_OF_FORMATION,
    Neighbourhood,
    StateBlock,
    TableRows,
)  # fmt: skip

ME, TEAM = 0, 5
TIMEOUT_S, KEEP_S = 3.0, 6.0


class Record:
    """The dicts of messages a brain kept: what ``Neighbourhood`` must agree with."""

    def __init__(self) -> None:
        self.newest: dict[int, UavState] = {}
        self.previous: dict[int, UavState] = {}
        self.heard: dict[int, float] = {}
        self.silent: dict[int, UavState] = {}

    def take(self, states: list[UavState], now: float) -> None:
        for s in states:
            old = self.newest.get(s.uav)
            if s.uav != ME and (old is None or s.t > old.t):
                self.newest[s.uav] = s
                self.silent.pop(s.uav, None)
                self.heard[s.uav] = now
                if old is not None:
                    self.previous[s.uav] = old
                else:
                    self.previous.pop(s.uav, None)

    def sweep(self, now: float) -> None:
        for uav in [u for u, at in self.heard.items() if now - at > TIMEOUT_S]:
            self.silent[uav] = self.newest.pop(uav)
            del self.heard[uav]
        for uav in [u for u, s in self.silent.items() if now - s.t > KEEP_S]:
            del self.silent[uav]

    def rate(self, uav: int) -> float:
        s, p = self.newest[uav], self.previous.get(uav)
        return 0.0 if p is None else guidance.wrap(s.yaw_rad - p.yaw_rad) / (s.t - p.t)


def _state(uav: int, t: float, yaw: float, east: float, phase: float, mode: str) -> UavState:
    return UavState(
        uav=uav, seq=1, t=t, east_m=east, north_m=0.5 * east, alt_m=300.0, yaw_rad=yaw,
        speed_m_s=20.0, vel_east_m_s=20.0 * math.cos(yaw), vel_north_m_s=20.0 * math.sin(yaw),
        va_east_m=east + 1.0, va_north_m=2.0, phase_rad=phase, mode=mode,
    )  # fmt: skip


message = st.builds(
    _state, uav=st.integers(0, TEAM + 1), t=st.floats(0.0, 20.0), yaw=st.floats(-4.0, 4.0),
    east=st.floats(-800.0, 800.0), phase=st.floats(-3.2, 3.2),
    mode=st.sampled_from(["formation", "formation", "operator"]),
)  # fmt: skip
step = st.tuples(
    st.sampled_from(["list", "block", "sweep"]), st.lists(message, max_size=6),
    st.floats(0.0, 2.0), st.integers(0, 63),
)  # fmt: skip


@settings(max_examples=300, deadline=None)
@given(steps=st.lists(step, max_size=25), keep_blocks=st.sampled_from([0, 2, 32]))
def test_the_table_keeps_what_the_record_kept(steps, keep_blocks) -> None:
    table, record, now = Neighbourhood(ME, TEAM, keep_blocks), Record(), 0.0
    for kind, states, advance, pick in steps:
        now += advance
        if kind == "sweep":
            table.sweep(now, TIMEOUT_S, KEEP_S)
            record.sweep(now)
        elif kind == "list":
            table.take(StateBlock(states), None, now)
            record.take(states, now)
        elif states:  # a block of which some rows reach this UAV, in order
            rows = np.array([i for i in range(len(states)) if pick >> i & 1], dtype=np.int64)
            table.take(StateBlock(states), rows, now)
            record.take([states[i] for i in rows], now)
        assert list(table.newest().items()) == list(record.newest.items())
        assert table.silent_rows().tolist() == [
            [u, s.t, s.east_m, s.north_m, s.vel_east_m_s, s.vel_north_m_s]
            for u, s in sorted(record.silent.items())
        ]  # fmt: skip
        assert table.any_silent == bool(record.silent)
        ids, rows, mean = table.near(10.0, 5.0, 600.0, now, 0.3)
        near = [s for s in record.newest.values()
                if math.hypot(s.east_m - 10.0, s.north_m - 5.0) < 600.0]  # fmt: skip
        assert ids.tolist() == [s.uav for s in near]
        for s, row in zip(near, rows.tolist(), strict=True):
            age = min(max(now - s.t, 0.0), MAX_AGE_S)
            assert row == [s.east_m + s.vel_east_m_s * age, s.north_m + s.vel_north_m_s * age,
                           s.vel_east_m_s, s.vel_north_m_s, record.rate(s.uav)]  # fmt: skip
        phases = [s.phase_rad for s in near if s.mode not in OUT_OF_FORMATION]
        assert mean == guidance.circular_mean([0.3, *phases])
        ids, vas = table.formation_within(10.0, 5.0, 600.0)
        assert list(zip(ids.tolist(), map(tuple, vas.tolist()), strict=True)) == [
            (s.uav, (s.va_east_m, s.va_north_m)) for s in near if s.mode not in OUT_OF_FORMATION
        ]  # fmt: skip


@settings(max_examples=100, deadline=None)
@given(steps=st.lists(step, max_size=25))
def test_a_table_in_a_teams_rows_keeps_what_its_own_kept(steps) -> None:
    """A brain's table kept in its rows of a team's arrays (``TableRows.row``, the offline
    engine's) reads as a table in its own arrays, and leaves the other brains' rows alone;
    a peer beyond the team's rows is refused."""
    size = TEAM + 2  # every id the messages carry
    team = TableRows.of(3, size)
    shared, own, now = Neighbourhood(ME, size, rows=team.row(1)), Neighbourhood(ME, size), 0.0
    for kind, states, advance, pick in steps:
        now += advance
        for table in (shared, own):
            if kind == "sweep":
                table.sweep(now, TIMEOUT_S, KEEP_S)
            elif states:
                rows = np.array([i for i in range(len(states)) if pick >> i & 1], dtype=np.int64)
                table.take(StateBlock(states), None if kind == "list" else rows, now)
        assert list(shared.newest().items()) == list(own.newest().items())
        assert (shared.count, shared.any_silent) == (own.count, own.any_silent)
        assert team.count[1] == own.count
        assert team.any_silent[1] == own.any_silent
        assert np.array_equal(team.table[1], own.table)
        assert np.array_equal(team.order[1, : own.count], own.order[: own.count])
        assert np.array_equal(team.silent[1], own.silent)
        assert shared.silent_rows().tolist() == own.silent_rows().tolist()
        assert shared.near(10.0, 5.0, 600.0, now, 0.3)[0].tolist() == own.near(
            10.0, 5.0, 600.0, now, 0.3
        )[0].tolist()  # fmt: skip
    for other in (0, 2):
        assert not team.table[other].any()
        assert team.count[other] == 0
    with pytest.raises(ValueError, match="beyond the team"):
        shared.take(StateBlock([_state(size, now + 1.0, 0.0, 0.0, 0.0, "formation")]), None, now)


FINITE = st.floats(-5e4, 5e4, allow_nan=False)
SMALL = mission.load("small")
BRAIN = Brain(0, SMALL.brain_config(1), np.zeros(SMALL.grid.shape, bool),
              Pose(100.0, 100.0, 300.0, 0.0, 20.0))  # fmt: skip


@settings(max_examples=100, deadline=None)
@given(
    t=st.floats(0.0, 1e5),
    uavs=st.lists(
        st.tuples(FINITE, FINITE, st.floats(0.0, 3000.0), st.floats(-4.0, 4.0),
                  st.floats(0.0, 60.0), FINITE, FINITE, st.booleans(), st.booleans()),
        min_size=1, max_size=6,
    ),
)  # fmt: skip
def test_a_teams_block_is_the_block_of_the_brains_messages(t, uavs) -> None:
    """``StateBlock.of_team`` (the engine's) gives the rows and the messages a block of the
    messages of ``Brain.state`` gives, to the bit."""
    messages, poses, extras = [], [], []
    for uav, (e, n, alt, yaw, speed, va_e, va_n, patrolling, reserve) in enumerate(uavs):
        brain, pose = BRAIN, Pose(e, n, alt, yaw, speed)
        brain.uav, brain.va, brain.patrolling = uav, np.array([va_e, va_n]), patrolling
        brain.roles.side.rank = 0 if reserve else None
        extras.append(brain.state_extra())
        brain._seq -= 1  # the same sequence number again, for the message
        messages.append(brain.state(t, pose))
        poses.append(pose)
    ids = np.arange(len(uavs), dtype=np.int64)
    team = StateBlock.of_team(t, ids, *np.array(poses).T.copy(), np.array(extras, dtype=np.float64))
    sent = StateBlock(messages)
    assert team.rows.tobytes() == sent.rows.tobytes()
    assert team.uav.tolist() == sent.uav.tolist()
    assert team.top == sent.top
    assert team.messages.tolist() == messages
