"""Which of a peer's messages a UAV (or the ground base) admits: the semantic checks every
message passes, however well-formed, before it reaches a brain, a figure or the metrics
(docs/security.md).

A message is admitted only if

- its ``uav`` field is the sender its key names (``fire/3`` carries ``uav = 3``) and lies in
  the team (``0 <= uav < team``); the world sim and the ground base speak under their own
  ids on their own keys;
- its time lies within the mission clock: not ahead of ``now + max_skew_s`` (a snapshot
  stamped in the future would beat every camera), not before the mission;
- it is newer than the last one of its kind from that sender (``seq`` strictly increasing:
  a replay of an old message is refused);
- a fire delta holds at most ``max_delta_cells`` cells, all within a square of
  ``delta_side_cells`` (what one camera frame can see change): one lie cannot paint the map;
- with ``cell_m`` set, a fire delta lies where its sender is: every cell within one
  footprint (half the square's diagonal) of the sender's *track*, moved on at
  ``max_speed_m_s`` for the time since; a sender with no track yet has its deltas refused.
  The track follows the positions the sender's states report, but no faster than
  ``max_speed_m_s``: a member's deltas can only be painted along a path a plane could fly.
  A state itself is never refused for its speed (it is counted in ``noted``): collision
  avoidance must see a real plane whose position jumped (a GPS glitch, a restarted
  agent), and believing a lie about where a plane is costs less than hiding one;
- the sender stays under its rate for that kind of message (``rates_per_s``: a token
  bucket per sender and kind, mission time): a flood from one key is cut, the others are
  served, and a member's deltas come no faster than its camera's frames.

Every refusal is counted by cause; the caller logs the counts now and then, not per message.
Pure: time comes in as an argument.
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, field

from fmon.core.messages import FireDelta, UavState

#: causes of a refusal, as counted
SENDER, TEAM, FUTURE, PAST, REPLAY, OVERSIZE, RATE, ELSEWHERE = (
    "sender", "team", "future", "past", "replay", "oversize", "rate", "elsewhere",
)  # fmt: skip
SPEED = "speed"  #: noted, not refused: a state faster than a plane flies


@dataclass(frozen=True, slots=True)
class AdmissionRules:
    """The bounds of the checks, resolved from a mission (``Mission.admission``)."""

    team: int  #: UAV ids 0..team-1
    max_delta_cells: int  #: cells one fire delta may set or clear
    delta_side_cells: int  #: side of the square all of one delta's cells must fit in
    grid_cols: int  #: to read a cell id's row and column
    #: messages per mission second one sender may keep up, by kind (others: ``rate_per_s``)
    rates_per_s: tuple[tuple[str, float], ...] = ()
    rate_per_s: float = 10.0
    max_skew_s: float = 2.0  #: how far a sender's clock may run ahead of ours, mission s
    cell_m: float = 0.0  #: the grid's cell size; 0 turns the position checks off
    max_speed_m_s: float = 0.0  #: the fastest a plane covers ground (with wind and margin)
    slack_m: float = 0.0  #: position noise allowed on top of the speed bound

    def reach_m(self, dt_s: float) -> float:
        """How far from a reported position a delta's cell may lie ``dt_s`` later: half the
        footprint square's diagonal, one cell, and the distance flown meanwhile."""
        return ((self.delta_side_cells / 2.0 + 1.0) * self.cell_m
                + self.max_speed_m_s * abs(dt_s) + self.slack_m)  # fmt: skip

    def rate(self, kind: str) -> float:
        return dict(self.rates_per_s).get(kind, self.rate_per_s)


@dataclass
class Gate:
    """The checks of the module docstring for one receiver; ``admit`` returns the cause of a
    refusal, or None."""

    rules: AdmissionRules
    refused: Counter[str] = field(default_factory=Counter)
    noted: Counter[str] = field(default_factory=Counter)  #: admitted, but implausible
    admitted: int = 0
    _last_seq: dict[tuple[str, int], int] = field(default_factory=dict)
    _bucket: dict[tuple[str, int], tuple[float, float]] = field(default_factory=dict)
    #: sender -> (t, east_m, north_m): its track, where its states say it is at a
    #: plane's speed at most
    _where: dict[int, tuple[float, float, float]] = field(default_factory=dict)

    def admit(self, kind: str, key_uav: int | None, msg: object, now: float) -> str | None:
        """Whether ``msg`` (decoded, of ``kind``, received on a key naming ``key_uav``, or
        None for a key without one) passes, at mission time ``now``."""
        cause = self._check(kind, key_uav, msg, now)
        if cause is None:
            self.admitted += 1
        else:
            self.refused[cause] += 1
        return cause

    def _check(self, kind: str, key_uav: int | None, msg: object, now: float) -> str | None:
        uav, seq, t = msg.uav, msg.seq, msg.t  # type: ignore[attr-defined]
        r = self.rules
        if key_uav is not None:
            if uav != key_uav:
                return SENDER
            if not 0 <= uav < r.team:
                return TEAM
        if t > now + r.max_skew_s:
            return FUTURE
        if t < -r.max_skew_s:
            return PAST
        is_delta = isinstance(msg, FireDelta)
        if is_delta and not self._delta_fits(msg):
            return OVERSIZE
        if not self._take_token(kind, uav, now):
            return RATE
        last = self._last_seq.get((kind, uav))
        if last is not None and seq <= last:
            return REPLAY
        if r.cell_m > 0 and key_uav is not None:
            if is_delta and not self._delta_near_sender(msg):
                return ELSEWHERE
            if isinstance(msg, UavState):
                self._follow(msg)
        self._last_seq[(kind, uav)] = seq
        return None

    def _delta_near_sender(self, delta: FireDelta) -> bool:
        where = self._where.get(delta.uav)
        ids = [*delta.on, *delta.off]
        if not ids:
            return True
        if where is None:
            return False
        r = self.rules
        t, east, north = where
        reach2 = r.reach_m(delta.t - t) ** 2
        for i in ids:
            row, col = divmod(i, r.grid_cols)
            de, dn = (col + 0.5) * r.cell_m - east, (row + 0.5) * r.cell_m - north
            if de * de + dn * dn > reach2:
                return False
        return True

    def _follow(self, state: UavState) -> None:
        """Move the sender's track toward the position ``state`` reports, at most as far as
        a plane flies in the time between."""
        where = self._where.get(state.uav)
        east, north = state.east_m, state.north_m
        if where is not None:
            t, e0, n0 = where
            r = self.rules
            step = r.max_speed_m_s * abs(state.t - t)  # slack is tolerated, never flown:
            d = math.hypot(east - e0, north - n0)  # a liar cannot add it state after state
            if d > step + r.slack_m:
                self.noted[SPEED] += 1
            if d > step:
                east, north = e0 + (east - e0) * step / d, n0 + (north - n0) * step / d
        self._where[state.uav] = (state.t, east, north)

    def _delta_fits(self, delta: FireDelta) -> bool:
        r = self.rules
        ids = [*delta.on, *delta.off]
        if len(ids) > r.max_delta_cells:
            return False
        if not ids:
            return True
        rows = [i // r.grid_cols for i in ids]
        cols = [i % r.grid_cols for i in ids]
        side = r.delta_side_cells
        return max(rows) - min(rows) < side and max(cols) - min(cols) < side

    def _take_token(self, kind: str, sender: int, now: float) -> bool:
        """A token bucket per sender and kind: ``rate`` a second, bursts of twice that
        (and at least 4)."""
        rate = self.rules.rate(kind)
        burst = max(4.0, 2.0 * rate)
        level, at = self._bucket.get((kind, sender), (burst, now))
        level = min(burst, level + max(0.0, now - at) * rate)
        if level < 1.0:
            self._bucket[(kind, sender)] = (level, now)
            return False
        self._bucket[(kind, sender)] = (level - 1.0, now)
        return True

    def summary(self) -> str:
        """``admitted N, refused: future 3, replay 1`` for a log line."""
        causes = ", ".join(f"{c} {n}" for c, n in sorted(self.refused.items()))
        noted = "".join(f", {c} {n} (admitted)" for c, n in sorted(self.noted.items()))
        return f"admitted {self.admitted}, refused: {causes or 'none'}{noted}"
