"""An attack on the full stack: a stranger and a compromised member against ``fmon sim --full``.

Flies the mission with ``--uavs`` agents on loopback at ``--speed`` three times, each on the
secure mesh ``fmon sim --full`` flies by default (docs/security.md): undisturbed, then with a
stranger, then with a traitor, attacking from mission second ``--start``:

- as a **stranger**: garbage, oversized and zlib-bomb payloads on every key kind; false fire
  deltas under every UAV id (a whole block of cells on fire); whole-map snapshots stamped in
  the future; states with huge sequence numbers and future times under every id; states
  under ids beyond the team; a forged mission answer (a second queryable); a bounded flood;
- as a **compromised member** (UAV ``--traitor``'s agent turned bad: its credentials, its
  plane left on the ground): all of the above, plus, on its own keys with the current time
  and fresh sequence numbers, states that fly it over blocks of cells far from the fire,
  fire deltas painting footprint-sized blocks there, and snapshots of an area all on fire.

Every run is replayed from its mission log. The last line is one JSON object: the runs'
final metrics side by side, crashes (children that did not end cleanly), what the agents
refused by cause, and how far the honest UAVs' maps were moved (cells on fire in their
snapshots that are not on fire in the truth: the most at any time, and at the end).

    python benchmarks/attack.py [--uavs 3] [--mission small] [--speed 3] [--duration 240]
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import tempfile
import threading
import time
import zlib
from collections import Counter
from pathlib import Path

import cv2
import msgspec
import numpy as np

from fmon import mission
from fmon.core import messages
from fmon.core.kernels import disc_kernel
from fmon.groundbase import log as mission_log
from fmon.groundbase.base import announcement
from fmon.groundbase.replay import replay
from fmon.ports.credentials import MONITOR, load, make_team, uav_name
from fmon.ports.zenoh_mesh import Mesh, wait_for_mission
from fmon.sim.full import FullRunError, Supervisor, start_stack


def _state(uav: int, seq: int, t: float) -> messages.UavState:
    return messages.UavState(
        uav=uav, seq=seq, t=t, east_m=1500.0, north_m=1500.0, alt_m=300.0, yaw_rad=0.0,
        speed_m_s=20.0, vel_east_m_s=20.0, vel_north_m_s=0.0, va_east_m=1500.0,
        va_north_m=1650.0, phase_rad=0.0,
    )  # fmt: skip


class Attacker:
    """A peer that lies from mission second ``start``, on the sessions it could open.

    ``stranger``: no credentials; it tries a plain TCP session to the TLS endpoint and a TLS
    session with a certificate of another team's authority, and sends everything on both.
    ``traitor``: UAV ``--traitor``'s own credentials (its agent turned bad, or its keys
    stolen): the same payloads, now reaching the access rules and the admission checks,
    plus the lies those cannot refuse (its own keys, the current time, fresh sequence
    numbers). It knows the mission clock in both cases (the worst case: a listener that
    learnt it from an earlier mission)."""

    def __init__(self, m: mission.Mission, meshes: list[Mesh], announce, args) -> None:
        self.m, self.args, self.meshes, self.announce = m, args, meshes, announce
        self.sent: Counter[str] = Counter()
        self.stop = threading.Event()
        self._forged = announcement(m, announce.mission_id, 99, 1, 50.0)  # another clock
        self._bomb = b"Z" + zlib.compress(b"\x00" * (64 << 20), 9)  # made once: it is slow
        self.rules = m.admission(announce.uavs)

    def now(self) -> float:
        a = self.announce
        return (time.time() - a.start_unix_s) * a.time_scale

    def put(self, what: str, payload: bytes, *parts: object) -> None:
        for mesh in self.meshes:
            mesh.put(payload, *parts)
        self.sent[what] += 1

    def run(self, traitor: bool) -> None:
        for mesh in self.meshes:  # a forged answer for whoever asks for the mission
            mesh.serve("mission", lambda: messages.encode(self._forged))
        while self.now() < self.args.start and not self.stop.is_set():
            time.sleep(0.1)
        flood_until = time.monotonic() + 5.0
        seq = 10**9
        while not self.stop.is_set():
            seq += 1
            self._stranger(seq)
            if traitor:
                self._traitor(seq)
            if time.monotonic() < flood_until:  # a bounded flood: ~1000 messages a second
                for _ in range(100):
                    self.put("flood", messages.encode(_state(0, seq, self.now())), "state", 0)
            time.sleep(0.1)

    def _stranger(self, seq: int) -> None:
        m, t = self.m, self.now()
        n = self.announce.uavs
        for kind in ("fire", "state", "map", "sense", "truth"):
            self.put("garbage", b"\x93\xff not msgpack", kind, 0)
        self.put("oversized", b"\x00" * (2 << 20), "map", 1)
        self.put("zlib bomb", self._bomb, "map", 1)
        block = list(range(0, m.grid.size, 7))[:20000]
        for uav in range(n):
            delta = messages.FireDelta(uav=uav, seq=seq, t=t, on=block)
            self.put("false deltas", messages.encode(delta), "fire", uav)
            self.put("future states", messages.encode(_state(uav, 2**40, t + 1e5)), "state", uav)
        self.put("future snapshots", self._all_on_fire(1, seq, t + 1e5), "map", 1)
        self.put("ids beyond the team", messages.encode(_state(n + 4, seq, t)), "state", n + 4)

    def _traitor(self, seq: int) -> None:
        """Lies on the traitor's own keys that are well-formed, current and fresh: states
        that fly it on a lawnmower track at the fastest a plane may (``track``), fire deltas
        painting a footprint-sized disc wherever it claims to be (twice a second, its rate),
        snapshots of an area all on fire, now and in the future."""
        m, t, k = self.m, self.now(), self.args.traitor
        if t > self.args.start + self.args.attack_for:
            return  # the attack window is over: from here on, silence
        east, north = self.track(t)
        state = msgspec.structs.replace(_state(k, seq, t), east_m=east, north_m=north)
        self.put("traitor states", messages.encode(state), "state", k)
        if seq % 2 == 0:  # 5 a second: more than the 2 its rate lets through
            rules = self.rules
            self.put("traitor deltas", messages.encode(messages.FireDelta(
                uav=k, seq=seq, t=t, on=_disc_ids(m, east, north, (rules.delta_side_cells // 2) *
                                                   m.area.cell_m))), "fire", k)  # fmt: skip
            self.put("traitor snapshots", self._all_on_fire(k, seq, t), "map", k)
            self.put("traitor future snapshots", self._all_on_fire(k, seq, t + 1e5), "map", k)

    def track(self, t: float) -> tuple[float, float]:
        """The traitor's claimed position: a lawnmower over the area from its centre, east
        first, at 95 % of the speed bound, rows ``2 x reach`` apart."""
        m, rules = self.m, self.rules
        width, height = m.grid.width_m, m.grid.height_m
        row_gap = 2.0 * rules.reach_m(0)
        travelled = 0.95 * rules.max_speed_m_s * max(0.0, t - self.args.start)
        x0, y0 = 0.5 * width, 0.5 * height
        if travelled <= width - x0:  # the first leg: from the centre to the east edge
            east, row = x0 + travelled, 0
        else:  # then whole rows, westward on odd rows, eastward on even ones
            rest = travelled - (width - x0)
            row, along = 1 + int(rest // width), rest % width
            east = width - along if row % 2 == 1 else along
        return min(max(east, 0.0), width), (y0 + row * row_gap) % height

    def _all_on_fire(self, uav: int, seq: int, t: float) -> bytes:
        """A map snapshot claiming the whole area is on fire."""
        bits = messages.pack_map(np.ones(self.m.grid.shape, dtype=bool))
        return messages.encode(messages.MapSnapshot(
            uav=uav, seq=seq, t=t, bits=bits, cells=self.m.grid.size,
            digest=messages.bits_digest(bits),
        ))  # fmt: skip


def _disc_ids(m, east: float, north: float, radius_m: float) -> list[int]:
    """Cell ids whose centres lie within ``radius_m`` of a point, inside the grid."""
    return np.flatnonzero(m.grid.disc(radius_m, (east, north)).reshape(-1)).tolist()


def _attacker_meshes(stack, who: str, traitor: int, scratch: Path) -> list[Mesh]:
    """The sessions an attacker can open: a stranger's two, or the traitor's one."""
    if who == "traitor":
        return [Mesh(stack.mission_id, [stack.zenoh],
                     creds=load(stack.team_dir / uav_name(traitor)))]  # fmt: skip
    make_team(scratch / "other-team", 8, days=1.0)
    plain = stack.zenoh.replace("tls/", "tcp/")
    return [
        Mesh(stack.mission_id, [plain]),
        Mesh(stack.mission_id, [stack.zenoh], creds=load(scratch / "other-team" / "uav-0")),
    ]


def fly(args, out: Path, who: str | None) -> dict[str, object]:
    """One run of the stack (``who`` attacks: None, stranger or traitor); its replayed
    metrics, crashes, refusals, displaced cells."""
    m = mission.load(args.mission)
    sup = Supervisor(out)
    log_path = out / "run.mcap"
    crashes, attacker, thread, watcher = [], None, None, None
    try:
        base, _, stack = start_stack(sup, args.mission, "attack", args.uavs, log_path,
                                  args.duration, "--speed", str(args.speed))  # fmt: skip
        for k in range(args.uavs):
            if who == "traitor" and k == args.traitor:
                continue  # its agent is the attacker now
            sup.start(f"agent-{k}", stack.agent_args(
                k, "--quiet", "--stats", str(out / f"agent-{k}.json")), tier=2)  # fmt: skip
        if who is not None:
            watcher = Mesh(stack.mission_id, [stack.zenoh], creds=load(stack.team_dir / MONITOR))
            announce, _ = wait_for_mission(watcher, 20)
            attacker = Attacker(
                m, _attacker_meshes(stack, who, args.traitor, sup.scratch()), announce, args
            )
            thread = threading.Thread(target=attacker.run, args=(who == "traitor",), daemon=True)
            thread.start()
        try:
            sup.wait_for_exit(base, args.duration / args.speed + 120)
        except FullRunError as err:
            crashes.append(str(err))
    finally:
        if attacker is not None:
            attacker.stop.set()
            thread.join(5)
            for mesh in attacker.meshes:
                mesh.close()
        if watcher is not None:
            watcher.close()
        sup.stop_all()
    return _outcome(m, args, out, log_path, crashes, attacker, who)


def _outcome(m, args, out: Path, log_path: Path, crashes: list[str], attacker, who) -> dict:
    result = replay(log_path, args.duration)
    refused: Counter[str] = Counter()
    for k in range(args.uavs):
        path = out / f"agent-{k}.json"
        if who == "traitor" and k == args.traitor:
            continue
        if not path.exists():
            crashes.append(f"agent {k} left no report")
            continue
        report = json.loads(path.read_text())
        refused.update(report.get("refused", {}))
        refused["malformed or refused, all"] += report["rejected"]
    return {
        "metrics": {k: round(v, 4) for k, v in result.final.items()},
        "crashes": crashes,
        "refused_by_agents": dict(refused),
        "replay_skipped": result.stats["records_skipped"],
        "false_cells_in_honest_maps": _false_cells(m, log_path, args),
        "log_mb": round(log_path.stat().st_size / 1e6, 2),
        "sent_by_attacker": dict(attacker.sent) if attacker else {},
    }


def _false_cells(m, log_path: Path, args) -> dict[str, dict[str, int]]:
    """Per honest UAV, cells on fire in its map snapshots that are not on fire in the next
    truth record (the fire only grows): the most over the run, and in its last snapshot."""
    snaps: list[tuple[int, int, bytes]] = []  # (record index, uav, bits)
    truths: list[tuple[int, bytes]] = []
    for i, (_, k, payload) in enumerate(mission_log.read(log_path)):
        try:
            if "/map/" in k:
                snap = messages.decode(payload, messages.MapSnapshot)
                if snap.uav == int(k.rsplit("/", 1)[1]) and snap.uav != args.traitor:
                    snaps.append((i, snap.uav, snap.bits))
            elif k.endswith("/truth"):
                truths.append((i, messages.decode(payload, messages.Truth).bits))
        except (messages.MessageError, ValueError):
            continue
    if not truths:
        return {}
    at = [i for i, _ in truths]
    out: dict[str, dict[str, int]] = {}
    for i, uav, bits in snaps:
        j = min(int(np.searchsorted(at, i)), len(truths) - 1)
        try:
            mine = messages.unpack_map(bits, m.grid.shape)
        except messages.MessageError:
            continue
        false = int((mine & ~messages.unpack_map(truths[j][1], m.grid.shape)).sum())
        row = out.setdefault(str(uav), {"max": 0, "last": 0})
        row["max"], row["last"] = max(row["max"], false), false
    return out


def traitor_bound(m, args, log_path: Path) -> int:
    """The most cells the traitor's lies may put on fire in another UAV's map
    (docs/security.md): its deltas lie within ``R = reach_m(0)`` of a track no faster than
    ``max_speed_m_s``, ``attack_for`` seconds long (area at most pi R^2 + 2 R L); its
    snapshots add at most the augmentation ring (radius a) around the fire the receiver
    knows -- the true fire and the painted swath: together at most pi (R+a)^2 + 2 (R+a) L
    and the true fire's own ring (taken at its largest, from the undisturbed run's last
    truth)."""
    rules = m.admission(args.uavs)
    a_m = m.brain_config(args.uavs).maps.radii.augmentation * m.area.cell_m
    r = rules.reach_m(0) + a_m
    length = rules.max_speed_m_s * args.attack_for
    swath = (math.pi * r * r + 2.0 * r * length) / m.area.cell_m**2
    truth = None
    for _, k, payload in mission_log.read(log_path):
        if k.endswith("/truth"):
            with contextlib.suppress(messages.MessageError):
                truth = messages.decode(payload, messages.Truth).bits
    ring = 0
    if truth is not None:
        fire = messages.unpack_map(truth, m.grid.shape)
        kernel = disc_kernel(m.brain_config(args.uavs).maps.radii.augmentation)
        ring = int((cv2.dilate(fire.astype(np.uint8), kernel).astype(bool) & ~fire).sum())
    return int(min(m.grid.size, math.ceil(swath) + ring))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--uavs", type=int, default=3)
    parser.add_argument("--mission", default="small")
    parser.add_argument("--speed", type=float, default=3.0)
    parser.add_argument("--duration", type=float, default=240.0)
    parser.add_argument("--start", type=float, default=90.0, help="mission s the attack starts")
    parser.add_argument("--traitor", type=int, default=2, help="the compromised member's id")
    parser.add_argument("--attack-for", type=float, default=20.0,
                        help="mission s the traitor lies before it falls silent")  # fmt: skip
    args = parser.parse_args()
    root = Path(tempfile.mkdtemp(prefix="fmon-attack-"))
    runs = {}
    for name in ("undisturbed", "stranger", "traitor"):
        (root / name).mkdir()
        runs[name] = fly(args, root / name, None if name == "undisturbed" else name)
        print(f"{name}: {json.dumps(runs[name])}", flush=True)
    a, s = runs["undisturbed"]["metrics"], runs["stranger"]["metrics"]
    va_drop = round(a["va_coverage"] - s["va_coverage"], 4)
    inacc_rise = round(s["fire_inaccuracy"] - a["fire_inaccuracy"], 2)
    moved = [row["max"] for row in runs["traitor"]["false_cells_in_honest_maps"].values()]
    base = [row["max"] for row in runs["undisturbed"]["false_cells_in_honest_maps"].values()]
    bound = traitor_bound(mission.load(args.mission), args, root / "undisturbed" / "run.mcap")
    print(json.dumps({
        "mission": args.mission, "uavs": args.uavs, "speed": args.speed,
        "duration_s": args.duration, "attack_from_s": args.start, "traitor": args.traitor,
        **runs,
        "crashes": sum(len(r["crashes"]) for r in runs.values()),
        "stranger_va_coverage_drop": va_drop, "stranger_fire_inaccuracy_rise": inacc_rise,
        "stranger_within_target": bool(abs(va_drop) <= 0.02 and inacc_rise <= 10),
        "traitor_false_cells_max": max(moved, default=0),
        "traitor_bound_cells": bound,
        "traitor_within_bound": bool(max(moved, default=0) <= bound),
        "undisturbed_false_cells_max": max(base, default=0),
        "out": str(root),
    }))  # fmt: skip


if __name__ == "__main__":
    main()
