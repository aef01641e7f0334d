"""``fmon simplane``'s ground-station link, as PX4 SITL's: every plane streams to the GCS
port and takes commands there. The ground station here is a pymavlink parser on a plain
loopback UDP socket, as QGroundControl listens on 14550."""

from __future__ import annotations

import socket
import time

from conftest import free_udp_base, run_fmon
from pymavlink.dialects.v20 import common as mavlink

#: what QGroundControl draws a plane on its map from
DRAWN = {"HEARTBEAT", "GLOBAL_POSITION_INT", "ATTITUDE"}


def _listen(port: int) -> socket.socket:
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", port))
    sock.settimeout(0.2)
    return sock


def _messages(sock: socket.socket, parser: mavlink.MAVLink, seconds: float):
    """(message, sender) for everything that arrives within ``seconds``."""
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        try:
            data, sender = sock.recvfrom(65535)
        except TimeoutError:
            continue
        for msg in parser.parse_buffer(data) or []:
            yield msg, sender


def test_a_ground_station_sees_every_plane_and_commands_each(simplane) -> None:
    port = free_udp_base(1)
    sock = _listen(port)
    try:
        planes = simplane(3, 2.0, "--gcs", f"127.0.0.1:{port}")
        parser = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
        parser.robust_parsing = True
        senders: dict[int, tuple[str, int]] = {}
        kinds: dict[int, set[str]] = {}
        for msg, sender in _messages(sock, parser, 10.0):
            sysid = msg.get_srcSystem()
            senders.setdefault(sysid, sender)
            kinds.setdefault(sysid, set()).add(msg.get_type())
            if len(senders) == 3 and all(k >= DRAWN for k in kinds.values()):
                break
        assert set(senders) == {1, 2, 3}
        for k in kinds.values():
            assert k >= DRAWN
        assert len(set(senders.values())) == 3  # a socket of its own per plane, as PX4's
        # a command from the ground station to plane 2 is answered there, by plane 2
        rtl = parser.command_long_encode(2, 1, mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH, 0,
                                         0, 0, 0, 0, 0, 0, 0)  # fmt: skip
        sock.sendto(rtl.pack(parser), senders[2])
        acks = [
            m for m, _ in _messages(sock, parser, 5.0)
            if m.get_type() == "COMMAND_ACK" and m.command == mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH
        ]  # fmt: skip
        assert acks
        assert acks[0].get_srcSystem() == 2
        assert acks[0].result == mavlink.MAV_RESULT_DENIED  # on the ground: nowhere to return
        assert planes.proc.poll() is None
    finally:
        sock.close()


def test_a_bad_gcs_address_is_one_line_and_exit_2() -> None:
    r = run_fmon(["simplane", "--gcs", "nowhere", "--duration", "1"])
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    assert "--gcs 'nowhere'" in lines[0]
