"""A team beyond one radio's range (docs/relays.md): agents reach the ground base through
``fmon relay`` processes (Zenoh routers) rather than a flat peer mesh, with the team's
credentials and access rules at every hop; on loopback, with separate relay processes.

    base (peer, listens E0) <- relay-0 (listens E1) <- relay-1 (listens E2)
                                 ^ uav-1 (client)        ^ uav-0 (client)

UAV 0's messages cross two relays to the base, UAV 1's one; each hears the other's.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from conftest import Heard, fast_fire_mission, free_udp_base, run_fmon, start_secure_base

from fmon.core import messages
from fmon.ports.credentials import load
from fmon.ports.zenoh_mesh import Mesh, MeshError, access_control, kind_of
from fmon.sim.full import FMON, Supervisor, free_tcp_port

pytestmark = pytest.mark.integration


def _start_relays(sup: Supervisor, team: Path, base: str) -> tuple[str, str]:
    """relay-0 connected to the base at ``base``, relay-1 to relay-0 (each waited for);
    the endpoints they listen on."""
    e1, e2 = (f"tls/127.0.0.1:{free_tcp_port()}" for _ in range(2))
    for k, (listen, connect) in enumerate(((e1, base), (e2, e1))):
        relay = sup.start(f"relay-{k}", [
            *FMON, "relay", "--listen", listen, "--connect", connect,
            "--credentials", str(team / f"relay-{k}"),
        ], tier=1)  # fmt: skip
        sup.wait_for_line(relay, "routing on", 30)
    return e1, e2


@pytest.fixture
def chain(team: Path, tmp_path: Path) -> Iterator[dict[str, Mesh]]:
    """The base, two relays in a chain, and a UAV client on each relay; all closed after."""
    e0 = f"tls/127.0.0.1:{free_tcp_port()}"
    opened: list[Mesh] = []
    sup = Supervisor(tmp_path)
    try:
        base = Mesh("r", [], [e0], load(team / "base"))
        opened.append(base)
        e1, e2 = _start_relays(sup, team, e0)
        uav0 = Mesh("r", [e2], [], load(team / "uav-0"), mode="client")
        uav1 = Mesh("r", [e1], [], load(team / "uav-1"), mode="client")
        monitor = Mesh("r", [e2], [], load(team / "monitor"))  # a peer on the far relay
        opened += [uav0, uav1, monitor]
        yield {"base": base, "uav-0": uav0, "uav-1": uav1, "monitor": monitor}
    finally:
        for m in opened:
            m.close()
        sup.stop_all()


def _delta(uav: int, seq: int, cell: int) -> bytes:
    return messages.encode(messages.FireDelta(uav=uav, seq=seq, t=float(seq), on=[cell], off=[]))


def test_fire_deltas_cross_one_and_two_relays_both_ways(chain: dict[str, Mesh]) -> None:
    heard = {name: Heard() for name in chain}
    for name, mesh in chain.items():
        mesh.subscribe("**", heard[name])
    time.sleep(1.5)  # the routers' link state and the subscriptions spread
    a, b = _delta(0, 1, 101), _delta(1, 1, 202)
    deadline = time.monotonic() + 20
    # the first puts may race the routes still forming: repeat until both are through
    while not (a in heard["base"].payloads() and b in heard["base"].payloads()):
        assert time.monotonic() < deadline, heard["base"].items
        chain["uav-0"].put(a, "fire", 0)
        chain["uav-1"].put(b, "fire", 1)
        time.sleep(0.3)
    heard["uav-1"].wait_for(a)  # UAV 0 -> relay-1 -> relay-0 -> UAV 1
    heard["uav-0"].wait_for(b)  # and back
    heard["monitor"].wait_for(b)  # a peer on a relay hears the team too
    mission = messages.encode(messages.FireDelta(uav=messages.BASE, seq=9, t=9.0, on=[], off=[]))
    chain["base"].put(mission, "mission")
    heard["uav-0"].wait_for(mission)  # the base's word crosses both relays outwards


def test_a_relay_keeps_each_uav_to_its_own_keys(chain: dict[str, Mesh]) -> None:
    """A UAV speaking as another is refused where it comes in (its relay), so a relay's
    right to forward anything is not a way round the rules."""
    heard = Heard()
    chain["base"].subscribe("**", heard)
    time.sleep(1.5)
    forged, honest = b"uav0 as uav1", b"uav0 fire"
    deadline = time.monotonic() + 20
    while honest not in heard.payloads():
        assert time.monotonic() < deadline, heard.items
        chain["uav-0"].put(forged, "fire", 1)
        chain["uav-0"].put(b"uav0 as base", "mission")
        chain["uav-0"].put(honest, "fire", 0)  # after the forged ones: Zenoh keeps the order
        time.sleep(0.3)
    assert heard.payloads() & {forged, b"uav0 as base"} == set()


def test_the_rules_know_relays_and_a_client_listens_nowhere(team: Path) -> None:
    rules = access_control(4)
    relays = next(s for s in rules["subjects"] if s["id"] == "relays")["cert_common_names"]
    assert relays[:2] == ["relay-0", "relay-1"]
    team_names = next(s for s in rules["subjects"] if s["id"] == "team")["cert_common_names"]
    assert set(relays) <= set(team_names)  # they may ask and be sent to, as members
    with pytest.raises(MeshError, match="a Zenoh client listens nowhere"):
        Mesh("r", ["tls/127.0.0.1:1"], ["tls/127.0.0.1:0"], load(team / "uav-0"), mode="client")
    with pytest.raises(MeshError, match="needs a relay or peer to connect to"):
        Mesh("r", [], [], load(team / "uav-0"), mode="client")


def test_fmon_relay_takes_only_a_relays_credentials(team: Path) -> None:
    r = run_fmon(["relay", "--listen", "tls/127.0.0.1:0", "--credentials", str(team / "uav-0")])
    assert r.returncode == 2
    assert r.stderr.strip().splitlines() == [
        f"fmon: error: credentials {team / 'uav-0'} belong to 'uav-0'; this process is one of "
        "'relay-0'..'relay-15'"
    ]
    r = run_fmon(["relay", "--listen", "tls/127.0.0.1:0", "--insecure"])
    assert r.returncode == 1
    assert "a TLS endpoint needs credentials" in r.stderr


def test_a_mission_flown_through_two_relays_keeps_the_agents_maps_agreeing(tmp_path: Path) -> None:
    """Two agents, each a client of its own relay (UAV 0 two relays from the base, UAV 1
    one), fly the small mission's fire spreading fast: every fire cell one reported is in
    the other's later map snapshots (the deltas crossed the relays), and the base recorded
    both agents' deltas and states through them."""
    from fmon import mission
    from fmon.groundbase import log as mission_log
    from fmon.ports.credentials import make_team

    team = tmp_path / "team"
    make_team(team, 2, days=1.0, relays=2)
    mission_file = fast_fire_mission(tmp_path)
    e0 = f"tls/127.0.0.1:{free_tcp_port()}"
    log_path = tmp_path / "r.mcap"
    port = free_udp_base(2)
    sup = Supervisor(tmp_path)
    try:
        base = start_secure_base(sup, mission_file, "rl", e0, 2, log_path, 200, 4, team / "base")
        e1, e2 = _start_relays(sup, team, e0)
        planes = sup.start("simplane", [
            # the world sim (the cameras, which real planes carry) joins at the near relay:
            # its frames must reach agents on both relays, and a peer forwards nothing
            *FMON, "simplane", "--world", "--mission-id", "rl", "--zenoh", e1, "--base-port",
            str(port), "--host", "127.0.0.1", "--gcs", "off", "--quiet",
            "--credentials", str(team / "world"),
        ], tier=1)  # fmt: skip
        sup.wait_for_line(planes, "flying at", 30)
        for k, relay_endpoint in ((0, e2), (1, e1)):
            sup.start(f"agent-{k}", [
                *FMON, "agent", "--uav", str(k), "--mission-id", "rl", "--zenoh", relay_endpoint,
                "--zenoh-mode", "client", "--autopilot", f"udpin://127.0.0.1:{port + k}",
                "--credentials", str(team / f"uav-{k}"),
            ], tier=2)  # fmt: skip
        sup.wait_for_exit(base, 150)
    finally:
        sup.stop_all()
    fire: dict[int, list[messages.FireDelta]] = {0: [], 1: []}
    maps: dict[int, list[messages.MapSnapshot]] = {0: [], 1: []}
    states = {0: 0, 1: 0}
    for _, k, payload in mission_log.read(log_path):
        kind = kind_of(k)
        if kind == "fire":
            d = messages.decode(payload, messages.FireDelta)
            fire[d.uav].append(d)
        elif kind == "map":
            snap = messages.decode(payload, messages.MapSnapshot)
            maps[snap.uav].append(snap)
        elif kind == "state":
            states[messages.decode(payload, messages.UavState).uav] += 1
    assert min(states.values()) > 100  # both flew, heard by the base through the relays
    assert all(fire.values())  # both cameras reported fire, each delta recorded at the base
    shape = mission.load(mission_file).grid.shape
    for sender, receiver in ((0, 1), (1, 0)):
        last = maps[receiver][-1]
        known = messages.unpack_map(last.bits, shape).reshape(-1)
        sent = [c for d in fire[sender] if d.t < last.t - 10.0 for c in d.on]
        assert sent, f"UAV {sender} reported nothing 10 s before UAV {receiver}'s last map"
        missing = [c for c in sent if not known[c]]
        assert missing == [], f"UAV {receiver}'s map lacks UAV {sender}'s cells {missing[:10]}"
