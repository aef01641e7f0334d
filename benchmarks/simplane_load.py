"""CPU per plane of ``fmon simplane`` when 8 and 32 planes stream at PX4 rates.

Each size runs ``fmon simplane --uavs N --duration D`` (real time) as a child process; this
process listens on every plane's port on 127.0.0.1 and counts what arrives, so the figures
include sending to a real listener. CPU is the child's user + system time
(``getrusage(RUSAGE_CHILDREN)``) over its wall time; "steady" subtracts a 0.1 s run of the
same size (start-up: imports, sockets), measured side by side. The last line is one JSON
object.

    python benchmarks/simplane_load.py [--duration 20] [--sizes 8 32]
"""

from __future__ import annotations

import argparse
import json
import resource
import select
import socket
import subprocess
import sys
import time

from fmon.sim.full import free_udp_range


def listen(n: int) -> tuple[int, list[socket.socket]]:
    """Bind n consecutive free UDP ports on loopback; return the base and the sockets."""
    base = free_udp_range(n)
    socks = []
    for k in range(n):
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.bind(("127.0.0.1", base + k))
        s.setblocking(False)
        socks.append(s)
    return base, socks


def measure(n: int, duration: float) -> dict[str, float]:
    base, socks = listen(n)
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    wall = time.monotonic()
    proc = subprocess.Popen(
        [sys.executable, "-m", "fmon", "simplane", "--uavs", str(n), "--mission", "exp2_1",
         "--base-port", str(base), "--duration", str(duration), "--quiet"],
        stdout=subprocess.DEVNULL,
    )  # fmt: skip
    received = 0
    try:
        while proc.poll() is None:
            readable, _, _ = select.select(socks, [], [], 0.2)
            for s in readable:
                while True:
                    try:
                        s.recv(65535)
                        received += 1
                    except BlockingIOError:
                        break
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.wait(timeout=10)
        for s in socks:
            s.close()
    wall = time.monotonic() - wall
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return {
        "planes": n,
        "wall_s": round(wall, 2),
        "cpu_s": round(cpu, 2),
        "cpu_percent_per_plane": round(100.0 * cpu / wall / n, 2),
        "messages_per_plane_s": round(received / duration / n, 1),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=20.0)
    parser.add_argument("--sizes", type=int, nargs="*", default=[8, 32])
    args = parser.parse_args()
    figures: dict[str, object] = {}
    for n in args.sizes:
        start = measure(n, 0.1)
        r = measure(n, args.duration)
        steady = (r["cpu_s"] - start["cpu_s"]) / (r["wall_s"] - start["wall_s"]) / n * 100.0
        r["steady_cpu_percent_per_plane"] = round(steady, 2)
        print(f"{n:3d} planes, {args.duration:g} s: CPU {r['cpu_s']:.1f} s of {r['wall_s']:.1f} s "
              f"wall = {r['cpu_percent_per_plane']:.2f}% of a core per plane, "
              f"steady {steady:.2f}% (start-up {start['cpu_s']:.1f} s CPU), "
              f"{r['messages_per_plane_s']:.0f} messages per plane per second")  # fmt: skip
        figures[f"steady_cpu_percent_per_plane_{n}"] = r["steady_cpu_percent_per_plane"]
        figures[f"cpu_percent_per_plane_{n}"] = r["cpu_percent_per_plane"]
        figures[f"messages_per_plane_s_{n}"] = r["messages_per_plane_s"]
    print(json.dumps(figures))


if __name__ == "__main__":
    main()
