"""In-memory mesh for the offline engine and tests: the real message types, no network.

The engine sends a whole step's messages at once (``publish_states`` works out every
sender-receiver range in one distance matrix) and collects every UAV's inbox at once;
``endpoint(uav)`` is one UAV's view of the same bus as the ``Mesh`` port, for code written
against the port (the agent's wiring in tests).

Fire deltas go to every other UAV, state messages to the UAVs within range of the sender.
Without faults a state step's messages travel as one block (``neighbourhood.StateBlock``):
each receiver gets the block and the rows in its range, and takes them in a few array
operations (with hundreds of UAVs in range of one another a list per receiver would cost
more than their flight).
For tests it can drop, delay, duplicate and (with a delay spread) reorder messages, driven
by a seeded ``numpy.random.Generator``. Without faults a message is due when it is sent and
goes straight into its receiver's list (no queue: the engine sends ~30 000 a minute).
"""

from __future__ import annotations

import heapq
import itertools
import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from fmon.core.cadence import Inbox
from fmon.core.messages import FireDelta, MapSnapshot, UavState
from fmon.core.neighbourhood import EAST, NORTH, StateBlock, in_range
from fmon.ports.protocols import Clock, PeerMessage


@dataclass(frozen=True, slots=True)
class Faults:
    drop: float = 0.0  #: probability a delivery is lost
    duplicate: float = 0.0  #: probability a delivery arrives twice
    delay_s: float = 0.0  #: fixed latency
    jitter_s: float = 0.0  #: extra uniform latency in [0, jitter): reorders messages


@dataclass
class MemoryBus:
    n: int
    state_range_m: float = float("inf")
    faults: Faults = Faults()
    rng: np.random.Generator = field(default_factory=lambda: np.random.default_rng(0))

    def __post_init__(self) -> None:
        self._queue: list[tuple[float, int, int, FireDelta | UavState | MapSnapshot]] = []
        self._order = itertools.count()
        self._direct = self.faults == Faults()
        #: without faults: per kind (``_KIND``, then the state blocks), per receiver that has
        #: any, the messages in sending order and their sending times
        self._msgs: list[dict[int, list]] = self._empty()
        self._times: list[dict[int, list[float]]] = self._empty()
        self._newest = -math.inf  #: latest sending time held (-inf: nothing held)
        self._in_order = True  #: every list is in time order (the engine's way)
        #: what ``collect`` hands out while nothing is held: one empty inbox per receiver,
        #: read only (an ``Inbox``'s lists are read, never changed, by their readers)
        self.idle = [Inbox() for _ in range(self.n)]
        one = np.zeros(1)  # the range kernel loaded before any clock runs
        in_range(one, one, np.zeros(1, np.int64), np.zeros((1, 2)), 1.0)

    def _send(
        self, t: float, receivers: Iterable[int], msg: FireDelta | UavState | MapSnapshot
    ) -> None:
        """``msg``, sent at ``t``, to each of ``receivers`` in turn."""
        if self._direct:
            kind = _KIND[type(msg)]
            held, at = self._msgs[kind], self._times[kind]
            for to in receivers:
                held.setdefault(to, []).append(msg)
                at.setdefault(to, []).append(t)
            self._in_order = self._in_order and t >= self._newest
            self._newest = max(self._newest, t)
            return
        f = self.faults
        for to in receivers:
            copies = 0 if (f.drop and self.rng.random() < f.drop) else 1
            if copies and f.duplicate and self.rng.random() < f.duplicate:
                copies = 2
            for _ in range(copies):
                due = t + f.delay_s + (self.rng.random() * f.jitter_s if f.jitter_s else 0.0)
                heapq.heappush(self._queue, (due, next(self._order), to, msg))

    def publish_fire(self, t: float, delta: FireDelta) -> None:
        self._send(t, (to for to in range(self.n) if to != delta.uav), delta)

    def publish_map(self, t: float, snap: MapSnapshot) -> None:
        self._send(t, (to for to in range(self.n) if to != snap.uav), snap)

    def publish_states(
        self, t: float, states: list[UavState], positions: npt.ArrayLike
    ) -> None:  # fmt: skip
        """Send each state to every other UAV within ``state_range_m`` of its sender;
        ``positions`` are the receivers' (N, 2) east, north (one per UAV)."""
        if states:
            self.publish_block(t, StateBlock(states), positions)

    def publish_block(self, t: float, block: StateBlock, positions: npt.ArrayLike) -> None:
        """``publish_states`` of a block of states (``StateBlock.of_team``: the engine's
        way); ``positions``: the receivers' (N, 2) east, north."""
        if not len(block):
            return
        to = np.ascontiguousarray(positions, dtype=np.float64).reshape(-1, 2)
        east, north = (np.ascontiguousarray(block.rows[:, k]) for k in (EAST, NORTH))
        start, rows = in_range(east, north, block.uav, to, float(self.state_range_m))
        if self._direct:  # each receiver: the block, and the rows in its range
            held, at = self._msgs[_BLOCKS], self._times[_BLOCKS]
            bounds = start.tolist()
            for receiver in np.flatnonzero(start[1:] > start[:-1]).tolist():
                held.setdefault(receiver, []).append(
                    (block, rows[bounds[receiver] : bounds[receiver + 1]])
                )
                at.setdefault(receiver, []).append(t)
            self._in_order = self._in_order and t >= self._newest
            self._newest = max(self._newest, t)
            return
        ok = np.zeros((len(block), len(to)), dtype=np.bool_)  # sender -> receivers
        ok[rows, np.repeat(np.arange(len(to)), np.diff(start))] = True
        for state, row in zip(block.messages.tolist(), ok, strict=True):
            self._send(t, np.flatnonzero(row).tolist(), state)

    def collect(self, t: float) -> list[Inbox]:
        """Everything due by ``t``, per receiver, in the order it fell due."""
        if self._direct and self._newest == -math.inf:  # nothing held: the idle inboxes
            return self.idle
        if self._direct and self._in_order and self._newest <= t:
            # sent in time order and all due (the engine's way): the lists as they stand
            fire, states, maps, blocks = self._msgs
            self._msgs, self._times = self._empty(), self._empty()
            self._newest, self._in_order = -math.inf, True
            nothing: list = []  # read only, shared by the inboxes without a kind
            return [
                Inbox(fire.get(to, nothing), states.get(to, nothing), maps.get(to, nothing), None,
                      blocks.get(to, nothing))
                for to in range(self.n)
            ]  # fmt: skip
        inbox = [Inbox() for _ in range(self.n)]
        if self._direct:
            self._collect_direct(t, inbox)
        while self._queue and self._queue[0][0] <= t:
            _, _, to, msg = heapq.heappop(self._queue)
            _file(inbox[to], msg)
        return inbox

    def collect_for(self, to: int, t: float) -> Inbox:
        """What is due for receiver ``to`` by ``t``, in the order it fell due (the others'
        messages stay held), the states as a list (the ``Mesh`` port's inbox)."""
        box = Inbox()
        if self._direct:
            box.fire, box.states, box.maps, box.state_blocks = (
                _take_due(held_kind, at_kind, to, t)
                for held_kind, at_kind in zip(self._msgs, self._times, strict=True)
            )
            box.states, box.state_blocks = box.state_messages(), []  # the port's lists
            return box  # _newest stays an upper bound of what is held: still correct
        mine = sorted(e for e in self._queue if e[2] == to and e[0] <= t)
        if mine:
            self._queue = [e for e in self._queue if not (e[2] == to and e[0] <= t)]
            heapq.heapify(self._queue)
        for _, _, _, msg in mine:
            _file(box, msg)
        return box

    def endpoint(
        self, uav: int, clock: Clock,
        positions: Callable[[], list[tuple[float, float]]] | None = None,
    ) -> BusEndpoint:  # fmt: skip
        """UAV ``uav``'s ``Mesh`` port on this bus, on ``clock``; ``positions()`` gives
        every UAV's position for the range of state messages (default: all at one point)."""
        return BusEndpoint(self, uav, clock, positions or (lambda: [(0.0, 0.0)] * self.n))

    def _empty(self) -> list[dict[int, list]]:
        return [{} for _ in range(len(_KIND) + 1)]

    def _collect_direct(self, t: float, inbox: list[Inbox]) -> None:
        """The queue's order without the queue (``collect`` hands over lists sent in time
        order and all due as they stand): each kind's due messages taken stably by time (an
        inbox keeps the kinds apart anyway)."""
        if self._newest == -math.inf:
            return  # nothing held
        taken = [
            [_take_due(held_kind, at_kind, to, t) for to in range(self.n)]
            for held_kind, at_kind in zip(self._msgs, self._times, strict=True)
        ]
        for to, box in enumerate(inbox):
            box.fire, box.states, box.maps, box.state_blocks = (
                taken_kind[to] for taken_kind in taken
            )  # fmt: skip
        if not any(at for at_kind in self._times for at in at_kind.values()):
            self._newest, self._in_order = -math.inf, True


def _take_due(
    held_kind: dict[int, list], at_kind: dict[int, list[float]], to: int, t: float
) -> list:  # fmt: skip
    """Receiver ``to``'s messages of one kind sent by ``t``, stably by time; the later
    ones stay held."""
    held, at = held_kind.pop(to, []), at_kind.pop(to, [])
    due = sorted((i for i, s in enumerate(at) if s <= t), key=at.__getitem__)
    later = [i for i, s in enumerate(at) if s > t]
    if later:
        held_kind[to], at_kind[to] = [held[i] for i in later], [at[i] for i in later]
    return [held[i] for i in due]


_KIND = {FireDelta: 0, UavState: 1, MapSnapshot: 2}  #: index of a message's list in an inbox
_BLOCKS = len(_KIND)  #: the index of the state blocks' lists (without faults)


def _file(box: Inbox, msg: FireDelta | UavState | MapSnapshot) -> None:
    (box.fire, box.states, box.maps)[_KIND[type(msg)]].append(msg)


@dataclass
class BusEndpoint:
    """One UAV's ``Mesh`` port on a ``MemoryBus``."""

    bus: MemoryBus
    uav: int
    clock: Clock
    positions: Callable[[], list[tuple[float, float]]]

    def publish(self, msg: PeerMessage) -> None:
        t = self.clock.now()
        if isinstance(msg, FireDelta):
            self.bus.publish_fire(t, msg)
        elif isinstance(msg, MapSnapshot):
            self.bus.publish_map(t, msg)
        else:
            self.bus.publish_states(t, [msg], self.positions())

    def drain(self) -> Inbox:
        return self.bus.collect_for(self.uav, self.clock.now())
