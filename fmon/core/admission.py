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
- a fire delta holds at most ``max_delta_cells`` cells (a camera frame's worth, with
  headroom): one lie cannot paint the whole map;
- the sender stays under ``rate_per_s`` messages per mission second (a token bucket of
  ``burst`` messages): a flood from one key is cut, the others are served.

Every refusal is counted by cause; the caller logs the counts now and then, not per message.
Pure: time comes in as an argument.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field

from fmon.core.messages import FireDelta

#: causes of a refusal, as counted
SENDER, TEAM, FUTURE, PAST, REPLAY, OVERSIZE, RATE = (
    "sender", "team", "future", "past", "replay", "oversize", "rate",
)  # fmt: skip


@dataclass(frozen=True, slots=True)
class AdmissionRules:
    """The bounds of the checks, resolved from a mission (``Mission.admission``)."""

    team: int  #: UAV ids 0..team-1
    max_delta_cells: int  #: cells one fire delta may set or clear
    max_skew_s: float = 2.0  #: how far a sender's clock may run ahead of ours, mission s
    rate_per_s: float = 40.0  #: messages per mission second one sender may keep up
    burst: float = 80.0  #: messages one sender may send at once


@dataclass
class Gate:
    """The checks of the module docstring for one receiver; ``admit`` returns the cause of a
    refusal, or None."""

    rules: AdmissionRules
    refused: Counter[str] = field(default_factory=Counter)
    admitted: int = 0
    _last_seq: dict[tuple[str, int], int] = field(default_factory=dict)
    _bucket: dict[int, tuple[float, float]] = field(default_factory=dict)  #: level, time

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
        if isinstance(msg, FireDelta) and len(msg.on) + len(msg.off) > r.max_delta_cells:
            return OVERSIZE
        if not self._take_token(uav, now):
            return RATE
        last = self._last_seq.get((kind, uav))
        if last is not None and seq <= last:
            return REPLAY
        self._last_seq[(kind, uav)] = seq
        return None

    def _take_token(self, sender: int, now: float) -> bool:
        r = self.rules
        level, at = self._bucket.get(sender, (r.burst, now))
        level = min(r.burst, level + max(0.0, now - at) * r.rate_per_s)
        if level < 1.0:
            self._bucket[sender] = (level, now)
            return False
        self._bucket[sender] = (level - 1.0, now)
        return True

    def summary(self) -> str:
        """``admitted N, refused: future 3, replay 1`` for a log line."""
        causes = ", ".join(f"{c} {n}" for c, n in sorted(self.refused.items()))
        return f"admitted {self.admitted}, refused: {causes or 'none'}"
