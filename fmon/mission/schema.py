"""A whole mission: its sections (``sections.py``: validated, frozen msgspec Structs, paper
tables 1 and 2) and the core's resolved configurations derived from them
(docs/architecture.md)."""

from __future__ import annotations

import math

import msgspec
import numpy as np
import numpy.typing as npt
import shapely
from shapely.geometry.base import BaseGeometry

from fmon.core import airspace, launch
from fmon.core.admission import AdmissionRules
from fmon.core.aircraft import PlaneParams
from fmon.core.airspace import Fence
from fmon.core.brain_config import (
    BrainConfig,
    FormationConfig,
    GuidanceConfig,
    MapConfig,
    ModuleSwitches,
)
from fmon.core.cadence import MAP_PERIOD_S, Cadence
from fmon.core.failsafe import ORPHAN_CLIMB, FailsafeRules, climb_out_s, layers_needed
from fmon.core.fire_spread import FireStart, SpreadLaw
from fmon.core.geo import GeoOrigin
from fmon.core.grid import Grid
from fmon.core.kernels import MapRadii
from fmon.core.placement import FormationConstants, lattice_distance
from fmon.core.sensing import coverage_radius_m, footprint_width_m
from fmon.mission.rules import check
from fmon.mission.sections import (
    Area,
    Failsafe,
    Fire,
    Formation,
    Guidance,
    MissionInfo,
    Modules,
    Monitoring,
    Plane,
    Team,
    Uav,
    _Section,
)


class Mission(_Section, kw_only=True):
    """A whole validated mission. Derived quantities are properties."""

    mission: MissionInfo
    area: Area
    fire: Fire
    team: Team
    uav: Uav = Uav()
    monitoring: Monitoring = Monitoring()
    modules: Modules = Modules()
    formation: Formation = Formation()
    plane: Plane = Plane()
    guidance: Guidance = Guidance()
    failsafe: Failsafe = Failsafe()

    @property
    def name(self) -> str:
        return self.mission.name

    @property
    def grid(self) -> Grid:
        return Grid(self.area.rows, self.area.cols, self.area.cell_m)

    @property
    def origin(self) -> GeoOrigin:
        """The local frame: origin at the area's south-west corner, axes of the ellipsoidal
        ENU at the area's centre (``core.geo``)."""
        return GeoOrigin(self.area.origin_lat_deg, self.area.origin_lon_deg,
                         centre_m=self.grid.centre_m)  # fmt: skip

    @property
    def width_fov_m(self) -> float:
        """Camera footprint width (eq. 3)."""
        return footprint_width_m(self.uav.alt_m, self.uav.camera_hfov_rad)

    @property
    def r_cov_m(self) -> float:
        """Coverage radius of a UAV loitering over a point (eq. 2)."""
        return coverage_radius_m(self.uav.loiter_radius_m, self.width_fov_m)

    @property
    def map_radii(self) -> MapRadii:
        """Kernel radii of the fire maps as the paper defines them (sec. 5.1): the truth."""
        return MapRadii.from_metres(
            self.area.cell_m, self.uav.loiter_radius_m, self.monitoring.distance_m, self.r_cov_m
        )

    def _reserve_depth_m(self) -> float:
        """How far outside the fire a reserve VA stands off (core/standoff.py): the ring's
        VAs sit at the edge of the augmentation map; the reserve's loiter circles clear
        theirs by two safety radii."""
        u = self.uav
        ring = self.brain_radii.augmentation * self.grid.cell_m
        return ring + 2.0 * u.loiter_radius_m + 2.0 * u.safety_radius_m

    @property
    def brain_radii(self) -> MapRadii:
        """The radii a UAV's own maps use: the augmentation widened by ``fire_margin_m``."""
        return MapRadii.from_metres(
            self.area.cell_m, self.uav.loiter_radius_m, self.monitoring.distance_m, self.r_cov_m,
            self.formation.fire_margin_m,
        )  # fmt: skip

    def start_line(self, n: int) -> list[tuple[float, float, float]]:
        """(east_m, north_m, yaw_rad) of ``n`` UAVs on the start line through the base,
        heading to the ignition (``launch.start_line``): where the engine starts them and
        where the simulated planes have their homes."""
        t = self.team
        inset, g = self.start_inset_m, self.grid
        box = (inset, inset, g.width_m - inset, g.height_m - inset)
        return launch.start_line((t.base_east_m, t.base_north_m), self.ignition_m, n,
                                 t.spacing_m, box)  # fmt: skip

    @property
    def start_inset_m(self) -> float:
        """How far inside the area a start point must be: a tight turn and the safety
        radius, so that a plane's first turn never leaves it."""
        p = self.plane
        turn = p.v_max_m_s**2 / (9.81 * math.tan(math.radians(p.max_bank_deg)))
        return turn + self.uav.safety_radius_m

    def check_team(self, n: int) -> None:
        """``ValueError`` (one line) unless ``n`` UAVs find start points inside the area
        (``start_line``'s rows, ``start_inset_m`` from its edge)."""
        line = self.start_line(n)
        if len(line) < n:
            raise ValueError(
                f"only {len(line)} of {n} UAVs find a start point at least "
                f"{self.start_inset_m:.0f} m inside the area from team.base_east_m/"
                "base_north_m: move the base inward or shorten team.spacing_m"
            )
        if self.area.operation_polygons:
            import shapely

            room = self.operation_area.buffer(-self.start_inset_m)
            east, north = (np.array([p[k] for p in line]) for k in (0, 1))
            out = int(np.count_nonzero(~shapely.contains_xy(room, east, north)))
            if out:
                raise ValueError(
                    f"{out} of {n} start points lie outside area.operation (or within "
                    f"{self.start_inset_m:.0f} m of its edge): move team.base_east_m/"
                    "base_north_m into it"
                )

    # -- resolved configurations of the core (docs/architecture.md) ---------------------
    @property
    def plane_params(self) -> PlaneParams:
        """``[plane]`` in SI units."""
        p = self.plane
        return PlaneParams(
            v_min_m_s=p.v_min_m_s, v_max_m_s=p.v_max_m_s, thrust_at_v_min=p.thrust_at_v_min,
            speed_tau_s=p.speed_tau_s, max_bank_rad=math.radians(p.max_bank_deg),
            attitude_tau_s=p.roll_tau_s, roll_rate_rad_s=math.radians(p.roll_rate_deg_s),
            max_pitch_rad=math.radians(p.max_pitch_deg), max_climb_m_s=p.max_climb_m_s,
            v_stall_m_s=(0.85 * (p.v_min_m_s - p.airspeed_margin_m_s) if p.v_stall_m_s is None
                         else p.v_stall_m_s),
            airspeed_margin_m_s=p.airspeed_margin_m_s,
        )  # fmt: skip

    @property
    def patrol_speed_m_s(self) -> float:
        """``[formation] patrol_speed_m_s``, or its default: midway between the plane's
        v_min and the lesser of its v_max and the VA speed limit."""
        given = self.formation.patrol_speed_m_s
        if given is not msgspec.UNSET:
            return given
        return 0.5 * (self.plane.v_min_m_s + min(self.plane.v_max_m_s, self.uav.vel_max_m_s))

    @property
    def arrival_speed_m_s(self) -> float:
        """``[formation] arrival_speed_m_s``, or its default: the lesser of the plane's
        v_min and the VA speed limit."""
        given = self.formation.arrival_speed_m_s
        if given is not msgspec.UNSET:
            return given
        return min(self.plane.v_min_m_s, self.uav.vel_max_m_s)

    @property
    def formation_constants(self) -> FormationConstants:
        f = self.formation
        return FormationConstants(f.c1, f.c2, f.c3, f.c4, f.c5, f.e3, f.t1, f.t2)

    @property
    def spread_law(self) -> SpreadLaw:
        f = self.fire
        return SpreadLaw(
            law=f.law, p_spread=f.p_spread or 0.0, diagonal_factor=f.diagonal_factor,
            burn_steps=f.burn_steps, front_burns=f.front_burns,
            wind_speed_m_s=f.wind_speed_m_s, wind_toward_deg=f.wind_toward_deg,
            p_veg=f.p_veg, p_den=f.p_den, slope_deg=f.slope_deg,
            uphill_toward_deg=f.uphill_toward_deg, head_rate_m_min=f.head_rate_m_min,
            update_s=self.mission.duration_s / max(1, self.mission.fire_updates),
            rate_jitter=f.rate_jitter,
        )  # fmt: skip

    @property
    def fire_start(self) -> FireStart:
        """The true fire's law, ignition cells and initial size, or its perimeter; and the
        ground that cannot burn."""
        f = self.fire
        points = f.ignitions or [self.ignition_m]
        cells = tuple((int(r), int(c)) for r, c in (self.grid.cell_of(e, n) for e, n in points))
        perimeter, unburnable = self.fire_masks
        return FireStart(self.spread_law, cells, f.initial_cells, perimeter, unburnable)

    @property
    def fire_masks(self) -> tuple[npt.NDArray[np.bool_] | None, npt.NDArray[np.bool_] | None]:
        """(the perimeter's cells, the unburnable cells) on the grid; None where not given
        (``mission/geometry.py``: ``GeometryError`` for a polygon that cannot be used)."""
        from fmon.mission import geometry

        def cells(polygons: list) -> npt.NDArray[np.bool_] | None:
            if not polygons:
                return None
            return geometry.cells_inside(geometry.to_local(polygons, self.origin), self.grid)

        f = self.fire
        first = cells(f.perimeter_polygons)
        if f.raster_bits:
            from fmon.core.messages import MessageError, unpack_map

            try:
                first = unpack_map(f.raster_bits, self.grid.shape)
            except MessageError as err:
                raise geometry.GeometryError(f"the raster does not fit the grid: {err}") from None
        return first, cells(f.unburnable_polygons)

    def failsafe_rules(self, team: int | None = None) -> FailsafeRules:
        """The team's failsafe geometry (``core.failsafe``) for ``team`` UAVs."""
        f, u = self.failsafe, self.uav
        n = team or self.team.uavs
        layers = layers_needed(self.team.spacing_m, u.loiter_radius_m, u.safety_radius_m)
        return FailsafeRules(
            formation_top_m=u.alt_m + self.guidance.heat_climb_m,
            clearance_m=max(f.clearance_m, 2.0 * u.safety_radius_m + 10.0),
            layer_m=max(f.layer_m, 2.0 * u.safety_radius_m + 10.0), layers=min(n, layers),
            offboard_loss_s=f.offboard_loss_s,
        )  # fmt: skip

    @property
    def cadence(self) -> Cadence:
        """When camera frames, states and map snapshots fall due in the control steps."""
        g = self.guidance
        return Cadence.of(g.control_hz, g.sense_hz, g.state_hz)

    def admission(self, team: int | None = None) -> AdmissionRules:
        """The bounds of the mesh's admission checks (``core.admission``). A fire delta holds
        what one camera frame saw change: cells within the square that bounds the footprint
        at the highest a UAV flies (the mission altitude plus a heat climb), at any yaw."""
        width = footprint_width_m(self.uav.alt_m + self.guidance.heat_climb_m,
                                  self.uav.camera_hfov_rad)  # fmt: skip
        side = math.ceil(math.sqrt(2.0) * width / self.area.cell_m) + 2
        g = self.guidance
        rates = (  # twice (states: four times) what an honest sender needs
            ("state", 4.0 * g.state_hz), ("fire", 2.0 * g.sense_hz), ("sense", 2.0 * g.sense_hz),
            ("map", 2.0 / MAP_PERIOD_S), ("truth", 2.0),
        )  # fmt: skip
        # the fastest a plane covers ground: full thrust with the wind behind it, and half as
        # much again for gusts and position noise; states may be off by two cells more
        ground_speed = 1.5 * (self.plane.v_max_m_s + self.fire.wind_speed_m_s)
        return AdmissionRules(
            team=team or self.team.uavs, max_delta_cells=side * side, delta_side_cells=side,
            grid_cols=self.area.cols, rates_per_s=rates, cell_m=self.area.cell_m,
            max_speed_m_s=ground_speed, slack_m=2.0 * self.area.cell_m,
        )  # fmt: skip

    def brain_config(self, team: int | None = None) -> BrainConfig:
        """What a brain reads (``team``: the team size, default the mission's)."""
        f, u, g = self.formation, self.uav, self.guidance
        rules = self.failsafe_rules(team)
        return BrainConfig(
            formation=FormationConfig(
                constants=self.formation_constants, lattice_d_m=lattice_distance(self.r_cov_m),
                step_s=f.step_s, vel_max_m_s=u.vel_max_m_s, loiter_radius_m=u.loiter_radius_m,
                comm_radius_m=u.comm_radius_m, r_cov_m=self.r_cov_m,
                reinit_distance_m=f.reinit_distance_m, adaptive_spacing=f.adaptive_spacing,
                realised_minima=f.minimum_test == "realised", va_tau_s=f.va_tau_s,
                fire_constraint=f.fire_constraint, fire_gradient=f.away_from == "gradient",
                refine=f.refine, refine_after_s=f.refine_after_s, inside=self._va_box(),
                inside_shape=self._va_shape(), inside_fence=self._fence(),
                patrol_m_s=self.patrol_speed_m_s, patrol_below_share=f.patrol_below_share,
                arrival_m_s=self.arrival_speed_m_s, arrival_min_team=f.arrival_min_team,
                reserve=f.reserve, reserve_depth_m=self._reserve_depth_m(),
            ),
            guidance=GuidanceConfig(
                alt_m=u.alt_m, loiter_radius_m=u.loiter_radius_m, heading_gain=g.heading_gain,
                altitude_gain=g.altitude_gain, neighbour_radius_m=u.neighbour_radius_m,
                neighbour_timeout_s=g.neighbour_timeout_s, safety_radius_m=u.safety_radius_m,
                rvo_horizon_s=g.rvo_horizon_s, rvo_margin=g.rvo_margin,
                heat_limit_c=g.heat_limit_c, heat_climb_m=g.heat_climb_m,
                fire_safe_turns=g.fire_safe_turns, sync_when_level=g.sync_when_level,
                airspeed_guard=g.airspeed_guard,
                silent_obstacle_s=(climb_out_s(rules, u.alt_m, u.safety_radius_m,
                                               ORPHAN_CLIMB * self.plane.max_climb_m_s)
                                   if g.silent_obstacles else 0.0),
                offboard_loss_s=rules.offboard_loss_s,
                homes=tuple((e, n) for e, n, _ in self.start_line(team or self.team.uavs)),
            ),
            limits=self.plane_params,
            modules=ModuleSwitches(
                collision_avoidance=self.modules.collision_avoidance,
                synchronisation=self.modules.synchronisation,
            ),
            maps=MapConfig(
                self.grid, self.brain_radii, priority=f.refine,
                max_repair_cells=self.admission().max_delta_cells,
            ),
            team=team or self.team.uavs,
        )  # fmt: skip

    @property
    def ignition_m(self) -> tuple[float, float]:
        """Where the fire is: its ignition point (default the area's centre), the mean of
        its ignitions, or its perimeter's centroid."""
        e, n = self.grid.centre_m
        f = self.fire
        if f.perimeter_polygons:
            from fmon.mission import geometry

            c = geometry.to_local(f.perimeter_polygons, self.origin).centroid
            return float(c.x), float(c.y)
        if f.raster_bits:
            first = self.fire_masks[0]
            if first is not None and first.any():
                rows, cols = np.nonzero(first)
                cell = self.area.cell_m
                return float((cols.mean() + 0.5) * cell), float((rows.mean() + 0.5) * cell)
        if f.ignitions:
            return (sum(p[0] for p in f.ignitions) / len(f.ignitions),
                    sum(p[1] for p in f.ignitions) / len(f.ignitions))  # fmt: skip
        return (
            e if f.ignition_east_m is None else f.ignition_east_m,
            n if f.ignition_north_m is None else f.ignition_north_m,
        )

    @property
    def operation_area(self) -> BaseGeometry:
        """Where the UAVs may fly, local metres: ``[area] operation``'s polygons, or the
        grid."""
        from fmon.mission import geometry

        if self.area.operation_polygons:
            return geometry.to_local(self.area.operation_polygons, self.origin)
        return geometry.area_polygon(self.grid)

    def _va_shape(self) -> BaseGeometry | None:
        """Where a VA may be in an operation area of polygons (``FormationConfig.
        inside_shape``): the area shrunk as the grid's box is (``_va_box``); None for the
        grid itself (the box serves) or without keep_inside."""
        if not (self.formation.keep_inside and self.area.operation_polygons):
            return None
        return self.operation_area.buffer(-(self.uav.loiter_radius_m + self.start_inset_m))

    def _fence(self) -> Fence | None:
        """Where a UAV's next seconds must stay (``FormationConfig.inside_fence``): the
        grid, and ``[area] operation``'s polygons if any, shrunk by r_s; None without
        keep_inside."""
        if not self.formation.keep_inside:
            return None
        r, g = self.uav.safety_radius_m, self.grid
        box = (r, r, g.width_m - r, g.height_m - r)
        if not self.area.operation_polygons:
            return airspace.BoxFence(box)
        return airspace.ShapeFence(self.operation_area.buffer(-r).intersection(shapely.box(*box)))

    def _va_box(self) -> tuple[float, float, float, float] | None:
        """Where a VA may be (``FormationConfig.inside``), or None without keep_inside."""
        if not self.formation.keep_inside:
            return None
        # the loiter circle, and the overshoot of a plane converging onto it (a tight turn)
        inset = self.uav.loiter_radius_m + self.start_inset_m
        g = self.grid
        return (inset, inset, g.width_m - inset, g.height_m - inset)

    def cut_to(self, duration_s: float) -> Mission:
        """The same mission flown for ``duration_s``: the fire keeps its pace (an update
        every ``duration_s / fire_updates`` of the file) and stops growing at the file's
        count, as the offline engine flies a ``--duration``; the team ends then."""
        info = self.mission
        every = info.duration_s / max(1, info.fire_updates)
        updates = min(info.fire_updates, int(duration_s / every + 1e-9))
        return msgspec.structs.replace(self, mission=msgspec.structs.replace(
            info, duration_s=duration_s, fire_updates=updates,
        ))  # fmt: skip

    def __post_init__(self) -> None:
        check(self)
