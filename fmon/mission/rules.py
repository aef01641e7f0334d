"""The cross-field rules a mission must keep (``Mission.__post_init__`` calls ``check``):
what no single field's bounds can say, each failure one ValueError naming its keys (msgspec
adds the place)."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import msgspec

from fmon.core.grid import Grid
from fmon.core.sensing import coverage_radius_m, footprint_width_m

if TYPE_CHECKING:
    from fmon.mission.schema import Mission
    from fmon.mission.sections import Fire


def check(m: Mission) -> None:
    """Cross-field rules; each raises ValueError naming its key (msgspec adds the place)."""
    grid = Grid(m.area.rows, m.area.cols, m.area.cell_m)
    width = footprint_width_m(m.uav.alt_m, m.uav.camera_hfov_rad)
    if not width / 2.0 > m.uav.loiter_radius_m:
        raise ValueError(
            f"uav.loiter_radius_m {m.uav.loiter_radius_m:g} must be below half the camera "
            f"footprint {width / 2:.1f} m (eq. 2)"
        )
    if m.mission.fire_updates > 10 * m.mission.duration_s:
        raise ValueError(
            f"mission.fire_updates {m.mission.fire_updates} must be at most ten a second "
            f"(duration_s {m.mission.duration_s:g})"
        )
    longest = max(grid.rows, grid.cols)
    for key, radius in (("uav.loiter_radius_m", m.uav.loiter_radius_m),
                        ("monitoring.distance_m", m.monitoring.distance_m),
                        ("formation.fire_margin_m", m.formation.fire_margin_m),
                        ("the coverage radius of uav.alt_m and uav.camera_hfov_rad",
                         m.r_cov_m)):  # fmt: skip
        if radius / m.area.cell_m > longest:
            raise ValueError(f"{key} {radius:g} is wider than the area "
                             f"({longest} cells of {m.area.cell_m:g} m)")  # fmt: skip
    fire_cells = _fire(m, grid)
    _operation(m, grid)
    e, n = m.ignition_m
    if not (m.team.base_east_m < grid.width_m and m.team.base_north_m < grid.height_m):
        raise ValueError("team.base_east_m/base_north_m lies outside the area")
    m.check_team(m.team.uavs)
    # The base must be outside the monitoring area of the initial fire (coverage starts at 0,
    # sec. 6.3.1): estimate the fire as a disc of its initial size.
    fire_r = math.sqrt(fire_cells / math.pi) * m.area.cell_m
    r_cov = coverage_radius_m(m.uav.loiter_radius_m, width)
    need = fire_r + m.monitoring.distance_m + r_cov + m.uav.loiter_radius_m
    have = math.hypot(m.team.base_east_m - e, m.team.base_north_m - n)
    if have < need:
        raise ValueError(
            f"team.base_east_m/base_north_m is {have:.0f} m from the ignition; it must be "
            f">= {need:.0f} m so the team starts outside the monitoring area"
        )
    if m.team.spacing_m <= 2.0 * m.uav.safety_radius_m:
        raise ValueError("team.spacing_m must exceed 2 * uav.safety_radius_m")
    if m.plane.v_max_m_s <= m.plane.v_min_m_s:
        raise ValueError("plane.v_max_m_s must exceed plane.v_min_m_s")
    p = m.plane
    if p.airspeed_margin_m_s >= p.v_min_m_s:
        raise ValueError("plane.airspeed_margin_m_s must be less than plane.v_min_m_s")
    if p.v_stall_m_s is not None and p.v_stall_m_s >= p.v_min_m_s - p.airspeed_margin_m_s:
        raise ValueError("plane.v_stall_m_s must be below the airframe's minimum airspeed "
                         "(plane.v_min_m_s - plane.airspeed_margin_m_s)")  # fmt: skip
    _plane(m)


#: what each spread law ignores, and what a user who gave it may have meant
_IGNORED = {
    "uniform": (("wind_speed_m_s", "slope_deg", "p_veg", "p_den", "head_rate_m_min",
                 "rate_jitter"),
                'law = "elliptical" spreads at a head rate with the wind; "alexandridis" '
                "with wind, slope and vegetation"),
    "alexandridis": (("head_rate_m_min", "rate_jitter"),
                     'law = "elliptical" spreads at a head rate'),
    "elliptical": (("p_spread", "slope_deg", "p_veg", "p_den"),
                   'it spreads at head_rate_m_min, shaped by the wind; "alexandridis" '
                   "models slope and vegetation"),
}  # fmt: skip


def _law(f: Fire) -> None:
    """A spread law given what it needs and nothing it ignores."""
    keys, hint = _IGNORED[f.law]
    ignored = [k for k in keys if getattr(f, k)]
    if ignored:
        raise ValueError(f"fire.{ignored[0]}: the {f.law} law ignores it ({hint})")
    if f.law == "uniform" and f.p_spread is msgspec.UNSET:
        raise ValueError("fire.p_spread: the uniform law needs it")
    if f.law == "elliptical" and f.head_rate_m_min <= 0:
        raise ValueError("fire.head_rate_m_min: the elliptical law needs a head rate above 0")


def _operation(m: Mission, grid: Grid) -> None:
    """An operation area of polygons: valid, inside the grid, room for a VA's circle."""
    if not m.area.operation_polygons:
        return
    from fmon.mission.geometry import GeometryError, area_polygon

    try:
        shape = m.operation_area
    except GeometryError as err:
        raise ValueError(f"area.operation: {err}") from None
    if not shape.within(area_polygon(grid).buffer(1e-6)):
        raise ValueError("area.operation lies (partly) outside the area's grid")
    if m.formation.keep_inside and m._va_shape().is_empty:
        raise ValueError("area.operation is too narrow for a VA's loiter circle and a turn")


def _fire(m: Mission, grid: Grid) -> int:
    """The first fire's rules; how many cells it has."""
    from fmon.mission.geometry import GeometryError, area_polygon, to_local

    f = m.fire
    _law(f)
    given = [k for k, v in (("fire.perimeter", f.perimeter_polygons), ("fire.raster",
                            f.raster_bits), ("fire.ignitions", f.ignitions)) if v]  # fmt: skip
    if len(given) > 1:
        raise ValueError(f"{' and '.join(given)}: give one of them")
    try:
        perimeter, unburnable = m.fire_masks
    except GeometryError as err:
        which = given[0] if given and given[0] != "fire.ignitions" else "fire.unburnable"
        raise ValueError(f"{which}: {err}") from None
    if perimeter is not None:
        if f.perimeter_polygons:
            shape = to_local(f.perimeter_polygons, m.origin)
            if not shape.within(area_polygon(grid)):
                raise ValueError("fire.perimeter lies (partly) outside the area")
        cells = int(perimeter.sum())
        if cells == 0:
            raise ValueError(f"{given[0]} holds no cell of the grid on fire")
    else:
        cells = f.initial_cells
        if cells < 1:
            raise ValueError("fire.initial_cells must be at least 1 (or give fire.perimeter)")
        for e, n in f.ignitions or [m.ignition_m]:
            if not (e < grid.width_m and n < grid.height_m):
                raise ValueError(f"fire.ignition ({e:g}, {n:g}) m lies outside the area")
            r, c = grid.cell_of(e, n)
            if unburnable is not None and unburnable[int(r), int(c)]:
                raise ValueError(f"fire.ignition ({e:g}, {n:g}) m lies on unburnable ground")
    if cells >= grid.size // 2:
        raise ValueError(f"the first fire ({cells} cells) must be under half the grid")
    return cells


def _plane(m: Mission) -> None:
    patrol, p = m.patrol_speed_m_s, m.plane
    if patrol and not (p.v_min_m_s <= patrol <= min(p.v_max_m_s, m.uav.vel_max_m_s)):
        raise ValueError(
            f"formation.patrol_speed_m_s {patrol:g} must lie between plane.v_min_m_s "
            f"{p.v_min_m_s:g} and plane.v_max_m_s {p.v_max_m_s:g} (a UAV flies abreast of its "
            f"patrolling VA) and within uav.vel_max_m_s {m.uav.vel_max_m_s:g}, or be 0"
        )
    arrival = m.arrival_speed_m_s
    if arrival > min(p.v_min_m_s, m.uav.vel_max_m_s):
        raise ValueError(
            f"formation.arrival_speed_m_s {arrival:g} must not exceed plane.v_min_m_s "
            f"{p.v_min_m_s:g} (a UAV keeps its loiter circle round a VA moving this fast) "
            f"nor uav.vel_max_m_s {m.uav.vel_max_m_s:g}"
        )
    g_turn = 9.81 * math.tan(math.radians(m.plane.max_bank_deg))
    if m.plane.v_max_m_s**2 / g_turn >= m.uav.loiter_radius_m:
        raise ValueError(
            f"plane: at v_max {m.plane.v_max_m_s:g} m/s and {m.plane.max_bank_deg:g} deg bank "
            f"the turn radius exceeds uav.loiter_radius_m {m.uav.loiter_radius_m:g}"
        )
