"""Virtual agent placement by virtual forces (paper sec. 5.2, eq. 4-13).

One implementation of the forces, in scalar math compiled by numba: ``place_one`` moves the
one VA a brain owns, ``place`` moves a batch of VAs (every VA of every chromosome of a GA
generation) through the same compiled step. The plain numpy transcription of the equations
lives in ``tests/reference_placement.py``, and both entry points are held to it there.
numba, because the brain's single VA is a handful of floats where numpy's per-call overhead
dominates, while the GA needs thousands of VAs a step.

Readings of the paper (its figures are missing; each choice is the one that serves flying):

* Forces are velocities in m/s. Eq. 12 adds the resultant to the VA position once per
  placement step ``dt`` (1 s by default): ``q(t+dt) = q(t) + F dt``.
* "Normalised to vel_max" (eq. 12) is read as a clip: ``|F| <= vel_max``. A VA then slows
  as forces balance, which is what the paper's fig. 7 describes.
* Eq. 7, ``c3 pow(d_ij - d, e3)``, is negative inside ``d`` and undefined for a fractional
  ``e3``; we use the relative deficit ``c3 ((d - d_ij) / d)^e3`` along ``n_ji`` (repulsive),
  which keeps the constants scale-free across mission sizes.
* Eq. 5 uses ``c1`` while the VA is within ``d_mon + r_cov`` of fire, fire cells included
  (the VA-area map leaves fire cells out only so that VAs are not placed there; a VA the
  fire has overtaken must not be pulled inward harder), and ``c2`` when farther out.
* The escape force (eq. 13) is perpendicular to the VA -> fire-centre direction, turned
  anticlockwise, so stuck VAs circle the fire in the loiter direction.

Beyond the paper, each behind a switch that the paper profile turns off
(``fmon.mission.paper_profile``):

* ``fire_constraint`` (``[formation] fire_constraint``): a hard constraint joins the soft
  fire repulsion (eq. 9). A step that would carry the VA from outside the augmentation map
  into it keeps only its tangential part, bent outwards as much as it takes, or is dropped;
  inside (the fire grew over it) eq. 9 acts in full and the other forces keep only their
  parts that do not point at the fire. So a formed VA never enters the augmentation map.
* ``realised_minima`` (``[formation] minimum_test = "realised"``): local minima (sec. 5.2.5)
  are also judged on the VA's REALISED velocity after the constraint: a VA pressed against
  the fire by its neighbours has a large resultant that the constraint cancels, and is as
  stuck as one whose forces cancel. Without it a team arriving from one side piles up there
  as a lattice; the price is a VA that can chatter between escape and attraction.
* ``tau_s`` (``[formation] va_tau_s``): the commanded velocity follows the forces through a
  first-order lag, so a VA never jumps between escape and attraction from one second to
  the next (0, the paper's: no lag).
* ``fire_gradient`` (``[formation] away_from = "gradient"``): "away from the fire" (eq. 9,
  and the constraint) is down the gradient of the number of fire cells within the VA-area
  kernel, where that gradient exists, else away from the fire's centre of gravity as in
  the paper. For a round fire the two agree; for a ragged one the centre direction often
  runs ALONG the fire's edge, and a VA the fire overtook slid inside the augmentation map.
* ``adaptive_lattice_distance``: the lattice spacing stretched so a few UAVs ring a large
  fire (``[formation] adaptive_spacing``).
* ``patrol_m_s`` (``[formation] patrol_speed_m_s``): a team too small to ring the fire
  (``must_patrol``: its r_cov discs side by side span less than ``patrol_below_share`` of
  the ring round it) would park, its discs apart, and leave the edge between them unseen
  for the whole mission. Each VA within reach of the fire then also moves at this speed
  along the anticlockwise tangent of the fire (perpendicular to "away from fire", the
  loiter direction, as the escape force of eq. 13): the team circles the fire at its
  lattice spacing, all at the one speed, so none overtakes another, and every part of the
  edge is revisited each ring length over team size over this speed. The constraint slides
  it along the augmentation map's edge as before. Its UAV flies along the fire's edge
  abreast of it (``guidance.follow_edge``, ``brain``): loitering over a VA that moves near
  its own speed, a UAV locks on the outer side of its circle, where its camera misses the
  edge. The same speed, signed and for one VA, carries a VA of an arriving team to its
  sector of the ring (``fmon.core.arrival``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple, Protocol

import numba
import numpy as np
import numpy.typing as npt

from fmon.core import dilation
from fmon.core.grid import Grid

Points = npt.NDArray[np.float64]  # (..., 2) east/north metres
Vec = tuple[float, float]
EPS = 1e-9
_jit = numba.njit(cache=True, nogil=True)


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

    def as_array(self) -> npt.NDArray[np.float64]:
        """(8,) in field order, for the compiled step."""
        return np.array([self.c1, self.c2, self.c3, self.c4, self.c5, self.e3, self.t1, self.t2])


class PlacementRules(NamedTuple):
    """How a step is taken: the lattice spacing, the speed limit and the switches above."""

    d_m: float  #: triangular-lattice spacing d (eq. 8, or stretched)
    vel_max_m_s: float  #: eq. 12's limit
    dt_s: float  #: placement period
    realised_minima: bool = True
    tau_s: float = 0.0
    fire_constraint: bool = True
    fire_gradient: bool = True  #: "away from fire" down the fire-count gradient
    #: the VA's speed along the fire's edge, anticlockwise (negative: clockwise), within
    #: reach of the fire: a patrol, or an arrival's drift to its sector (0: the paper's)
    patrol_m_s: float = 0.0


class FireField(Protocol):
    """What placement reads of a fire map (``FireMaps`` provides it)."""

    grid: Grid

    @property
    def augmentation(self) -> npt.NDArray[np.bool_]: ...

    @property
    def fire(self) -> npt.NDArray[np.bool_]: ...

    @property
    def va_widths(self) -> npt.NDArray[np.int64]: ...

    @property
    def va_counts(self) -> npt.NDArray[np.int16]: ...


def lattice_distance(r_cov_m: float) -> float:
    """Triangular-lattice spacing d = 2 r_cov / sqrt(2) (eq. 8)."""
    return 2.0 * r_cov_m / math.sqrt(2.0)


def adaptive_lattice_distance(d: float, augmentation_cells: int, cell_m: float, team: int) -> float:
    """Lattice spacing stretched so a team can ring the fire: max(d, L / team).

    With few UAVs around a large fire, ``d`` of eq. 8 is shorter than the ring's length over
    the team size, VAs stop repelling before they surround the fire and one side stays
    unwatched. ``L`` is the perimeter of the circle with the augmentation map's area, where
    VAs settle.
    """
    return max(d, ring_length(augmentation_cells, cell_m) / max(team, 1))


def ring_length(augmentation_cells: int, cell_m: float) -> float:
    """The perimeter of the circle with the augmentation map's area, where VAs settle."""
    return 2.0 * math.pi * math.sqrt(augmentation_cells * cell_m * cell_m / math.pi)


def must_patrol(
    augmentation_cells: int, cell_m: float, team: int, r_cov_m: float, below_share: float
) -> bool:
    """Whether ``team`` discs of r_cov side by side span less than ``below_share`` of the
    ring round the fire: parked, they would leave much of its edge unwatched for good."""
    return team * 2.0 * r_cov_m < below_share * ring_length(augmentation_cells, cell_m)


def init_va(pos: Points, yaw_rad: npt.ArrayLike, r_l_m: float) -> Points:
    """VA r_l ahead of each UAV along its heading (eq. 4)."""
    yaw = np.asarray(yaw_rad, dtype=np.float64)
    return pos + r_l_m * np.stack([np.cos(yaw), np.sin(yaw)], axis=-1)


# -- the compiled step --------------------------------------------------------------------
@_jit
def _norm(x: float, y: float) -> float:
    return math.sqrt(x * x + y * y)


@_jit
def _unit(x: float, y: float) -> tuple[float, float]:
    n = max(_norm(x, y), EPS)
    return x / n, y / n


@_jit
def _augmented_at(aug, cell_m: float, e: float, n: float) -> bool:
    """Whether the point lies in the augmentation map (False outside the grid)."""
    r, c = math.floor(n / cell_m), math.floor(e / cell_m)
    return 0 <= r < aug.shape[0] and 0 <= c < aug.shape[1] and aug[r, c]


@_jit
def _toward_fire_at(fire, widths, counts, cell_m, e, n) -> tuple[float, float]:
    """Unit vector up the gradient of the fire count within the VA-area kernel (of row
    half-widths ``widths``, ``dilation``), central differences a cell inside the grid; zero
    where the count is flat or outside the grid. Read from ``counts`` when the maps keep
    them (``FireMaps(va_counts=True)``), else summed from the fire map: the same integers."""
    r, c = math.floor(n / cell_m), math.floor(e / cell_m)
    rows, cols = fire.shape
    if not (0 <= r < rows and 0 <= c < cols):
        return 0.0, 0.0
    r = min(max(r, 1), rows - 2)
    c = min(max(c, 1), cols - 2)
    if counts.shape[0] > 0:
        g_east = float(counts[r, c + 1]) - float(counts[r, c - 1])
        g_north = float(counts[r + 1, c]) - float(counts[r - 1, c])
    else:
        ge, gn = dilation.count_gradient(fire, widths, r, c)
        g_east, g_north = float(ge), float(gn)
    norm = math.sqrt(g_east * g_east + g_north * g_north)
    if norm > 0:
        return g_east / max(norm, 1e-12), g_north / max(norm, 1e-12)
    return 0.0, 0.0


@_jit
def _formation_force(qe, qn, src, split, d, c3, e3) -> tuple[float, float]:
    """Triangular-lattice repulsion from the linked VAs ``src`` (M, 2) closer than d
    (eq. 6-8): the sum of ``c3 ((d - d_ij) / d)^e3 n_ji``. Two VAs on one point are split
    east or west by ``split`` (M,) (+1 / -1, a fixed order)."""
    fe = fn = 0.0
    for j in range(src.shape[0]):
        de, dn = qe - src[j, 0], qn - src[j, 1]
        dist = _norm(de, dn)
        if not dist < d:
            continue
        magnitude = c3 * ((d - dist) / d) ** e3
        if dist < EPS:
            ue, un = split[j], 0.0
        else:
            s = max(dist, EPS)
            ue, un = de / s, dn / s
        fe += magnitude * ue
        fn += magnitude * un
    return fe, fn


@_jit
def _escape(qe, qn, ce, cn, c5) -> tuple[float, float]:
    """c5 along the anticlockwise perpendicular of the VA -> fire-centre direction (eq. 13)."""
    ue, un = _unit(ce - qe, cn - qn)
    return c5 * un, c5 * -ue


@_jit
def _away(qe, qn, ce, cn, fire, widths, counts, cell_m, gradient) -> tuple[float, float]:
    """Unit vector away from fire: down the fire-count gradient (``gradient``) where it
    exists, else away from the fire's centre."""
    te, tn = _toward_fire_at(fire, widths, counts, cell_m, qe, qn) if gradient else (0.0, 0.0)
    if _norm(te, tn) < 0.5:
        return _unit(qe - ce, qn - cn)
    return -te, -tn


@_jit
def _move(qe, qn, ve, vn, ae, an, dt, aug, cell_m, constrained) -> tuple[float, float]:
    """Eq. 12's position update; with the constraint it never carries a VA into, or deeper
    into, the augmentation map (see the module docstring)."""
    if not constrained:
        return qe + ve * dt, qn + vn * dt
    inward = max(-(ve * ae + vn * an), 0.0)
    te, tn = ve + inward * ae, vn + inward * an
    was_in = _augmented_at(aug, cell_m, qe, qn)
    if was_in:
        ve, vn = te, tn
    xe, xn = qe + ve * dt, qn + vn * dt
    if was_in or not _augmented_at(aug, cell_m, xe, xn):
        return xe, xn
    speed = _norm(te, tn)
    for bend in (0.0, 0.25, 0.5, 1.0):  # outward share of the slide
        se = qe + (te + bend * speed * ae) * dt
        sn = qn + (tn + bend * speed * an) * dt
        if not _augmented_at(aug, cell_m, se, sn):
            return se, sn
    return qe, qn


@_jit
def _step(qe, qn, ce, cn, in_area, src, split, k, d, vel_max, dt, aug, fire, widths, counts,
          cell_m, realised, ve0, vn0, tau, constrained, gradient, patrol):  # fmt: skip
    """One placement step of one VA (eq. 10-13): new position, realised velocity, whether
    it was in a local minimum. ``k`` holds c1..c5, e3, t1, t2; ``patrol`` the speed along
    the fire's edge (anticlockwise positive)."""
    c1, c2, c3, c4, c5, e3, t1, t2 = k[0], k[1], k[2], k[3], k[4], k[5], k[6], k[7]
    in_aug = _augmented_at(aug, cell_m, qe, qn)
    patrolling = patrol != 0.0 and in_area and not in_aug
    # "away from fire" (a fire-count gradient: a thousand reads of the fire map) only where
    # a term reads it: inside the augmentation map, on patrol, or a constrained move into
    # the map (``_reads_away``); elsewhere every term that reads it is zero
    have_away = in_aug or patrolling
    ae, an = _away(qe, qn, ce, cn, fire, widths, counts, cell_m, gradient) if have_away else (
        0.0, 0.0)  # fmt: skip
    ffe, ffn = _formation_force(qe, qn, src, split, d, c3, e3)
    ue, un = _unit(ce - qe, cn - qn)
    gain = c1 if in_area else c2
    oe, on = gain * ue + ffe, gain * un + ffn  # eq. 5 + eq. 6
    inward = max(-(oe * ae + on * an), 0.0) * in_aug if constrained else 0.0
    rep = c4 if in_aug else 0.0  # eq. 9
    te = oe + inward * ae + rep * ae
    tn = on + inward * an + rep * an
    if patrolling:  # along the edge, anticlockwise
        te -= patrol * an
        tn += patrol * ae
    weak = _norm(te, tn) < t1  # eq. 10-11
    f_form_large = _norm(ffe, ffn) > t2
    stuck = weak and f_form_large and not in_aug
    if weak:
        te, tn = 0.0, 0.0
    if stuck:
        te, tn = _escape(qe, qn, ce, cn, c5)
    scale = min(1.0, vel_max / max(_norm(te, tn), EPS))  # eq. 12's clip
    we, wn = te * scale, tn * scale
    have_move = False
    me, mn = qe, qn
    if realised:
        if not have_away and _reads_away(qe, qn, we, wn, dt, aug, cell_m, constrained):
            ae, an = _away(qe, qn, ce, cn, fire, widths, counts, cell_m, gradient)
            have_away = True
        me, mn = _move(qe, qn, we, wn, ae, an, dt, aug, cell_m, constrained)
        have_move = True
        if _norm(me - qe, mn - qn) / dt < t1 and f_form_large and not in_aug:
            ee, en = _escape(qe, qn, ce, cn, c5)
            s = min(1.0, vel_max / max(_norm(ee, en), EPS))
            we, wn = ee * s, en * s
            have_move = False
            stuck = True
    if tau > 0.0:
        lag = min(1.0, dt / tau)
        we = ve0 + (we - ve0) * lag
        wn = vn0 + (wn - vn0) * lag
        have_move = False
    if not have_move:
        if not have_away and _reads_away(qe, qn, we, wn, dt, aug, cell_m, constrained):
            ae, an = _away(qe, qn, ce, cn, fire, widths, counts, cell_m, gradient)
        me, mn = _move(qe, qn, we, wn, ae, an, dt, aug, cell_m, constrained)
    return me, mn, (me - qe) / dt, (mn - qn) / dt, stuck


@_jit
def _reads_away(qe, qn, ve, vn, dt, aug, cell_m, constrained) -> bool:
    """Whether ``_move`` of a VA outside the augmentation map reads "away from fire": a
    constrained step whose end lies inside the map."""
    return constrained and _augmented_at(aug, cell_m, qe + ve * dt, qn + vn * dt)


@_jit
def _step_batch(q, centre, in_area, linked, k, d, vel_max, dt, aug, fire, widths, counts,
                cell_m, realised, velocity, tau, constrained, gradient, patrol, moved, vel,
                stuck):  # fmt: skip
    """``_step`` for every VA of a (P, N, 2) batch, each pushed by the linked VAs of its own
    row at their positions before the step; two on one point split by index. Writes into
    ``moved``, ``vel`` (P, N, 2) and ``stuck`` (P, N): returning new arrays would box them
    through numba's unpickler on every call, where a Ctrl-C turns into a SystemError."""
    p_n, n = q.shape[0], q.shape[1]
    src = np.empty((n, 2))
    split = np.empty(n)
    for p in range(p_n):
        for i in range(n):
            m = 0
            for j in range(n):
                if j != i and linked[i, j]:
                    src[m, 0], src[m, 1] = q[p, j, 0], q[p, j, 1]
                    split[m] = 1.0 if i > j else -1.0
                    m += 1
            r = _step(q[p, i, 0], q[p, i, 1], centre[p, i, 0], centre[p, i, 1], in_area[p, i],
                      src[:m], split[:m], k[p], d, vel_max, dt, aug, fire, widths, counts,
                      cell_m, realised, velocity[p, i, 0], velocity[p, i, 1], tau,
                      constrained, gradient, patrol)  # fmt: skip
            moved[p, i, 0], moved[p, i, 1], vel[p, i, 0], vel[p, i, 1], stuck[p, i] = r


# -- the Python entry points ------------------------------------------------------------
class Placed(NamedTuple):
    """A VA after one step."""

    q: Vec  #: new position, east/north m
    velocity: Vec  #: realised velocity, m/s
    local_minimum: bool


def place_one(
    q: Vec, centre: Vec, in_area: bool, sources: list[Vec], k: FormationConstants,
    rules: PlacementRules, field: FireField, velocity: Vec = (0.0, 0.0),
) -> Placed:  # fmt: skip
    """One placement step for a brain's own VA, pushed by its neighbours' VAs ``sources``
    (two on one point split towards the west)."""
    src = np.array(sources, dtype=np.float64).reshape(-1, 2)
    me, mn, ve, vn, stuck = _step(
        q[0], q[1], centre[0], centre[1], in_area, src, np.full(len(src), -1.0),
        k.as_array(), rules.d_m, rules.vel_max_m_s, rules.dt_s, field.augmentation,
        field.fire, field.va_widths, field.va_counts, field.grid.cell_m, rules.realised_minima,
        velocity[0], velocity[1],
        rules.tau_s, rules.fire_constraint, rules.fire_gradient, rules.patrol_m_s,
    )  # fmt: skip
    return Placed((me, mn), (ve, vn), stuck)


def away_from_fire(q: Vec, centre: Vec, field: FireField, gradient: bool) -> Vec:
    """The unit vector away from fire at ``q`` that eq. 9 and the constraint use."""
    return _away(q[0], q[1], centre[0], centre[1], field.fire, field.va_widths,
                 field.va_counts, field.grid.cell_m, gradient)  # fmt: skip


def warm_up(field: FireField) -> None:
    """Compile the step for ``field``'s array types now (or load it from numba's cache),
    not at a flight's first placement: a first compile takes seconds, far longer than an
    autopilot in offboard waits for its next setpoint."""
    place_one((0.0, 0.0), (1.0, 1.0), False, [], FormationConstants(*[1.0] * 8),
              PlacementRules(1.0, 1.0, 1.0), field)  # fmt: skip


def place(
    q: Points, centre: Points, in_area: npt.NDArray[np.bool_], linked: npt.NDArray[np.bool_],
    k: FormationConstants | npt.NDArray[np.float64], rules: PlacementRules, field: FireField,
    velocity: Points | None = None,
) -> tuple[Points, Points, npt.NDArray[np.bool_]]:  # fmt: skip
    """One step for every VA of ``q`` (N, 2), or of a batch (P, N, 2) of teams with one row
    of constants each (``k`` as (P, 8), ``FormationConstants.as_array`` rows); ``linked[i,
    j]``: VA j pushes VA i. Returns new positions, realised velocities, local minima."""
    batch = q.ndim == 3
    qb = np.ascontiguousarray(q if batch else q[None], dtype=np.float64)
    shape = qb.shape
    ks = k.as_array() if isinstance(k, FormationConstants) else np.asarray(k, np.float64)
    ks = np.ascontiguousarray(np.broadcast_to(ks.reshape(-1, 8), (shape[0], 8)))
    cb = np.ascontiguousarray(np.broadcast_to(centre, shape), dtype=np.float64)
    ab = np.ascontiguousarray(np.broadcast_to(in_area, shape[:2]), dtype=np.bool_)
    vb = np.zeros(shape) if velocity is None else np.broadcast_to(velocity, shape)
    moved, vel = np.empty(shape), np.empty(shape)
    stuck = np.empty(shape[:2], dtype=np.bool_)
    _step_batch(
        qb, cb, ab, np.ascontiguousarray(linked, dtype=np.bool_), ks, rules.d_m,
        rules.vel_max_m_s, rules.dt_s, field.augmentation, field.fire, field.va_widths,
        field.va_counts, field.grid.cell_m,
        rules.realised_minima, np.ascontiguousarray(vb, dtype=np.float64), rules.tau_s,
        rules.fire_constraint, rules.fire_gradient, rules.patrol_m_s, moved, vel, stuck,
    )  # fmt: skip
    return (moved, vel, stuck) if batch else (moved[0], vel[0], stuck[0])
