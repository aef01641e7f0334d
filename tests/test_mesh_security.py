"""Who may speak on the mesh (docs/security.md): a team's credentials, mutual TLS and the
access rules, on real Zenoh sessions on loopback.

Absence is shown against presence: each test sends the forbidden messages first and an
allowed one last, waits for the allowed one, and only then checks the forbidden are not
there (Zenoh keeps one sender's order).
"""

from __future__ import annotations

import datetime as dt
import shutil
import time
from collections.abc import Iterator

import pytest
from conftest import Heard, run_fmon

from fmon.ports import credentials
from fmon.ports.credentials import CredentialError, load, make_team
from fmon.ports.zenoh_mesh import Mesh, MeshError, access_control, wait_for_mission
from fmon.sim.full import free_tcp_port

pytestmark = pytest.mark.integration


@pytest.fixture
def mesh_of(team) -> Iterator:
    """Factory ``mesh_of(name_or_None, connect)``: sessions closed at the end of the test."""
    opened: list[Mesh] = []

    def open_(name: str | None, connect: list[str], listen: list[str] = ()) -> Mesh:
        creds = load(team / name) if name else None
        m = Mesh("sec", connect, listen, creds)
        opened.append(m)
        return m

    try:
        yield open_
    finally:
        for m in opened:
            m.close()


def _joined(*meshes: Mesh, peers: int, timeout_s: float = 10.0) -> None:
    """Until every session sees ``peers`` others (the mesh is built), bounded."""
    deadline = time.monotonic() + timeout_s
    for m in meshes:
        while len(list(m.session.info.peers_zid())) < peers:
            assert time.monotonic() < deadline, "the team's sessions did not find each other"
            time.sleep(0.05)


def test_a_member_publishes_only_its_own_keys_and_a_monitor_only_reads(mesh_of):
    endpoint = f"tls/127.0.0.1:{free_tcp_port()}"
    base = mesh_of("base", [], [endpoint])
    uav0, uav1, monitor = (mesh_of(n, [endpoint]) for n in ("uav-0", "uav-1", "monitor"))
    heard_by_1, heard_by_monitor = Heard(), Heard()
    uav1.subscribe("**", heard_by_1)
    monitor.subscribe("**", heard_by_monitor)
    _joined(base, uav0, uav1, monitor, peers=3)
    time.sleep(0.5)  # subscriptions declared to every peer
    uav0.put(b"uav0 as uav1", "fire", 1)
    uav0.put(b"uav0 as world", "sense", 1)
    uav0.put(b"uav0 as base", "mission")
    monitor.put(b"monitor writes", "fire", 0)
    base.put(b"base as uav0", "state", 0)
    uav0.put(b"uav0 fire", "fire", 0)
    uav0.put(b"uav0 state", "state", 0)
    base.put(b"the mission", "mission")
    heard_by_1.wait_for(b"uav0 state")
    heard_by_1.wait_for(b"the mission")
    heard_by_monitor.wait_for(b"uav0 state")  # a monitor reads everything
    forged = {b"uav0 as uav1", b"uav0 as world", b"uav0 as base", b"monitor writes",
              b"base as uav0"}  # fmt: skip
    assert heard_by_1.payloads() & forged == set()
    assert heard_by_1.payloads() >= {b"uav0 fire", b"uav0 state"}
    # what reaches the monitor from others is what the rules allow (its own put is local)
    assert heard_by_monitor.payloads() & (forged - {b"monitor writes"}) == set()


def test_a_stranger_cannot_join_read_the_mission_or_be_heard(mesh_of, tmp_path):
    endpoint = f"tls/127.0.0.1:{free_tcp_port()}"
    port = endpoint.rsplit(":", 1)[1]
    base = mesh_of("base", [], [endpoint])
    base.serve("mission", lambda: b"MISSION")
    uav0 = mesh_of("uav-0", [endpoint])
    heard = Heard()
    uav0.subscribe("**", heard)
    plain = mesh_of(None, [f"tcp/127.0.0.1:{port}"])  # no TLS at all
    other = tmp_path / "other"  # a member of another team: a valid certificate, wrong authority
    make_team(other, 4, days=1.0)
    outsider = Mesh("sec", [endpoint], creds=load(other / "uav-1"))
    try:
        _joined(base, uav0, peers=1)
        assert uav0.query("mission", 5.0) == b"MISSION"  # the team can ask
        assert plain.query("mission", 2.0) is None
        assert outsider.query("mission", 2.0) is None
        plain.put(b"stranger", "fire", 1)
        outsider.put(b"outsider", "fire", 1)
        time.sleep(0.5)
        base.put(b"after them", "mission")
        heard.wait_for(b"after them")
        assert heard.payloads() & {b"stranger", b"outsider"} == set()
        assert list(plain.session.info.peers_zid()) == []
        assert list(outsider.session.info.peers_zid()) == []
    finally:
        outsider.close()


def test_without_credentials_a_mission_is_never_answered(team, mesh_of):
    endpoint = f"tls/127.0.0.1:{free_tcp_port()}"
    base = mesh_of("base", [], [endpoint])
    base.serve("mission", lambda: b"not a mission")
    stranger = mesh_of(None, [endpoint.replace("tls/", "tcp/")])
    with pytest.raises(MeshError, match="no ground base answered"):
        wait_for_mission(stranger, 1.5)


def test_the_rules_name_every_member_and_deny_the_rest():
    acl = access_control(3)
    assert acl["enabled"]
    assert acl["default_permission"] == "deny"
    by_id = {r["id"]: r for r in acl["rules"]}
    assert by_id["uav-2"]["key_exprs"] == ["fmon/*/fire/2", "fmon/*/state/2", "fmon/*/map/2"]
    assert by_id["uav-2"]["flows"] == ["ingress"]
    assert "put" not in by_id["team-asks"]["messages"]  # a monitor may ask, never write
    team = next(s for s in acl["subjects"] if s["id"] == "team")
    relays = {f"relay-{k}" for k in range(16)}  # docs/relays.md: they forward, as members
    assert set(team["cert_common_names"]) == {"base", "world", "monitor", "uav-0", "uav-1",
                                              "uav-2"} | relays  # fmt: skip
    assert by_id["relay"]["flows"] == ["ingress"]
    policies = {p["rules"][0]: p["subjects"] for p in acl["policies"]}
    assert policies["relay"] == ["relays"]


def test_credentials_are_checked_before_the_mesh_opens(tmp_path, team):
    made = make_team(tmp_path / "t", 2, days=1.0)
    assert [c.name for c in made] == ["base", "world", "monitor", "uav-0", "uav-1"]
    assert load(tmp_path / "t" / "uav-1").team == 2
    assert (tmp_path / "t" / "uav-1" / "key.pem").stat().st_mode & 0o077 == 0
    assert (tmp_path / "t" / "ca.key").stat().st_mode & 0o077 == 0
    with pytest.raises(CredentialError, match="already holds"):
        make_team(tmp_path / "t", 2)
    swapped = tmp_path / "swapped"  # uav-0's folder with uav-1's certificate and key
    shutil.copytree(tmp_path / "t" / "uav-0", swapped)
    for f in ("cert.pem", "key.pem"):
        shutil.copy(tmp_path / "t" / "uav-1" / f, swapped / f)
    with pytest.raises(CredentialError, match="not 'uav-0''s certificate"):
        load(swapped)
    foreign = tmp_path / "foreign"  # a certificate of another team's authority
    shutil.copytree(tmp_path / "t" / "uav-0", foreign)
    shutil.copy(team / "uav-0" / "cert.pem", foreign / "cert.pem")
    with pytest.raises(CredentialError, match=r"not issued by ca\.pem"):
        load(foreign)
    stolen = tmp_path / "stolen"  # the right certificate with another member's key
    shutil.copytree(tmp_path / "t" / "uav-0", stolen)
    shutil.copy(tmp_path / "t" / "uav-1" / "key.pem", stolen / "key.pem")
    with pytest.raises(CredentialError, match="does not match"):
        load(stolen)
    later = dt.datetime.now(dt.UTC) + dt.timedelta(days=3)
    with pytest.raises(CredentialError, match="not now"):
        load(tmp_path / "t" / "uav-0", now=later)
    with pytest.raises(CredentialError, match="no such folder"):
        load(tmp_path / "nowhere")


def test_a_tls_endpoint_needs_credentials_and_credentials_need_tls(team):
    with pytest.raises(MeshError, match="needs credentials"):
        Mesh("sec", ["tls/127.0.0.1:1"])
    with pytest.raises(MeshError, match="runs on TLS"):
        Mesh("sec", ["tcp/127.0.0.1:1"], creds=load(team / "uav-0"))


def test_fmon_keys_and_the_processes_that_take_them(tmp_path, team):
    r = run_fmon(["keys", str(tmp_path / "k"), "--uavs", "2"])
    assert r.returncode == 0, r.stderr
    assert f"uav-1: --credentials {tmp_path / 'k' / 'uav-1'}" in r.stdout
    assert load(tmp_path / "k" / "uav-1").name == credentials.uav_name(1)
    r = run_fmon(["keys", str(tmp_path / "k")])
    assert (r.returncode, r.stderr.count("\n")) == (2, 1)
    r = run_fmon(["agent", "--uav", "0", "--mission-id", "x"])
    assert r.returncode == 2
    assert "the mesh needs credentials" in r.stderr
    r = run_fmon(["agent", "--uav", "1", "--mission-id", "x", "--credentials", str(team / "uav-0")])
    assert r.returncode == 2
    assert "belong to 'uav-0'; this process is 'uav-1'" in r.stderr
    r = run_fmon(["groundbase", "start", "--credentials", str(team / "base"), "--insecure"])
    assert (r.returncode, r.stderr.strip()) == (2, "fmon: error: --credentials and --insecure: "
                                                   "choose one")  # fmt: skip


def test_only_the_ground_base_answers_for_the_mission(mesh_of):
    endpoint = f"tls/127.0.0.1:{free_tcp_port()}"
    base = mesh_of("base", [], [endpoint])
    traitor = mesh_of("uav-1", [endpoint])
    traitor.serve("mission", lambda: b"FORGED")  # a member's queryable: not allowed
    late = mesh_of("uav-0", [endpoint])
    _joined(base, traitor, late, peers=2)
    time.sleep(0.5)
    assert late.query("mission", 2.0) is None  # nobody allowed has answered yet
    base.serve("mission", lambda: b"MISSION")
    deadline = time.monotonic() + 10
    answers = set()
    while b"MISSION" not in answers and time.monotonic() < deadline:
        for reply in late.session.get("fmon/sec/mission", timeout=2.0):
            if reply.ok is not None:
                answers.add(reply.ok.payload.to_bytes())
    assert answers == {b"MISSION"}
