"""A team's arrival at a fire it must ring: each VA drifts along the fire's edge to its own
sector before the paper's forces alone place it (beyond the paper).

A team launched from one side of a large fire reaches the near side of it as one crowd.
The lattice repulsion (eq. 6-8) then spreads the crowd along the ring only from its ends,
the VAs between pushed equally both ways: 32 UAVs round a 15 km ring had covered three
quarters of it after 20 minutes, in two rows where it was crowded, their loiter circles
overlapping and their planes in conflict (docs/results/large-team.md).

So every UAV takes a sector of the ring the moment it first knows the fire: the team's
homes (the start line, known to all from the mission) ranked by their bearing from the
fire's centre, the sectors ranked alike, ``2 pi / N`` wide each and centred on the homes'
mean bearing. No message is needed: each brain ranks the same homes. Within reach of the
fire its VA moves along the edge towards its sector (a signed speed along the fire's
tangent, which placement adds as it adds the patrol speed), slowing within a lattice
spacing; once there, the drift ends for good and the paper's forces alone hold it -- the
sectors are equal angles, which a ragged fire's edge does not divide into equal lengths.
Teams of ``[formation] arrival_min_team`` or more only: a smaller team's crowd is spread by
the lattice within its transit, and sectors only add crossings.

Pure: math only.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

Vec = tuple[float, float]


def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def sector_bearing(uav: int, homes: Sequence[Vec], centre: Vec) -> float | None:
    """The bearing (rad, anticlockwise from east) from ``centre`` of ``uav``'s sector, or
    None without a home for it."""
    if not 0 <= uav < len(homes) or len(homes) < 2:
        return None
    bearings = [math.atan2(n - centre[1], e - centre[0]) for e, n in homes]
    mean = math.atan2(sum(math.sin(b) for b in bearings), sum(math.cos(b) for b in bearings))
    offsets = [_wrap(b - mean) for b in bearings]
    rank = sorted(range(len(homes)), key=lambda j: (offsets[j], j)).index(uav)
    width = 2.0 * math.pi / len(homes)
    return _wrap(mean + (rank - (len(homes) - 1) / 2.0) * width)


def drift_m_s(q: Vec, centre: Vec, bearing: float, d_m: float, speed_m_s: float) -> float:
    """The signed speed along the fire's edge (anticlockwise positive) that takes a VA at
    ``q`` towards its sector ``bearing``: ``speed_m_s``, scaled down within ``d_m`` of it
    along the ring; 0 within half of ``d_m`` (arrived)."""
    de, dn = q[0] - centre[0], q[1] - centre[1]
    arc = _wrap(bearing - math.atan2(dn, de)) * math.hypot(de, dn)
    if abs(arc) < 0.5 * d_m:
        return 0.0
    return math.copysign(speed_m_s * min(1.0, abs(arc) / d_m), arc)
