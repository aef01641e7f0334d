"""The reference transcription of virtual-agent placement (paper sec. 5.2, eq. 5-13).

Plain numpy over (..., N, 2) arrays of east/north metres, one function per equation, with
the readings of ``fmon/core/placement.py``. Production runs the compiled scalar step of that
module; ``tests/test_placement_one.py`` holds it to this reference on random
configurations, and ``tests/test_placement.py`` checks the physics here.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np
import numpy.typing as npt

from fmon.core.kernels import Kernels, convolve_count
from fmon.core.placement import EPS, FormationConstants

Points = npt.NDArray[np.float64]  # (N, 2) east/north metres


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

    @property
    def fire(self) -> npt.NDArray[np.bool_]: ...

    kernels: Kernels


def toward_fire(field: FireField, points: Points) -> Points:
    """(N, 2) unit vectors up the gradient of the fire-cell count within the VA-area kernel
    (central differences, clamped a cell inside the grid); zero where it is flat or outside.
    The counts by the paper's convolution of the whole map."""
    counts = convolve_count(field.fire, field.kernels.va_area).astype(np.int64)
    rows, cols = counts.shape
    cell = field.grid.cell_m
    r = np.floor(points[..., 1] / cell).astype(np.int64)
    c = np.floor(points[..., 0] / cell).astype(np.int64)
    inside = (r >= 0) & (r < rows) & (c >= 0) & (c < cols)
    r, c = np.clip(r, 1, rows - 2), np.clip(c, 1, cols - 2)
    g_east = (counts[r, c + 1] - counts[r, c - 1]).astype(np.float64)
    g_north = (counts[r + 1, c] - counts[r - 1, c]).astype(np.float64)
    g = np.stack([g_east, g_north], axis=-1) * inside[..., None]
    norm = np.linalg.norm(g, axis=-1, keepdims=True)
    return np.where(norm > 0, g / np.maximum(norm, 1e-12), 0.0)


def away_from_fire(q: Points, centre: Points, field: FireField, gradient: bool = True) -> Points:
    """Unit vectors away from fire: down the fire-count gradient (``gradient``), else away
    from the centre."""
    toward = toward_fire(field, q) if gradient else np.zeros_like(q)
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
    constrained: bool = True,
    patrol: float = 0.0,
) -> Forces:
    """Eq. 10-13: sum the forces, drop weak ones, escape local minima, clip to vel_max.
    ``patrol``: the speed along the fire's edge (anticlockwise positive) added within reach
    of fire.

    ``away`` is the unit direction away from fire for eq. 9 (default: away from the centre);
    ``sources`` are the VAs exerting the formation force (default: ``q``).
    """
    f_form = formation_force(q, linked, d, k, sources)
    if away is None:
        away, _ = _unit(q - centre)
    others = attraction(q, centre, in_area, k) + f_form
    # Inside the augmentation map safety wins: eq. 9 acts in full and the other forces keep
    # only their parts that do not point at the fire, so the VA always makes its way out.
    inward = np.maximum(-(others * away).sum(axis=-1), 0.0) * in_aug * constrained
    total = others + inward[..., None] * away + fire_repulsion(away, in_aug, k)
    tangent = np.stack([-away[..., 1], away[..., 0]], axis=-1)
    total = total + patrol * (in_area & ~in_aug)[..., None] * tangent
    norm = np.linalg.norm(total, axis=-1)
    weak = norm < k.t1
    stuck = weak & (np.linalg.norm(f_form, axis=-1) > k.t2) & ~in_aug
    total = np.where(weak[..., None], 0.0, total)
    total = np.where(stuck[..., None], escape_force(q, centre, k), total)
    norm = np.linalg.norm(total, axis=-1)
    scale = np.minimum(1.0, vel_max / np.maximum(norm, EPS))
    return Forces(total * scale[..., None], stuck, f_form)


def constrained_move(
    q: Points, velocity: Points, away: Points, dt: float, field: FireField,
    constrained: bool = True,
) -> Points:  # fmt: skip
    """Position update (eq. 12) that never carries a VA into, or deeper into, the fire.

    A VA outside the augmentation map keeps only the part of a step that would enter it
    that does not head towards the fire (``-away``), bent outwards as much as it takes to
    stay out (it follows the map's edge, which curves away from a straight slide), or stays;
    a VA already inside (the fire grew over it) may not move towards the fire at all, so its
    neighbours' repulsion cannot push it in while eq. 9 pushes it out.
    """
    if not constrained:
        return q + velocity * dt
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
    constrained: bool = True,
    gradient: bool = True,
    patrol: float = 0.0,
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
    away = away_from_fire(q, centre, field, gradient)
    in_aug = field.in_augmentation(q)
    forces = resultant(
        q, centre, in_area, in_aug, linked, d, k, vel_max, away, sources, constrained, patrol
    )
    wanted = forces.velocity
    stuck = forces.local_minimum
    moved = None  # the first constrained move serves unless the velocity changes below
    if realised_minima:
        moved = constrained_move(q, wanted, away, dt, field, constrained)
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
        moved = constrained_move(q, wanted, away, dt, field, constrained)
    return moved, (moved - q) / dt, stuck
