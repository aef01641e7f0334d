"""Several fires: which a UAV's map holds, and how the team shares them (beyond the paper).

The paper's attraction (eq. 5) pulls every VA towards the centre of gravity of ALL fire.
With two fires apart that point lies between them: the team crowds there, the far sides
go unwatched, and a VA may cross a fire on its way. Here each fire is watched on its own:

* ``separate_fires``: the fires of a map are the connected parts of its augmentation map (fire
  cells closer than twice the augmentation radius are one fire: one ring of VAs can watch
  them), each with its centre of gravity and the length of the ring round it;
* ``quotas``: the team split in proportion to each fire's ring (at least one UAV a fire
  while there are UAVs enough);
* ``choose``: the fire a UAV's VA serves, decided by every brain alike from what it knows
  (its own VA and its neighbours' from their states, no message of its own): a VA serves
  the fire it is nearest (by the distance to that fire's ring); where more VAs are near a
  fire than its quota and another has fewer, the ones nearest that other fire go, as many
  as the surplus. A brain with only a part of the team in range may misjudge a count; it
  is judged again at every placement step as VAs move and states arrive.

With one fire nothing changes: its centre is the map's centre of gravity and its quota the
whole team, as the paper has it. Pure: numpy and OpenCV.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
import numpy.typing as npt

from fmon.core.placement import ring_length

#: the augmentation map is looked at in blocks of this many cells a side (``blocks_any``
#: reads a block's row as one 32-bit word)
BLOCK = 4


@dataclass(frozen=True, slots=True)
class Fire:
    """One fire of a map."""

    centre_m: tuple[float, float]  #: east, north of its cells' centre of gravity
    augmentation_cells: int  #: its augmentation map's cells (where VAs ring it)
    ring_m: float  #: the perimeter of the circle of that area

    @property
    def ring_radius_m(self) -> float:
        return self.ring_m / (2.0 * math.pi)


def separate_fires(
    fire: npt.NDArray[np.bool_], augmentation: npt.NDArray[np.bool_], cell_m: float,
    window: tuple[int, int, int, int] | None = None,
) -> list[Fire]:  # fmt: skip
    """The fires of a map, ordered by their centres (east, then north): the connected
    parts (8-neighbours, at ``BLOCK`` cells) of the augmentation map that hold fire; an
    empty list while it holds one or none (the paper's case: the map's own centre).
    ``window``: (r0, r1, c0, c1), rows and columns outside which the augmentation map
    holds nothing (``FireMaps.augmentation_window``): only they are looked at, in the
    grid's blocks, the same parts found."""
    r0 = c0 = 0
    if window is not None:
        r0, r1, c0, c1 = window
        r0, c0 = r0 - r0 % BLOCK, c0 - c0 % BLOCK  # the grid's blocks
        fire, augmentation = fire[r0:r1, c0:c1], augmentation[r0:r1, c0:c1]
        if augmentation.size == 0:
            return []
    count, labels = cv2.connectedComponents(blocks_any(augmentation).view(np.uint8), connectivity=8)
    if count <= 2:  # one part (or none) besides the background
        return []

    def label(r: npt.NDArray[np.int64], c: npt.NDArray[np.int64]) -> npt.NDArray[np.int32]:
        return labels[r // BLOCK, c // BLOCK]

    fr, fc = np.nonzero(fire)
    fl = label(fr, fc)
    aug_per = np.bincount(label(*np.nonzero(augmentation)), minlength=count)
    n_per = np.bincount(fl, minlength=count)
    # the grid's rows and columns, summed: the centres to the bit of a whole-map look
    r_per = np.bincount(fl, weights=fr + r0, minlength=count)
    c_per = np.bincount(fl, weights=fc + c0, minlength=count)
    out = [
        _fire(((c_per[k] / n_per[k]) + 0.5) * cell_m, ((r_per[k] / n_per[k]) + 0.5) * cell_m,
              int(aug_per[k]), cell_m)
        for k in range(1, count) if n_per[k] > 0
    ]  # fmt: skip
    return sorted(out, key=lambda f: f.centre_m) if len(out) > 1 else []


def blocks_any(cells: npt.NDArray[np.bool_]) -> npt.NDArray[np.bool_]:
    """Per block of ``BLOCK`` x ``BLOCK`` cells (from the map's south-west corner; the last
    row and column of blocks partial), whether any of its cells is set: each row's four
    cells read as one 32-bit word, then four rows OR'd (every brain does this every
    ``roles.FIRES_EVERY_S``: it must not cost a pass per cell)."""
    rows, cols = cells.shape
    br, bc = -(-rows // BLOCK), -(-cols // BLOCK)
    if rows % BLOCK or cols % BLOCK or not cells.flags.c_contiguous:
        padded = np.zeros((br * BLOCK, bc * BLOCK), dtype=np.bool_)
        padded[:rows, :cols] = cells
        cells = padded
    words = cells.view(np.uint32) != 0  # (rows, bc)
    out = words[0::BLOCK] | words[1::BLOCK]
    out |= words[2::BLOCK]
    out |= words[3::BLOCK]
    return out


def _fire(east: float, north: float, aug_cells: int, cell_m: float) -> Fire:
    return Fire((float(east), float(north)), aug_cells, ring_length(aug_cells, cell_m))


def quotas(fires: list[Fire], team: int) -> list[int]:
    """UAVs per fire, in proportion to the rings: one each, then each next UAV to the fire
    furthest below its share (ties: the first); a team smaller than the number of fires
    serves the largest."""
    if not fires:
        return []
    rings = np.array([f.ring_m for f in fires])
    if team < len(fires):
        out = np.zeros(len(fires), dtype=int)
        out[np.argsort(-rings, kind="stable")[:team]] = 1
        return out.tolist()
    share = rings / rings.sum() * team
    out = np.ones(len(fires), dtype=int)  # one each, then each next UAV to the fire
    for _ in range(team - len(fires)):  # furthest below its share
        out[int(np.argmax(share - out))] += 1
    return out.tolist()


def ring_distance(point: tuple[float, float], fire: Fire) -> float:
    """How far a point is from the ring round a fire (0 on it or inside)."""
    d = math.hypot(point[0] - fire.centre_m[0], point[1] - fire.centre_m[1])
    return max(0.0, d - fire.ring_radius_m)


def choose(
    own: tuple[float, float], others: list[tuple[float, float]], fires: list[Fire],
    quota: list[int],
) -> int:  # fmt: skip
    """The index of the fire the VA at ``own`` serves (module docstring)."""
    if len(fires) == 1:
        return 0
    vas = [own, *others]
    near = [min(range(len(fires)), key=lambda k, v=v: ring_distance(v, fires[k])) for v in vas]
    counts = np.bincount(near, minlength=len(fires))
    mine = near[0]
    surplus = int(counts[mine]) - quota[mine]
    short = [k for k in range(len(fires)) if counts[k] < quota[k]]
    if surplus <= 0 or not short:
        return mine
    # the fire short of most UAVs (then the nearest) takes the VAs nearest it
    target = min(short, key=lambda k: (counts[k] - quota[k], ring_distance(own, fires[k])))
    here = [v for v, k in zip(vas, near, strict=True) if k == mine]
    dist = sorted(ring_distance(v, fires[target]) for v in here)
    return target if ring_distance(own, fires[target]) <= dist[surplus - 1] else mine
