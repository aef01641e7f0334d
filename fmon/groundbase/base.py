"""The ground base: issues the mission and the first fire map, watches, records.

It opens a Zenoh peer that listens (the endpoint agents connect to), publishes the
``MissionAnnounce`` on ``fmon/<id>/mission`` and answers queries for it there (an agent
started late still gets it), and records every message under ``fmon/<id>/`` to the mission
log (``groundbase/log.py``) that ``fmon replay`` turns into the offline engine's metrics and
figures. ``Watch`` keeps the latest state of every UAV for the live table.

The first fire map is the mission's fire grown with the mission seed (``fire_spread.
from_mission``): the same fire the world sim starts from, so the digest must match.
"""

from __future__ import annotations

import contextlib
import threading
import time
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import msgspec
import numpy as np
import numpy.typing as npt

from fmon.core import fire_spread, messages, metrics
from fmon.core.admission import Gate
from fmon.core.fire_map import FireMaps
from fmon.core.geo import GeoOrigin
from fmon.groundbase import foxglove
from fmon.groundbase import log as mission_log
from fmon.groundbase.log import MissionLog
from fmon.mission import Mission
from fmon.ports import zenoh_mesh
from fmon.ports.clock import WallClock
from fmon.ports.credentials import Credentials
from fmon.ports.protocols import Clock
from fmon.ports.zenoh_mesh import Mesh, MeshError, decode_mission, kind_of, uav_of

if TYPE_CHECKING:
    from fmon.groundbase.cot import CotFeed


def announcement(
    m: Mission, mission_id: str, seed: int, uavs: int, time_scale: float,
    start_unix_s: float | None = None,
) -> messages.MissionAnnounce:  # fmt: skip
    """The mission message: config, team size, clock and the first (true) fire map."""
    world = fire_spread.initial_fire(m.grid, m.fire_start, np.random.default_rng(seed))
    bits = messages.pack_map(world.on_fire)
    return messages.MissionAnnounce(
        uav=messages.BASE, seq=1, t=0.0, mission_id=mission_id,
        mission=msgspec.msgpack.encode(m), seed=seed, uavs=uavs,
        start_unix_s=time.time() if start_unix_s is None else start_unix_s,
        time_scale=time_scale, fire_bits=bits, digest=messages.bits_digest(bits),
    )  # fmt: skip


def announced(
    records: Iterable[tuple[float, str, bytes]],
) -> tuple[messages.MissionAnnounce, Mission] | None:
    """The first valid mission announcement among a mission log's records, and its
    mission; None if there is none."""
    for _, key, payload in records:
        if kind_of(key) == "mission":
            with contextlib.suppress(messages.MessageError):
                return decode_mission(payload)
    return None


class ResumeError(ValueError):
    """A mission log that cannot be resumed; one line."""


def resumable(log_path: Path) -> tuple[messages.MissionAnnounce, Mission]:
    """The mission a restarted ground base resumes: the announcement its log starts with,
    if that mission has not ended yet (``ResumeError`` otherwise)."""
    try:
        found = announced(mission_log.read(log_path))
    except OSError as err:
        raise ResumeError(f"cannot read the mission log {log_path}: "
                          f"{err.strerror or err}") from None  # fmt: skip
    if found is None:
        raise ResumeError(f"{log_path}: no mission announcement to resume")
    announce, m = found
    t = (time.time() - announce.start_unix_s) * announce.time_scale
    if t >= m.mission.duration_s:
        raise ResumeError(f"{log_path}: mission {announce.mission_id!r} ended "
                          f"{t - m.mission.duration_s:.0f} s ago; nothing to resume")  # fmt: skip
    return announce, m


#: Mission seconds without a state after which a UAV leaves the coverage figures (lost,
#: landed, or its agent dead while its plane flies on): a dead UAV's last VA covers nothing.
#: The table still lists it, with the age of its last state.
SILENT_AFTER_S = 10.0


#: the message type of each key kind the ground base checks (the mission is its own)
#: the kinds whose every record passes the admission checks (all but the announcement)
CHECKED = {kind: t for kind, t in mission_log.TYPES.items() if kind != "mission"}
#: bytes of refused records the mission log keeps (then it counts them only): a flood
#: cannot fill the disk
REFUSED_LOG_QUOTA_BYTES = 1 << 20


def admitted(
    key: str, payload: bytes, grid_shape: tuple[int, int] | None, gate: Gate | None,
    now: float,
) -> msgspec.Struct | None:  # fmt: skip
    """The message of a record of a ``CHECKED`` kind if the ground base may use it: it
    decodes as its key's kind, a whole map fits ``grid_shape``, and ``gate`` admits it at
    mission time ``now``; None otherwise (the live table, monitor and replay all judge so)."""
    kind = kind_of(key)
    try:
        msg = messages.decode(payload, CHECKED[kind])
        if grid_shape is not None and kind in ("truth", "map"):
            messages.unpack_map(msg.bits, grid_shape)  # fits the grid
    except messages.MessageError:
        return None
    if gate is not None and gate.admit(kind, uav_of(key), msg, now) is not None:
        return None
    return msg


@dataclass(slots=True)
class Watch:
    """The latest of everything, for the live table (updated from Zenoh threads).

    With a ``gate`` (and the mission ``clock`` and ``grid_shape`` it judges by) every
    message passes the admission checks of ``core.admission`` and a whole-map payload must
    fit the grid; what fails is counted, never kept."""

    time_scale: float = 1.0  #: mission seconds per wall second
    gate: Gate | None = None
    clock: Clock | None = None
    grid_shape: tuple[int, int] | None = None
    states: dict[int, tuple[float, messages.UavState]] = field(default_factory=dict)
    maps: dict[int, bytes] = field(default_factory=dict)  #: each UAV's latest snapshot bits
    #: the announced first fire: with ``maps``, the fire the team knows (``known_fire``)
    first: npt.NDArray[np.bool_] | None = None
    truth: messages.Truth | None = None
    messages: int = 0
    rejected: int = 0  #: malformed or refused
    lock: threading.Lock = field(default_factory=threading.Lock)
    _area: tuple[int, int, metrics.MonitoringArea] | None = None  #: (fire_updates, cells, area)
    _maps_seen: int = 0  #: snapshots taken, the version of ``known_fire``
    _known: tuple[int, int, metrics.MonitoringArea] | None = None  #: (version, cells, area)

    def see(self, key: str, payload: bytes) -> bool:
        """Take one record off the mesh; whether it was admitted (the mission's own
        announcement and kinds the table does not read count as admitted)."""
        kind = kind_of(key)
        with self.lock:
            self.messages += 1
            if kind not in CHECKED:
                return True
            now = 0.0 if self.clock is None else self.clock.now()
            msg = admitted(key, payload, self.grid_shape, self.gate, now)
            if msg is None:
                self.rejected += 1
                return False
            if kind == "state":
                self.states[msg.uav] = (time.monotonic(), msg)
            elif kind == "map":
                self.maps[msg.uav] = msg.bits
                self._maps_seen += 1
            elif kind == "truth":
                self.truth = msg
            return True

    @property
    def maps_seen(self) -> int:
        """Snapshots taken so far: the version of ``known_fire``."""
        with self.lock:
            return self._maps_seen

    def recent_states(self) -> list[messages.UavState]:
        """The newest state of each UAV heard within ``SILENT_AFTER_S``."""
        recent = time.monotonic() - SILENT_AFTER_S / self.time_scale
        with self.lock:
            return [s for heard, s in sorted(self.states.values(), key=lambda v: v[1].uav)
                    if heard >= recent]  # fmt: skip

    def known_fire(self, first: npt.NDArray[np.bool_] | None = None) -> npt.NDArray[np.bool_]:
        """The fire the team knows: ``first`` (default: the announced map) and every UAV's
        latest snapshot, united -- what a real flight has, without a world sim's truth."""
        first = self.first if first is None else first
        if first is None:
            raise ValueError("no first fire to start the known fire from")
        with self.lock:
            snapshots = list(self.maps.values())
        fire = first.copy()
        for bits in snapshots:
            fire |= messages.unpack_map(bits, first.shape)
        return fire

    def known(self, m: Mission) -> tuple[int, float | None] | None:
        """Fire cells the team knows, and the VA coverage of the UAVs heard lately
        measured against it (None without states); None without the first fire. Rebuilt
        when a snapshot arrived."""
        if self.first is None:
            return None
        version = self.maps_seen
        if self._known is None or self._known[0] != version:
            fire = self.known_fire()
            self._known = (version, int(fire.sum()), _monitoring_area(m, fire))
        _, cells, area = self._known
        return cells, self._va_share(m, area)

    def rows(self, origin: GeoOrigin | None = None) -> list[tuple[str, ...]]:
        """UAV, mode, position (latitude and longitude with ``origin``, else local metres),
        VA, altitude, thrust, age of the last state (s)."""
        now = time.monotonic()
        with self.lock:
            states = sorted(self.states.items())
        rows = []
        for uav, (seen, s) in states:
            where = f"{s.east_m:.0f} {s.north_m:.0f}"
            if origin is not None:
                lat, lon = origin.to_geo(s.east_m, s.north_m)
                where = f"{lat:.5f} {lon:.5f}"
            rows.append((str(uav), s.activity, where, f"{s.va_east_m:.0f} {s.va_north_m:.0f}",
                         f"{s.alt_m:.0f}", f"{s.thrust:.2f}", f"{now - seen:.1f}"))  # fmt: skip
        return rows

    def _truth_area(self, m: Mission) -> tuple[int, metrics.MonitoringArea] | None:
        """Fire cells and monitoring area of the latest truth, rebuilt only when the fire
        changed (the world republishes the same fire every second between its updates)."""
        with self.lock:
            truth = self.truth
        if truth is None:
            return None
        if self._area is None or self._area[0] != truth.fire_updates:
            fire = messages.unpack_map(truth.bits, m.grid.shape)
            self._area = (truth.fire_updates, int(fire.sum()), _monitoring_area(m, fire))
        return self._area[1], self._area[2]

    def fire_cells(self, m: Mission) -> int | None:
        seen = self._truth_area(m)
        return None if seen is None else seen[0]

    def va_coverage(self, m: Mission) -> float | None:
        """VA coverage against the latest truth, when a world sim publishes one, of the
        UAVs heard from within ``SILENT_AFTER_S``."""
        seen = self._truth_area(m)
        return None if seen is None else self._va_share(m, seen[1])

    def _va_share(self, m: Mission, area: metrics.MonitoringArea) -> float | None:
        """The share of ``area`` the VAs of the UAVs heard lately cover (None: none)."""
        states = self.recent_states()
        if not states:
            return None
        vas = np.array([[s.va_east_m, s.va_north_m] for s in states])
        return area.covered(vas, m.r_cov_m)


def _monitoring_area(m: Mission, fire: npt.NDArray[np.bool_]) -> metrics.MonitoringArea:
    return metrics.LiveArea(m.grid, FireMaps(m.grid, m.map_radii, fire)).area


class GroundBase:
    """A running ground base: ``with GroundBase(...) as base: ...``."""

    def __init__(
        self, m: Mission, mission_id: str, seed: int, uavs: int, listen: str, log_path: Path,
        time_scale: float = 1.0, creds: Credentials | None = None,
        duration_s: float | None = None, *, resume: messages.MissionAnnounce | None = None,
        replace_log: bool = False, cot_url: str | None = None,
    ) -> None:  # fmt: skip
        """``duration_s`` overrides the mission's length in what is announced
        (``Mission.cut_to``): the agents, the world and the planes all end the mission
        then. The log must not be an existing file (``FileExistsError``; a device such as
        a pipe is written to) unless ``replace_log``; with
        ``resume`` (the announcement of a mission in flight, ``resumable``) the ground base
        announces it again, with its clock, and appends to its log. ``cot_url``: send the
        team's picture to TAK clients there (``groundbase.cot``; ``CotUrlError``)."""
        if duration_s is not None:
            m = m.cut_to(duration_s)
        self.m = m
        self.cot: CotFeed | None = None  #: the TAK picture, with ``cot_url``
        if resume is not None:
            self.announce = resume
            uavs, time_scale = resume.uavs, resume.time_scale
        else:
            self.announce = announcement(m, mission_id, seed, uavs, time_scale)
        self.payload = messages.encode(self.announce)
        if creds is not None and uavs > creds.team:
            raise MeshError(f"the credentials are for a team of {creds.team}, not {uavs}")
        self.mesh = Mesh(mission_id, listen=[listen], creds=creds)
        try:
            if resume is None and not replace_log and Path(log_path).is_file():
                raise FileExistsError(log_path)  # another mission's log: never appended to
            first = messages.unpack_map(self.announce.fire_bits, m.grid.shape)
            view = foxglove.derive_for(m, first, self.announce.start_unix_s, time_scale)
            self.log = MissionLog(log_path, "wb" if replace_log else "ab", view)
        except OSError:
            self.mesh.close()
            raise
        clock = WallClock(self.announce.start_unix_s, time_scale)
        self.watch = Watch(
            time_scale,
            Gate(m.admission(uavs)),
            clock,
            m.grid.shape,
            first=messages.unpack_map(self.announce.fire_bits, m.grid.shape),
        )
        self.refused_bytes = 0  #: of refused records written to the log
        self.unlogged = 0  #: refused records past the quota, counted only

        own = zenoh_mesh.key(mission_id, "mission")

        def log_one(k: str, payload: bytes) -> None:
            admitted = self.watch.see(k, payload)
            if not admitted:
                if self.refused_bytes + len(payload) > REFUSED_LOG_QUOTA_BYTES:
                    self.unlogged += 1
                    return
                self.refused_bytes += len(payload)
            self.log.write(time.time(), k, payload, view=admitted)

        def record(k: str, payload: bytes) -> None:
            if not (k == own and payload == self.payload):  # ours, back from the mesh
                log_one(k, payload)

        # the log starts with the announcement, whenever the mesh hands it back (a base
        # stopped at once, on a loaded machine, had logged nothing to resume from)
        log_one(own, self.payload)
        self.mesh.subscribe("**", record)
        self.mesh.serve("mission", lambda: self.payload)
        self.mesh.put(self.payload, "mission")
        if cot_url is not None:
            try:
                self.cot = self._tak_feed(cot_url, mission_id)
            except (ValueError, OSError):
                self.close()
                raise

    def _tak_feed(self, url: str, mission_id: str) -> CotFeed:
        """The team's picture to TAK clients at ``url``: the UAVs heard lately and the
        fire the team knows."""
        from fmon.groundbase.cot import CotFeed  # pytak: only for a ground base that sends

        watch = self.watch
        return CotFeed(url, self.m, mission_id, lambda: (watch.recent_states(), watch.known_fire()))

    def mission_time(self) -> float:
        return (time.time() - self.announce.start_unix_s) * self.announce.time_scale

    def close(self) -> None:
        if self.cot is not None:
            self.cot.close()
        self.mesh.close()
        self.log.close()

    def __enter__(self) -> GroundBase:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
