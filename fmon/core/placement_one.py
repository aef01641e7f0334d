"""One placement step (eq. 5-13 and the constraint) for the ONE VA a brain moves.

``placement.place`` is the reference: vectorised over VAs (and over GA chromosomes), with
every reading of the paper documented there. A brain moves a single VA once per placement
step, where numpy's per-call overhead dominated (~170-240 us per step for a handful of
floats: a quarter of the offline engine's time). This module repeats the same arithmetic
in scalar math, operation for operation (``sqrt(x*x + y*y)`` as numpy's norm, the same
order of sums), and ``tests/test_placement_one.py`` holds it to ``placement.place`` on
random configurations. Change both together.
"""

from __future__ import annotations

import math
from typing import Protocol

from fmon.core.placement import EPS, FormationConstants

Vec = tuple[float, float]


class FireLookup(Protocol):
    """Point queries on a fire map (``FireMaps`` provides them)."""

    def augmented_at(self, east_m: float, north_m: float) -> bool: ...

    def toward_fire_at(self, east_m: float, north_m: float) -> Vec: ...


def _norm(x: float, y: float) -> float:
    return math.sqrt(x * x + y * y)


def _unit(x: float, y: float) -> Vec:
    n = max(_norm(x, y), EPS)
    return x / n, y / n


def formation_force(q: Vec, sources: list[Vec], d: float, k: FormationConstants) -> Vec:
    """Eq. 6-8 from the neighbours' VAs (``placement.formation_force`` with sources)."""
    fe = fn = 0.0
    for se, sn in sources:
        de, dn = q[0] - se, q[1] - sn
        dist = _norm(de, dn)
        if not dist < d:
            continue
        magnitude = k.c3 * ((d - dist) / d) ** k.e3
        if dist < EPS:  # on the same point: split along -east (the reference's index order)
            ue, un = -1.0, 0.0
        else:
            s = max(dist, EPS)
            ue, un = de / s, dn / s
        fe += magnitude * ue
        fn += magnitude * un
    return fe, fn


def escape_force(q: Vec, centre: Vec, k: FormationConstants) -> Vec:
    """Eq. 13: c5 along the anticlockwise perpendicular of the VA -> centre direction."""
    ue, un = _unit(centre[0] - q[0], centre[1] - q[1])
    return k.c5 * un, k.c5 * -ue


def away_from_fire(q: Vec, centre: Vec, field: FireLookup) -> Vec:
    te, tn = field.toward_fire_at(*q)
    if _norm(te, tn) < 0.5:
        return _unit(q[0] - centre[0], q[1] - centre[1])
    return -te, -tn


def constrained_move(q: Vec, v: Vec, away: Vec, dt: float, field: FireLookup) -> Vec:
    """``placement.constrained_move`` for one VA."""
    inward = max(-(v[0] * away[0] + v[1] * away[1]), 0.0)
    te, tn = v[0] + inward * away[0], v[1] + inward * away[1]
    was_in = field.augmented_at(*q)
    ve, vn = (te, tn) if was_in else v
    target = (q[0] + ve * dt, q[1] + vn * dt)
    if was_in or not field.augmented_at(*target):
        return target
    speed = _norm(te, tn)
    for bend in (0.0, 0.25, 0.5, 1.0):  # outward share of the slide
        slide = (
            q[0] + (te + bend * speed * away[0]) * dt,
            q[1] + (tn + bend * speed * away[1]) * dt,
        )
        if not field.augmented_at(*slide):
            return slide
    return q


def place_one(
    q: Vec, centre: Vec, in_area: bool, sources: list[Vec], d: float, k: FormationConstants,
    vel_max: float, dt: float, field: FireLookup, realised_minima: bool, velocity: Vec,
    tau_s: float,
) -> tuple[Vec, Vec, bool]:  # fmt: skip
    """``placement.place`` for one VA: new position, realised velocity, local minimum."""
    away = away_from_fire(q, centre, field)
    in_aug = field.augmented_at(*q)
    # resultant (eq. 10-13)
    ff = formation_force(q, sources, d, k)
    ae, an = _unit(centre[0] - q[0], centre[1] - q[1])
    gain = k.c1 if in_area else k.c2
    oe, on = gain * ae + ff[0], gain * an + ff[1]
    inward = max(-(oe * away[0] + on * away[1]), 0.0) * in_aug
    rep = k.c4 if in_aug else 0.0
    total = (oe + inward * away[0] + rep * away[0], on + inward * away[1] + rep * away[1])
    weak = _norm(*total) < k.t1
    f_form_large = _norm(*ff) > k.t2
    stuck = weak and f_form_large and not in_aug
    if weak:
        total = (0.0, 0.0)
    if stuck:
        total = escape_force(q, centre, k)
    scale = min(1.0, vel_max / max(_norm(*total), EPS))
    wanted = (total[0] * scale, total[1] * scale)
    moved: Vec | None = None
    if realised_minima:
        moved = constrained_move(q, wanted, away, dt, field)
        realised = _norm(moved[0] - q[0], moved[1] - q[1]) / dt
        if realised < k.t1 and f_form_large and not in_aug:
            esc = escape_force(q, centre, k)
            s = min(1.0, vel_max / max(_norm(*esc), EPS))
            wanted = (esc[0] * s, esc[1] * s)
            moved = None
            stuck = True
    if tau_s > 0.0:
        lag = min(1.0, dt / tau_s)
        wanted = (velocity[0] + (wanted[0] - velocity[0]) * lag,
                  velocity[1] + (wanted[1] - velocity[1]) * lag)  # fmt: skip
        moved = None
    if moved is None:
        moved = constrained_move(q, wanted, away, dt, field)
    return moved, ((moved[0] - q[0]) / dt, (moved[1] - q[1]) / dt), stuck
