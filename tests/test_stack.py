"""The distributed stack on loopback, no mocks: ground base, simplane + world, agents.

Every process is a real child (``fmon.sim.full.Supervisor``), every port a free loopback
port, and everything started is stopped in a ``finally``. Mission time runs 3x real time.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import socket
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import fast_fire_mission, fmon_child, free_udp_base, run_fmon, start_secure_base

from fmon import mission
from fmon.core.messages import Sense, UavState, decode, encode
from fmon.groundbase import log as mission_log
from fmon.groundbase.base import GroundBase
from fmon.groundbase.replay import replay
from fmon.ports import credentials
from fmon.ports.zenoh_mesh import Mesh
from fmon.sim.engine import Engine
from fmon.sim.full import FullRunError, Supervisor, free_tcp_port, start_stack

SMALL = mission.load("small")

IN_OFFBOARD = ": offboard\n"  #: the agent's line once the autopilot took offboard


def wait_for_records(base: GroundBase, timeout_s: float = 10.0) -> None:
    """Until the ground base has recorded something (its own announcement at least)."""
    deadline = time.monotonic() + timeout_s
    while base.log.records == 0 and time.monotonic() < deadline:
        time.sleep(0.05)


def stack_member(zenoh: str, mission_id: str, creds: credentials.Credentials) -> Mesh:
    """A team member's session on the mesh of ``zenoh`` (a test's stand-in for an agent)."""
    return Mesh(mission_id, [zenoh], creds=creds)


def one_error_line(stderr: str) -> str:
    lines = [line for line in stderr.splitlines() if line.strip()]
    assert len(lines) == 1, stderr
    return lines[0]


def test_one_agent_flies_one_simplane_from_takeoff_to_a_patrol_round_the_fire(tmp_path):
    """A lone UAV is too small a team to ring the fire: once in formation it patrols, its VA
    circling the fire and the UAV flying along the edge abreast of it (core/placement.py);
    the loiter over a VA is flown by the four-UAV test below."""
    log_path = tmp_path / "one.mcap"
    sup = Supervisor(tmp_path)
    try:
        base, _, stack = start_stack(sup, "small", "one", 1, log_path, 150, "--speed", "3")
        agent = sup.start("agent", stack.agent_args(0, "--stats", str(tmp_path / "a.json")),
                          tier=2)  # fmt: skip
        sup.wait_for_line(agent, IN_OFFBOARD, 60)
        assert stack.team_dir is not None  # the secure mesh is the default
        world = credentials.load(stack.team_dir / "world")
        # garbage on the agent's camera input from a member allowed to send it, while it flies
        with Mesh("one", [stack.zenoh], creds=world) as hostile:
            for _ in range(5):
                hostile.put(b"\x93\xff not msgpack", "sense", 0)
                hostile.put(b"\x81\xa3uav\xcd\x03\xe7", "sense", 0)
                time.sleep(0.2)
        sup.wait_for_exit(base, 90)  # FullRunError if any child fails
        assert base.proc.returncode == 0
    finally:
        sup.stop_all()
    assert not stack.team_dir.exists()  # the throw-away credentials are gone with the run
    agent_log = (tmp_path / "agent.log").read_text()
    assert "taking off" in agent_log
    assert "malformed" in agent_log  # the garbage, counted and logged
    assert json.loads((tmp_path / "a.json").read_text())["rejected"] >= 5
    states = []
    for _, k, payload in mission_log.read(log_path):
        if k.endswith("/state/0"):  # the hostile state/7 payloads are recorded too
            states.append(decode(payload, UavState))
        assert not k.endswith("/state/7")  # nobody but UAV 0 may speak as a UAV
    late = [s for s in states if s.t > 110]
    assert len(late) > 50
    assert all(s.mode == "formation" for s in late)  # in offboard, flown by the brain
    assert all(s.patrolling for s in late)
    radius = np.array([math.hypot(s.east_m - s.va_east_m, s.north_m - s.va_north_m) for s in late])
    assert float(np.median(radius)) < SMALL.uav.loiter_radius_m  # abreast of it, not round it
    fire_e, fire_n = SMALL.ignition_m
    round_fire = np.unwrap([math.atan2(s.north_m - fire_n, s.east_m - fire_e) for s in late])
    assert round_fire[-1] - round_fire[0] > 0.5 * math.pi  # anticlockwise round the fire
    assert min(s.alt_m for s in late) > SMALL.uav.alt_m - 20  # climbed to the mission altitude


def test_full_stack_matches_the_offline_engine_on_the_small_mission(tmp_path):
    r = run_fmon(["sim", "--full", "--uavs", "4", "--mission", "small", "--speed", "3",
                  "--out", str(tmp_path), "--json"], timeout=170)  # fmt: skip
    assert r.returncode == 0, r.stderr[-2000:]
    full = json.loads(r.stdout)
    assert full["engine"] == "full"
    assert full["uavs"] == 4
    offline = Engine(SMALL, uavs=4, seed=full["seed"]).run().final
    assert abs(full["metrics"]["va_coverage"] - offline["va_coverage"]) <= 0.10
    # the world's own account of any collision (time, pair, distance) when there is one
    world_log = (tmp_path / "simplane.log").read_text()
    assert full["metrics"]["collisions"] == 0, [ln for ln in world_log.splitlines()
                                                 if "collision" in ln]  # fmt: skip
    assert full["stats"]["min_separation_m"] > 2 * SMALL.uav.safety_radius_m
    assert 0.0 <= full["metrics"]["uav_coverage"] <= 1.0
    for k in range(4):
        report = json.loads((tmp_path / f"agent-{k}.json").read_text())
        assert report["control"]["steps"] > 1000


def test_full_stack_loses_an_agent_and_the_rest_fly_on(tmp_path):
    """``--lose 1@60``: agent 1 is killed (its plane falls into Hold); the run is not a
    failure, the ground base's log shows it silent from then, the others fly to the end."""
    r = run_fmon(["sim", "--full", "--uavs", "3", "--mission", "small", "--speed", "4",
                  "--duration", "150", "--lose", "1@60", "--out", str(tmp_path), "--json"],
                 timeout=170)  # fmt: skip
    assert r.returncode == 0, r.stderr[-2000:]
    full = json.loads(r.stdout)
    log = tmp_path / f"small_3uav_seed{full['seed']}_150s_lose1at60_full.mcap"
    va = replay(log, 150).tracks["va"]
    assert np.isfinite(va[55, 1]).all()  # flying before its end
    assert np.isnan(va[80:, 1]).all()  # silent 10 s after it (and a second or two late)
    assert np.isfinite(va[-1, [0, 2]]).all()  # the others to the end
    assert not (tmp_path / "agent-1.json").exists()  # killed: no report
    assert (tmp_path / "agent-0.json").exists()


def test_an_agent_without_an_autopilot_ends_with_one_line(tmp_path):
    zenoh = f"tcp/127.0.0.1:{free_tcp_port()}"
    with GroundBase(SMALL, "noap", 1, 1, zenoh, tmp_path / "noap.mcap"):
        r = run_fmon(["agent", "--uav", "0", "--mission-id", "noap", "--zenoh", zenoh,
                      "--autopilot", f"udpin://127.0.0.1:{free_udp_base(1)}",
                      "--autopilot-timeout", "2", "--quiet", "--insecure"], timeout=60)  # fmt: skip
    assert r.returncode == 1
    assert "no autopilot heard on" in one_error_line(r.stderr)


def test_a_mission_nobody_serves_ends_with_one_line(team):
    r = run_fmon(["agent", "--uav", "0", "--mission-id", "nobody", "--quiet",
                  "--zenoh", f"tls/127.0.0.1:{free_tcp_port()}", "--mission-timeout", "2",
                  "--credentials", str(team / "uav-0")], timeout=60)  # fmt: skip
    assert r.returncode == 1
    assert "no ground base answered for mission 'nobody' within 2 s" in one_error_line(r.stderr)


@pytest.mark.parametrize("endpoint", ["bogus", "tcp/127.0.0.1:99999"])
def test_a_bad_zenoh_endpoint_is_one_line_in_plain_words(tmp_path, endpoint):
    r = run_fmon(["groundbase", "start", "--mission", "small", "--quiet", "--insecure",
                  "--listen", endpoint, "--log", str(tmp_path / "x.log")])  # fmt: skip
    assert r.returncode != 0
    line = one_error_line(r.stderr)
    assert endpoint in line or "invalid port" in line
    assert ".rs" not in line  # not the Rust source locations zenoh's errors carry


def test_a_ground_base_on_a_port_in_use_ends_with_one_line(tmp_path):
    blocker = socket.socket()
    blocker.bind(("127.0.0.1", 0))
    blocker.listen()
    port = blocker.getsockname()[1]
    try:
        listen = f"tcp/127.0.0.1:{port}"
        r = run_fmon(["groundbase", "start", "--mission", "small", "--quiet", "--insecure",
                      "--listen", listen, "--log", str(tmp_path / "x.log")])  # fmt: skip
    finally:
        blocker.close()
    assert r.returncode == 1
    assert "address already in use" in one_error_line(r.stderr)
    assert not (tmp_path / "x.log").exists()


def test_the_supervisor_names_a_child_that_dies_and_stops_the_rest(tmp_path):
    sup = Supervisor(tmp_path)
    try:
        sleeper = sup.start("sleeper", [sys.executable, "-c", "import time; time.sleep(60)"])
        sup.start("agent-3", [sys.executable, "-c", "import sys; print('boom'); sys.exit(3)"])
        with pytest.raises(FullRunError, match="agent-3 exited with code 3: boom"):
            sup.wait_for_line(sleeper, "never printed", 30)
    finally:
        sup.stop_all(grace_s=2)
    assert sleeper.proc.returncode is not None


def test_a_cut_mission_log_still_replays(tmp_path):
    log_path = tmp_path / "cut.mcap"
    zenoh = f"tcp/127.0.0.1:{free_tcp_port()}"
    with GroundBase(SMALL, "cut", 1, 4, zenoh, log_path) as base:
        wait_for_records(base)
    data = log_path.read_bytes()
    log_path.write_bytes(data + data[:7])  # a record cut short at the end
    result = replay(log_path, duration_s=5)
    assert len(result.series) == 6
    assert result.uavs == 4


def test_fmon_replay_turns_a_log_into_the_engine_json_and_rejects_junk(tmp_path):
    log_path = tmp_path / "rec.mcap"
    zenoh = f"tcp/127.0.0.1:{free_tcp_port()}"
    with GroundBase(SMALL, "rec", 1, 2, zenoh, log_path) as base:
        wait_for_records(base)
    r = run_fmon(["replay", str(log_path), "--duration", "3", "--out", str(tmp_path), "--json"])
    assert r.returncode == 0, r.stderr
    record = json.loads(r.stdout)
    assert (record["engine"], record["uavs"], record["sim_seconds"]) == ("replay", 2, 3.0)
    manifest = json.loads(Path(record["manifest"]).read_text())
    assert (manifest["engine"], manifest["log"]) == ("replay", str(log_path))
    assert manifest["log_sha256"] == hashlib.sha256(log_path.read_bytes()).hexdigest()
    # the human summary too (a replay takes no mission time: no "x real time" to divide)
    r = run_fmon(["replay", str(log_path), "--duration", "3", "--out", str(tmp_path)])
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith("small: 2 UAVs, 3 s of mission in ")
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"\x05\x00\x00\x00hello")
    r = run_fmon(["replay", str(junk)])
    assert r.returncode == 2
    assert "no mission announcement" in one_error_line(r.stderr)


def test_a_replay_lasts_as_long_as_its_log(tmp_path):
    """A ground base stopped a few seconds into a 240 s mission: the replay is those few
    seconds, not 240 of a team gone silent."""
    log_path = tmp_path / "short.mcap"
    zenoh = f"tcp/127.0.0.1:{free_tcp_port()}"
    with GroundBase(SMALL, "short", 1, 2, zenoh, log_path) as base, Mesh("short", [zenoh]) as uav0:
        deadline = time.monotonic() + 2.5
        while time.monotonic() < deadline:
            t = (time.time() - base.announce.start_unix_s) * base.announce.time_scale
            uav0.put(encode(UavState(
                uav=0, seq=int(t * 10) + 1, t=t, east_m=100, north_m=100, alt_m=150,
                yaw_rad=0, speed_m_s=16, vel_east_m_s=16, vel_north_m_s=0, va_east_m=300,
                va_north_m=300, phase_rad=0,
            )), "state", 0)  # fmt: skip
            time.sleep(0.2)
        time.sleep(0.5)  # the last state recorded
        heard = base.watch.states[0][1]
    r = run_fmon(["replay", str(log_path), "--out", str(tmp_path), "--json"])
    assert r.returncode == 0, r.stderr
    record = json.loads(r.stdout)
    assert record["sim_seconds"] == math.ceil(heard.t)
    assert record["sim_seconds"] < SMALL.mission.duration_s
    assert record["metrics"]["va_coverage"] > 0.0  # UAV 0's VA was heard to the end
    # the log for GIS tools: its UAV's track (KML, read back by fastkml)
    from fastkml import kml

    r = run_fmon(["export", "kml", str(log_path), "--out", str(tmp_path / "short.kml")])
    assert r.returncode == 0, r.stderr
    doc = kml.KML.from_string((tmp_path / "short.kml").read_bytes()).features[0]
    folders = {f.name: f for f in doc.features}
    assert [p.name for p in folders["uav_track"].features] == ["uav_track UAV 0"]
    assert "fire" in folders


def test_fmon_monitor_shows_the_team_table_and_stops_on_ctrl_c(tmp_path, team):
    import signal

    zenoh = f"tls/127.0.0.1:{free_tcp_port()}"
    base_creds = credentials.load(team / "base")
    with GroundBase(SMALL, "mon", 1, 2, zenoh, tmp_path / "mon.mcap", creds=base_creds):
        uav1 = stack_member(zenoh, "mon", credentials.load(team / "uav-1"))
        state = UavState(uav=1, seq=1, t=0.0, east_m=10, north_m=20, alt_m=150, yaw_rad=0,
                         speed_m_s=12, vel_east_m_s=12, vel_north_m_s=0, va_east_m=30,
                         va_north_m=40, phase_rad=0, thrust=0.7)  # fmt: skip
        monitor_creds = str(team / "monitor")
        with uav1, fmon_child("monitor", "--mission-id", "mon", "--zenoh", zenoh,
                              "--credentials", monitor_creds) as proc:  # fmt: skip
            for _ in range(20):  # let it join, then show it one UAV
                uav1.put(encode(state), "state", 1)
                time.sleep(0.2)
            proc.send_signal(signal.SIGINT)
            out, err = proc.communicate(timeout=15)
    assert proc.returncode == 0, err
    assert "fmon monitor: mon" in out
    assert "formation" in out  # the UAV's row
    assert "0.70" in out


def _one_agent_in_offboard(sup: Supervisor, tmp_path, mission_id: str):
    """Ground base, simplane + world and one agent (small mission, 3x), the agent's plane
    in offboard: (planes, stack, agent)."""
    _, planes, stack = start_stack(sup, "small", mission_id, 1, tmp_path / f"{mission_id}.mcap",
                                   600, "--speed", "3")  # fmt: skip
    agent = sup.start("agent", stack.agent_args(0), tier=2)
    sup.wait_for_line(agent, IN_OFFBOARD, 60)
    return planes, stack, agent


def test_an_agent_rides_out_a_lost_autopilot_link_and_takes_control_again(tmp_path):
    import signal

    sup = Supervisor(tmp_path)
    try:
        planes, stack, agent = _one_agent_in_offboard(sup, tmp_path, "lost")
        time.sleep(3.0)
        planes.proc.send_signal(signal.SIGSTOP)  # the radio link goes silent
        try:
            sup.wait_for_line(agent, "autopilot link lost", 15)
            time.sleep(3.0)  # past MAVSDK's 3 s heartbeat time-out too
        finally:
            planes.proc.send_signal(signal.SIGCONT)
        sup.wait_for_line(agent, "autopilot link back", 20)
        sup.wait_for_line(agent, "asking again", 20)  # the autopilot held; offboard again
        time.sleep(3.0)
        assert sup.failed() is None
        assert agent.proc.poll() is None  # still flying the mission
        agent.proc.kill()  # the agent itself dies in flight; a new one takes over
        agent.proc.wait(timeout=5)
        sup.forget(agent)
        again = sup.start("agent2", stack.agent_args(0), tier=2)
        sup.wait_for_line(again, "already in the air: taking over", 30)
        sup.wait_for_line(again, IN_OFFBOARD, 30)
        time.sleep(2.0)
        assert again.proc.poll() is None
    finally:
        sup.stop_all()
    assert "taking off" not in (tmp_path / "agent2.log").read_text()
    log_text = (tmp_path / "agent2.log").read_text()
    assert "returning to launch" in log_text  # the Ctrl-C at the end: offboard stop, RTL
    assert "RTL failed" not in log_text  # the planes were still there to take it


def test_an_agent_relaunches_its_plane_after_the_autopilot_restarts(tmp_path):
    sup = Supervisor(tmp_path)
    try:
        planes, stack, agent = _one_agent_in_offboard(sup, tmp_path, "reboot")
        time.sleep(2.0)
        planes.proc.kill()  # the autopilot reboots: a new process, the plane on the ground
        planes.proc.wait(timeout=5)
        sup.forget(planes)
        sup.wait_for_line(agent, "autopilot link lost", 15)
        sup.start("simplane2", stack.simplane_args(), tier=1)
        sup.wait_for_line(agent, "on the ground", 30)
        sup.wait_for_line(agent, "relaunched: back in the formation", 60)
        time.sleep(2.0)
        assert sup.failed() is None
        assert agent.proc.poll() is None
    finally:
        sup.stop_all()
    log_text = (tmp_path / "agent.log").read_text()
    assert log_text.count("taking off to") == 2  # the first launch and the relaunch
    assert "failsafe set" in log_text.split("relaunching")[1]  # a rebooted autopilot's params
    assert "replay" not in log_text  # the restarted world sim's frames were taken


def _run_children(pid: int) -> list[int]:
    """Live processes of the ``fmon sim --full`` run of ``pid`` (its mission id names it)."""
    from pathlib import Path

    marker = f"-{pid}-".encode()
    found = []
    for p in Path("/proc").iterdir():
        if not p.name.isdigit():
            continue
        try:
            cmd = (p / "cmdline").read_bytes()
            state = (p / "stat").read_text().rsplit(")", 1)[1].split()[0]
        except OSError:
            continue
        if b"--mission-id" in cmd and marker in cmd and state != "Z":
            found.append(int(p.name))
    return found


@pytest.mark.parametrize("how", ["SIGTERM", "SIGKILL"])
def test_the_whole_stack_stops_with_its_parent(tmp_path, how):
    """SIGTERM stops ``fmon sim --full`` as Ctrl-C does; SIGKILL leaves its children
    orphans, and they stop on their own."""
    import signal

    with fmon_child("sim", "--full", "--uavs", "2", "--mission", "small", "--speed", "3",
                    "--duration", "600", "--out", str(tmp_path)) as proc:  # fmt: skip
        deadline = time.monotonic() + 60
        while len(_run_children(proc.pid)) < 4:  # ground base, simplane, two agents
            assert proc.poll() is None, proc.stderr.read() if proc.stderr else ""
            assert time.monotonic() < deadline, "the stack did not come up"
            time.sleep(0.2)
        time.sleep(2.0)
        proc.send_signal(getattr(signal, how))
        proc.wait(timeout=40)
    deadline = time.monotonic() + 45
    while _run_children(proc.pid) and time.monotonic() < deadline:
        time.sleep(0.5)
    assert _run_children(proc.pid) == []


def test_fmon_world_gives_agents_on_other_autopilots_their_camera(tmp_path):
    """Planes fmon's world does not own (here ``fmon simplane`` without ``--world``, as a
    PX4 SITL would be): ``fmon world`` sees them through their agents' states, and the agent
    gets camera frames, finds the fire and reports it."""
    from fmon.ports.credentials import make_team
    from fmon.sim.full import FMON

    team_dir = tmp_path / "team"
    make_team(team_dir, 1, days=1.0)
    zenoh = f"tls/127.0.0.1:{free_tcp_port()}"
    log_path = tmp_path / "w.mcap"
    mission_file = fast_fire_mission(tmp_path)
    base_port = free_udp_base(1)
    sup = Supervisor(tmp_path)
    try:
        start_secure_base(sup, mission_file, "w", zenoh, 1, log_path, 900, 3, team_dir / "base")
        planes = sup.start("planes", [
            *FMON, "simplane", "--uavs", "1", "--mission", str(mission_file), "--base-port",
            str(base_port), "--speed", "3", "--quiet",
        ], tier=1)  # fmt: skip
        sup.wait_for_line(planes, "flying at", 30)
        world = sup.start("world", [
            *FMON, "world", "--mission-id", "w", "--zenoh", zenoh,
            "--credentials", str(team_dir / "world"),
        ], tier=1)  # fmt: skip
        sup.wait_for_line(world, "from the agents' states", 30)
        agent = sup.start("agent", [
            *FMON, "agent", "--uav", "0", "--mission-id", "w", "--zenoh", zenoh,
            "--autopilot", f"udpin://127.0.0.1:{base_port}",
            "--credentials", str(team_dir / "uav-0"),
        ], tier=2)  # fmt: skip
        # until its camera reports the fire (the flight there takes ~100 mission-s), not
        # a fixed mission length that a loaded machine's slow start-up eats into
        sup.wait_for_line(agent, "first fire delta", 200)
        time.sleep(2.0)  # its delta on its way to the base's log
    finally:
        sup.stop_all()
    kinds = {k.split("/")[2] for _, k, _ in mission_log.read(log_path)}
    assert {"sense", "truth", "fire", "state"} <= kinds  # frames, truth, and the fire it saw
    frames = [decode(p, Sense) for _, k, p in mission_log.read(log_path)
              if k.endswith("/sense/0")]  # fmt: skip
    assert any(f.fire for f in frames)


@pytest.mark.skipif(not os.path.exists("/dev/full"), reason="needs Linux's /dev/full")
def test_a_full_disk_stops_the_recording_not_the_mission(tmp_path):
    log = mission_log.MissionLog("/dev/full")  # every write fails: No space left on device
    for k in range(50):
        log.write(float(k), "fmon/x/state/0", b"x" * 100)
    log.flush()
    log.write(99.0, "fmon/x/state/0", b"late")
    log.close()  # no exception on the way
    assert log.error == "No space left on device"
    assert log.records == 0
    assert log.lost == 51  # everything it was given, counted
    kept = tmp_path / "kept.mcap"  # a log that fails later keeps what it had flushed
    good = mission_log.MissionLog(kept)
    good.write(1.0, "fmon/x/state/0", b"early")
    good.flush()

    def disk_full(data: bytes) -> int:
        raise OSError(28, "No space left on device")

    good._file.write = disk_full  # the disk fills up mid-mission
    good.write(2.0, "fmon/x/state/0", b"late")
    good.close()
    assert (good.records, good.lost) == (1, 1)
    assert [p for _, _, p in mission_log.read(kept)] == [b"early"]
    zenoh = f"tcp/127.0.0.1:{free_tcp_port()}"
    r = run_fmon(["groundbase", "start", "--mission", "small", "--insecure", "--listen", zenoh,
                  "--log", "/dev/full", "--duration", "4", "--speed", "2", "--quiet"],
                 timeout=60)  # fmt: skip
    assert r.returncode == 1
    assert "recording stops here, the mission flies on" in r.stderr
    assert r.stderr.strip().splitlines()[-1].startswith("fmon: error: the mission log lost ")
    assert "Traceback" not in r.stderr


def test_the_ground_bases_duration_is_the_teams(tmp_path):
    """``--duration`` overrides the mission's length in the announcement itself: agents,
    the world and the planes all end the mission when the ground base does."""
    from fmon.ports.zenoh_mesh import decode_mission

    zenoh = f"tcp/127.0.0.1:{free_tcp_port()}"
    with GroundBase(SMALL, "dur", 1, 2, zenoh, tmp_path / "d.mcap", duration_s=42.0) as base:
        _, announced = decode_mission(base.payload)
    assert announced.mission.duration_s == 42.0
    assert SMALL.mission.duration_s != 42.0
    # the fire keeps its pace: the updates that fall within the 42 s, as the engine's run
    every = SMALL.mission.duration_s / SMALL.mission.fire_updates
    assert announced.mission.fire_updates == int(42.0 / every) < SMALL.mission.fire_updates
    r = run_fmon(["groundbase", "start", "--mission", "small", "--insecure", "--duration", "0.5",
                  "--listen", zenoh, "--log", str(tmp_path / "x.mcap")])  # fmt: skip
    assert r.returncode == 2  # shorter than any mission may be


class _GroundStation:
    """A ground station on a loopback UDP port: records who sends what (pymavlink), and
    sends commands back to a plane's own socket, as QGroundControl does."""

    def __init__(self) -> None:
        from pymavlink.dialects.v20 import common as mavlink

        self.mavlink = mavlink
        self.port = free_udp_base(1)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", self.port))
        self.sock.settimeout(0.1)
        self.parser = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
        self.parser.robust_parsing = True
        self.senders: dict[int, tuple[str, int]] = {}
        self.heartbeats: dict[tuple[int, int], object] = {}  #: (sysid, compid) -> newest

    def listen(self, seconds: float) -> None:
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            try:
                data, sender = self.sock.recvfrom(65535)
            except TimeoutError:
                continue
            for msg in self.parser.parse_buffer(data) or []:
                self.senders.setdefault(msg.get_srcSystem(), sender)
                if msg.get_type() == "HEARTBEAT":
                    self.heartbeats[(msg.get_srcSystem(), msg.get_srcComponent())] = msg

    def command(self, sysid: int, cmd: int) -> None:
        msg = self.parser.command_long_encode(sysid, 1, cmd, 0, 0, 0, 0, 0, 0, 0, 0)
        self.sock.sendto(msg.pack(self.parser), self.senders[sysid])

    def close(self) -> None:
        self.sock.close()


def test_a_ground_station_sees_the_team_and_its_rtl_takes_a_plane_out_of_the_formation(tmp_path):
    """simplane streams every plane to the ground station's port; an agent forwards its own
    link there too (--gcs), as a companion computer. An RTL from the ground station takes
    its plane: its agent stops commanding it and asks for offboard no more."""
    from fmon.simplane.px4_modes import Mode

    gcs, forwarded = _GroundStation(), _GroundStation()
    sup = Supervisor(tmp_path)
    try:
        _, _, stack = start_stack(sup, "small", "gcs", 2, tmp_path / "gcs.mcap", 600,
                                  "--speed", "3", gcs=f"127.0.0.1:{gcs.port}")  # fmt: skip
        a0 = sup.start("agent0", stack.agent_args(0), tier=2)
        a1 = sup.start("agent1", stack.agent_args(1, "--gcs", f"udpout://127.0.0.1:{forwarded.port}"),
                       tier=2)  # fmt: skip
        for a in (a0, a1):
            sup.wait_for_line(a, IN_OFFBOARD, 60)
        gcs.listen(3.0)
        forwarded.listen(3.0)
        assert {1, 2} <= {sysid for sysid, _ in gcs.heartbeats}  # every plane, from simplane
        assert (2, 1) in forwarded.heartbeats  # plane 2 through its agent's MAVSDK
        companions = [
            hb for hb in forwarded.heartbeats.values()
            if hb.type == gcs.mavlink.MAV_TYPE_ONBOARD_CONTROLLER
        ]  # fmt: skip
        assert companions  # the agent speaks as a companion computer, not a ground station
        gcs.command(2, gcs.mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH)
        sup.wait_for_line(a1, "the plane was put in RETURN_TO_LAUNCH", 15)
        gcs.listen(8.0)  # 24 s of mission time: it stays where the ground station put it
        custom = gcs.heartbeats[(2, 1)].custom_mode
        assert Mode.from_px4((custom >> 16) & 0xFF, (custom >> 24) & 0xFF) is Mode.RTL
        assert sup.failed() is None
    finally:
        sup.stop_all()
        gcs.close()
        forwarded.close()
    text = (tmp_path / "agent1.log").read_text()
    assert "asking again" not in text
    assert "the plane stays in RETURN_TO_LAUNCH" in text  # not commanded at the exit either
    assert "put in" not in (tmp_path / "agent0.log").read_text()
    # what its peers heard (the ground base's log): UAV 1 out of the formation from then on,
    # so no brain takes its VA any more (tests/test_takeover.py); UAV 0 flies on in it
    modes: dict[int, list[str]] = {0: [], 1: []}
    for _, key, payload in mission_log.read(tmp_path / "gcs.mcap"):
        if "/state/" in key:
            s = decode(payload, UavState)
            modes[s.uav].append(s.mode)
    assert "operator" in modes[1]
    assert modes[1][-1] == "operator"
    assert set(modes[1][modes[1].index("operator") :]) == {"operator"}
    assert "operator" not in modes[0]
