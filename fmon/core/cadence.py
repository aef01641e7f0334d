"""The step cadence of a UAV (fig. 4): when each part of a control step falls due, and the
observation a brain steps on, assembled the same way by every body (docs/architecture.md).

A body runs control steps k = 1, 2, ... every ``dt_s`` of mission time. A camera frame is
taken every ``sense_every`` steps, a state message sent every ``state_every`` and a whole-map
snapshot every ``map_every`` steps at ``map_phase``: half-way between camera frames, when
the deltas of the last frame have landed, so a fault-free team's maps agree and a peer's
snapshot is settled by one byte comparison (at the frame itself each would need a diff).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from fmon.core.brain import Observation, Pose
from fmon.core.messages import FireDelta, MapSnapshot, Sense, UavState
from fmon.core.neighbourhood import StateBlock

MAP_PERIOD_S = 5.0  #: seconds between a UAV's whole-map snapshots to its peers (sec. 7)


@dataclass(slots=True)
class Inbox:
    """What reached one UAV since its last step, by kind (its lists are read, never changed,
    by their readers: an empty one may be shared)."""

    fire: list[FireDelta] = field(default_factory=list)
    states: list[UavState] = field(default_factory=list)
    maps: list[MapSnapshot] = field(default_factory=list)
    sense: Sense | None = None  #: the newest camera frame, where a world sim sends them
    #: states in blocks, each with the rows of it for this UAV (``Observation.state_blocks``)
    state_blocks: list[tuple[StateBlock, npt.NDArray[np.int64]]] = field(default_factory=list)

    def holds_any(self) -> bool:
        """Whether anything reached the UAV."""
        return bool(self.fire or self.states or self.maps or self.state_blocks) or (
            self.sense is not None
        )  # fmt: skip

    def state_messages(self) -> list[UavState]:
        """Every state message in the inbox, in the order a brain takes them (the blocks'
        first)."""
        blocked = [m for block, rows in self.state_blocks for m in block.messages[rows].tolist()]
        return blocked + self.states


@dataclass(frozen=True, slots=True)
class Cadence:
    """Which parts of control step k fall due."""

    dt_s: float  #: control period, mission seconds
    sense_every: int
    state_every: int
    map_every: int
    map_phase: int

    @classmethod
    def of(
        cls, control_hz: float, sense_hz: float, state_hz: float, map_period_s: float = MAP_PERIOD_S
    ) -> Cadence:
        sense_every = max(1, round(control_hz / sense_hz))
        map_every = max(1, round(map_period_s * control_hz))
        return cls(
            dt_s=1.0 / control_hz,
            sense_every=sense_every,
            state_every=max(1, round(control_hz / state_hz)),
            map_every=map_every,
            map_phase=(sense_every // 2) % map_every,
        )

    def sense_due(self, k: int) -> bool:
        return k % self.sense_every == 0

    def state_due(self, k: int) -> bool:
        return k % self.state_every == 0

    def map_due(self, k: int) -> bool:
        return k % self.map_every == self.map_phase


def seen_cells(frame: Sense) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.bool_]]:
    """A camera frame as the brain reads it: the cells seen and the detector's verdict."""
    ids = np.asarray(frame.ids, dtype=np.int64)
    return ids, np.isin(ids, np.asarray(frame.fire, dtype=np.int64))


def observe(
    t: float,
    pose: Pose,
    inbox: Inbox,
    heat_c: float,
    seen: tuple[npt.NDArray[np.int64], npt.NDArray[np.bool_]] | None = None,
    into: Observation | None = None,
) -> Observation:
    """The brain's observation at ``t``: the inbox's peer messages, a camera frame (``seen``,
    else the inbox's frame if any) and the thermometer reading. ``into``: an observation to
    fill instead of a new one (the offline engine's, one per UAV: a brain reads its
    observation only while it steps on it)."""
    if seen is None and inbox.sense is not None:
        seen = seen_cells(inbox.sense)
    obs = Observation(t=t, pose=pose) if into is None else into
    obs.t, obs.pose, obs.heat_c, obs.airspeed_m_s = t, pose, heat_c, None
    obs.fire_deltas, obs.states, obs.snapshots = inbox.fire, inbox.states, inbox.maps
    obs.state_blocks = inbox.state_blocks
    obs.seen_ids, obs.seen_on_fire = seen if seen is not None else (None, None)
    return obs
