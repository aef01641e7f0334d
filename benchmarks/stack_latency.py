"""The whole stack in real time on this machine: 8 agents + simplane + world + ground base.

Starts the stack on loopback (as ``fmon sim --full`` does) for ``--duration`` mission
seconds at real time, and this process joins the mesh as one more peer. Reports:

- each agent's control period (start to start, wall clock, from its report): p50/p99
  against the nominal 1 / control_hz, and its CPU (user + system) per wall second;
- fire-delta latency over Zenoh: from the moment the brain saw the cells (the delta's
  mission time ``t``) to its arrival here, p50/p99 (same clock: one machine);
- the floor under any process's timing on this machine, measured in the same run
  (``benchmarks/jitter_probe.py``): first, on the idle machine, as many bare 10 Hz asyncio
  sleepers as agents (no MAVSDK, no Zenoh, no brain) side by side, timed exactly as the
  agents' loops, and a spinning process counting the stalls it suffers though it never
  sleeps (a virtual machine's vCPUs held off by the host); then two bare sleepers beside
  the running stack. An agent cannot keep better time than a process that does nothing.

The stack flies twice in one run, side by side: on the secure mesh (throw-away team
credentials, mutual TLS, the access rules; the listening peer is the team's monitor) and on
an open one (plain TCP, no rules), so the cost of the security is measured on the same
machine under the same load. The last line is one JSON object: both runs and the ratios.

- Zenoh traffic: the payload bytes per second of each UAV's keys (fire, state, map) that
  reached the listening peer, per UAV (what each agent adds to every link it is on).

With several ``--uavs`` (``--uavs 4 8 16``) the whole measurement repeats per team size and
the last line also says how CPU per agent and traffic per UAV grow with it.

    python benchmarks/stack_latency.py [--uavs 8 ...] [--duration 300] [--mission exp2_1]
                                       [--modes secure,open]

(The UAVs reach the exp2_1 fire after about two minutes; fire deltas flow from then on.)
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

from fmon.core import messages
from fmon.ports.credentials import MONITOR, load
from fmon.ports.zenoh_mesh import Mesh, wait_for_mission
from fmon.sim.full import FullRunError, Supervisor, start_stack

PROBE = str(Path(__file__).with_name("jitter_probe.py"))


def machine_floor(n: int, seconds: float, out: Path) -> dict[str, object]:
    """Before the stack: ``n`` bare 10 Hz sleepers side by side on the idle machine (the
    same statistic as the agents', worst of ``n`` as for the agents), then the spin probe."""
    paths = [out / f"idle-sleeper-{k}.json" for k in range(n)]
    procs = [subprocess.Popen([sys.executable, PROBE, "sleep", "--duration", str(seconds),
                               "--out", str(path)], stdout=subprocess.DEVNULL)
             for path in paths]  # fmt: skip
    try:
        for proc in procs:
            proc.wait(timeout=seconds + 30)
        spin = json.loads(subprocess.run(
            [sys.executable, PROBE, "spin", "--duration", "10"], capture_output=True,
            check=True, timeout=60).stdout)  # fmt: skip
    finally:
        for proc in procs:
            proc.kill()
    p99 = sorted(json.loads(path.read_text())["p99_ms"] for path in paths)
    return {"idle_sleepers": n, "idle_sleeper_period_p99_ms": p99, "spin": spin}


def coincidence(
    worst: list[list[tuple[float, float]]], probes: list[list[tuple[float, float]]], long_ms: float
) -> dict[str, int]:
    """How many of the agents' long periods end within 50 ms of another agent's long period
    (a common cause: the machine, or a burst of messages to all), and how many within 50 ms
    of a bare sleeper's (the machine: the sleepers have no messages, no work)."""
    events = [(t, k) for k, w in enumerate(worst) for t, ms in w if ms > long_ms]
    bare = [t for w in probes for t, ms in w if ms > long_ms]
    return {
        "long": len(events),
        "shared": sum(any(abs(t - u) < 0.05 and j != k for u, j in events) for t, k in events),
        "with_sleeper": sum(any(abs(t - u) < 0.05 for u in bare) for t, _ in events),
    }


def fly(
    args: argparse.Namespace, out: Path, secure: bool
) -> tuple[dict[str, list[float]], dict[str, int], float]:
    """Run the stack with ``args.uavs`` agents and two bare sleepers beside them: the
    latencies (seconds) of the fire deltas and states a listening peer received, the
    payload bytes it received per kind, and the wall seconds. Agents and sleepers leave
    their reports in ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    sup = Supervisor(out)
    latencies: dict[str, list[float]] = {"fire": [], "state": []}
    traffic: dict[str, int] = {}  #: payload bytes received, per kind of the UAVs' keys
    lock = threading.Lock()
    wall0 = time.monotonic()
    try:
        base, _, stack = start_stack(sup, args.mission, "bench", args.uavs, out / "bench.mcap",
                                  args.duration, secure=secure)  # fmt: skip
        creds = load(stack.team_dir / MONITOR) if stack.team_dir else None
        peer = Mesh("bench", [stack.zenoh], creds=creds)
        announce, _ = wait_for_mission(peer, 10)

        def recorder(kind: str, message: type[messages.FireDelta | messages.UavState]):
            def on_sample(key: str, payload: bytes) -> None:
                now = (time.time() - announce.start_unix_s) * announce.time_scale
                try:
                    sent = messages.decode(payload, message).t
                except messages.MessageError:
                    return
                with lock:
                    latencies[kind].append(now - sent)

            return on_sample

        peer.subscribe("fire/*", recorder("fire", messages.FireDelta))
        peer.subscribe("state/*", recorder("state", messages.UavState))

        def count(key: str, payload: bytes) -> None:
            kind = key.split("/")[2]
            with lock:
                traffic[kind] = traffic.get(kind, 0) + len(payload)

        for kind in ("fire", "state", "map"):
            peer.subscribe(f"{kind}/*", count)
        for k in range(args.uavs):
            sup.start(f"agent-{k}", stack.agent_args(
                k, "--quiet", "--stats", str(out / f"agent-{k}.json")), tier=2)  # fmt: skip
        probe_s = max(10.0, args.duration - 40.0)  # while the agents fly offboard
        for k in range(2):
            sup.start(f"probe-{k}", [sys.executable, PROBE, "sleep", "--duration", str(probe_s),
                                     "--out", str(out / f"probe-{k}.json")], tier=3)  # fmt: skip
        try:
            sup.wait_for_exit(base)
        except FullRunError as err:
            sys.exit(str(err))
        peer.close()
    finally:
        sup.stop_all()
    return latencies, traffic, time.monotonic() - wall0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--uavs", type=int, nargs="+", default=[8])
    parser.add_argument("--duration", type=float, default=300.0)
    parser.add_argument("--mission", default="exp2_1")
    parser.add_argument(
        "--floor-seconds",
        type=float,
        default=60.0,
        help="how long the idle-machine sleepers run before the stack",
    )
    parser.add_argument("--modes", default="secure,open",
                        help="mesh modes to fly, in order: secure, open or both")  # fmt: skip
    args = parser.parse_args()
    modes = [m.strip() for m in args.modes.split(",") if m.strip()]
    if not modes or set(modes) - {"secure", "open"}:
        parser.error("--modes: secure, open or secure,open")
    top = Path(tempfile.mkdtemp(prefix="fmon-stack-"))
    sizes, records = list(args.uavs), {}
    for n in sizes:
        args.uavs, out = n, top / f"{n}uav"
        out.mkdir()
        print(f"=== {n} agents")
        floor = machine_floor(n, args.floor_seconds, out)
        results = {}
        for mode in modes:
            latencies, traffic, wall = fly(args, out / mode, mode == "secure")
            print(f"--- {mode} mesh: {wall:.0f} s wall")
            results[mode] = report(args, out / mode, floor, latencies, traffic, wall)
        record: dict[str, object] = dict(results)
        if len(results) == 2:
            s, o = results["secure"], results["open"]
            record["secure_over_open"] = {
                k: round(s[k] / o[k], 3) if o[k] else None
                for k in ("wall_seconds", "period_p99_ms_worst_agent", "cpu_percent_per_agent",
                          "fire_delta_latency_p50_ms", "fire_delta_latency_p99_ms",
                          "state_latency_p50_ms", "state_latency_p99_ms")
            }  # fmt: skip
        records[n] = record
    if len(sizes) == 1:
        print(json.dumps(records[sizes[0]]))
        return
    first = modes[0]
    growth = {}
    for figure in ("cpu_percent_per_agent", "traffic_bytes_per_s_per_uav"):
        values = [records[n][first][figure] for n in sizes]
        slope = np.polyfit(np.log(sizes), np.log(values), 1)[0]
        growth[figure] = {"by_uavs": dict(zip(map(str, sizes), values, strict=True)),
                          "exponent": round(float(slope), 2)}  # fmt: skip
        print(f"{figure} ({first} mesh): {values} at {sizes} agents, ~ N^{slope:.2f}")
    print(json.dumps({"by_uavs": {str(n): r for n, r in records.items()}, "growth": growth}))


def report(
    args: argparse.Namespace, out: Path, floor: dict, latencies: dict[str, list[float]],
    traffic: dict[str, int], wall: float,
) -> dict[str, object]:  # fmt: skip
    """Print the agents', the mesh's and the sleepers' figures; return them as a dict."""
    reports = [json.loads((out / f"agent-{k}.json").read_text()) for k in range(args.uavs)]
    nominal = reports[0]["control"]["nominal_ms"]
    p99 = [r["control"]["p99_ms"] for r in reports]
    p50 = [r["control"]["p50_ms"] for r in reports]
    cpu = [r["cpu_s"] / wall * 100.0 for r in reports]
    lat = np.array(latencies["fire"] or [np.nan]) * 1e3
    state_lat = np.array(latencies["state"] or [np.nan]) * 1e3
    for r, c in zip(reports, cpu, strict=True):
        ctl = r["control"]
        print(f"agent {r['uav']}: {ctl['steps']} control steps, period p50 {ctl['p50_ms']:.1f} "
              f"p99 {ctl['p99_ms']:.1f} max {ctl['max_ms']:.1f} ms (nominal {nominal:.0f}), "
              f"CPU {c:.1f}% of a core")  # fmt: skip
    print(f"fire deltas received: {len(latencies['fire'])}, "
          f"latency p50 {np.percentile(lat, 50):.2f} ms, "
          f"p99 {np.percentile(lat, 99):.2f} ms; states received: {len(latencies['state'])}, "
          f"latency p50 {np.percentile(state_lat, 50):.2f} ms, "
          f"p99 {np.percentile(state_lat, 99):.2f} ms")  # fmt: skip
    probes = [json.loads((out / f"probe-{k}.json").read_text()) for k in range(2)]
    print("bare 10 Hz sleepers beside them: period p99 "
          f"{', '.join(str(p['p99_ms']) for p in probes)} ms, late wake-up p99 "
          f"{', '.join(str(p['late_p99_ms']) for p in probes)} ms")  # fmt: skip
    print(
        f"idle machine before the stack: {floor['idle_sleepers']} bare sleepers, period p99 "
        f"{floor['idle_sleeper_period_p99_ms']} ms; spinning process: {floor['spin']}"
    )
    shared = coincidence(
        [r["control"]["worst"] for r in reports], [p["worst"] for p in probes], 1.2 * nominal
    )
    print(
        f"long periods (> 1.2 x nominal) among the agents' 20 worst: {shared['long']}; "
        f"ending within 50 ms of another agent's long period: {shared['shared']}, "
        f"of a bare sleeper's: {shared['with_sleeper']}"
    )
    worst = max(p99)
    floor_worst = max(floor["idle_sleeper_period_p99_ms"])
    per_uav = {k: round(v / wall / args.uavs, 1) for k, v in sorted(traffic.items())}
    total = round(sum(traffic.values()) / wall / args.uavs, 1)
    print(f"Zenoh payload per UAV: {total} B/s ({per_uav}); agents' period p99 worst "
          f"{worst:.1f} ms = {worst / floor_worst:.2f} x the idle machine's sleepers' "
          f"{floor_worst:.1f} ms")  # fmt: skip
    return {
        "traffic_bytes_per_s_per_uav": total,
        "traffic_bytes_per_s_per_uav_by_kind": per_uav,
        "period_p99_over_idle_floor": round(worst / floor_worst, 3),
        "uavs": args.uavs, "mission_seconds": args.duration, "wall_seconds": round(wall, 1),
        "nominal_period_ms": nominal,
        "period_p50_ms": round(float(np.median(p50)), 2),
        "period_p99_ms_worst_agent": round(worst, 2),
        "period_p99_within_20pct": bool(worst <= 1.2 * nominal),
        "cpu_percent_per_agent": round(float(np.mean(cpu)), 2),
        "fire_delta_latency_p50_ms": round(float(np.percentile(lat, 50)), 3),
        "fire_delta_latency_p99_ms": round(float(np.percentile(lat, 99)), 3),
        "fire_deltas": len(latencies["fire"]),
        "state_latency_p50_ms": round(float(np.percentile(state_lat, 50)), 3),
        "state_latency_p99_ms": round(float(np.percentile(state_lat, 99)), 3),
        "late_wakeup_p99_ms_worst_agent": max(r["control"]["late_p99_ms"] for r in reports),
        "work_p99_ms_worst_agent": max(r["control"]["work_p99_ms"] for r in reports),
        "gc_max_ms_worst_agent": max(r["gc"]["max_ms"] for r in reports),
        "bare_probe_period_p99_ms": [p["p99_ms"] for p in probes],
        "bare_probe_late_p99_ms": [p["late_p99_ms"] for p in probes],
        "idle_machine_sleeper_period_p99_ms_worst": floor_worst,
        "idle_machine_sleepers_within_20pct": sum(
            p <= 1.2 * nominal for p in floor["idle_sleeper_period_p99_ms"]),
        "agents_within_20pct": sum(p <= 1.2 * nominal for p in p99),
        "idle_machine_stalls_over_20ms_per_s": floor["spin"]["stalls_over_20ms_per_s"],
        "idle_machine_stall_max_ms": floor["spin"]["stall_max_ms"],
        "long_periods_shared_with_another_agent": f"{shared['shared']}/{shared['long']}",
        "long_periods_shared_with_a_bare_sleeper": f"{shared['with_sleeper']}/{shared['long']}",
    }  # fmt: skip


if __name__ == "__main__":
    main()
