"""``fmon world``'s world sim driven by published states (PX4 SITL or real aircraft), on
real Zenoh sessions on loopback with the team's credentials."""

from __future__ import annotations

import threading
import time

import pytest

from fmon import mission
from fmon.core import messages, sensing
from fmon.groundbase.base import announcement
from fmon.ports.credentials import load
from fmon.ports.zenoh_mesh import Mesh
from fmon.sim.full import free_tcp_port
from fmon.simplane.state_world import StateWorld

pytestmark = pytest.mark.integration
SMALL = mission.load("small")


def _state(uav: int, seq: int, t: float, east: float, north: float, alt: float):
    return messages.UavState(
        uav=uav, seq=seq, t=t, east_m=east, north_m=north, alt_m=alt, yaw_rad=0.3,
        speed_m_s=12.0, vel_east_m_s=12.0, vel_north_m_s=0.0, va_east_m=east,
        va_north_m=north, phase_rad=0.0,
    )  # fmt: skip


def test_the_world_gives_camera_frames_to_uavs_it_only_hears_about(team):
    endpoint = f"tls/127.0.0.1:{free_tcp_port()}"
    ann = announcement(SMALL, "sw", 1, 2, 1.0, start_unix_s=time.time())
    world_mesh = Mesh("sw", [], [endpoint], load(team / "world"))
    uav0 = Mesh("sw", [endpoint], creds=load(team / "uav-0"))
    watcher = Mesh("sw", [endpoint], creds=load(team / "monitor"))
    frames: list[messages.Sense] = []
    truths: list[messages.Truth] = []
    watcher.subscribe("sense/*", lambda k, p: frames.append(messages.decode(p, messages.Sense)))
    watcher.subscribe("truth", lambda k, p: truths.append(messages.decode(p, messages.Truth)))
    stop = threading.Event()
    world = StateWorld(ann, SMALL, world_mesh)
    runner = threading.Thread(target=world.run, args=(stop,), daemon=True)
    try:
        runner.start()
        deadline = time.monotonic() + 15
        east, north = SMALL.grid.centre_m  # over the fire
        seq = 0
        while not frames and time.monotonic() < deadline:
            seq += 1
            t = (time.time() - ann.start_unix_s) * ann.time_scale
            uav0.put(messages.encode(_state(0, seq, t, east, north, 150.0)), "state", 0)
            time.sleep(0.2)
        assert frames, "no camera frame for a UAV the world only heard about"
        frame = frames[-1]
        assert frame.uav == 0
        width = sensing.footprint_width_m(150.0, SMALL.uav.camera_hfov_rad)
        expected = sensing.footprint_cells(SMALL.grid, east, north, 0.3, width)
        assert frame.ids == expected.tolist()
        assert frame.fire  # the fire is under it
        assert set(frame.fire) <= set(frame.ids)
        assert {f.uav for f in frames} == {0}  # UAV 1 was never heard: no frames
        deadline = time.monotonic() + 5
        while not truths and time.monotonic() < deadline:
            time.sleep(0.1)
        assert truths
        fire = messages.unpack_map(truths[-1].bits, SMALL.grid.shape)
        assert fire.reshape(-1)[frame.fire].all()  # what it saw burning is in the truth
    finally:
        stop.set()
        runner.join(5)
        for m in (uav0, watcher, world_mesh):
            m.close()
