"""The whole stack in real time on this machine: 8 agents + simplane + world + ground base.

Starts the stack on loopback (as ``fmon sim --full`` does) for ``--duration`` mission
seconds at real time, and this process joins the mesh as one more peer. Reports:

- each agent's control period (start to start, wall clock, from its report): p50/p99
  against the nominal 1 / control_hz, and its CPU (user + system) per wall second;
- fire-delta latency over Zenoh: from the moment the brain saw the cells (the delta's
  mission time ``t``) to its arrival here, p50/p99 (same clock: one machine);
- side by side, the machine's own scheduling jitter: two bare asyncio processes that only
  sleep to a 10 Hz schedule (no MAVSDK, no Zenoh, no brain) report their late wake-ups
  over the same minutes. If they are as late as the agents, the jitter is the shared
  machine's, not the agent's.

The last line is one JSON object.

    python benchmarks/stack_latency.py [--uavs 8] [--duration 300] [--mission exp2_1]

(The UAVs reach the exp2_1 fire after about two minutes; fire deltas flow from then on.)
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

from fmon import messages
from fmon.agent.mesh import Mesh, wait_for_mission
from fmon.sim.full import FullRunError, Supervisor, start_stack

PROBE = """
import asyncio, json, sys, time
async def main(duration, out):
    loop = asyncio.get_running_loop()
    wake = loop.time()
    end, late = wake + duration, []
    while loop.time() < end:
        late.append(loop.time() - wake)
        wake += 0.1
        await asyncio.sleep(max(0.0, wake - loop.time()))
    late.sort()
    with open(out, "w") as f:
        json.dump({"late_p99_ms": late[int(0.99 * (len(late) - 1))] * 1e3}, f)
asyncio.run(main(float(sys.argv[1]), sys.argv[2]))
"""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--uavs", type=int, default=8)
    parser.add_argument("--duration", type=float, default=300.0)
    parser.add_argument("--mission", default="exp2_1")
    args = parser.parse_args()
    out = Path(tempfile.mkdtemp(prefix="fmon-stack-"))
    sup = Supervisor(out)
    latencies: dict[str, list[float]] = {"fire": [], "state": []}
    lock = threading.Lock()
    wall0 = time.monotonic()
    try:
        base, _, stack = start_stack(sup, args.mission, "bench", args.uavs, out / "bench.fmonlog",
                                  args.duration)  # fmt: skip
        peer = Mesh("bench", [stack.zenoh])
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
        for k in range(args.uavs):
            sup.start(f"agent-{k}", stack.agent_args(
                k, "--quiet", "--stats", str(out / f"agent-{k}.json")), tier=2)  # fmt: skip
        probe_s = max(10.0, args.duration - 40.0)  # while the agents fly offboard
        for k in range(2):
            sup.start(f"probe-{k}", [sys.executable, "-c", PROBE, str(probe_s),
                                     str(out / f"probe-{k}.json")], tier=3)  # fmt: skip
        try:
            sup.wait_for_exit(base)
        except FullRunError as err:
            sys.exit(str(err))
        peer.close()
    finally:
        sup.stop_all()
    wall = time.monotonic() - wall0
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
    probes = [json.loads((out / f"probe-{k}.json").read_text())["late_p99_ms"] for k in range(2)]
    print(f"bare asyncio probes beside them: late wake-up p99 "
          f"{', '.join(f'{p:.1f}' for p in probes)} ms")  # fmt: skip
    worst = max(p99)
    print(json.dumps({
        "uavs": args.uavs, "mission_seconds": args.duration, "nominal_period_ms": nominal,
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
        "bare_probe_late_p99_ms": [round(p, 2) for p in probes],
    }))  # fmt: skip


if __name__ == "__main__":
    main()
