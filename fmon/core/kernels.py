"""The paper's kernels (sec. 5.1): their radii, the discs, and the from-scratch
convolution every incremental map (``fire_map``) is held to.

The paper convolves the fire map with a circular kernel and marks a cell
when the result is >= 1. Its 5 x 5 example (corners 0) is a disc of radius 2 that includes
offsets (2, 1) at 2.24 cells: we read a radius of R cells as "offsets with
dr^2 + dc^2 <= (R + 0.5)^2", i.e. the cell centre lies within R of the fire cell's edge.
This reproduces the example for R = 2.

The priority map (sec. 3.4): 1.0 for the ring of non-fire cells 8-adjacent to fire, 0.2 for
the other non-fire cells within ``d_mon / cell``.

Pure: numpy, OpenCV and numba arithmetic only.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import cv2
import numba
import numpy as np
import numpy.typing as npt

BoolMap = npt.NDArray[np.bool_]
CountMap = npt.NDArray[np.int8] | npt.NDArray[np.int16] | npt.NDArray[np.int32]

RING_PRIORITY = 1.0
NEAR_PRIORITY = 0.2


def disc_kernel(radius_cells: float) -> npt.NDArray[np.uint8]:
    """Circular kernel of the given radius in cells (sec. 5.1), shape (2h+1, 2h+1)."""
    if radius_cells < 0:
        raise ValueError("radius must be >= 0")
    reach = (radius_cells + 0.5) ** 2
    half = int(np.floor(radius_cells + 0.5))
    d = np.arange(-half, half + 1)
    return ((d[:, None] ** 2 + d[None, :] ** 2) <= reach).astype(np.uint8)


@dataclass(frozen=True, slots=True)
class MapRadii:
    """Kernel radii in cells of the three derived maps."""

    augmentation: float  #: r_l / cell + 1
    va_area: float  #: (d_mon + r_cov) / cell
    monitoring: float  #: d_mon / cell

    @classmethod
    def from_metres(
        cls, cell_m: float, r_l_m: float, d_mon_m: float, r_cov_m: float, margin_m: float = 0.0
    ) -> MapRadii:
        """The paper's radii (sec. 5.1); ``margin_m`` widens the augmentation map only."""
        return cls(
            (r_l_m + margin_m) / cell_m + 1.0, (d_mon_m + r_cov_m) / cell_m, d_mon_m / cell_m
        )


@dataclass(frozen=True)
class Kernels:
    """The four kernels: 8-adjacency ring, augmentation, VA area, monitoring distance."""

    radii: MapRadii

    @cached_property
    def adjacent(self) -> npt.NDArray[np.uint8]:
        return np.ones((3, 3), dtype=np.uint8)

    @cached_property
    def augmentation(self) -> npt.NDArray[np.uint8]:
        return disc_kernel(self.radii.augmentation)

    @cached_property
    def va_area(self) -> npt.NDArray[np.uint8]:
        return disc_kernel(self.radii.va_area)

    @cached_property
    def monitoring(self) -> npt.NDArray[np.uint8]:
        return disc_kernel(self.radii.monitoring)

    def all(self) -> dict[str, npt.NDArray[np.uint8]]:
        return {n: getattr(self, n) for n in ("adjacent", "augmentation", "va_area", "monitoring")}


def count_dtype(
    kernel: npt.NDArray[np.uint8],
) -> type[np.int8] | type[np.int16] | type[np.int32]:
    """The narrowest integer that holds every count under ``kernel`` (at most its sum): int8
    for the 3 x 3 neighbours, int16 for the missions' discs (VA area: 13,581), int32 beyond:
    each UAV holds four count maps of the whole grid."""
    total = int(kernel.sum())
    for dtype in (np.int8, np.int16):
        if total <= np.iinfo(dtype).max:
            return dtype
    return np.int32


def convolve_count(fire: BoolMap, kernel: npt.NDArray[np.uint8]) -> CountMap:
    """Number of fire cells under ``kernel`` centred on every cell (the paper's convolution).

    OpenCV switches to a DFT for large kernels; counts are integers, so rounding is exact.
    """
    out = cv2.filter2D(
        fire.astype(np.float32), cv2.CV_32F, kernel.astype(np.float32),
        borderType=cv2.BORDER_CONSTANT,
    )  # fmt: skip
    return np.rint(out).astype(count_dtype(kernel))


def priority_of(
    fire: BoolMap, ring: BoolMap, near: BoolMap
) -> npt.NDArray[np.float32]:  # fmt: skip
    """The priority map from the fire map and its dilations by the 8-adjacency ring and by
    the monitoring distance."""
    not_fire = ~fire
    out = np.zeros(fire.shape, dtype=np.float32)
    out[not_fire & near] = NEAR_PRIORITY
    out[not_fire & ring] = RING_PRIORITY
    return out


#: The kernels only the priority map needs (a UAV's own maps do without them).
PRIORITY_KERNELS = ("adjacent", "monitoring")


@dataclass(frozen=True)
class DerivedMaps:
    """The maps a from-scratch recompute gives for one fire map (the reference)."""

    augmentation: BoolMap
    va_area: BoolMap
    priority: npt.NDArray[np.float32]


def derive(fire: BoolMap, counts: dict[str, CountMap]) -> DerivedMaps:
    """Threshold the kernel counts into the augmentation, VA area and priority maps."""
    near = {name: c > 0 for name, c in counts.items()}
    return DerivedMaps(
        near["augmentation"], ~fire & near["va_area"],
        priority_of(fire, near["adjacent"], near["monitoring"]),
    )  # fmt: skip


def recompute(fire: BoolMap, kernels: Kernels) -> DerivedMaps:
    """All derived maps from scratch, the paper's way: each kernel convolved over the map."""
    return derive(fire, {name: convolve_count(fire, k) for name, k in kernels.all().items()})


class PriorityWindows:
    """The priority map of a ``FireMaps``, computed for the window asked for
    (``windows[r0:r1, c0:c1]``): a brain's refinement reads a few hundred cells round its
    VA, not the whole grid it would otherwise keep in float32."""

    def __init__(self, fire: BoolMap, ring: BoolMap, near: BoolMap) -> None:
        self.maps = (fire, ring, near)  #: what the window's priority is made of
        self.shape = fire.shape

    def __getitem__(self, key: tuple[slice, slice]) -> npt.NDArray[np.float32]:
        fire, ring, near = self.maps
        (r0, r1, dr), (c0, c1, dc) = (k.indices(n) for k, n in zip(key, self.shape, strict=True))
        if dr != 1 or dc != 1:
            return priority_of(fire[key], ring[key], near[key])
        return priority_window(fire, ring, near, r0, max(r0, r1), c0, max(c0, c1))


@numba.njit(cache=True, nogil=True)
def priority_window(fire, ring, near, r0, r1, c0, c1):
    """``priority_of`` of the maps' cells ``[r0:r1, c0:c1]`` in one pass (a refinement's
    window, or the window of the whole map its dilations reach)."""
    out = np.zeros((r1 - r0, c1 - c0), dtype=np.float32)
    for i in range(r1 - r0):
        for j in range(c1 - c0):
            if fire[r0 + i, c0 + j]:
                continue
            if ring[r0 + i, c0 + j]:
                out[i, j] = RING_PRIORITY
            elif near[r0 + i, c0 + j]:
                out[i, j] = NEAR_PRIORITY
    return out
