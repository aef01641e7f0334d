"""What one brain knows of its neighbours, as rows of numbers (sec. 4, message type 2).

A brain keeps each peer's newest state message. Every control step reads a few numbers of
each: who is within d_n, where dead reckoning puts them now, their turn rates, their loiter
phases (eq. 16); every state step a message from each peer in range may arrive. With
hundreds of UAVs in one another's radio range a Python pass per message or per neighbour
is what a step costs, so ``Neighbourhood`` keeps those numbers in a table with one row per
UAV of the team and takes the state messages in blocks (``StateBlock``: the offline
engine's bus hands every receiver the one block of a state step and the rows in its range)
with a few array operations, and a step reads them in one compiled call (``near``).

Its rules are the brain's (``brain.Brain``):

- a state is taken when it is newer, by its time, than the one held of a peer heard
  within the neighbour time-out (a peer gone silent takes any state); its turn rate is
  worked out from the yaws of the two (0 for a peer just heard again);
- the peers are read in the order they were (last) first heard: the order of the sums of
  the phases, as the brain's record of them has always been kept;
- a peer not heard for ``timeout`` is silent (``sweep``): out of the neighbourhood, an
  obstacle still (``silent_rows``) until its failsafe has climbed it out of the layer.

Pure: numpy, numba and math only.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import numba
import numpy as np
import numpy.typing as npt

from fmon.core.messages import UavState

#: a neighbour in these modes flies for someone else (``agent.flight.Takeover``): an obstacle
#: still, but its VA pushes no other and its loiter phase is not synchronised with
OUT_OF_FORMATION = frozenset({"operator"})

#: the columns of a ``StateBlock``'s rows and of the table (which adds the last two)
T, EAST, NORTH, VEL_EAST, VEL_NORTH, YAW, PHASE, VA_EAST, VA_NORTH, IN_FORMATION = range(10)
#: its turn rate from its last two states; when it arrived (receiver's time); the block
#: and row it came in (``Neighbourhood.newest``)
TURN_RATE, HEARD, BLOCK, ROW = 10, 11, 12, 13
MESSAGE_COLUMNS, COLUMNS = 10, 14
MAX_AGE_S = 5.0  #: dead reckoning runs a state on for at most this long


class StateBlock:
    """State messages as columns, one row per message (``MESSAGE_COLUMNS``).

    Made from the messages, or (the offline engine, ``of_team``) from the senders' numbers,
    the messages then made only if asked for (``messages``): a brain reads the rows."""

    __slots__ = ("_extra", "_messages", "rows", "top", "uav")

    def __init__(self, states: Sequence[UavState]) -> None:
        self._messages: npt.NDArray[np.object_] | None = np.empty(len(states), dtype=object)
        self._messages[:] = list(states)
        self._extra: tuple[npt.NDArray[np.float64], ...] = ()  #: a block made ``of_team``'s
        self.uav = np.array([s.uav for s in states], dtype=np.int64)
        self.top = max((s.uav for s in states), default=0)  #: the highest UAV id
        self.rows = np.array(
            [(s.t, s.east_m, s.north_m, s.vel_east_m_s, s.vel_north_m_s, s.yaw_rad, s.phase_rad,
              s.va_east_m, s.va_north_m, s.mode not in OUT_OF_FORMATION) for s in states],
            dtype=np.float64,
        ).reshape(len(states), MESSAGE_COLUMNS)  # fmt: skip

    @classmethod
    def of_team(
        cls, t: float, uav: npt.NDArray[np.int64], east: npt.NDArray[np.float64],
        north: npt.NDArray[np.float64], alt: npt.NDArray[np.float64],
        yaw: npt.NDArray[np.float64], speed: npt.NDArray[np.float64],
        extra: npt.NDArray[np.float64],
    ) -> StateBlock:  # fmt: skip
        """The block of the messages ``Brain.state`` would send at ``t`` (the same numbers)
        from UAVs ``uav``: their poses at those rows of the team's ``east`` .. ``speed``
        arrays, and (K, 5) ``EXTRA`` (sequence number, VA east, north, patrolling, reserve)."""
        block = cls.__new__(cls)
        block.rows, kinematics, block.top = _team_rows(t, uav, east, north, alt, yaw, speed, extra)
        block._messages, block._extra = None, (kinematics, extra)
        block.uav = uav
        return block

    @property
    def messages(self) -> npt.NDArray[np.object_]:
        """The messages themselves (made from the rows once, for a block made ``of_team``)."""
        if self._messages is None:
            kinematics, extra = self._extra
            made = np.empty(len(self), dtype=object)
            made[:] = [
                UavState(uav=u, seq=int(seq), t=r[T], east_m=r[EAST], north_m=r[NORTH], alt_m=alt,
                         yaw_rad=r[YAW], speed_m_s=speed, vel_east_m_s=r[VEL_EAST],
                         vel_north_m_s=r[VEL_NORTH], va_east_m=r[VA_EAST], va_north_m=r[VA_NORTH],
                         phase_rad=r[PHASE], patrolling=bool(patrolling), reserve=bool(reserve))
                for u, r, (alt, speed), (seq, _, _, patrolling, reserve) in zip(
                    self.uav.tolist(), self.rows.tolist(), kinematics.tolist(), extra.tolist(),
                    strict=True,
                )
            ]  # fmt: skip
            self._messages = made
        return self._messages

    def __len__(self) -> int:
        return len(self.uav)


#: ``StateBlock.of_team``'s extra columns
EXTRA = ("seq", "va_east_m", "va_north_m", "patrolling", "reserve")


@numba.njit(cache=True, nogil=True)
def _team_rows(t, uav, east, north, alt, yaw, speed, extra):
    """``StateBlock.of_team``'s rows (``Brain.state``'s arithmetic: ``guidance.polar_angle``),
    each message's altitude and speed, and the highest UAV id (0 for none)."""
    rows = np.empty((uav.shape[0], MESSAGE_COLUMNS))
    kinematics = np.empty((uav.shape[0], 2))
    top = 0
    for k in range(uav.shape[0]):
        i = uav[k]
        top = max(top, i)
        e, n, heading, v = east[i], north[i], yaw[i], speed[i]
        va_east, va_north = extra[k, 1], extra[k, 2]
        rows[k, T], rows[k, EAST], rows[k, NORTH] = t, e, n
        rows[k, VEL_EAST], rows[k, VEL_NORTH] = v * math.cos(heading), v * math.sin(heading)
        rows[k, YAW] = heading
        rows[k, PHASE] = math.atan2(n - va_north, e - va_east)
        rows[k, VA_EAST], rows[k, VA_NORTH], rows[k, IN_FORMATION] = va_east, va_north, 1.0
        kinematics[k, 0], kinematics[k, 1] = alt[i], v
    return rows, kinematics, top


class TableRows(NamedTuple):
    """A ``Neighbourhood``'s arrays: its own (``of``), or one brain's rows of a team's
    (``team_control.TeamRows``: the offline engine steps a team's control in one call).
    ``count`` and ``any_silent`` are one-element arrays."""

    table: npt.NDArray[np.float64]  #: (S, COLUMNS) by UAV id
    present: npt.NDArray[np.bool_]  #: heard within the time-out
    silent: npt.NDArray[np.bool_]  #: gone silent, still an obstacle
    order: npt.NDArray[np.int64]  #: the present UAVs, first heard first
    count: npt.NDArray[np.int64]  #: of them
    any_silent: npt.NDArray[np.bool_]  #: ``silent.any()``
    near_idx: npt.NDArray[np.int64]  #: scratch of ``near`` and ``formation_within``: UAVs
    near_rows: npt.NDArray[np.float64]  #: and their (S, 5) rows

    @classmethod
    def of(cls, n: int, size: int) -> TableRows:
        """The arrays of ``n`` brains' tables of ``size`` UAVs (each with a leading axis of
        ``n``: ``row`` takes one brain's)."""
        return cls(
            np.zeros((n, size, COLUMNS)), np.zeros((n, size), np.bool_),
            np.zeros((n, size), np.bool_), np.zeros((n, size), np.int64), np.zeros(n, np.int64),
            np.zeros(n, np.bool_), np.zeros((n, size), np.int64), np.zeros((n, size, 5)),
        )  # fmt: skip

    def row(self, i: int) -> TableRows:
        """Brain ``i``'s views (one-element views of ``count`` and ``any_silent``)."""
        return TableRows(*(a[i : i + 1] if a.ndim == 1 else a[i] for a in self))


class Neighbourhood:
    """One brain's table of its peers' newest states (module docstring)."""

    def __init__(
        self, me: int, team: int, keep_blocks: int = 32, rows: TableRows | None = None,
        grows: bool | None = None,
    ) -> None:  # fmt: skip
        """``keep_blocks``: state blocks held before a sweep lets go of those that hold no
        peer's newest state any more. ``rows``: the arrays to keep the table in
        (``TableRows.row``), else its own. ``grows``: whether a peer beyond them makes
        room for itself (in new arrays; the default: when the arrays are its own), else it
        is refused (``ValueError``)."""
        self.me, self.keep_blocks = me, keep_blocks
        size = max(team, me + 1, 1)
        self._grows = rows is None if grows is None else grows
        if rows is None:
            rows = TableRows.of(1, size).row(0)
        elif rows.table.shape[0] < size:
            raise ValueError(f"rows for {rows.table.shape[0]} UAVs, not {size}")
        self.table, self.present, self.silent, self.order = rows[:4]
        self._count, self._any_silent = rows.count, rows.any_silent
        self._silent_rows: npt.NDArray[np.float64] | None = None  #: ``silent_rows``, kept
        #: scratch that ``near`` (``near_pass``, ``control.steer``) and ``formation_within``
        #: fill: UAVs and their rows
        self.near_idx, self.near_rows = rows.near_idx, rows.near_rows
        #: the blocks that hold the newest state of some peer, by their number
        self._blocks: dict[int, StateBlock] = {}
        self._next_block = 0

    @property
    def count(self) -> int:
        """How many peers are present (``order[:count]``)."""
        return int(self._count[0])

    @count.setter
    def count(self, value: int) -> None:
        self._count[0] = value

    @property
    def any_silent(self) -> bool:
        """Whether any peer is silent (``silent.any()``)."""
        return bool(self._any_silent[0])

    @any_silent.setter
    def any_silent(self, value: bool) -> None:
        self._any_silent[0] = value

    # -- intake ---------------------------------------------------------------------------
    def take(self, block: StateBlock, senders: npt.NDArray[np.int64] | None, now: float) -> None:
        """The states of ``block`` (its rows ``senders``, or all), received at ``now``,
        taken one after another (module docstring)."""
        if block.top >= self.table.shape[0]:
            self._grow(block.top + 1)
        number = self._next_block
        count, taken, cleared = _take(
            self.table, self.present, self.silent, self.order, self.count, block.uav,
            block.rows, np.arange(len(block)) if senders is None else senders, self.me, now,
            number,
        )  # fmt: skip
        self.count = count
        if taken:
            self._blocks[number] = block
            self._next_block += 1
        if cleared:
            self.any_silent = bool(self.silent.any())
            self._silent_rows = None

    def sweep(self, now: float, timeout_s: float, keep_silent_s: float) -> None:
        """Peers not heard for ``timeout_s`` (by the receiver's clock: a sender's own cannot
        keep it alive) fall silent; silent ones whose last state is ``keep_silent_s`` old
        are forgotten (known to have climbed out of the layer)."""
        self.count, any_silent, changed = _sweep(
            self.table, self.present, self.silent, self.order, self.count, now, timeout_s,
            keep_silent_s, self.any_silent,
        )  # fmt: skip
        if changed:
            self.any_silent, self._silent_rows = any_silent, None
        if len(self._blocks) > self.keep_blocks:
            held = set(self.table[self.present | self.silent, BLOCK].astype(np.int64).tolist())
            for number in [k for k in self._blocks if k not in held]:
                del self._blocks[number]  # no peer's newest state is in it any more

    # -- reading --------------------------------------------------------------------------
    def newest(self) -> dict[int, UavState]:
        """The newest state of each present peer, first heard first."""
        return {u: self._message(u) for u in self.order[: self.count].tolist()}

    def silent_rows(self) -> npt.NDArray[np.float64]:
        """(K, 6) rows of UAV, time, east, north, velocity east, north of the last states
        of the peers gone silent that are still obstacles, by UAV (``failsafe.orphans_near``;
        read-only, kept until a peer falls silent or is heard again)."""
        if self._silent_rows is None:
            rows = _silent_table(self.table, self.silent)
            rows.flags.writeable = False
            self._silent_rows = rows
        return self._silent_rows

    def _message(self, uav: int) -> UavState:
        row = self.table[uav]
        return self._blocks[int(row[BLOCK])].messages[int(row[ROW])]

    def formation_within(
        self, east: float, north: float, radius_m: float
    ) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.float64]]:
        """The UAVs and (M, 2) VAs of the peers in formation whose last states lie within
        ``radius_m``, first heard first: the VAs a placement step weighs (copies)."""
        m = _formation_pass(self.table, self.order, self.count, east, north, radius_m,
                            self.near_idx, self.near_rows)  # fmt: skip
        return self.near_idx[:m].copy(), self.near_rows[:m, :2].copy()

    def near(
        self, east: float, north: float, radius_m: float, t: float, own_phase: float
    ) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.float64], float]:
        """The present peers within ``radius_m`` of (east, north) by their states: their
        UAVs and their (M, 5) rows dead-reckoned to ``t`` (for at most ``MAX_AGE_S``) as
        ``avoidance`` takes them (views, valid until the next call), and the circular mean of
        ``own_phase`` and the loiter phases of those in formation (eq. 16, in the order of
        ``guidance.circular_mean``: its own first)."""
        m, mean = near_pass(self.table, self.order, self.count, east, north, radius_m, t,
                        own_phase, self.near_idx, self.near_rows)  # fmt: skip
        return self.near_idx[:m], self.near_rows[:m], mean

    def _grow(self, size: int) -> None:
        """Room for UAV ids below ``size`` (a peer beyond the team the brain was made for)."""
        if not self._grows:
            raise ValueError(f"UAV {size - 1} is beyond the team's table of {len(self.table)}")
        extra = size - self.table.shape[0]
        self.table = np.concatenate([self.table, np.zeros((extra, COLUMNS))])
        self.present = np.concatenate([self.present, np.zeros(extra, dtype=np.bool_)])
        self.silent = np.concatenate([self.silent, np.zeros(extra, dtype=np.bool_)])
        self.order = np.concatenate([self.order, np.zeros(extra, dtype=np.int64)])
        self.near_idx = np.zeros(size, dtype=np.int64)
        self.near_rows = np.zeros((size, 5))


@numba.njit(cache=True, nogil=True)
def _closer(de, dn, radius):
    """``math.hypot(de, dn) < radius``, the same answer, mostly without the hypot: the
    squared distance errs by a few ulps, far inside the margin of 1e-9 either way."""
    d2, r2 = de * de + dn * dn, radius * radius
    if d2 < r2 * (1.0 - 1e-9):
        return True
    if d2 > r2 * (1.0 + 1e-9):
        return False
    return math.hypot(de, dn) < radius


@numba.njit(cache=True, nogil=True)
def in_range(east, north, uav, to, range_m):
    """Which senders at (``east``, ``north``) each receiver at a row of ``to`` hears: those
    closer than ``range_m``, not itself (the offline bus's delivery of state messages). By
    receiver, as ``rows[start[r]:start[r + 1]]`` (the senders' rows, in order)."""
    start = np.zeros(to.shape[0] + 1, dtype=np.int64)
    rows = np.empty(east.shape[0] * to.shape[0], dtype=np.int64)
    k = 0
    for r in range(to.shape[0]):
        start[r] = k
        for s in range(east.shape[0]):
            if uav[s] != r and _closer(to[r, 0] - east[s], to[r, 1] - north[s], range_m):
                rows[k] = s
                k += 1
    start[to.shape[0]] = k
    return start, rows[:k]


@numba.njit(cache=True, nogil=True)
def near_pass(table, order, count, east, north, radius, t, own_phase, out_idx, out):
    """``Neighbourhood.near`` in one pass: fills ``out_idx`` (UAVs), ``out``; returns
    (M, the mean phase)."""
    s = c = 0.0
    s += math.sin(own_phase)
    c += math.cos(own_phase)
    m = 0
    for k in range(count):
        i = order[k]
        if not _closer(table[i, EAST] - east, table[i, NORTH] - north, radius):
            continue
        age = min(max(t - table[i, T], 0.0), MAX_AGE_S)
        out_idx[m] = i
        out[m, 0] = table[i, EAST] + table[i, VEL_EAST] * age
        out[m, 1] = table[i, NORTH] + table[i, VEL_NORTH] * age
        out[m, 2], out[m, 3] = table[i, VEL_EAST], table[i, VEL_NORTH]
        out[m, 4] = table[i, TURN_RATE]
        if table[i, IN_FORMATION] != 0.0:
            s += math.sin(table[i, PHASE])
            c += math.cos(table[i, PHASE])
        m += 1
    return m, math.atan2(s, c)


@numba.njit(cache=True, nogil=True)
def _take(table, present, silent, order, count, uav, rows, senders, me, now, number):
    """``Neighbourhood.take``, row by row, from block ``number``; returns (the new count of
    present peers, how many rows were taken, whether a silent peer was heard again)."""
    taken, cleared = 0, False
    for r in senders:
        u = uav[r]
        if u == me or (present[u] and not rows[r, T] > table[u, T]):
            continue  # its own, or not newer than the state held
        rate = 0.0
        if present[u]:  # the turn rate from its last two states (a wrapped yaw change)
            turn = (rows[r, YAW] - table[u, YAW] + math.pi) % math.tau - math.pi
            rate = turn / (rows[r, T] - table[u, T])
        else:
            present[u] = True
            order[count] = u
            count += 1
        for c in range(MESSAGE_COLUMNS):
            table[u, c] = rows[r, c]
        table[u, TURN_RATE], table[u, HEARD] = rate, now
        table[u, BLOCK], table[u, ROW] = number, r
        if silent[u]:
            silent[u], cleared = False, True
        taken += 1
    return count, taken, cleared


@numba.njit(cache=True, nogil=True)
def _formation_pass(table, order, count, east, north, radius, out_idx, out):
    """``Neighbourhood.formation_within`` in one pass: fills ``out_idx`` (UAVs) and the
    first two columns of ``out`` (their VAs); returns how many."""
    m = 0
    for k in range(count):
        i = order[k]
        if table[i, IN_FORMATION] == 0.0:
            continue
        if not _closer(table[i, EAST] - east, table[i, NORTH] - north, radius):
            continue
        out_idx[m], out[m, 0], out[m, 1] = i, table[i, VA_EAST], table[i, VA_NORTH]
        m += 1
    return m


@numba.njit(cache=True, nogil=True)
def _silent_table(table, silent):
    """``Neighbourhood.silent_rows``: the rows of the ``silent`` peers, by UAV."""
    rows = np.empty((np.count_nonzero(silent), 6))
    k = 0
    for i in range(silent.shape[0]):
        if silent[i]:
            rows[k, 0] = i
            rows[k, 1], rows[k, 2], rows[k, 3] = table[i, T], table[i, EAST], table[i, NORTH]
            rows[k, 4], rows[k, 5] = table[i, VEL_EAST], table[i, VEL_NORTH]
            k += 1
    return rows


@numba.njit(cache=True, nogil=True)
def _sweep(table, present, silent, order, count, now, timeout, keep, any_silent):
    """``Neighbourhood.sweep``'s pass over the table: returns (the new count of present
    peers, whether any is silent, whether the silent ones were looked at)."""
    kept, gone = 0, False
    for k in range(count):
        i = order[k]
        if now - table[i, HEARD] > timeout:
            present[i], silent[i], gone = False, True, True
        else:
            order[kept] = i  # the present ones in their order
            kept += 1
    if not (any_silent or gone):
        return kept, any_silent, False
    still = False
    for i in range(silent.shape[0]):
        if silent[i] and now - table[i, T] > keep:
            silent[i] = False
        still = still or silent[i]
    return kept, still, True
