"""The offline engine's in-memory mesh: without faults, delivery straight to the receivers'
lists must be what the time-ordered queue delivers."""

from __future__ import annotations

import math

import msgspec
from hypothesis import given, settings
from hypothesis import strategies as st

from fmon.core.cadence import Inbox
from fmon.core.messages import FireDelta, MapSnapshot, UavState
from fmon.ports.memory_bus import MemoryBus

N = 4


def _state(uav: int, seq: int, t: float, east: float) -> UavState:
    return UavState(
        uav=uav, seq=seq, t=t, east_m=east, north_m=0.0, alt_m=300.0, yaw_rad=0.0,
        speed_m_s=20.0, vel_east_m_s=20.0, vel_north_m_s=0.0, va_east_m=0.0, va_north_m=0.0,
        phase_rad=0.0,
    )  # fmt: skip


action = st.tuples(
    st.sampled_from(["fire", "map", "state", "collect"]), st.integers(0, N - 1),
    st.floats(0.0, 10.0), st.floats(0.0, 3000.0),
)  # fmt: skip


@settings(max_examples=200, deadline=None)
@given(actions=st.lists(action, max_size=40), monotone=st.booleans())
def test_direct_delivery_equals_the_queue(actions, monotone) -> None:
    if monotone:
        actions = sorted(actions, key=lambda a: a[2])
    direct, queued = MemoryBus(N, 1500.0), MemoryBus(N, 1500.0)
    queued._direct = False  # the queue path, as with faults, but none drawn
    positions = [(0.0, 0.0), (1000.0, 0.0), (2000.0, 0.0), (3000.0, 0.0)]
    for seq, (kind, uav, t, east) in enumerate(actions):
        for bus in (direct, queued):
            if kind == "fire":
                bus.publish_fire(t, FireDelta(uav=uav, seq=seq, t=t, on=[seq], off=[]))
            elif kind == "map":
                bus.publish_map(t, MapSnapshot(uav=uav, seq=seq, t=t, bits=b"\\0", cells=0,
                                               digest=""))  # fmt: skip
            elif kind == "state":
                bus.publish_states(t, [_state(uav, seq, t, east)], positions)
        if kind == "collect":
            assert _lists(direct.collect(t)) == _lists(queued.collect(t))
    assert _lists(direct.collect(1e9)) == _lists(queued.collect(1e9))


def _lists(inboxes: list[Inbox]) -> list[tuple[list, list, list]]:
    """Each inbox's messages by kind, its state blocks' rows as their messages."""
    return [(box.fire, box.state_messages(), box.maps) for box in inboxes]


XY = st.tuples(st.floats(-3000.0, 3000.0), st.floats(-3000.0, 3000.0))


@settings(max_examples=200, deadline=None)
@given(senders=st.lists(st.tuples(st.integers(0, N - 1), XY), min_size=1, max_size=6),
       receivers=st.lists(XY, min_size=N, max_size=N), direct=st.booleans())  # fmt: skip
def test_a_state_reaches_the_others_within_range(senders, receivers, direct) -> None:
    """Each receiver gets the states of the senders closer than the range, not its own."""
    bus = MemoryBus(N, 1500.0)
    bus._direct = direct
    states = [msgspec.structs.replace(_state(uav, k, 1.0, e), north_m=n)
              for k, (uav, (e, n)) in enumerate(senders)]  # fmt: skip
    bus.publish_states(1.0, states, receivers)
    for to, box in enumerate(bus.collect(1.0)):
        want = [s for s in states if s.uav != to and math.hypot(
            s.east_m - receivers[to][0], s.north_m - receivers[to][1]) < 1500.0]  # fmt: skip
        assert box.state_messages() == want
