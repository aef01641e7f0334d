"""One UAV's brain: the per-UAV pipeline of the paper's fig. 4, pure and clock-free.

    camera detections -> fire delta to publish + local map update (own and peers' deltas)
    -> virtual agent placement -> VA following + synchronisation -> avoidance -> command

``Brain.step(obs)`` runs one control step. The slow parts run when due by the time in the
observation: the map update whenever a camera frame is in the observation, VA placement
every ``formation.step_s``. The offline engine and the distributed agent both drive the
same ``Brain``; neither the wall clock nor any I/O is touched here.
"""

from __future__ import annotations

import copy
import functools
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from fmon.core import airspace, avoidance, failsafe, fires, guidance, placement, refinement
from fmon.core.aircraft import Pose
from fmon.core.brain_config import BrainConfig
from fmon.core.fire_map import FireMaps
from fmon.core.grid import TiledCells
from fmon.core.map_sync import MapSync
from fmon.core.messages import FireDelta, MapSnapshot, UavState
from fmon.core.neighbourhood import Neighbourhood, StateBlock
from fmon.core.roles import Roles
from fmon.core.warm_up import step_kernels


@dataclass(slots=True)
class Observation:
    """Everything that reached the brain since its last step."""

    t: float  #: mission time, s
    pose: Pose
    seen_ids: npt.NDArray[np.int64] | None = None  #: cells in a new camera frame
    seen_on_fire: npt.NDArray[np.bool_] | None = None  #: the detector's verdict per cell
    heat_c: float = 20.0  #: thermometer reading
    fire_deltas: list[FireDelta] = field(default_factory=list)  #: from peers
    states: list[UavState] = field(default_factory=list)  #: from neighbours
    #: from neighbours too, in blocks (the offline engine's bus): each block with the rows
    #: of it that reached this UAV, taken before ``states``
    state_blocks: list[tuple[StateBlock, npt.NDArray[np.int64]]] = field(default_factory=list)
    snapshots: list[MapSnapshot] = field(default_factory=list)  #: peers' whole maps
    #: the autopilot's airspeed where it differs from the pose's ground speed (wind)
    airspeed_m_s: float | None = None


class StepOutput(NamedTuple):
    command: guidance.AttitudeCommand
    fire_delta: FireDelta | None  #: to publish to every UAV, if the camera saw a change
    conflicts: tuple[int, ...]  #: neighbours whose RVO holds the desired velocity
    yaw_desired: float  #: before avoidance, for logs


def own_maps(cfg: BrainConfig, fire: npt.NDArray[np.bool_]) -> FireMaps:
    """A UAV's maps of ``fire``: its radii, and the priority map only when its formation
    refines (``refinement``): the map costs a share of every update."""
    m = cfg.maps
    return FireMaps(m.grid, m.radii, fire, priority=m.priority)


AVOID_HOLD_S = 3.0  #: keep an avoidance heading this long after the last conflict
OFF_STATION = 1.5  #: a UAV farther than this many r_l from its VA is off station
#: a patrolling UAV flies along the fire's edge this far from it (its camera's footprint
#: reaches ~150 m), turning in over ``PATROL_APPROACH_M``, when the edge is within
#: ``PATROL_SEARCH`` r_l of it or of its VA (else it loiters over its VA as before)
PATROL_STANDOFF_M = 90.0
PATROL_APPROACH_M = 80.0
PATROL_SEARCH = 2.0
LEVEL_M = 5.0  #: within this of its target altitude a UAV flies level
#: what a UAV is doing (``Brain.phase``): on station over its VA, on the way to it, climbing
#: to the mission altitude, climbing away from heat, or descending
PHASES = ("station", "transit", "climb", "heat_climb", "descent")
LEVEL_PHASES = ("station", "transit")  #: synchronisation acts in these (``sync_when_level``)


class Brain:
    """The decision-making of one UAV."""

    def __init__(
        self, uav: int, cfg: BrainConfig, fire: npt.NDArray[np.bool_] | FireMaps, pose: Pose,
        seq_start: int = 0,
    ) -> None:  # fmt: skip
        """``fire``: the mission's first fire map, or maps built from it with the mission's
        ``brain_radii`` (copied: a team's brains then share one build of the kernels), with
        a priority map when ``formation.refine`` needs one (``own_maps``). ``seq_start``: the
        first sequence number of its messages (an agent starts from its mission clock, so a
        restarted one is not taken for a replay of its earlier run)."""
        self.uav = uav
        self.cfg = cfg
        f = cfg.formation
        if isinstance(fire, FireMaps):
            if cfg.maps.priority and not fire.has_priority:
                raise ValueError("formation.refine needs maps with the priority map (own_maps)")
            self.maps = copy.deepcopy(fire)
        else:
            self.maps = own_maps(cfg, fire)
        self.va = placement.init_va(
            np.array([[pose.east_m, pose.north_m]]), [pose.yaw_rad], f.loiter_radius_m
        )[0]
        self.va_vel = np.zeros(2)
        self.alt_target_m = cfg.guidance.alt_m
        self.phase = "transit"  #: ``PHASES``: what the UAV did in its last step
        self._inside = False  #: the VA has been inside the operation area's VA box
        self.reinits = 0  #: times the VA was re-initialised next to its UAV (sec. 5.2)
        self.patrolling = False  #: the VA moves along the fire's edge (placement.py)
        #: which fire it serves, its arrival sector, the reserve (beyond the paper)
        self.roles = Roles(uav, cfg)
        self._next_place_t = -math.inf
        #: coverage refinement's timing (None: the paper's forces throughout)
        self._climber = refinement.Climber(f.refine_after_s) if f.refine else None
        self._seq = seq_start
        #: the peers' newest states, and those gone silent, still obstacles for avoidance
        #: (``silent_obstacle_s``)
        self._nearby = Neighbourhood(uav, cfg.team)
        self._homes = np.array(cfg.guidance.homes, dtype=np.float64).reshape(-1, 2)
        self._avoid_omega: float | None = None  #: turn rate held while a conflict lasts
        self._avoid_until = -math.inf
        self._next_sweep_t = -math.inf
        #: when this UAV's own camera last saw each cell (mission s: its eyes beat a peer's
        #: old map). float32, steps 8 ms apart at a day's mission time, far finer than the
        #: camera's frames, compared only with float32 times (``MapSync``); in tiles made
        #: where the camera has looked (``TiledCells``)
        self._seen_t = TiledCells(cfg.maps.grid, -np.inf)
        #: snapshots and repair
        self._sync = MapSync(uav, self.maps, self._seen_t, cfg.maps.max_repair_cells)
        self._fire_grid = avoidance.FireGrid(self.maps.fire, cfg.maps.grid.cell_m)
        step_kernels(self)  # compiled before any flight depends on them

    # -- inputs ---------------------------------------------------------------------------
    def _take_messages(self, obs: Observation) -> None:
        for delta in obs.fire_deltas:
            if delta.uav == self.uav:
                continue
            try:
                self.maps.apply(delta.on, delta.off)
            except ValueError:
                continue  # ids outside this mission's grid: a message for another mission
        # the newest by its time, not its sequence number: an agent that restarts counts from
        # a new start, and the mesh's admission bounds a sender's time by ours
        for block, senders in obs.state_blocks:
            self._nearby.take(block, senders, obs.t)
        if obs.states:
            self._nearby.take(StateBlock(obs.states), None, obs.t)
        for snap in obs.snapshots:
            self._sync.repair(snap)
        if obs.t >= self._next_sweep_t:  # drop silent neighbours, once a second
            self._next_sweep_t = obs.t + 1.0
            g = self.cfg.guidance
            self._nearby.sweep(obs.t, g.neighbour_timeout_s, g.silent_obstacle_s)

    def snapshot(self, t: float) -> MapSnapshot:
        """This UAV's whole fire map, for peers' repair and the inaccuracy metric."""
        return self._sync.snapshot(t)

    @property
    def neighbours(self) -> Mapping[int, UavState]:
        """The newest state of each peer heard within the neighbour timeout, by UAV id."""
        return MappingProxyType(self._nearby.newest())

    @property
    def repaired(self) -> int:
        """Cells added from peers' snapshots (deltas this UAV missed)."""
        return self._sync.repaired

    def _sense(self, obs: Observation) -> FireDelta | None:
        """Compare the camera frame with the local map; apply and return what changed."""
        if obs.seen_ids is None or obs.seen_on_fire is None or obs.seen_ids.size == 0:
            return None
        self._seen_t[obs.seen_ids] = obs.t
        known = self.maps.fire.reshape(-1)[obs.seen_ids]
        new_on = obs.seen_ids[obs.seen_on_fire & ~known]
        new_off = obs.seen_ids[~obs.seen_on_fire & known]
        if new_on.size == 0 and new_off.size == 0:
            return None
        self.maps.apply(new_on, new_off)
        self._seq += 1
        return FireDelta(
            uav=self.uav, seq=self._seq, t=obs.t, on=new_on.tolist(), off=new_off.tolist()
        )

    # -- placement ------------------------------------------------------------------------
    def _place(self, obs: Observation) -> None:
        f, pose = self.cfg.formation, obs.pose
        dt = f.step_s
        pos = np.array([pose.east_m, pose.north_m])
        if np.linalg.norm(self.va - pos) > f.reinit_distance_m:
            fresh = placement.init_va(pos[None], [pose.yaw_rad], f.loiter_radius_m)[0]
            # eq. 4's point may lie by the fire (a UAV pushed off its VA by an avoidance
            # manoeuvre, over the fire's edge): the VA then waits where it is, outside the
            # augmentation map, and the UAV flies back to it (our reading of sec. 5.2)
            if not (f.fire_constraint and self.maps.augmented_at(*fresh.tolist())):
                self.va = fresh
                self.reinits += 1
        centre = self.maps.centre_m()
        if centre is None:
            self.va_vel = np.zeros(2)
            return
        known = self._nearby.formation_within(pose.east_m, pose.north_m, f.comm_radius_m)
        others = [va for _, va in known]
        d = f.lattice_d_m
        cells, cell_m, team = self.maps.augmentation_cells, self.cfg.maps.grid.cell_m, self.cfg.team
        many = self.roles.fires_now(obs.t, self.maps)
        if len(many) > 1:  # several fires: this VA serves one, with its share of the team
            quota = fires.quotas(many, team)
            k = fires.choose(tuple(self.va.tolist()), others, many, quota)
            centre, cells, team = many[k].centre_m, many[k].augmentation_cells, max(quota[k], 1)
        if f.adaptive_spacing:
            d = placement.adaptive_lattice_distance(d, cells, cell_m, team)
        patrol = f.patrol_m_s > 0 and placement.must_patrol(
            cells, cell_m, team, f.r_cov_m, f.patrol_below_share
        )  # fmt: skip
        self.patrolling = patrol
        q = tuple(self.va.tolist())
        held = self.roles.reserve(obs.t, q, known, cells, self.maps, not patrol and len(many) < 2)
        if held is not None:
            self.va, self.va_vel = held
            return
        in_area = self.maps.va_reach_at(*q)
        if self._climber is not None and not patrol:  # coverage refinement (beyond the paper)
            look = functools.partial(
                refinement.refine, q, self.maps.priority_windows, self.cfg.maps.grid.cell_m, others,
                f.r_cov_m, f.vel_max_m_s * dt, self.maps.in_augmentation,
            )  # fmt: skip
            near = math.hypot(pose.east_m - q[0], pose.north_m - q[1]) <= (
                refinement.UAV_NEAR * f.loiter_radius_m
            )  # fmt: skip
            to = self._climber.step(obs.t, q, in_area, self.maps.augmented_at(*q), look, near)
            if to is not None:  # a climb, or q itself: holding still
                va = np.array(to)
                self.va, self.va_vel = va, (va - self.va) / dt
                return
        # patrol: every VA at the one speed, so the team circles the fire as a whole and no
        # UAV overtakes another (one behind its VA catches up: guidance.pace_thrust)
        along = f.patrol_m_s if patrol else self.roles.arrival(q, centre, in_area, d, len(many) > 1)
        rules = placement.PlacementRules(
            d, f.vel_max_m_s, dt, f.realised_minima, f.va_tau_s, f.fire_constraint,
            f.fire_gradient, along,
        )  # fmt: skip
        placed = placement.place_one(
            q, centre, in_area, others, f.constants, rules, self.maps, tuple(self.va_vel.tolist())
        )
        self.va, self.va_vel = np.array(placed.q), np.array(placed.velocity)

    @property
    def reserve(self) -> int | None:
        """This VA's place in the reserve at a stand-off (0: the next in), or None."""
        return self.roles.side.rank

    def _keep_inside(self) -> None:
        """Once inside the operation area's VA box or shape, a VA stays in it (``airspace``)."""
        f = self.cfg.formation
        va, vel = tuple(self.va.tolist()), tuple(self.va_vel.tolist())
        if f.inside_shape is not None:
            if not self._inside:
                self._inside = airspace.in_shape(va, f.inside_shape)
                return
            va, vel = airspace.hold_in_shape(va, vel, f.inside_shape)
        elif f.inside is not None:
            if not self._inside:
                self._inside = airspace.in_box(va, f.inside)
                return
            va, vel = airspace.hold_in_box(va, vel, f.inside, self.maps.augmented_at,
                                           f.vel_max_m_s * f.step_s)  # fmt: skip
        else:
            return
        self.va, self.va_vel = np.array(va), np.array(vel)

    # -- control --------------------------------------------------------------------------
    def _control(self, obs: Observation) -> tuple[guidance.AttitudeCommand, tuple[int, ...], float]:
        plane, pose, g = self.cfg.limits, obs.pose, self.cfg.guidance
        east, north, alt, yaw, speed = pose
        va_e, va_n = self.va.tolist()
        # the neighbours within d_n where dead reckoning puts them now (their last states'
        # ages, at most 5 s), and the mean of the loiter phases (eq. 16)
        phase = guidance.polar_angle(east, north, va_e, va_n)
        near_ids, near, mean_phase = self._nearby.near(
            east, north, g.neighbour_radius_m, obs.t, phase
        )  # fmt: skip
        omega_max = guidance.max_turn_rate(speed, plane.max_bank_rad)
        va = guidance.VaMotion(va_e, va_n, *self.va_vel.tolist())
        edge = None
        if self.patrolling:  # along the fire's edge, abreast of its VA
            reach = PATROL_SEARCH * g.loiter_radius_m
            edge = self.maps.nearest_fire(east, north, reach)
            edge = edge or self.maps.nearest_fire(va_e, va_n, reach)
        if edge is None:
            demand = guidance.follow_va(pose, va, g.loiter_radius_m, speed / omega_max)
        else:
            demand = guidance.follow_edge(pose, *edge, PATROL_STANDOFF_M, PATROL_APPROACH_M)
        self.alt_target_m = avoidance.heat_altitude(
            obs.heat_c, g.heat_limit_c, alt, g.alt_m, g.heat_climb_m, self.alt_target_m
        )
        self.phase = self._phase(east, north, alt, va_e, va_n)
        if edge is not None:  # no loiter phase to synchronise: keep abreast of the VA
            thrust = guidance.pace_thrust(pose, va, g.loiter_radius_m)
        elif self.cfg.modules.synchronisation and (
            self.phase in LEVEL_PHASES or not g.sync_when_level
        ):
            thrust = guidance.thrust_toward(phase, mean_phase)
        else:
            thrust = guidance.THRUST_NOMINAL
        omega = self._safe_turn(
            pose, guidance.turn_rate(demand, yaw, g.heading_gain, omega_max), omega_max
        )  # fmt: skip
        yaw_des = guidance.wrap(yaw + omega / g.heading_gain)
        ids, neighbours = self._obstacles(pose, obs.t, near_ids, near)
        in_conflict = avoidance.rvo_conflicts(
            pose, yaw_des, plane.steady_speed(thrust), neighbours, g.safety_radius_m,
            g.rvo_horizon_s,
        )  # fmt: skip
        conflicts = tuple(ids[in_conflict].tolist()) if len(in_conflict) else ()
        yaw_cmd = yaw_des
        if self.cfg.modules.collision_avoidance:
            avoided = self._resolve(obs.t, pose, omega, omega_max, conflicts, neighbours)
            if avoided != omega:
                omega = avoided
                yaw_cmd = guidance.wrap(yaw + omega / g.heading_gain)
        command = guidance.attitude_command(
            omega, pose, self.alt_target_m, yaw_cmd, thrust, plane, g.altitude_gain,
            obs.airspeed_m_s,
        )  # fmt: skip
        return command, conflicts, yaw_des

    def _obstacles(
        self, pose: Pose, t: float, ids: npt.NDArray[np.int64], near: npt.NDArray[np.float64]
    ) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.float64]]:
        """The neighbours within d_n (``ids``, ``near``) and the silent peers there, where
        fmon's failsafe has flown them (``failsafe.orphans_near``): what avoidance avoids."""
        if not self._nearby.any_silent:
            return ids, near
        g = self.cfg.guidance
        orphan_ids, orphans = failsafe.orphans_near(
            self._nearby.silent_rows(), pose.east_m, pose.north_m, t, g.neighbour_radius_m,
            self._homes, g.offboard_loss_s,
        )  # fmt: skip
        if not len(orphans):
            return ids, near
        return np.concatenate([ids, orphan_ids]), np.concatenate([near, orphans])

    def _safe_turn(self, pose: Pose, omega: float, omega_max: float) -> float:
        """The turn rate nearest ``omega`` that keeps the UAV in the airspace (the fence,
        with the fire weighed in) and, where the fence has nothing to say, off known fire."""
        g, fence = self.cfg.guidance, self.cfg.formation.inside_fence
        fire = self._fire_grid if g.fire_safe_turns else None
        if fence is not None:
            fenced = avoidance.fenced_turn(pose, omega, omega_max, fence, fire)
            if fenced is not None:
                return fenced
        if fire is None:
            return omega
        va_e, va_n = self.va.tolist()
        return avoidance.fire_safe_turn(
            pose, omega, omega_max, fire, *self.maps.fire_clearance(),
            self._fire_goal(pose.east_m, pose.north_m, va_e, va_n),
        )  # fmt: skip

    def _phase(self, east: float, north: float, alt: float, va_e: float, va_n: float) -> str:
        """One of ``PHASES``: climbing or descending while more than ``LEVEL_M`` from the
        target altitude, else on station within ``OFF_STATION`` r_l of the VA."""
        to_go = self.alt_target_m - alt
        if to_go > LEVEL_M:
            heat = self.alt_target_m > self.cfg.guidance.alt_m + LEVEL_M
            return "heat_climb" if heat else "climb"
        if to_go < -LEVEL_M:
            return "descent"
        d = math.hypot(east - va_e, north - va_n)
        return "station" if d <= OFF_STATION * self.cfg.guidance.loiter_radius_m else "transit"

    def _fire_goal(
        self, east: float, north: float, va_e: float, va_n: float
    ) -> tuple[float, float] | None:
        """The VA, for ``avoidance.fire_safe_turn``, while the UAV is off station inside the
        augmentation map (a manoeuvre or the arrival took it by the fire); OFF_STATION r_l
        from its VA (docs/results/readings.md)."""
        if math.hypot(east - va_e, north - va_n) <= OFF_STATION * self.cfg.guidance.loiter_radius_m:
            return None  # on station: the common case, one hypot
        return (va_e, va_n) if self.maps.augmented_at(east, north) else None

    def _resolve(
        self, t: float, pose: Pose, omega: float, omega_max: float, conflicts: tuple[int, ...],
        neighbours: npt.NDArray[np.float64],
    ) -> float:  # fmt: skip
        """Turn rate after conflict resolution; holds a manoeuvre AVOID_HOLD_S past a conflict."""
        holding = t < self._avoid_until
        if not (conflicts or holding):
            return omega
        if conflicts:
            self._avoid_until = t + AVOID_HOLD_S
        g = self.cfg.guidance
        choice = avoidance.resolve_turn(
            pose, omega, omega_max, neighbours, g.rvo_margin * 2.0 * g.safety_radius_m,
            g.rvo_horizon_s, self._avoid_omega if holding else None,
            self._fire_grid if g.fire_safe_turns else None,
        )  # fmt: skip
        self._avoid_omega = choice.omega if choice.omega != omega else None
        return choice.omega

    def step(self, obs: Observation) -> StepOutput:
        """One pass of fig. 4 for this UAV."""
        self._take_messages(obs)
        delta = self._sense(obs)
        if obs.t >= self._next_place_t:
            self._place(obs)
            self._keep_inside()
            self._next_place_t = obs.t + self.cfg.formation.step_s - 1e-9
        command, conflicts, yaw_des = self._control(obs)
        return StepOutput(command, delta, conflicts, yaw_des)

    def state(self, t: float, pose: Pose) -> UavState:
        """The state message neighbours need (sec. 4, message type 2)."""
        self._seq += 1
        return UavState(
            uav=self.uav, seq=self._seq, t=t,
            east_m=pose.east_m, north_m=pose.north_m, alt_m=pose.alt_m, yaw_rad=pose.yaw_rad,
            speed_m_s=pose.speed_m_s,
            vel_east_m_s=pose.speed_m_s * math.cos(pose.yaw_rad),
            vel_north_m_s=pose.speed_m_s * math.sin(pose.yaw_rad),
            va_east_m=float(self.va[0]), va_north_m=float(self.va[1]),
            phase_rad=guidance.polar_angle(
                pose.east_m, pose.north_m, float(self.va[0]), float(self.va[1])
            ),
            patrolling=self.patrolling, reserve=self.reserve is not None,
        )  # fmt: skip
