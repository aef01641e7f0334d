"""``fmon simplane`` and ``fmon autopilot check`` as a pilot runs them (child processes)."""

from __future__ import annotations

import json
import signal
import socket

from conftest import fmon_child, free_udp_base, run_fmon


def one_error_line(stderr: str) -> str:
    lines = [line for line in stderr.splitlines() if line.strip()]
    assert len(lines) == 1, stderr
    assert "Traceback" not in stderr
    return lines[0]


def test_check_reports_a_ready_simplane(simplane):
    sp = simplane(1)
    r = run_fmon(["autopilot", "check", "--url", sp.url(0), "--timeout", "10"], timeout=60)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "system 1, FIXED_WING, PX4" in r.stdout
    assert "result     READY" in r.stdout
    r = run_fmon(["autopilot", "check", "--url", sp.url(0), "--json"], timeout=60)
    record = json.loads(r.stdout)
    assert r.returncode == 0
    assert record["problems"] == []
    assert record["mode"] == "HOLD"


def test_check_reads_the_failsafe_the_airspeeds_and_the_distance_to_the_start(simplane):
    sp = simplane(1)  # a plane of the small mission, at UAV 0's start point
    r = run_fmon(["autopilot", "check", "--url", sp.url(0), "--mission", "small", "--uav", "0",
                  "--uavs", "1"], timeout=60)  # fmt: skip
    assert r.returncode == 0, r.stdout + r.stderr
    assert "offboard loss after 1 s: Position (straight on)" in r.stdout  # PX4's default
    assert "airspeed   stall 6.8, min 8.0" in r.stdout  # the small mission's plane
    assert "start      0 m from the start point of UAV 0 of small" in r.stdout
    r = run_fmon(["autopilot", "check", "--url", sp.url(0), "--mission", "exp2_1", "--json"],
                 timeout=60)  # another mission's area: its home is elsewhere  # fmt: skip
    assert r.returncode == 1
    record = json.loads(r.stdout)
    assert record["params"]["COM_OBL_RC_ACT"] == 0
    assert any("from the start point of UAV 0 of exp2_1" in p for p in record["problems"])
    assert record["start_distance_m"] > record["start_tolerance_m"]


def test_simplane_reports_the_lowest_airspeed_of_each_plane_when_it_stops(simplane):
    sp = simplane(2)
    lines = [line for line in sp.stop().splitlines() if "lowest airspeed" in line]
    # never in the air: no phase flown; the airframe's minimum named
    assert lines == [f"plane {k}: lowest airspeed (m/s) -; FW_AIRSPD_MIN 8.0" for k in (1, 2)]


def test_check_says_not_ready_when_the_plane_cannot_arm(simplane):
    sp = simplane(1, 2.0, "--gps-fix-after", "3600")
    r = run_fmon(["autopilot", "check", "--url", sp.url(0), "--timeout", "10"], timeout=60)
    assert r.returncode == 1
    assert "NOT READY" in r.stdout
    assert "not armable" in r.stdout


def test_check_without_an_autopilot_is_one_line_and_exit_1():
    port = free_udp_base(1)
    r = run_fmon(["autopilot", "check", "--url", f"udpin://127.0.0.1:{port}", "--timeout", "1"])
    assert r.returncode == 1
    assert "no autopilot heard on" in one_error_line(r.stderr)


def test_check_on_a_port_in_use_is_one_line_and_exit_1():
    port = free_udp_base(1)
    blocker = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    blocker.bind(("127.0.0.1", port))
    try:
        r = run_fmon(["autopilot", "check", "--url", f"udpin://127.0.0.1:{port}"])
    finally:
        blocker.close()
    assert r.returncode == 1
    assert "port in use" in one_error_line(r.stderr)


def test_check_with_a_bad_url_is_one_line_and_exit_2():
    r = run_fmon(["autopilot", "check", "--url", "udpin://:14540"])
    assert r.returncode == 2
    assert "invalid autopilot URL" in one_error_line(r.stderr)


def test_simplane_rejects_ports_past_65535_and_bad_missions():
    r = run_fmon(["simplane", "--uavs", "8", "--base-port", "65530"])
    assert r.returncode == 2
    assert "runs past port 65535" in one_error_line(r.stderr)
    r = run_fmon(["simplane", "--mission", "no_such_mission"])
    assert r.returncode == 2
    assert "no_such_mission" in one_error_line(r.stderr)


def test_simplane_rejects_a_signing_key_that_is_not_one(tmp_path):
    bad = tmp_path / "mavlink.key"
    bad.write_text("00" * 31)
    r = run_fmon(["simplane", "--mavlink-key", str(bad)])
    assert r.returncode == 2
    assert "a MAVLink signing key is 64 hex digits" in one_error_line(r.stderr)
    r = run_fmon(["simplane", "--mavlink-key", str(tmp_path / "nowhere.key")])
    assert r.returncode == 2
    assert "cannot read nowhere.key" in one_error_line(r.stderr)


def test_simplane_stops_cleanly_on_ctrl_c():
    base = free_udp_base(2)
    args = ["simplane", "--uavs", "2", "--mission", "small", "--base-port", str(base), "--quiet"]
    with fmon_child(*args) as proc:
        assert proc.stdout is not None
        banner = [proc.stdout.readline() for _ in range(3)]
        assert f"udp 127.0.0.1:{base + 1}" in banner[1]
        proc.send_signal(signal.SIGINT)
        _out, err = proc.communicate(timeout=10)
    assert proc.returncode == 0
    assert "Traceback" not in err
