"""Offline engine: N brains, N kinematic planes, the true fire and the cameras on a virtual
clock, talking over the in-memory bus with the real message types (docs/architecture.md).

Timeline, per control step ``dt = 1 / control_hz``: the fire advances when an update is due
(``fire_updates`` evenly over the mission, sec. 6.1); each UAV gets its inbox, a camera frame
when one is due (``sense_hz``), its thermometer reading, and steps its brain; state
messages go out at ``state_hz``; the planes fly the commands for ``dt``; the metrics are
sampled every simulated second. Deterministic for a seed.
"""

from __future__ import annotations

import functools
import math
import time
from collections.abc import Callable, Mapping

import numpy as np
import numpy.typing as npt
import shapely

from fmon.core import aircraft, failsafe, fire_spread, messages, metrics, navigator, sensing
from fmon.core.brain import Brain, Observation, Pose, own_maps
from fmon.core.brain_config import BrainConfig
from fmon.core.cadence import Cadence, Inbox, observe
from fmon.core.control import PHASES
from fmon.core.fire_map import FireMaps
from fmon.core.guidance import THRUST_NOMINAL
from fmon.core.neighbourhood import EXTRA, StateBlock
from fmon.core.run_result import RunResult, is_frame
from fmon.core.team_control import TeamRows
from fmon.mission import Mission
from fmon.ports.memory_bus import Faults, MemoryBus


def start_poses(m: Mission, n: int, speed: float) -> list[Pose]:
    """UAVs on the mission's start line (``Mission.start_line``), in the air at speed."""
    return [Pose(e, nn, m.uav.alt_m, yaw, speed) for e, nn, yaw in m.start_line(n)]


#: what a lost UAV's plane does (``Engine(lost_plane=...)``)
LOST_PLANES = ("vanish", "hold", "return")


class Engine:
    """One offline mission run."""

    def __init__(
        self, m: Mission, uavs: int | None = None, seed: int | None = None,
        duration_s: float | None = None, faults: Faults | None = None,
        world: fire_spread.FireWorld | None = None, lost: Mapping[int, float] | None = None,
        lost_plane: str = "vanish", team_step: bool = True,
    ) -> None:  # fmt: skip
        """``world`` replaces the mission's grown fire (benchmarks, tests).

        ``team_step``: the team's control steps in one compiled call (``team_control``)
        after each brain has prepared its step, where no brain needs Python in its control
        step (a geofence of polygons); False: each brain's ``step`` in turn, as each agent
        steps its own (the same floats: the tests hold the two to it).

        ``lost`` (beyond the paper): UAV -> the mission time it leaves the team (a battery,
        a fault, a pilot taking it home). From then it neither flies the mission nor talks,
        and counts in no metric: coverage, safety and inaccuracy are those of the rest.
        ``lost_plane``: what its plane does then. ``vanish``: it is gone (it counts in no
        separation). Otherwise its agent died and the autopilot flies it on, unseen by the
        team, yet in the separations and collisions: ``hold`` (PX4's Hold on offboard loss,
        a clockwise loiter of r_l around where it was), ``return`` (fmon's failsafe,
        ``core.failsafe``: Return to its home at its own return altitude above the
        formation's layer, where it loiters).
        """
        self.m = m
        self.n = uavs or m.team.uavs
        m.check_team(self.n)
        if lost_plane not in LOST_PLANES:
            raise ValueError(f"lost_plane {lost_plane!r}: one of {', '.join(LOST_PLANES)}")
        self._plan_losses(dict(lost or {}), lost_plane)
        self.seed = m.mission.seed if seed is None else seed
        self.duration_s = m.mission.duration_s if duration_s is None else duration_s
        rng = np.random.default_rng(self.seed)
        self.world = (
            world if world is not None else fire_spread.initial_fire(m.grid, m.fire_start, rng)
        )
        self.truth = FireMaps(m.grid, m.map_radii, self.world.on_fire)
        cfg = m.brain_config(self.n)
        self.plane = cfg.limits
        speed = float(cfg.limits.steady_speed(0.7))
        poses = start_poses(m, self.n, speed)
        self._make_brains(cfg, poses, team_step)
        self.disagreement = self._watch_maps()
        columns = zip(Pose._fields, zip(*poses, strict=True), strict=True)
        self.planes = aircraft.PlaneStates(**{k: np.array(v) for k, v in columns})
        self.bus = MemoryBus(
            self.n, m.uav.comm_radius_m, faults or Faults(), np.random.default_rng(self.seed + 1)
        )
        self.seen = metrics.SeenWindow(m.grid, m.monitoring.uav_coverage_window_s)
        self.edge_age = metrics.EdgeAge()
        self.conflicts = metrics.PairEpisodes()
        self.collisions = metrics.PairEpisodes()
        self.footprints: list[npt.NDArray[np.int64]] = [np.empty(0, np.int64)] * self.n
        self._t = 0.0  #: mission time of the step being run
        self._commands = (np.zeros(self.n), np.zeros(self.n), np.full(self.n, 0.7))
        self.area = metrics.LiveArea(m.grid, self.truth)  #: the true monitoring area
        self.heat = np.full(self.n, sensing.AMBIENT_C)  #: each UAV's thermometer reading
        self.min_separation_m = math.inf
        self.min_separation_at: tuple[float, int, int] | None = None
        self.va_in_augmentation_s = 0.0  #: seconds with any VA inside the TRUE augmentation map
        self.uav_over_fire_s = 0.0  #: seconds with any UAV above a truly on-fire cell
        self.outside_area_s = 0.0  #: seconds with any UAV outside the operation area
        #: the operation area when it is polygons (else the grid: ``Grid.inside``)
        self._operation = m.operation_area if m.area.operation_polygons else None
        self.airspeed = metrics.AirspeedLog(self.plane.airframe_min_m_s)
        self._nobody_gone = np.zeros(self.n, dtype=np.bool_)
        self._flying = ~self._nobody_gone  #: the UAVs in the mission, for the team step
        self._all = np.arange(self.n)  #: every UAV
        self._obs = [Observation(0.0, p) for p in poses]  #: each brain's, filled every step
        self._warm_up()

    def _make_brains(self, cfg: BrainConfig, poses: list[Pose], team_step: bool) -> None:
        """The brains, on their rows of the team's control state (``team_control``), and
        what the team's call reads beside them."""
        first = own_maps(cfg, self.world.on_fire)
        self.rows = TeamRows(self.n, max(cfg.team, self.n), self.m.grid.shape)
        self.brains = [Brain(i, cfg, first, p, rows=self.rows.row(i)) for i, p in enumerate(poses)]
        self._team_step = team_step and self.brains[0].one_call
        self._constants = self.brains[0].control_constants()  #: every brain's: one config
        self._airspeeds = np.full(self.n, math.nan)  #: the autopilots' (no wind: the poses')
        #: the lowest speed flown in each flight phase (``control.PHASES``) by the team step
        self._lowest = np.full(len(PHASES), math.inf)

    def _warm_up(self) -> None:
        """The engine's own kernels (the states' block, the metrics, the camera, the
        planes) compiled, or loaded from numba's cache, before a run's clock starts: reads
        of the state as it stands, and a step of a copy of one plane."""
        m, p, one = self.m, self.planes, np.zeros(1)
        StateBlock.of_team(0.0, np.zeros(1, np.int64), one, one, one, one, one,
                           np.zeros((1, len(EXTRA))))  # fmt: skip
        self.area.area.covered(self._vas(), m.r_cov_m)
        self.seen.coverage_of(0.0, self.area.area)
        metrics.coverage_efficiency(self.truth.priority, self.footprints)
        metrics.separations(p.east_m, p.north_m, p.alt_m, self._nobody_gone, 1.0)
        width = sensing.footprint_width_m(m.uav.alt_m, m.uav.camera_hfov_rad)
        sensing.footprint_cells(m.grid, float(p.east_m[0]), float(p.north_m[0]), 0.0, width)
        sensing.thermometer(m.grid, self.world.burning, 0.0, 0.0, m.uav.alt_m)
        first = (p.east_m, p.north_m, p.alt_m, p.yaw_rad, p.speed_m_s)
        copy = aircraft.PlaneStates(*(np.array(a[:1]) for a in first))
        aircraft.step(copy, np.zeros(1), np.zeros(1), np.full(1, 0.7), self.plane, 0.1)
        if self._team_step:  # no UAV active: nothing of the team's state changes
            self.rows.step(self._constants, ~self._flying, first, 0.0, self.heat,
                           self._airspeeds, tuple(np.zeros((3, self.n))),
                           self._lowest.copy())  # fmt: skip

    def _plan_losses(self, lost: dict[int, float], plane: str) -> None:
        if any(not 0 <= i < self.n for i in lost):
            raise ValueError(f"lost UAVs {sorted(lost)} not all in 0..{self.n - 1}")
        self.lost, self.lost_plane = lost, plane
        self.lost_hold = plane != "vanish"  #: a lost UAV's plane flies on, in the separations
        self.gone = [False] * self.n  #: per UAV, whether it has left (``lost``)
        self._holds: dict[int, navigator.Circle] = {}  #: lost UAVs' planes in Hold
        #: indices of the UAVs still flying the mission, None while that is all of them
        self.live: npt.NDArray[np.int64] | None = None

    def _watch_maps(self) -> metrics.Disagreement:
        """The fire-representation inaccuracy, fed every change to the truth and to each
        brain's map (their observers)."""
        disagreement = metrics.Disagreement(self.truth.fire, [b.maps.fire for b in self.brains])
        self.truth.observer = disagreement.truth_changed
        for i, brain in enumerate(self.brains):
            brain.maps.observer = functools.partial(disagreement.map_changed, i)
        return disagreement

    def _poses(self) -> list[Pose]:
        """Every plane's pose now (plain floats: one ``tolist`` per array, not per UAV)."""
        s = self.planes
        arrays = (s.east_m, s.north_m, s.alt_m, s.yaw_rad, s.speed_m_s)
        return list(map(Pose._make, zip(*(a.tolist() for a in arrays), strict=True)))

    def _sense(
        self, t: float, i: int, pose: Pose
    ) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.bool_]]:
        m, grid = self.m, self.truth.grid
        width = sensing.footprint_width_m(pose.alt_m, m.uav.camera_hfov_rad)
        ids = sensing.footprint_cells(grid, pose.east_m, pose.north_m, pose.yaw_rad, width)
        self.footprints[i] = ids
        self.seen.saw(t, ids)
        self.heat[i] = sensing.thermometer(
            grid, self.world.burning, pose.east_m, pose.north_m, pose.alt_m
        )
        return ids, sensing.detect(self.world.on_fire, ids)

    def _sample(self, t: float, vas: npt.NDArray[np.float64] | None = None) -> dict[str, float]:
        """The metrics at ``t``; ``vas``: the VAs of the UAVs in the mission, if known."""
        m, area = self.m, self.area.area
        vas = self._vas() if vas is None else vas
        return {
            "t": t,
            "va_coverage": area.covered(vas, m.r_cov_m),
            "uav_coverage": self.seen.coverage_of(t, area),
            "uav_coverage_efficiency": metrics.coverage_efficiency(
                self.truth.priority, self.footprints
            ),
            "conflicts": float(self.conflicts.count),
            "collisions": float(self.collisions.count),
            "fire_inaccuracy": self.disagreement.mean(self.live),
            "fire_cells": float(self.truth.fire_cells),  # the world's (the truth mirrors it)
            "edge_age_s": self.edge_age.sample(t, self.truth, self.seen),
        }  # fmt: skip

    def run(self, progress: Callable[[float], None] | None = None) -> RunResult:
        m, n = self.m, self.n
        cadence = m.cadence
        dt = cadence.dt_s
        steps = round(self.duration_s * m.guidance.control_hz)
        fire_every = m.mission.duration_s / max(1, m.mission.fire_updates)
        sample_every = max(1, round(m.guidance.control_hz))
        next_fire = fire_every
        start_state = self.world.state.copy()
        self.fire_frames = {0: self.truth.fire.copy()}
        series: list[dict[str, float]] = [self._sample(0.0)]
        tracks: dict[str, list] = {"t": [], "uav": [], "va": [], "alt": [], "mode": []}
        wall0 = time.perf_counter()
        for k in range(1, steps + 1):
            t = k * dt
            while t >= next_fire - 1e-9 and self.world.steps < m.mission.fire_updates:
                self.truth.apply(self.world.step())
                next_fire += fire_every
            self._t = t
            if self.lost:
                self._leave(t)
            self._control_step(t, k, cadence)
            aircraft.step(self.planes, *self._commands, self.plane, dt)
            self.airspeed.step(self.planes.speed_m_s, dt)
            self._safety()
            if k % sample_every == 0:
                self._second(t, series, tracks)
                if progress:
                    progress(t)
        wall = time.perf_counter() - wall0
        for phase, lowest in zip(PHASES, self._lowest.tolist(), strict=True):
            if lowest < math.inf:  # the team step's (``_team_control``)
                self.airspeed.see(phase, lowest)
        return RunResult(
            mission=m.name, uavs=n, seed=self.seed, sim_seconds=steps * dt, wall_seconds=wall,
            series=series, tracks={k: np.array(v) for k, v in tracks.items()},
            fire_start=start_state, fire_end=self.world.state.copy(),
            fire_frames=self.fire_frames,
            stats={"min_separation_m": self.min_separation_m,
                   "va_in_augmentation_s": self.va_in_augmentation_s,
                   "uav_over_fire_s": self.uav_over_fire_s,
                   "outside_area_s": self.outside_area_s,
                   "va_reinits": float(sum(b.reinits for b in self.brains)),
                   "uavs_lost": float(sum(self.gone)), **self.edge_age.stats(),
                   **self.airspeed.stats()},
        )  # fmt: skip

    def _second(self, t: float, series: list[dict[str, float]], tracks: dict[str, list]) -> None:
        """Once a simulated second: the metrics' sample, the tracks, the seconds any VA
        spent in the true augmentation map and any UAV over true fire."""
        vas = self.rows.va.copy()  # every brain's VA, in its row
        live_vas = self._vas(vas)
        if self.truth.in_augmentation(live_vas).any():
            self.va_in_augmentation_s += 1.0
        east, north = self.planes.east_m, self.planes.north_m
        if self.live is not None:
            east, north = east[self.live], north[self.live]
        grid = self.truth.grid
        rows, cols = grid.cell_of(east, north)
        inside = grid.inside(rows, cols)
        in_operation = inside if self._operation is None else shapely.contains_xy(
            self._operation, east, north
        )  # fmt: skip
        if not in_operation.all():
            self.outside_area_s += 1.0
        if self.world.on_fire[rows[inside], cols[inside]].any():
            self.uav_over_fire_s += 1.0
        series.append(self._sample(t, live_vas))
        tracks["t"].append(t)
        pos, alt = self.planes.pos, self.planes.alt_m.copy()
        if self.live is not None:  # the tracks of the UAVs gone end where they left
            vas[self.gone] = np.nan
            if not self.lost_hold:  # (a plane in Hold flies on)
                pos[self.gone], alt[self.gone] = np.nan, np.nan
        tracks["uav"].append(pos)
        tracks["va"].append(vas)
        tracks["alt"].append(alt)
        modes = [messages.activity("formation", b.patrolling, b.reserve is not None)
                 for b in self.brains]  # fmt: skip
        if self.live is not None:
            modes = ["lost" if gone else mode for mode, gone in zip(modes, self.gone, strict=True)]
        tracks["mode"].append(modes)
        if is_frame(round(t), round(self.duration_s)):
            self.fire_frames[round(t)] = self.truth.fire.copy()

    def _vas(self, vas: npt.NDArray[np.float64] | None = None) -> npt.NDArray[np.float64]:
        """(L, 2): the VAs of the UAVs still in the mission (of ``vas`` if given, (N, 2))."""
        if vas is None:
            vas = self.rows.va.copy()
        return vas if self.live is None else vas[self.live]

    def _leave(self, t: float) -> None:
        """The UAVs whose ``lost`` time has come leave the mission."""
        gone = [i for i, at in self.lost.items() if t >= at]
        for i in gone:
            del self.lost[i]
            p = self._poses()[i]
            if self.lost_plane == "hold":  # Hold about where it is
                self._holds[i] = navigator.Circle(p.east_m, p.north_m, self.m.uav.loiter_radius_m,
                                                  p.alt_m)  # fmt: skip
            elif self.lost_plane == "return":  # home, climbing to its return altitude
                home_e, home_n, _ = self.m.start_line(self.n)[i]
                alt = max(p.alt_m, failsafe.return_altitude(i, self.m.failsafe_rules(self.n)))
                self._holds[i] = navigator.Circle(home_e, home_n, self.m.uav.loiter_radius_m, alt)
            self.footprints[i] = np.empty(0, np.int64)
            self.gone[i] = True
        if gone:
            self.live = np.flatnonzero(~np.array(self.gone))
            self._flying = ~np.array(self.gone)

    def _control_step(self, t: float, k: int, cadence: Cadence) -> None:
        inbox, sense = self.bus.collect(t), cadence.sense_due(k)
        if self._team_step:
            self._team_control(t, sense, inbox)
        else:
            self._brains_control(t, sense, inbox)
        if cadence.map_due(k):
            for i, brain in enumerate(self.brains):
                if not self.gone[i]:
                    self.bus.publish_map(t, brain.snapshot(t))
        if cadence.state_due(k):
            self.bus.publish_block(t, self._states(t), self.planes.pos)

    def _brains_control(self, t: float, sense: bool, inbox: list[Inbox]) -> None:
        """Each brain's step in turn (``team_step=False``)."""
        commands = [(0.0, 0.0, 0.0)] * self.n  # (roll, pitch, thrust): wings level, no thrust
        conflict_pairs: list[tuple[int, int]] = []
        poses, see = self._poses(), self.airspeed.see
        for i, brain in enumerate(self.brains):
            pose = poses[i]
            if self.gone[i]:
                commands[i] = self._lost_command(i, pose)
                continue
            seen = self._sense(t, i, pose) if sense else None
            out = brain.step(observe(t, pose, inbox[i], self.heat[i], seen, self._obs[i]))
            see(brain.phase, pose.speed_m_s)
            if out.fire_delta is not None:
                self.bus.publish_fire(t, out.fire_delta)
            if out.conflicts:
                conflict_pairs.extend((i, j) for j in out.conflicts)
            command = out.command
            commands[i] = (command.roll_rad, command.pitch_rad, command.thrust)
        self.conflicts.update(conflict_pairs)
        roll, pitch, thrust = np.array(commands, dtype=np.float64).T.copy()
        self._commands = (roll, pitch, thrust)

    def _team_control(self, t: float, sense: bool, inbox: list[Inbox]) -> None:
        """The brains with something to do prepare their steps (``Brain.prepare``), then
        the team's control steps run in one call (``team_control``)."""
        idle = inbox is self.bus.idle  # nothing for anyone
        poses: list[Pose] | None = None
        for i, brain in enumerate(self.brains):
            if self.gone[i]:
                continue
            box = inbox[i]
            if not (sense or brain.prepare_due(t) or (not idle and box.holds_any())):
                continue
            if poses is None:
                poses = self._poses()
            pose = poses[i]
            seen = self._sense(t, i, pose) if sense else None
            delta = brain.prepare(observe(t, pose, box, self.heat[i], seen, self._obs[i]))
            if delta is not None:
                self.bus.publish_fire(t, delta)
        p, rows = self.planes, self.rows
        self._commands = commands = (np.empty(self.n), np.empty(self.n), np.empty(self.n))
        conflicts = rows.step(
            self._constants, self._flying, (p.east_m, p.north_m, p.alt_m, p.yaw_rad, p.speed_m_s),
            t, self.heat, self._airspeeds, commands, self._lowest,
        )  # fmt: skip
        if self._holds:
            poses = self._poses() if poses is None else poses
            for i in self._holds:
                commands[0][i], commands[1][i], commands[2][i] = self._lost_command(i, poses[i])
        if conflicts:
            ids, counts = rows.conflict_ids, rows.conflicts.tolist()
            self.conflicts.update(
                [(i, j) for i, c in enumerate(counts) if c for j in ids[i, :c].tolist()]
            )  # fmt: skip
        elif self.conflicts.active:  # the episodes end
            self.conflicts.update(())

    def _lost_command(self, i: int, pose: Pose) -> tuple[float, float, float]:
        """A lost UAV's plane's (roll, pitch, thrust): wings level and no thrust, or its
        failsafe's (``lost_plane``)."""
        if i not in self._holds:
            return (0.0, 0.0, 0.0)
        self.airspeed.see("failsafe", pose.speed_m_s)
        return navigator.loiter_command(pose, self._holds[i], THRUST_NOMINAL, self.plane)

    def _states(self, t: float) -> StateBlock:
        """The state messages of the UAVs still in the mission at ``t``, as one block (the
        numbers of ``Brain.state``'s)."""
        s, ids = self.planes, self._all if self.live is None else self.live
        extra = np.array([self.brains[i].state_extra() for i in ids.tolist()], dtype=np.float64)
        return StateBlock.of_team(t, ids, s.east_m, s.north_m, s.alt_m, s.yaw_rad, s.speed_m_s,
                                  extra.reshape(len(ids), len(EXTRA)))  # fmt: skip

    def _safety(self) -> None:
        """Collisions (pairs closer than 2 r_s) and the closest approach, every control step,
        in three dimensions: a plane that climbed out of the formation's layer is clear."""
        if self.n < 2:
            return
        p = self.planes
        # gone away: nobody's neighbours (a lost plane in Hold flies on among them)
        excluded = np.array(self.gone) if self.live is not None and not self.lost_hold else (
            self._nobody_gone
        )  # fmt: skip
        d2, i, j, close = metrics.separations(
            p.east_m, p.north_m, p.alt_m, excluded, 2.0 * self.m.uav.safety_radius_m
        )  # fmt: skip
        self.collisions.update(map(tuple, close.tolist()))
        if d2 < self.min_separation_m**2:
            self.min_separation_m = math.sqrt(d2)
            self.min_separation_at = (self._t, i, j)
