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

from fmon.core import airspace, avoidance, control, fires, guidance, placement, refinement
from fmon.core.aircraft import Pose
from fmon.core.brain_config import BrainConfig
from fmon.core.control import PATROL_SEARCH, PHASES
from fmon.core.fire_map import FireMaps
from fmon.core.grid import TiledCells
from fmon.core.map_sync import MapSync
from fmon.core.messages import FireDelta, MapSnapshot, UavState, delta_ids
from fmon.core.neighbourhood import Neighbourhood, StateBlock
from fmon.core.roles import Roles
from fmon.core.team_control import BrainRows, ControlConstants, TeamRows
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


_NO_EDGE = (math.nan, math.nan)  #: ``control.steer``'s "no fire edge to fly along"


class Brain:
    """The decision-making of one UAV."""

    def __init__(
        self, uav: int, cfg: BrainConfig, fire: npt.NDArray[np.bool_] | FireMaps, pose: Pose,
        seq_start: int = 0, rows: BrainRows | None = None,
    ) -> None:  # fmt: skip
        """``fire``: the mission's first fire map, or maps built from it with the mission's
        ``brain_radii`` (copied: a team's brains then share one build of the kernels), with
        a priority map when ``formation.refine`` needs one (``own_maps``). ``seq_start``: the
        first sequence number of its messages (an agent starts from its mission clock, so a
        restarted one is not taken for a replay of its earlier run). ``rows``: its rows of
        a team's control state (``team_control``: the offline engine's), else its own."""
        self.uav = uav
        self.cfg = cfg
        f = cfg.formation
        if isinstance(fire, FireMaps):
            if cfg.maps.priority and not fire.has_priority:
                raise ValueError("formation.refine needs maps with the priority map (own_maps)")
            self.maps = copy.deepcopy(fire)
        else:
            self.maps = own_maps(cfg, fire)
        size = max(cfg.team, uav + 1, 1)
        #: what its control step reads and writes (``team_control``)
        self.rows = TeamRows(1, size, cfg.maps.grid.shape).row(0) if rows is None else rows
        self.maps.adopt(self.rows.fire, self.rows.augmentation)
        self.va = placement.init_va(
            np.array([[pose.east_m, pose.north_m]]), [pose.yaw_rad], f.loiter_radius_m
        )[0]
        self.va_vel = np.zeros(2)
        self.alt_target_m = cfg.guidance.alt_m
        self.rows.code[0] = control.TRANSIT
        self._inside = False  #: the VA has been inside the operation area's VA box
        self.reinits = 0  #: times the VA was re-initialised next to its UAV (sec. 5.2)
        self.patrolling = False  #: the VA moves along the fire's edge (placement.py)
        self._aimed = False  #: its rows hold an edge to fly along (``_aim``)
        #: which fire it serves, its arrival sector, the reserve (beyond the paper)
        self.roles = Roles(uav, cfg)
        self._next_place_t = -math.inf
        #: coverage refinement's timing (None: the paper's forces throughout)
        self._climber = refinement.Climber(f.refine_after_s) if f.refine else None
        self._seq = seq_start
        #: the peers' newest states, and those gone silent, still obstacles for avoidance
        #: (``silent_obstacle_s``)
        self._nearby = Neighbourhood(uav, cfg.team, rows=self.rows.neighbours, grows=rows is None)
        self._homes = np.array(cfg.guidance.homes, dtype=np.float64).reshape(-1, 2)
        #: the avoidance manoeuvre held while a conflict lasts: (turn rate or NaN, until)
        self._hold = self.rows.hold
        self._hold[:] = (math.nan, -math.inf)
        self._conflict_ids = self.rows.conflict_ids  #: ``control.avoid`` fills
        self._times = avoidance.horizon_times(cfg.guidance.rvo_horizon_s)
        self._next_sweep_t = -math.inf
        #: when this UAV's own camera last saw each cell (mission s: its eyes beat a peer's
        #: old map). float32, steps 8 ms apart at a day's mission time, far finer than the
        #: camera's frames, compared only with float32 times (``MapSync``); in tiles made
        #: where the camera has looked (``TiledCells``)
        self._seen_t = TiledCells(cfg.maps.grid, -np.inf)
        #: snapshots and repair
        self._sync = MapSync(uav, self.maps, self._seen_t, cfg.maps.max_repair_cells)
        self._fire_grid = avoidance.FireGrid(self.maps.fire, cfg.maps.grid.cell_m)
        self._params = control.params(cfg, self.maps.fire_clearance()[1])
        fence = cfg.formation.inside_fence
        #: a box fence, checked in the compiled step (else empty)
        self._box = np.array(fence.box if fence is not None and fence.box is not None else (),
                             dtype=np.float64)  # fmt: skip
        #: the whole control step in one compiled call: no fence of polygons needs Python
        self._one_call = fence is None or fence.box is not None
        step_kernels(self)  # compiled before any flight depends on them

    # -- the state its control step reads: in its rows (``team_control``) -------------------
    @property
    def one_call(self) -> bool:
        """Whether its control step is one compiled call (no fence of polygons needs Python
        between its parts): ``team_control`` can run it."""
        return self._one_call

    def control_constants(self) -> ControlConstants:
        """What its control step reads beside its rows and its pose: the same for every
        brain of one config (``team_control.TeamRows.step`` takes them once)."""
        return ControlConstants(self._params, self._box, self._homes, self._times)

    @property
    def va(self) -> npt.NDArray[np.float64]:
        """(2,) its virtual agent, east and north, m (its row: a copy is the caller's to
        take)."""
        return self.rows.va

    @va.setter
    def va(self, value: npt.ArrayLike) -> None:
        self.rows.va[:] = value

    @property
    def va_vel(self) -> npt.NDArray[np.float64]:
        """(2,) its virtual agent's velocity, m/s (its row)."""
        return self.rows.va_vel

    @va_vel.setter
    def va_vel(self, value: npt.ArrayLike) -> None:
        self.rows.va_vel[:] = value

    @property
    def alt_target_m(self) -> float:
        """The altitude its control step flies to (the heat climb's, ``avoidance``)."""
        return float(self.rows.alt_target[0])

    @alt_target_m.setter
    def alt_target_m(self, value: float) -> None:
        self.rows.alt_target[0] = value

    @property
    def phase(self) -> str:
        """``PHASES``: what the UAV did in its last step."""
        return PHASES[int(self.rows.code[0])]

    # -- inputs ---------------------------------------------------------------------------
    def _take_messages(self, obs: Observation) -> None:
        # as one update; ids outside this mission's grid: a message for another mission, left
        if obs.fire_deltas:
            self.maps.apply_each([delta_ids(d) for d in obs.fire_deltas if d.uav != self.uav])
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
        va_e, va_n = self.va.tolist()
        if math.hypot(va_e - pose.east_m, va_n - pose.north_m) > f.reinit_distance_m:
            pos = np.array([[pose.east_m, pose.north_m]])
            fresh = placement.init_va(pos, [pose.yaw_rad], f.loiter_radius_m)[0]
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
        others = known[1]  # (M, 2) VAs
        d = f.lattice_d_m
        cells, cell_m, team = self.maps.augmentation_cells, self.cfg.maps.grid.cell_m, self.cfg.team
        many = self.roles.fires_now(obs.t, self.maps)
        if len(many) > 1:  # several fires: this VA serves one, with its share of the team
            quota = fires.quotas(many, team)
            k = fires.choose(tuple(self.va.tolist()), others.tolist(), many, quota)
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
                refinement.refine_windows, q, self.maps.priority_windows, self.maps.augmentation,
                self.cfg.maps.grid.cell_m, others, f.r_cov_m, f.vel_max_m_s * dt,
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
        """VA following, synchronisation and avoidance (sec. 5.3; ``control``'s steps)."""
        pose, nb = obs.pose, self._nearby
        # floats, whatever the caller's numbers: the kernels are compiled for floats
        east, north, alt, yaw, speed = map(float, pose)
        t = float(obs.t)
        edge = self.rows.edge.tolist()
        if len(self._conflict_ids) < len(nb.table):  # room for every peer
            self._conflict_ids = np.zeros(len(nb.table), dtype=np.int64)
        airspeed = math.nan if obs.airspeed_m_s is None else float(obs.airspeed_m_s)
        if self._one_call:
            maps = self.maps
            roll, pitch, thrust, yaw_cmd, yaw_des, code, self.alt_target_m, k = control.step(
                self._params, east, north, alt, yaw, speed, self.va, self.va_vel, *edge, t,
                float(obs.heat_c), self.alt_target_m, nb.table, nb.order, nb.count, nb.near_idx,
                nb.near_rows, self._box, nb.silent_rows(), self._homes, maps.fire,
                maps.augmentation, self._times, self._hold, self._conflict_ids, airspeed,
            )  # fmt: skip
        else:  # a fence of polygons: shapely's turn, in Python, between the steps
            g, fence = self.cfg.guidance, self.cfg.formation.inside_fence
            omega, omega_max, thrust, code, self.alt_target_m, m = control.steer(
                self._params, east, north, alt, yaw, speed, self.va, self.va_vel, *edge, t,
                float(obs.heat_c), self.alt_target_m, nb.table, nb.order, nb.count, nb.near_idx,
                nb.near_rows,
            )  # fmt: skip
            fire = self._fire_grid if g.fire_safe_turns else None
            fenced = airspace.fenced_turn(pose, omega, omega_max, fence, fire)
            omega, yaw_cmd, yaw_des, k = control.avoid(
                self._params, east, north, yaw, speed, omega if fenced is None else fenced,
                omega_max, fenced is not None, self._box, thrust, t, *self.va.tolist(),
                nb.near_idx, nb.near_rows, m, nb.silent_rows(), self._homes, self.maps.fire,
                self.maps.augmentation, self._times, self._hold, self._conflict_ids,
            )  # fmt: skip
            roll, pitch, thrust = control.attitude(
                self._params, omega, alt, speed, self.alt_target_m, thrust, airspeed
            )  # fmt: skip
        self.rows.code[0], self.rows.conflicts[0] = code, k
        conflicts = tuple(self._conflict_ids[:k].tolist()) if k else ()
        return guidance.AttitudeCommand(roll, pitch, yaw_cmd, thrust), conflicts, yaw_des

    def _edge(self, east: float, north: float) -> tuple[float, float]:
        """The fire's edge a patrolling UAV flies along: the nearest fire cell within
        ``PATROL_SEARCH`` r_l of it, else of its VA; NaNs if none (it loiters)."""
        reach = PATROL_SEARCH * self.cfg.guidance.loiter_radius_m
        edge = self.maps.nearest_fire(east, north, reach)
        return edge or self.maps.nearest_fire(*self.va.tolist(), reach) or _NO_EDGE

    def _aim(self, pose: Pose) -> None:
        """The fire's edge the step flies along from ``pose`` (``_edge``), into its rows:
        NaNs unless it patrols."""
        if self.patrolling:
            self.rows.edge[:] = self._edge(float(pose.east_m), float(pose.north_m))
            self._aimed = True
        elif self._aimed:  # (NaNs already, else)
            self.rows.edge[:] = _NO_EDGE
            self._aimed = False

    def step(self, obs: Observation) -> StepOutput:
        """One pass of fig. 4 for this UAV."""
        delta = self.prepare(obs)
        command, conflicts, yaw_des = self._control(obs)
        return StepOutput(command, delta, conflicts, yaw_des)

    def prepare(self, obs: Observation) -> FireDelta | None:
        """The step up to its control: the messages, the camera frame, the placement when
        due and the fire's edge to fly along; returns the fire delta to publish. The offline
        engine prepares the brains that have something to do, then runs their control steps
        in one call (``team_control``)."""
        self._take_messages(obs)
        delta = self._sense(obs)
        if obs.t >= self._next_place_t:
            self._place(obs)
            self._keep_inside()
            self._next_place_t = obs.t + self.cfg.formation.step_s - 1e-9
        self._aim(obs.pose)
        return delta

    def prepare_due(self, t: float) -> bool:
        """Whether ``prepare`` has anything to do at ``t`` beside the messages and a camera
        frame: a placement, the once-a-second sweep of its neighbours, or the edge to fly
        along (a patrolling UAV's moves with it)."""
        return self.patrolling or t >= self._next_place_t or t >= self._next_sweep_t

    def state(self, t: float, pose: Pose) -> UavState:
        """The state message neighbours need (sec. 4, message type 2)."""
        seq, va_e, va_n, patrolling, reserve = self.state_extra()
        return UavState(
            uav=self.uav, seq=seq, t=t,
            east_m=pose.east_m, north_m=pose.north_m, alt_m=pose.alt_m, yaw_rad=pose.yaw_rad,
            speed_m_s=pose.speed_m_s,
            vel_east_m_s=pose.speed_m_s * math.cos(pose.yaw_rad),
            vel_north_m_s=pose.speed_m_s * math.sin(pose.yaw_rad),
            va_east_m=va_e, va_north_m=va_n,
            phase_rad=guidance.polar_angle(pose.east_m, pose.north_m, va_e, va_n),
            patrolling=patrolling, reserve=reserve,
        )  # fmt: skip

    def state_extra(self) -> tuple[int, float, float, bool, bool]:
        """What ``state`` puts in a message beside the pose (``StateBlock.of_team``'s
        ``EXTRA``: the offline engine sends a team's states as one block): its sequence
        number (taken, as ``state`` takes it), VA, patrolling and reserve."""
        self._seq += 1
        return (self._seq, float(self.va[0]), float(self.va[1]), self.patrolling,
                self.reserve is not None)  # fmt: skip
