"""A team larger than its fire needs: the surplus UAVs held in reserve at a stand-off ring
(beyond the paper).

The paper's lattice (eq. 6-8) puts every VA on the one ring round the fire. A team with
many more UAVs than that ring holds squeezes it: 24 UAVs round exp2_1's fire fly their
loiter circles over one another, their footprints on each other's (coverage efficiency
0.76) and their planes in conflict all mission long (docs/results/surplus.md). Those extra
UAVs add nothing to the fire's coverage; they are worth more as a reserve: out of the
crowd, spread round the fire, ready to take a place on the ring when the fire grows or a
UAV leaves it.

* ``capacity``: the VAs the ring holds, its length over the lattice spacing d (eq. 8),
  rounded up. At d the VAs' coverage discs already overlap (d = sqrt(2) r_cov), so a VA
  more adds nothing to the VA coverage, and its UAV's footprint lies on its neighbours'.
  (Tried: 0.75 d, about a loiter diameter, fits a third more; their footprints overlap,
  and 24 UAVs round exp2_1 flew at efficiency 0.94.) The ring is the circle of the
  augmentation map's area, as the adaptive spacing has it (``placement``).
* ``RESERVE_ABOVE``: the reserve forms only for teams of one and a half times the capacity
  or more. A team a little over it rings the fire as the paper's does, squeezed, its planes
  still apart; table 2's exp3_1 puts 8 UAVs round a fire that holds 6 when first known and
  8 soon after, where a reserve of two that must then come in costs efficiency (0.997 ->
  0.988) and gains nothing.
* ``reserve_ranks``: which VAs ring the fire, decided by every brain alike from what it
  knows (its VA and its neighbours' from their states): the ``capacity`` VAs nearest the
  fire (by their ``depth`` outside it, in steps of ``DEPTH_STEP_M``; ties by UAV id) ring
  it, the rest are the reserve. The ring's VAs sit at the augmentation map's edge and the
  reserve's a loiter diameter and two safety radii farther out (``[formation] reserve``'s
  depth, from the mission), so the ranking is stable; when the fire grows (more capacity)
  or a ring UAV falls silent (one VA fewer), the reserve VA of the lowest id is the next
  in. A VA changes side only after ``SETTLE_STEPS`` placements of the ranking saying so, so
  a missed state does not send a UAV across. The ranking counts the VAs a brain hears: a
  team spread wider than the communication radius may misjudge it, and a reserve VA that
  joins a full ring leaves it again as soon as it hears the ring's VAs.
* ``hold``: a reserve VA's step: radially to ``target`` depth outside the fire, pushed
  along that ring only by the other reserve VAs closer than d (eq. 7's form), at most
  vel_max. Along it only: pushed radially as well, a crowded reserve ring squeezed VAs
  inwards, between it and the fire's ring, among the ring's planes.

Depth is measured on the fire's polar ``Profile``: the farthest fire from its centre in
each of ``BINS`` bearings, so a long fire's reserve stands off its ends as far as its
flanks. One fire only: with several (``fires``) the quotas share the team out and each
fire's ring takes what it is given; nor while a small team patrols (it cannot be over).

Pure: numpy and math.
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numba
import numpy as np
import numpy.typing as npt

from fmon.core.placement import FormationConstants

Vec = tuple[float, float]
BINS = 72  #: bearings of a fire's polar profile (5 degrees each)
DEPTH_STEP_M = 50.0  #: depth resolution of the ranking (``reserve_ranks``)
#: the reserve forms for teams of this many times the ring's capacity or more
RESERVE_ABOVE = 1.5
SETTLE_STEPS = 5  #: placements running a ranking must say so before a VA changes side


@dataclass(frozen=True, slots=True)
class Profile:
    """A fire seen from its centre: the farthest fire cell in each bearing."""

    centre: Vec  #: east, north m
    reach_m: npt.NDArray[np.float64]  #: (BINS,) m from the centre, bearing 0 = east, anticlockwise

    def depth(self, q: Vec) -> float:
        """How far ``q`` lies outside the fire along its bearing from the centre (m;
        negative inside)."""
        de, dn = q[0] - self.centre[0], q[1] - self.centre[1]
        return math.hypot(de, dn) - float(self.reach_m[_bin(math.atan2(dn, de))])

    def depths(
        self, east: npt.NDArray[np.float64], north: npt.NDArray[np.float64]
    ) -> npt.NDArray[np.float64]:
        """``depth`` of each point (east, north arrays)."""
        east, north = (np.ascontiguousarray(a, dtype=np.float64) for a in (east, north))
        return _depths(east, north, float(self.centre[0]), float(self.centre[1]), self.reach_m)


def _bin(bearing: float) -> int:
    return int((bearing % (2.0 * math.pi)) / (2.0 * math.pi) * BINS) % BINS


def profile(fire: npt.NDArray[np.bool_], cell_m: float, centre: Vec) -> Profile:
    """The polar profile of ``fire`` about ``centre``: each cell's far corner counted (half
    a cell's diagonal out), empty bearings filled from their neighbours round the circle."""
    rows, cols = np.nonzero(fire)
    de = (cols + 0.5) * cell_m - centre[0]
    dn = (rows + 0.5) * cell_m - centre[1]
    reach = np.full(BINS, np.nan)
    if len(rows):
        bins = ((np.arctan2(dn, de) % (2.0 * np.pi)) / (2.0 * np.pi) * BINS).astype(np.int64)
        far = np.zeros(BINS)
        np.maximum.at(far, bins % BINS, np.hypot(de, dn) + cell_m / math.sqrt(2.0))
        seen = np.bincount(bins % BINS, minlength=BINS) > 0
        reach[seen] = far[seen]
    known = np.flatnonzero(~np.isnan(reach))
    if len(known) == 0:
        return Profile(centre, np.zeros(BINS))
    x = np.arange(BINS, dtype=np.float64)
    filled = np.interp(x, known.astype(np.float64), reach[known], period=BINS)
    return Profile(centre, filled)


#: the last few maps' profiles, by their content (``profile_of``)
_PROFILES: dict[tuple[bytes, float, Vec], Profile] = {}
PROFILES_KEPT = 8


def profile_of(fire: npt.NDArray[np.bool_], cell_m: float, centre: Vec) -> Profile:
    """``profile``, kept for the last ``PROFILES_KEPT`` maps by their content: the brains of
    a team in one process (the offline engine) start from one first map, and the profile of
    a 20 km fire's millions of cells costs far more than hashing its bits."""
    key = (hashlib.blake2b(np.packbits(fire), digest_size=16).digest(), cell_m, centre)
    found = _PROFILES.get(key)
    if found is None:
        found = _PROFILES[key] = profile(fire, cell_m, centre)
        while len(_PROFILES) > PROFILES_KEPT:
            _PROFILES.pop(next(iter(_PROFILES)), None)
    return found


def capacity(ring_m: float, d_m: float) -> int:
    """The VAs a ring of ``ring_m`` holds: its length over the lattice spacing, rounded up."""
    return max(1, math.ceil(ring_m / d_m - 1e-9))


def reserve_ranks(
    members: Sequence[tuple[int, Vec]], prof: Profile, cap: int, target_m: float
) -> dict[int, int]:
    """The reserve among ``members`` (UAV id, VA): id -> place in it (0: the next in); the
    ``cap`` members nearest the fire ring it and are not in the mapping. Depths count in
    steps of ``DEPTH_STEP_M`` about ``target_m``, so the reserve, all at that depth within
    a few metres, is ranked by UAV id by every brain alike, not by the noise of stale
    states: when a place opens, one of them takes it."""
    ids = np.array([m[0] for m in members], dtype=np.int64)
    at = np.array([m[1] for m in members], dtype=np.float64).reshape(len(members), 2)
    return ranks_of(ids, at, prof, cap, target_m)


def ranks_of(
    ids: npt.NDArray[np.int64], at: npt.NDArray[np.float64], prof: Profile, cap: int,
    target_m: float,
) -> dict[int, int]:  # fmt: skip
    """``reserve_ranks`` of the members' UAV ids and their (M, 2) VAs as arrays."""
    rank = ranks(ids, at, prof, cap, target_m)
    held = np.flatnonzero(rank >= 0)
    held = held[np.argsort(rank[held])]
    return dict(zip(ids[held].tolist(), rank[held].tolist(), strict=True))


def ranks(
    ids: npt.NDArray[np.int64], at: npt.NDArray[np.float64], prof: Profile, cap: int,
    target_m: float,
) -> npt.NDArray[np.int64]:  # fmt: skip
    """``ranks_of`` member by member: each one's place in the reserve, -1 on the ring."""
    east, north = (np.ascontiguousarray(at[:, k], dtype=np.float64) for k in (0, 1))
    return _ranks(np.ascontiguousarray(ids, dtype=np.int64), east, north, float(prof.centre[0]),
                  float(prof.centre[1]), prof.reach_m, float(target_m), int(cap))  # fmt: skip


@numba.njit(cache=True, nogil=True)
def _depths(east, north, centre_e, centre_n, reach):
    """``Profile.depths``: each point's distance from the centre less the fire's reach in its
    bearing's bin (``_bin``'s, with libm's atan2 as ``Profile.depth``)."""
    turn = 2.0 * math.pi
    out = np.empty(east.shape[0])
    for k in range(east.shape[0]):
        de, dn = east[k] - centre_e, north[k] - centre_n
        out[k] = math.hypot(de, dn) - reach[int((math.atan2(dn, de) % turn) / turn * BINS) % BINS]
    return out


@numba.njit(cache=True, nogil=True)
def _ranks(ids, east, north, centre_e, centre_n, reach, target_m, cap):
    """``ranks``: depth steps about ``target_m`` (``_depths``), members ordered by step, then
    UAV id; past the first ``cap``, their places."""
    steps = np.rint((_depths(east, north, centre_e, centre_n, reach) - target_m) / DEPTH_STEP_M)
    by_id = np.argsort(ids, kind="mergesort")
    order = by_id[np.argsort(steps[by_id], kind="mergesort")]  # stable: ties by id
    out = np.full(ids.shape[0], -1, dtype=np.int64)
    for place in range(cap, ids.shape[0]):
        out[order[place]] = place - cap
    return out


class Side:
    """Which side of the reserve one brain's VA is on: the ranking's word, taken only once
    it has said the same ``SETTLE_STEPS`` placements running (a state missed, or one from a
    VA out of range, does not send a UAV across)."""

    def __init__(self) -> None:
        self.rank: int | None = None  #: place in the reserve (0: the next in), None: ring
        self._votes = 0

    def judge(self, rank: int | None, settle: bool = True) -> int | None:
        """The side after this placement's ranking ``rank`` (``settle=False``: at once)."""
        if (rank is None) == (self.rank is None) or not settle:
            self.rank, self._votes = rank, 0
        else:
            self._votes += 1
            if self._votes >= SETTLE_STEPS:
                self.rank, self._votes = rank, 0
        return self.rank


def hold(
    uav: int, q: Vec, prof: Profile, target_m: float, reserve: Sequence[tuple[int, Vec]],
    d_m: float, k: FormationConstants, vel_max_m_s: float, dt_s: float,
) -> tuple[Vec, Vec]:  # fmt: skip
    """One step of a reserve VA: new position and velocity. Radially towards ``target_m``
    outside the fire (closing a tenth of the gap a second), pushed by the ``reserve`` VAs
    closer than ``d_m`` with eq. 7's ``c3 ((d - d_ij) / d)^e3``; the sum at most vel_max."""
    c3, e3 = k.c3, k.e3
    de, dn = q[0] - prof.centre[0], q[1] - prof.centre[1]
    r = math.hypot(de, dn)
    ue, un = (de / r, dn / r) if r > 1e-9 else (1.0, 0.0)
    radial = 0.1 * (target_m - prof.depth(q))
    ve, vn = radial * ue, radial * un
    for k, (oe, on) in reserve:
        se, sn = q[0] - oe, q[1] - on
        dist = math.hypot(se, sn)
        if dist >= d_m:
            continue
        push = c3 * ((d_m - dist) / d_m) ** e3
        if dist < 1e-9:  # on one point: split along the ring, the lower id anticlockwise
            side = 1.0 if uav < k else -1.0
            se, sn, dist = -un * side, ue * side, 1.0  # (unit: the push's sign below)
        along = push * (se * -un + sn * ue) / dist  # along the ring only: the depth holds
        ve -= along * un
        vn += along * ue
    speed = math.hypot(ve, vn)
    if speed > vel_max_m_s:
        ve, vn = ve * vel_max_m_s / speed, vn * vel_max_m_s / speed
    return (q[0] + ve * dt_s, q[1] + vn * dt_s), (ve, vn)
