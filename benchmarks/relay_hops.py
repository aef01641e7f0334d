"""Fire-delta latency to the ground base directly, through one relay and through two.

    base (peer, listens E0) <- relay-0 (E1) <- relay-1 (E2)
      ^ uav-2 (peer, direct)    ^ uav-1 (client)  ^ uav-0 (client)

Mutual TLS and the team's access rules on every link, as in the field; the relays are
``fmon relay`` processes; all on loopback, so the figures are what the relays add, not
radio latency. Each UAV sends a fire delta of ``--cells`` cells every 0.1 s (the control
period), timestamped; the base records the delay of each. The last line is one JSON object.

    python benchmarks/relay_hops.py [--messages 300] [--cells 20]
"""

from __future__ import annotations

import argparse
import json
import struct
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

from fmon.core import messages
from fmon.ports.credentials import load, make_team
from fmon.ports.zenoh_mesh import Mesh
from fmon.sim.full import free_tcp_port


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--messages", type=int, default=300)
    parser.add_argument("--cells", type=int, default=20)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        team = Path(tmp) / "team"
        make_team(team, 3, days=1.0, relays=2)
        e0, e1, e2 = (f"tls/127.0.0.1:{free_tcp_port()}" for _ in range(3))
        relays: list[subprocess.Popen] = []
        meshes: list[Mesh] = []
        try:
            base = Mesh("b", [], [e0], load(team / "base"))
            meshes.append(base)
            for k, (listen, connect) in enumerate(((e1, e0), (e2, e1))):
                relays.append(subprocess.Popen(
                    [sys.executable, "-m", "fmon", "relay", "--listen", listen, "--connect",
                     connect, "--credentials", str(team / f"relay-{k}")],
                    stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                ))  # fmt: skip
            time.sleep(3.0)  # the relays up and linked
            senders = {
                2: Mesh("b", [e0], [], load(team / "uav-2")),
                1: Mesh("b", [e1], [], load(team / "uav-1"), mode="client"),
                0: Mesh("b", [e2], [], load(team / "uav-0"), mode="client"),
            }
            meshes += senders.values()
            delays: dict[int, list[float]] = {k: [] for k in senders}
            lock = threading.Lock()

            def heard(key: str, payload: bytes) -> None:
                now = time.perf_counter()
                d = messages.decode(payload, messages.FireDelta)
                (sent,) = struct.unpack("d", struct.pack("q", d.seq))  # the send time, bit-cast
                with lock:
                    delays[d.uav].append(now - sent)

            base.subscribe("fire/*", heard)
            time.sleep(2.0)
            cells = list(range(args.cells))
            for _ in range(args.messages):
                for k, mesh in senders.items():
                    (seq,) = struct.unpack("q", struct.pack("d", time.perf_counter()))
                    msg = messages.FireDelta(uav=k, seq=seq, t=0.0, on=cells, off=[])
                    mesh.put(messages.encode(msg), "fire", k)
                time.sleep(0.1)
            time.sleep(1.0)
        finally:
            for m in meshes:
                m.close()
            for p in relays:
                p.terminate()
                p.wait(timeout=15)
    hops = {2: 0, 1: 1, 0: 2}
    out: dict[str, object] = {"messages": args.messages, "cells": args.cells}
    for k, hop in sorted(hops.items(), key=lambda kv: kv[1]):
        ms = np.array(delays[k]) * 1e3
        got = len(ms)
        p50, p99, top = ([*np.percentile(ms, [50, 99]).tolist(), ms.max()]) if got else [0, 0, 0]
        print(f"{hop} relay hop(s): {got}/{args.messages} delivered, p50 {p50:.2f} ms, "
              f"p99 {p99:.2f} ms, max {top:.2f} ms")  # fmt: skip
        out[f"hops_{hop}"] = {"delivered": got, "p50_ms": round(p50, 3), "p99_ms": round(p99, 3),
                              "max_ms": round(float(top), 3)}  # fmt: skip
    print(json.dumps(out))


if __name__ == "__main__":
    main()
