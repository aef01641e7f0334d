"""The sections of a mission file, each a frozen msgspec Struct with bounded fields
(``schema.Mission`` holds them and resolves them into the core's configs)."""

from __future__ import annotations

from typing import Annotated, Literal

import msgspec

#: Every float of a mission is finite and bounded: TOML has ``inf`` and ``nan``, and an
#: unbounded length or rate becomes a kernel, an array or a loop of that size. 1e6 is far
#: beyond any sane metre, second or gain, and far below what breaks the arithmetic.
BIG = 1e6
#: no length, time, speed or gain of a mission is below a thousandth (as divisors, smaller
#: ones become endless loops)
Positive = Annotated[float, msgspec.Meta(ge=1e-3, le=BIG)]
NonNegative = Annotated[float, msgspec.Meta(ge=0, le=BIG)]
#: a name that can be part of a file name: letters, digits, '.', '-', '_'
NAME_PATTERN = r"^([A-Za-z0-9_][A-Za-z0-9_.-]{0,63})?$"
Probability = Annotated[float, msgspec.Meta(ge=0, le=1)]
Factor = Annotated[float, msgspec.Meta(ge=-1, le=1)]
Degrees = Annotated[float, msgspec.Meta(ge=-360, le=360)]


#: WGS84 polygons as GeoJSON holds them: [lon, lat] rings, a shell then its holes
LonLat = tuple[Annotated[float, msgspec.Meta(ge=-180, le=180)],
               Annotated[float, msgspec.Meta(ge=-90, le=90)]]  # fmt: skip
Ring = Annotated[list[LonLat], msgspec.Meta(min_length=4, max_length=200_000)]
Polygons = Annotated[
    list[Annotated[list[Ring], msgspec.Meta(min_length=1, max_length=1000)]],
    msgspec.Meta(max_length=1000),
]
MAX_IGNITIONS = 64
MAX_RASTER_BYTES = 4000 * 4000 // 8 + 1  #: a grid's cells, one bit each


class _Section(msgspec.Struct, frozen=True, forbid_unknown_fields=True, kw_only=True):
    pass


class MissionInfo(_Section, kw_only=True):
    """[mission]: identity and timing (sec. 6.1: 20 minutes, 190 fire updates)."""

    #: defaults to the file's stem; names output files, so no path separators
    name: Annotated[str, msgspec.Meta(pattern=NAME_PATTERN)] = ""
    description: Annotated[str, msgspec.Meta(max_length=2000)] = ""
    #: mission length, simulated seconds (one second to one day)
    duration_s: Annotated[float, msgspec.Meta(ge=1, le=86_400)] = 1200.0
    #: true-fire steps in duration_s (at most ten a second)
    fire_updates: Annotated[int, msgspec.Meta(ge=0, le=864_000)] = 190
    seed: Annotated[int, msgspec.Meta(ge=0, le=2**63 - 1)] = 0  #: default seed of a run
    #: "fmon": fmon's defaults; "paper": every beyond-the-paper option off (paper_profile)
    profile: Literal["fmon", "paper"] = "fmon"


class Area(_Section, kw_only=True):
    """[area]: the grid of the area of interest and where it lies on Earth."""

    cell_m: Annotated[float, msgspec.Meta(ge=0.5, le=1000)] = 10.0  #: side of a cell (table 1)
    rows: Annotated[int, msgspec.Meta(ge=10, le=4000)] = 500
    cols: Annotated[int, msgspec.Meta(ge=10, le=4000)] = 500
    origin_lat_deg: Annotated[float, msgspec.Meta(ge=-89, le=89)]  #: south-west corner
    origin_lon_deg: Annotated[float, msgspec.Meta(ge=-180, le=180)]
    #: the operation area, if smaller than the grid: a GeoJSON file (WGS84 polygons) the
    #: UAVs must stay inside (an airspace limit); read into ``operation_polygons``
    operation: Annotated[str, msgspec.Meta(max_length=4096)] = ""
    operation_polygons: Polygons = []


class Fire(_Section, kw_only=True):
    """[fire]: the true fire (sec. 3.3) and how big it is when the mission starts."""

    #: grown from the ignition(s) before the mission starts (0 with a perimeter: its fire)
    initial_cells: Annotated[int, msgspec.Meta(ge=0, le=8_000_000)] = 0
    #: uniform law: p per burning neighbour per update (the other laws have no use for it)
    p_spread: Probability | msgspec.UnsetType = msgspec.UNSET
    #: "uniform" (the paper's CA), "alexandridis" (Alexandridis et al. 2008) or "elliptical"
    #: (a head rate with Anderson 1983's wind shape, core/fire_ellipse.py)
    law: Literal["uniform", "alexandridis", "elliptical"] = "uniform"
    #: elliptical law: the forward rate of spread, m/min (back and flank rates follow from
    #: the wind, taken as the midflame wind)
    head_rate_m_min: Annotated[float, msgspec.Meta(ge=0, le=1000)] = 0.0
    #: elliptical law: each update's rates scaled by a lognormal factor of mean 1 and this
    #: coefficient of variation (gusts); 0: a steady fire, the same for every seed
    rate_jitter: Annotated[float, msgspec.Meta(ge=0, le=1)] = 0.0
    #: a burning cell with a burnable neighbour does not burn out: no unburned pockets
    #: (core/fire_spread.py; set false, with burn_steps 1, for the Alexandridis law's own timing)
    front_burns: bool = True
    burn_steps: Annotated[int, msgspec.Meta(ge=1, le=100_000)] = 65  #: updates a cell burns
    diagonal_factor: Probability = 0.05  #: uniform law: diagonal p = p_spread * this
    ignition_east_m: NonNegative | None = None  #: default: the centre of the area
    ignition_north_m: NonNegative | None = None
    #: several fires: [[east_m, north_m], ...] (replaces ignition_east_m/north_m), grown
    #: together to initial_cells
    ignitions: Annotated[list[tuple[NonNegative, NonNegative]],
                         msgspec.Meta(max_length=MAX_IGNITIONS)] = []  # fmt: skip
    #: a GeoJSON file (WGS84 polygons, holes allowed): the fire when the mission starts,
    #: its edge burning, its inside burned (mission/geometry.py); its polygons are read
    #: into ``perimeter_polygons`` when the mission is
    perimeter: Annotated[str, msgspec.Meta(max_length=4096)] = ""
    perimeter_polygons: Polygons = []
    #: or a raster of the cells on fire: an image of the grid's size (a column per cell, a
    #: row per cell, the top row the north edge; not black: on fire), read into
    #: ``raster_bits`` (the cells packed, row 0 the south edge) when the mission is
    raster: Annotated[str, msgspec.Meta(max_length=4096)] = ""
    raster_bits: Annotated[bytes, msgspec.Meta(max_length=MAX_RASTER_BYTES)] = b""
    #: a GeoJSON file of ground that cannot burn (rivers, roads, firebreaks, lakes)
    unburnable: Annotated[str, msgspec.Meta(max_length=4096)] = ""
    unburnable_polygons: Polygons = []
    # Alexandridis et al. 2008 inputs (law = "alexandridis"); the wind also for "elliptical".
    wind_speed_m_s: Annotated[float, msgspec.Meta(ge=0, le=60)] = 0.0
    wind_toward_deg: Degrees = 0.0  #: compass bearing the wind blows TO
    p_veg: Factor = 0.0
    p_den: Factor = 0.0
    slope_deg: Annotated[float, msgspec.Meta(ge=0, lt=80)] = 0.0  #: a planar slope
    uphill_toward_deg: Degrees = 0.0  #: compass bearing of the uphill direction


class Team(_Section, kw_only=True):
    """[team]: how many UAVs and where they start (a base away from the fire)."""

    uavs: Annotated[int, msgspec.Meta(ge=1, le=256)]
    base_east_m: NonNegative  #: centre of the start line, local frame
    base_north_m: NonNegative
    spacing_m: Annotated[float, msgspec.Meta(ge=1, le=10_000)] = 100.0  #: between UAVs
    #: how far from its start point an autopilot may be and still take off: farther, its
    #: home is not where the mission thinks (PX4 SITL's default home is 1,500 km away)
    start_tolerance_m: Annotated[float, msgspec.Meta(ge=1, le=100_000)] = 500.0


class Uav(_Section, kw_only=True):
    """[uav]: the platform constants of table 1."""

    alt_m: Annotated[float, msgspec.Meta(ge=1, le=5000)] = 300.0
    loiter_radius_m: Positive = 150.0  #: r_l
    vel_max_m_s: Positive = 25.0  #: virtual agent speed limit (eq. 12)
    safety_radius_m: Positive = 30.0  #: r_s; a collision is a distance < 2 r_s
    neighbour_radius_m: Positive = 500.0  #: d_n, neighbourhood for avoidance and sync
    comm_radius_m: Positive = 1500.0  #: r_com, VAs that exert formation force (eq. 6)
    #: horizontal camera angle. The paper's text says 1.047 rad but its footprint of
    #: 305.65 m at 300 m (and r_cov 302.8 m) follows from eq. 3 only for 0.94231 rad; we keep
    #: the paper's geometry. See fmon/core/sensing.py.
    camera_hfov_rad: Annotated[float, msgspec.Meta(ge=0.01, le=3.0)] = 0.94231


class Monitoring(_Section, kw_only=True):
    """[monitoring]: the area the team must watch (sec. 3.4) and metric windows (sec. 6.2)."""

    distance_m: Positive = 350.0  #: d_mon
    uav_coverage_window_s: Positive = 60.0


class Formation(_Section, kw_only=True):
    """[formation]: the virtual-force constants (sec. 5.2) and the placement step.

    Forces are velocities in m/s (eq. 12 adds them to the VA position every ``step_s``); the
    GA of sec. 5.2.6 bounds each constant to (0, 20). The defaults are hand-picked from a
    coarse sweep with fmon.sim.placement_sim; the bundled missions take ``fmon tune``'s.
    ``constants = "FILE"`` takes the eight constants from FILE's ``[formation]`` table (a
    ``fmon tune`` output), resolved next to the mission file; keys given here win.
    """

    #: constants file this table took its c1..t2 from, if any
    constants: Annotated[str, msgspec.Meta(max_length=4096)] = ""

    c1: Annotated[float, msgspec.Meta(gt=0, lt=20)] = 9.0  #: attraction inside the VA area
    c2: Annotated[float, msgspec.Meta(gt=0, lt=20)] = 19.0  #: attraction outside it
    c3: Annotated[float, msgspec.Meta(gt=0, lt=20)] = 18.0  #: formation repulsion gain
    c4: Annotated[float, msgspec.Meta(gt=0, lt=20)] = 13.0  #: repulsion from fire
    c5: Annotated[float, msgspec.Meta(gt=0, lt=20)] = 15.0  #: local-minimum escape
    e3: Annotated[float, msgspec.Meta(gt=0, lt=20)] = 1.0  #: formation exponent
    t1: Annotated[float, msgspec.Meta(gt=0, lt=20)] = 0.5  #: weak-force threshold, m/s
    t2: Annotated[float, msgspec.Meta(gt=0, lt=20)] = 0.5  #: local-minimum formation threshold
    step_s: Annotated[float, msgspec.Meta(ge=0.01, le=10)] = 1.0  #: placement period
    adaptive_spacing: bool = True  #: stretch d so the team rings the fire (placement.py)
    minimum_test: Literal["realised", "paper"] = "realised"  #: local-minimum test (placement.py)
    #: a formed VA never enters the augmentation map: a hard constraint beside eq. 9
    fire_constraint: bool = True
    #: "away from fire" (eq. 9) down the fire-count gradient, or from the fire's centre
    away_from: Literal["gradient", "centre"] = "gradient"
    va_tau_s: Annotated[float, msgspec.Meta(ge=0, le=60)] = 0.0  #: VA velocity lag; 0 = paper
    reinit_distance_m: Positive = 450.0  #: UAV-VA distance that re-initialises the VA
    #: extra width of each UAV's augmentation map: absorbs the lag of its fire map behind a
    #: growing fire so its VA stays out of the TRUE augmentation map (0 = the paper's).
    fire_margin_m: NonNegative = 20.0
    #: hill-climb a formed VA onto the most uncovered priority (refinement.py; False = the
    #: paper's forces throughout), once it has stayed in the VA area this long
    refine: bool = True
    refine_after_s: NonNegative = 240.0
    #: a VA stays inside the operation area by its loiter radius plus a tight turn and the
    #: safety radius, so its UAV's circle does too (an airspace limit; beyond the paper)
    keep_inside: bool = True
    #: a team too small to ring the fire (``patrol_below_share``) circles it at this VA
    #: speed rather than parking, so no part of the edge goes unseen for long, its UAVs
    #: flying along the edge (placement.py); default: midway between the plane's v_min and
    #: its v_max (or uav.vel_max_m_s); 0 parks, as the paper's forces do
    patrol_speed_m_s: Annotated[float, msgspec.Meta(ge=0, le=100)] | msgspec.UnsetType = (
        msgspec.UNSET
    )
    #: "too small": its discs side by side span less than this share of the ring (at 1, a
    #: team with any gap patrols; docs/results/patrol.md has the trade-off)
    patrol_below_share: Annotated[float, msgspec.Meta(gt=0, le=1)] = 0.67
    #: a team reaching a fire it can ring spreads round it first: each VA drifts along the
    #: fire's edge at this speed to a sector of its own (core/arrival.py); default: the
    #: plane's v_min (or uav.vel_max_m_s if lower); 0: the paper's forces alone
    arrival_speed_m_s: Annotated[float, msgspec.Meta(ge=0, le=100)] | msgspec.UnsetType = (
        msgspec.UNSET
    )
    #: ... for teams of at least this many UAVs (a smaller team's crowd is spread by the
    #: lattice in its transit, and sectors only add crossings: docs/results/large-team.md)
    arrival_min_team: Annotated[int, msgspec.Meta(ge=2)] = 16
    #: a team of 1.5 times what the ring round the fire holds (its length over the lattice
    #: spacing) or more keeps the surplus in reserve, spread round a ring a loiter diameter
    #: and two safety radii outside the others' (core/standoff.py); False: all on one ring
    reserve: bool = True


class Plane(_Section, kw_only=True):
    """[plane]: the kinematic fixed-wing model (eq. 1 under a PX4-like attitude loop)."""

    v_min_m_s: Positive = 16.0  #: speed at thrust_at_v_min (stall margin included)
    v_max_m_s: Positive = 26.0  #: speed at full thrust
    thrust_at_v_min: Annotated[float, msgspec.Meta(ge=0, lt=1)] = 0.4
    speed_tau_s: Positive = 3.0  #: speed response time constant
    max_bank_deg: Annotated[float, msgspec.Meta(ge=1, lt=70)] = 35.0
    roll_tau_s: Positive = 0.5  #: attitude loop time constant (roll and pitch)
    roll_rate_deg_s: Positive = 60.0
    max_pitch_deg: Annotated[float, msgspec.Meta(ge=1, lt=45)] = 15.0
    max_climb_m_s: Positive = 5.0
    #: v_min_m_s above the airframe's minimum airspeed (PX4's FW_AIRSPD_MIN = v_min - margin)
    airspeed_margin_m_s: Annotated[float, msgspec.Meta(ge=0, le=20)] = 2.0
    #: FW_AIRSPD_STALL (default 85 % of the airframe's minimum airspeed)
    v_stall_m_s: Positive | None = None


class Guidance(_Section, kw_only=True):
    """[guidance]: control rates and gains (sec. 5.3)."""

    control_hz: Annotated[float, msgspec.Meta(ge=1, le=50)] = 10.0  #: brain control rate
    sense_hz: Annotated[float, msgspec.Meta(ge=0.01, le=20)] = 1.0  #: camera and map update
    state_hz: Annotated[float, msgspec.Meta(ge=0.1, le=50)] = 5.0  #: state messages to peers
    heading_gain: Positive = 0.8  #: turn rate per rad of heading error, 1/s
    altitude_gain: Positive = 0.3  #: climb rate per m of altitude error, 1/s
    rvo_horizon_s: Positive = 12.0  #: time horizon of the velocity obstacles
    rvo_margin: Annotated[float, msgspec.Meta(ge=1, le=5)] = 1.5  #: disc inflation to choose
    neighbour_timeout_s: Positive = 3.0  #: a peer silent this long is dropped
    heat_limit_c: Positive = 80.0  #: thermometer reading that makes a UAV climb
    heat_climb_m: Annotated[float, msgspec.Meta(ge=1, le=1000)] = 60.0  #: climb while too hot
    #: no turn onto an arc over known fire; off station, the way back over least fire
    fire_safe_turns: bool = True
    #: synchronisation (eq. 16-18) only in level flight: in a climb or a descent a UAV flies
    #: the thrust its airspeed needs (core/guidance.py), not the phase's
    sync_when_level: bool = True
    #: the command keeps the airspeed: thrust for a climb, the climb given up near v_min
    #: (core/guidance.py); off only to measure what it does (benchmarks/airspeed.py)
    airspeed_guard: bool = True
    #: a peer gone silent stays an obstacle for avoidance, flown home as fmon's failsafe
    #: flies it, until it has climbed out of the formation's layer (core/failsafe.py)
    silent_obstacles: bool = True


class Failsafe(_Section, kw_only=True):
    """[failsafe]: what an orphaned plane's autopilot does (core/failsafe.py): Return, at a
    per-UAV altitude above the formation's layer."""

    #: above the mission altitude plus a heat climb, where the lowest return altitude lies
    #: (at least, and by default, twice the safety radius plus 10 m)
    clearance_m: Annotated[float, msgspec.Meta(ge=0, le=2000)] = 0.0
    #: between stacked return altitudes (at least, and by default, twice the safety radius
    #: plus 10 m)
    layer_m: Annotated[float, msgspec.Meta(ge=0, le=2000)] = 0.0
    #: seconds without offboard setpoints before the autopilot acts (COM_OF_LOSS_T)
    offboard_loss_s: Annotated[float, msgspec.Meta(ge=0.1, le=60)] = 1.0


class Modules(_Section, kw_only=True):
    """[modules]: switches of table 2."""

    collision_avoidance: bool = True
    synchronisation: bool = True
