"""What one UAV's brain needs, resolved once from a mission (docs/architecture.md).

``fmon.mission`` turns a mission file into these (``Mission.brain_config``); the brain never
sees the file's sections, so a constant is read in one place and a brain can be built from
any source of them (a test, the GA, a future mission format).
"""

from __future__ import annotations

from dataclasses import dataclass

from shapely.geometry.base import BaseGeometry

from fmon.core.aircraft import PlaneParams
from fmon.core.airspace import Fence
from fmon.core.grid import Grid
from fmon.core.kernels import MapRadii
from fmon.core.placement import FormationConstants


@dataclass(frozen=True, slots=True)
class FormationConfig:
    """Virtual-agent placement (sec. 5.2) and the readings beyond the paper."""

    constants: FormationConstants  #: the eight GA-tuned constants (sec. 5.2.6)
    lattice_d_m: float  #: triangular-lattice spacing d (eq. 8)
    step_s: float  #: placement period (eq. 12's dt)
    vel_max_m_s: float  #: VA speed limit (eq. 12)
    loiter_radius_m: float  #: r_l, the VA's lead over its UAV at (re)initialisation (eq. 4)
    comm_radius_m: float  #: r_com: the neighbours' VAs that exert formation force (eq. 6)
    r_cov_m: float  #: coverage radius (eq. 2), for coverage refinement
    reinit_distance_m: float  #: UAV-VA distance that re-initialises the VA (sec. 5.2)
    adaptive_spacing: bool  #: stretch d so the team rings the fire (placement.py)
    realised_minima: bool  #: local minima also judged on the realised velocity
    fire_constraint: bool  #: a formed VA never enters the augmentation map (placement.py)
    fire_gradient: bool  #: "away from fire" down the fire-count gradient (placement.py)
    va_tau_s: float  #: VA velocity lag; 0 = the paper's
    refine: bool  #: coverage refinement (refinement.py)
    refine_after_s: float  #: seconds in the VA area before refinement starts
    #: a team too small to ring the fire circles it at this VA speed (placement.py); 0: parks
    patrol_m_s: float = 0.0
    patrol_below_share: float = 1.0  #: ... when its discs span less than this of the ring
    #: a team reaching a fire spreads round it first, each VA to its sector at this speed
    #: (arrival.py); 0: the paper's forces alone
    arrival_m_s: float = 0.0
    arrival_min_team: int = 2  #: ... for teams of at least this many
    #: more UAVs than the ring holds: the surplus in reserve at a stand-off this far outside
    #: the fire (standoff.py); False: every VA on the ring (the paper)
    reserve: bool = False
    reserve_depth_m: float = 0.0
    #: (east_min, north_min, east_max, north_max): where a VA may be, its loiter circle
    #: inside the operation area; None: anywhere (the paper)
    inside: tuple[float, float, float, float] | None = None
    #: or, in an operation area of polygons, the shape a VA may be in (shapely, local m)
    inside_shape: BaseGeometry | None = None
    #: where a UAV's next seconds of flight must stay (``airspace.fenced_turn``): the
    #: operation area shrunk by r_s; None: no fence (the paper)
    inside_fence: Fence | None = None


@dataclass(frozen=True, slots=True)
class GuidanceConfig:
    """VA following, synchronisation and avoidance (sec. 5.3)."""

    alt_m: float  #: the mission altitude
    loiter_radius_m: float  #: r_l
    heading_gain: float  #: turn rate per rad of heading error, 1/s
    altitude_gain: float  #: climb rate per m of altitude error, 1/s
    neighbour_radius_m: float  #: d_n: neighbours for avoidance and synchronisation
    neighbour_timeout_s: float  #: a peer silent this long is dropped
    safety_radius_m: float  #: r_s; a collision is a distance < 2 r_s
    rvo_horizon_s: float  #: time horizon of the velocity obstacles
    rvo_margin: float  #: disc inflation when choosing an avoiding turn
    heat_limit_c: float  #: thermometer reading that makes a UAV climb
    heat_climb_m: float  #: how much higher it goes while too hot
    fire_safe_turns: bool  #: no turn onto an arc over known fire (avoidance.py)
    sync_when_level: bool  #: synchronise only in level flight (guidance.py: airspeed)
    airspeed_guard: bool = True  #: the command keeps the airspeed (guidance.attitude_command)
    #: a silent peer stays an obstacle this long after its last state (0: dropped with its
    #: state), flown as fmon's failsafe flies it (``failsafe.orphan_position``)
    silent_obstacle_s: float = 0.0
    offboard_loss_s: float = 1.0  #: the team's COM_OF_LOSS_T
    homes: tuple[tuple[float, float], ...] = ()  #: each UAV's home (the start line)


@dataclass(frozen=True, slots=True)
class ModuleSwitches:
    """The switches of table 2."""

    collision_avoidance: bool
    synchronisation: bool


@dataclass(frozen=True, slots=True)
class MapConfig:
    """The geometry of a UAV's own fire maps (sec. 5.1)."""

    grid: Grid
    radii: MapRadii  #: the UAV's radii (its augmentation map may be widened)
    priority: bool  #: keep the monitoring-priority map (coverage refinement needs it)
    max_repair_cells: int  #: the most cells one peer's snapshot may add (map_sync.py)


@dataclass(frozen=True, slots=True)
class BrainConfig:
    """Everything a brain reads, resolved: no mission file inside."""

    formation: FormationConfig
    guidance: GuidanceConfig
    limits: PlaneParams  #: the airframe's limits the commands respect
    modules: ModuleSwitches
    maps: MapConfig
    team: int  #: UAVs in the mission (the adaptive lattice spacing needs it)
