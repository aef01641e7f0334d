"""Virtual agent placement by virtual forces (paper sec. 5.2, eq. 4-13).

Every function is pure and works on (N, 2) arrays of east/north positions in metres, so the
same code moves one UAV's virtual agent (VA) in its brain and many VAs at once in the GA.

Readings of the paper (its figures are missing; each choice is the one that serves flying):

* Forces are velocities in m/s. Eq. 12 adds the resultant to the VA position once per
  placement step ``dt`` (1 s by default): ``q(t+dt) = q(t) + F dt``.
* "Normalised to vel_max" (eq. 12) is read as a clip: ``|F| <= vel_max``. A VA then slows
  as forces balance, which is what the paper's fig. 7 describes.
* Eq. 7, ``c3 pow(d_ij - d, e3)``, is negative inside ``d`` and undefined for a fractional
  ``e3``; we use the relative deficit ``c3 ((d - d_ij) / d)^e3`` along ``n_ji`` (repulsive),
  which keeps the constants scale-free across mission sizes.
* "Away from the fire" (eq. 9, and the constraint below) is down the gradient of the number
  of fire cells within the VA-area kernel, where that gradient exists, else away from the
  fire's centre of gravity as in the paper. For a round fire the two agree; for a ragged
  one the centre direction often runs ALONG the fire's edge and a VA the fire overtook
  slid inside the augmentation map for minutes (seen in exp2_1).
* Eq. 5 uses ``c1`` while the VA is within ``d_mon + r_cov`` of fire, fire cells included
  (the VA-area map leaves fire cells out only so that VAs are not placed there; a VA the
  fire has overtaken must not be pulled inward harder), and ``c2`` when farther out.
* A hard constraint joins the soft fire repulsion (eq. 9): a step that would carry the VA
  from outside the augmentation map into it keeps only its tangential part, or is dropped.
  So a VA, once formed, never enters the augmentation map and its UAV never loiters over
  fire; if the fire grows over a VA, eq. 9 pushes it out and no other force may push it
  towards the fire centre meanwhile.
* The escape force (eq. 13) is perpendicular to the VA -> fire-centre direction, turned
  anticlockwise, so stuck VAs circle the fire in the loiter direction.
* Local minima (sec. 5.2.5) are by default also judged on the VA's REALISED velocity, after
  the constraint above (``[formation] minimum_test = "realised"``; "paper" keeps the
  paper's test only): a VA pressed against the fire by its neighbours has a large resultant
  that the constraint cancels, and is as stuck as one whose forces cancel. With the paper's
  test a team arriving from one side piles up there as a lattice (exp1 VA coverage 0.73 vs
  0.91, exp2_1 0.65 vs 0.78, seed 0); the price is a VA that can chatter between escape and
  attraction at the fire's edge.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np
import numpy.typing as npt

Points = npt.NDArray[np.float64]  # (N, 2) east/north metres
EPS = 1e-9


@dataclass(frozen=True, slots=True)
class FormationConstants:
    """The eight constants the GA tunes (sec. 5.2.6); forces in m/s."""

    c1: float
    c2: float
    c3: float
    c4: float
    c5: float
    e3: float
    t1: float
    t2: float


def lattice_distance(r_cov_m: float) -> float:
    """Triangular-lattice spacing d = 2 r_cov / sqrt(2) (eq. 8)."""
    return 2.0 * r_cov_m / math.sqrt(2.0)


def adaptive_lattice_distance(d: float, augmentation_cells: int, cell_m: float, team: int) -> float:
    """Lattice spacing stretched so a team can ring the fire: max(d, L / team).

    An extension of the paper (``[formation] adaptive_spacing``, on by default): with few
    UAVs around a large fire, ``d`` of eq. 8 is shorter than the ring's length over the team
    size, VAs stop repelling before they surround the fire and one side stays unwatched.
    ``L`` is the perimeter of the circle with the augmentation map's area, where VAs settle.
    Placement-only, 3 seeds: exp1 VA coverage 0.855 -> 0.91, exp2 0.49 -> 0.55, exp3 0.67
    -> 0.72; the 8-UAV experiments unchanged.
    """
    ring = 2.0 * math.pi * math.sqrt(augmentation_cells * cell_m * cell_m / math.pi)
    return max(d, ring / max(team, 1))


def init_va(pos: Points, yaw_rad: npt.ArrayLike, r_l_m: float) -> Points:
    """VA r_l ahead of each UAV along its heading (eq. 4)."""
    yaw = np.asarray(yaw_rad, dtype=np.float64)
    return pos + r_l_m * np.stack([np.cos(yaw), np.sin(yaw)], axis=-1)


def _col(x: float | npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """A constant (scalar, or one per batch row) ready to scale (..., N, 2) vectors."""
    return np.asarray(x, dtype=np.float64)[..., None]


def _unit(v: Points) -> tuple[Points, npt.NDArray[np.float64]]:
    norm = np.linalg.norm(v, axis=-1)
    return v / np.maximum(norm, EPS)[..., None], norm


def attraction(
    q: Points, centre: Points, in_area: npt.NDArray[np.bool_], k: FormationConstants
) -> Points:
    """Pull towards the fire's centre of gravity: c1 inside the VA area, c2 outside (eq. 5)."""
    direction, _ = _unit(centre - q)
    gain = np.where(in_area, k.c1, k.c2)
    return gain[..., None] * direction


def formation_force(
    q: Points, linked: npt.NDArray[np.bool_], d: float, k: FormationConstants,
    sources: Points | None = None,
) -> Points:  # fmt: skip
    """Triangular-lattice repulsion between linked VAs closer than d (eq. 6-8).

    ``sources`` (M, 2) are the VAs that push (default: ``q`` itself, M = N, the diagonal then
    ignored); ``linked[i, j]`` says source j acts on VA i (UAV j within r_com of UAV i).
    Returns the (N, 2) sum over j of ``c3 ((d - d_ij) / d)^e3 n_ji``. Leading batch axes
    (..., N, 2) are allowed, with constants of shape (..., 1) (one chromosome per batch).
    """
    own = sources is None
    src = q if own else sources
    n, m = q.shape[-2], src.shape[-2]
    diff = q[..., :, None, :] - src[..., None, :, :]  # n_ji points from j to i
    dist = np.linalg.norm(diff, axis=-1)
    active = linked & (dist < d)
    if own:
        active &= ~np.eye(n, dtype=bool)
    deficit = np.where(active, (d - dist) / d, 0.0)
    magnitude = np.where(active, _col(k.c3) * deficit ** _col(k.e3), 0.0)
    coincident = active & (dist < EPS)
    # Two VAs on the same point: split them along a fixed, index-ordered direction.
    sign = np.sign(np.arange(n)[:, None] - np.arange(m)[None, :] - 0.5 * (not own))
    unit = np.where(
        coincident[..., None],
        np.stack([sign, np.zeros_like(sign)], axis=-1),
        diff / np.maximum(dist, EPS)[..., None],
    )
    return (magnitude[..., None] * unit).sum(axis=-2)


def fire_repulsion(away: Points, in_aug: npt.NDArray[np.bool_], k: FormationConstants) -> Points:
    """Push along ``away`` (unit, away from fire) while inside the augmentation area (eq. 9)."""
    return np.where(in_aug[..., None], _col(k.c4) * away, 0.0)


class FireField(Protocol):
    """What placement needs to know of a fire map (``FireMaps`` provides it)."""

    def in_augmentation(self, points: Points) -> npt.NDArray[np.bool_]: ...

    def toward_fire(self, points: Points) -> Points: ...


def away_from_fire(q: Points, centre: Points, field: FireField) -> Points:
    """Unit vectors away from fire: down the fire-count gradient, else away from the centre."""
    toward = field.toward_fire(q)
    fallback, _ = _unit(q - centre)
    flat = np.linalg.norm(toward, axis=-1) < 0.5
    return np.where(flat[..., None], fallback, -toward)


def escape_force(q: Points, centre: Points, k: FormationConstants) -> Points:
    """c5 along the anticlockwise perpendicular of the VA -> fire-centre direction (eq. 13)."""
    direction, _ = _unit(centre - q)
    # The VA -> centre direction turned clockwise by 90 deg is the anticlockwise tangent.
    return _col(k.c5) * np.stack([direction[..., 1], -direction[..., 0]], axis=-1)


@dataclass(frozen=True, slots=True)
class Forces:
    """Resultant velocity of each VA and which ones were stuck in a local minimum."""

    velocity: Points  #: (N, 2) m/s, after thresholds, escape and the vel_max clip
    local_minimum: npt.NDArray[np.bool_]  #: (N,)
    formation: Points  #: (N, 2) the formation part, for logs


def resultant(
    q: Points,
    centre: Points,
    in_area: npt.NDArray[np.bool_],
    in_aug: npt.NDArray[np.bool_],
    linked: npt.NDArray[np.bool_],
    d: float,
    k: FormationConstants,
    vel_max: float,
    away: Points | None = None,
    sources: Points | None = None,
) -> Forces:
    """Eq. 10-13: sum the forces, drop weak ones, escape local minima, clip to vel_max.

    ``away`` is the unit direction away from fire for eq. 9 (default: away from the centre);
    ``sources`` are the VAs exerting the formation force (default: ``q``).
    """
    f_form = formation_force(q, linked, d, k, sources)
    if away is None:
        away, _ = _unit(q - centre)
    others = attraction(q, centre, in_area, k) + f_form
    # Inside the augmentation map safety wins: eq. 9 acts in full and the other forces keep
    # only their parts that do not point at the fire, so the VA always makes its way out.
    inward = np.maximum(-(others * away).sum(axis=-1), 0.0) * in_aug
    total = others + inward[..., None] * away + fire_repulsion(away, in_aug, k)
    norm = np.linalg.norm(total, axis=-1)
    weak = norm < k.t1
    stuck = weak & (np.linalg.norm(f_form, axis=-1) > k.t2) & ~in_aug
    total = np.where(weak[..., None], 0.0, total)
    total = np.where(stuck[..., None], escape_force(q, centre, k), total)
    norm = np.linalg.norm(total, axis=-1)
    scale = np.minimum(1.0, vel_max / np.maximum(norm, EPS))
    return Forces(total * scale[..., None], stuck, f_form)


def constrained_move(
    q: Points, velocity: Points, away: Points, dt: float, field: FireField
) -> Points:
    """Position update (eq. 12) that never carries a VA into, or deeper into, the fire.

    A VA outside the augmentation map keeps only the part of a step that would enter it
    that does not head towards the fire (``-away``), bent outwards as much as it takes to
    stay out (it follows the map's edge, which curves away from a straight slide), or stays;
    a VA already inside (the fire grew over it) may not move towards the fire at all, so its
    neighbours' repulsion cannot push it in while eq. 9 pushes it out.
    """
    inward = np.maximum(-(velocity * away).sum(axis=-1), 0.0)
    tangential = velocity + inward[..., None] * away
    was_in = field.in_augmentation(q)
    velocity = np.where(was_in[..., None], tangential, velocity)
    target = q + velocity * dt
    enters = field.in_augmentation(target) & ~was_in
    if not enters.any():
        return target
    speed = np.linalg.norm(tangential, axis=-1, keepdims=True)
    result = np.where(enters[..., None], q, target)
    pending = enters.copy()
    for bend in (0.0, 0.25, 0.5, 1.0):  # outward share of the slide
        slide = q + (tangential + bend * speed * away) * dt
        ok = pending & ~field.in_augmentation(slide)
        result = np.where(ok[..., None], slide, result)
        pending &= ~ok
        if not pending.any():
            break
    return result


def place(
    q: Points,
    centre: Points,
    in_area: npt.NDArray[np.bool_],
    linked: npt.NDArray[np.bool_],
    d: float,
    k: FormationConstants,
    vel_max: float,
    dt: float,
    field: FireField,
    realised_minima: bool = True,
    velocity: Points | None = None,
    tau_s: float = 0.0,
    sources: Points | None = None,
) -> tuple[Points, Points, npt.NDArray[np.bool_]]:
    """One placement step for every VA (eq. 10-13 and the constraint).

    Returns the new positions, the realised velocities and which VAs were in a local
    minimum. Local minima as the paper tests them (``|F| < t1`` and ``|F_form| > t2``) take
    the escape force in ``resultant``; with ``realised_minima`` a VA whose REALISED speed is
    below t1 while its formation force exceeds t2 escapes too (the default, see above).
    With ``tau_s > 0`` the commanded velocity follows the forces through a first-order lag
    from ``velocity`` (the previous step's), so a VA never jumps between escape and
    attraction from one second to the next: a fixed-wing plane cannot follow that.
    ``sources`` as in ``formation_force``: a brain moves its own VA pushed by its neighbours'.
    """
    away = away_from_fire(q, centre, field)
    in_aug = field.in_augmentation(q)
    forces = resultant(q, centre, in_area, in_aug, linked, d, k, vel_max, away, sources)
    wanted = forces.velocity
    stuck = forces.local_minimum
    moved = None  # the first constrained move serves unless the velocity changes below
    if realised_minima:
        moved = constrained_move(q, wanted, away, dt, field)
        realised = np.linalg.norm(moved - q, axis=-1) / dt
        pressed = (realised < k.t1) & (np.linalg.norm(forces.formation, axis=-1) > k.t2) & ~in_aug
        if pressed.any():
            esc = escape_force(q, centre, k)
            scale = np.minimum(1.0, vel_max / np.maximum(np.linalg.norm(esc, axis=-1), EPS))
            wanted = np.where(pressed[..., None], esc * scale[..., None], wanted)
            moved = None
        stuck = stuck | pressed
    if velocity is not None and tau_s > 0.0:
        wanted = velocity + (wanted - velocity) * min(1.0, dt / tau_s)
        moved = None
    if moved is None:
        moved = constrained_move(q, wanted, away, dt, field)
    return moved, (moved - q) / dt, stuck
