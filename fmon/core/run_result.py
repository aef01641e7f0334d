"""What a mission run measured: the six metrics of table 3 per simulated second, the
tracks and the fire, whichever body flew it (offline engine, full stack, replay)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

METRIC_NAMES = (
    "va_coverage", "uav_coverage", "uav_coverage_efficiency", "conflicts", "collisions",
    "fire_inaccuracy",
)  # fmt: skip


FRAME_EVERY_S = 60  #: how often a run keeps the fire as it was (``RunResult.fire_frames``)


def is_frame(second: int, end: int) -> bool:
    """Whether a run keeps the fire of this mission second: every ``FRAME_EVERY_S`` from 0,
    and the last."""
    return second % FRAME_EVERY_S == 0 or second >= end


@dataclass
class RunResult:
    """What a run measured."""

    mission: str
    uavs: int
    seed: int
    sim_seconds: float
    wall_seconds: float
    series: list[dict[str, float]]  #: one row per simulated second
    tracks: dict[str, npt.NDArray[np.float64]]  #: t (T,), uav (T,N,2), va (T,N,2), alt (T,N)
    fire_start: npt.NDArray[np.uint8]
    fire_end: npt.NDArray[np.uint8]
    stats: dict[str, float] = field(default_factory=dict)
    #: the fire (cells on fire, as the truth's maps hold it) once every ``FRAME_EVERY_S``
    #: of mission time from 0 and at the end: mission second -> (rows, cols) bool
    fire_frames: dict[int, npt.NDArray[np.bool_]] = field(default_factory=dict)

    @property
    def final(self) -> dict[str, float]:
        last = self.series[-1]
        return {k: last[k] for k in METRIC_NAMES}

    def averaged(self) -> dict[str, float]:
        return {k: float(np.mean([row[k] for row in self.series])) for k in METRIC_NAMES}
