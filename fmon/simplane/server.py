"""N emulated PX4 planes in one process, on UDP like PX4 multi-vehicle SITL.

Plane ``k`` (0-based, MAVLink system id ``k + 1``) sends to UDP ``base_port + k`` on
``host`` from its own socket and answers on that socket, so an agent (or any MAVSDK
client) listens with ``udpin://127.0.0.1:<base_port + k>`` exactly as for PX4 SITL instance
``k``. Homes are the mission's start line (``Mission.start_line``) at its geographic origin.

Ground station. With ``gcs`` (``fmon simplane``'s default: UDP 127.0.0.1:14550, where PX4
SITL sends every instance's ground-station link and QGroundControl listens) each plane also
streams its telemetry from a second socket of its own to that address, and takes commands
on it (RTL, Hold, Land...), answering whoever sent them: a ground station sees every plane
of the team and can command each, beside the agents.

Time. The planes share one clock, their time since boot, which is what every message's
``time_boot_ms``/``time_usec`` carries. It runs ``speed`` times faster than the wall clock:
physics (50 Hz of plane time), telemetry rates, setpoint time-outs (0.5 s to enter offboard,
``COM_OF_LOSS_T`` to leave it) and the battery all scale. A client of a ``speed`` K run must
therefore read time from the autopilot (e.g. MAVSDK's ``attitude_euler().timestamp_us``)
or multiply its wall-clock intervals by K, and stream setpoints at least every
``0.5 / K`` wall seconds (MAVSDK's own 20 Hz repetition covers K <= 10).
One thread: a select loop wakes for the next physics step or an incoming datagram.
"""

from __future__ import annotations

import copy
import logging
import random
import select
import socket
import threading
import time

import numpy as np

from fmon.core import aircraft
from fmon.mission import Mission
from fmon.simplane.autopilot_emulator import EmulatedPx4
from fmon.simplane.throttled_log import ThrottledLog
from fmon.simplane.world import World

log = logging.getLogger("fmon.simplane")

PHYSICS_DT_S = 0.02  #: plane time per physics step (50 Hz)
MAX_CATCH_UP = 50  #: physics steps per loop pass when the machine falls behind


class Simplane:
    """The planes of a mission, their sockets and their shared clock."""

    def __init__(
        self, m: Mission, n: int, *, host: str = "127.0.0.1", base_port: int = 14540,
        speed: float = 1.0, gps_fix_after_s: float = 2.0, battery_mah: float = 16000.0,
        signing_key: bytes | None = None, drop: float = 0.0, drop_seed: int = 0,
        gcs: tuple[str, int] | None = None,
    ) -> None:  # fmt: skip
        if speed <= 0:
            raise ValueError("speed must be positive")
        if not 0.0 <= drop < 1.0:
            raise ValueError("drop must be in [0, 1)")
        #: fault injection: each datagram, sent or received, is lost with probability ``drop``
        #: (a radio link's packet loss; seeded, so a run can be repeated)
        self.drop = drop
        self._loss = random.Random(drop_seed).random
        self.dropped = 0
        self.speed, self.t = speed, 0.0
        self.params = m.plane_params
        line = m.start_line(n)
        self.states = aircraft.PlaneStates(
            np.array([e for e, _, _ in line]), np.array([nn for _, nn, _ in line]),
            np.zeros(n), np.array([y for _, _, y in line]), np.zeros(n),
        )  # fmt: skip
        # the planes' compiled step now, on a copy, not at the first tick (seconds)
        scratch = copy.deepcopy(self.states)
        aircraft.step(scratch, np.zeros(n), np.zeros(n), np.zeros(n), self.params, 0.01)
        geo = m.origin
        self.planes = [
            EmulatedPx4(k + 1, k, self.states, line[k][:2], geo, self.params,
                        m.uav.loiter_radius_m, gps_fix_after_s=gps_fix_after_s,
                        battery_mah=battery_mah, signing_key=signing_key)
            for k in range(n)
        ]  # fmt: skip
        self.dests = [(host, base_port + k) for k in range(n)]
        self.gcs = gcs
        self.sockets: list[socket.socket] = []  #: plane k's API link
        self.gcs_sockets: list[socket.socket] = []  #: plane k's ground-station link
        try:
            for _ in range(n):
                self.sockets.append(_udp_socket(host))
                if gcs is not None:
                    self.gcs_sockets.append(_udp_socket(gcs[0]))
        except OSError:
            self.close()
            raise
        self._by_fd = {s.fileno(): (k, s) for k, s in enumerate(self.sockets)}
        self._by_fd |= {s.fileno(): (k, s) for k, s in enumerate(self.gcs_sockets)}
        self.world: World | None = None  #: the world sim, ticked after every physics step
        self._send_log = ThrottledLog("simplane:")

    def close(self) -> None:
        for s in self.sockets + self.gcs_sockets:
            s.close()
        self.sockets, self.gcs_sockets = [], []

    def __enter__(self) -> Simplane:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def airspeed_report(self) -> list[str]:
        """Per plane, the lowest airspeed flown in each phase and the airframe's minimum."""
        lines = []
        for p in self.planes:
            lowest = ", ".join(f"{k} {v:.1f}" for k, v in sorted(p.min_airspeed.items()))
            floor = float(p.params["FW_AIRSPD_MIN"].value)
            lines.append(f"plane {p.sysid}: lowest airspeed (m/s) {lowest or '-'}; "
                         f"FW_AIRSPD_MIN {floor:.1f}")  # fmt: skip
        return lines

    # -- one pass ---------------------------------------------------------------------
    def _lost(self) -> bool:
        if self.drop and self._loss() < self.drop:
            self.dropped += 1
            return True
        return False

    def _send(
        self, k: int, packets: list[bytes], dest: tuple[str, int] | None = None,
        sock: socket.socket | None = None,
    ) -> None:  # fmt: skip
        """``packets`` from plane ``k``'s API socket (or ``sock``) to ``dest`` (default: its
        agent's port)."""
        for data in packets:
            if self._lost():
                continue
            try:
                (sock or self.sockets[k]).sendto(data, dest or self.dests[k])
            except OSError as err:  # nobody listening (ICMP), buffer full, network down
                self._send_log.warning(f"send{k}", f"plane {k + 1}: send failed: {err}")

    def _stream(self, k: int, packets: list[bytes]) -> None:
        """Telemetry to plane ``k``'s agent and, with ``gcs``, to the ground station."""
        self._send(k, packets)
        if self.gcs is not None:
            self._send(k, packets, self.gcs, self.gcs_sockets[k])

    def step(self) -> None:
        """One physics step of every plane, then the telemetry that fell due."""
        commands = np.array([p.command() for p in self.planes]).reshape(-1, 3)
        alt_before = self.states.alt_m.copy()
        aircraft.step(self.states, commands[:, 0], commands[:, 1], commands[:, 2],
                        self.params, PHYSICS_DT_S)  # fmt: skip
        self.t += PHYSICS_DT_S
        for k, plane in enumerate(self.planes):
            self._stream(k, plane.after_step(self.t, PHYSICS_DT_S, float(alt_before[k]),
                                            float(commands[k, 2])))  # fmt: skip
            self._stream(k, plane.telemetry())
        if self.world is not None:
            self.world.tick(self.states, [p.in_air for p in self.planes])

    def _receive(self, timeout_s: float) -> None:
        readable, _, _ = select.select(
            self.sockets + self.gcs_sockets, [], [], max(0.0, timeout_s)
        )  # fmt: skip
        for ready in readable:
            k, sock = self._by_fd[ready.fileno()]
            for _ in range(256):  # drain, bounded
                try:
                    data, sender = sock.recvfrom(65535)
                except (BlockingIOError, InterruptedError):
                    break
                except OSError as err:  # e.g. ICMP port unreachable reported late
                    self._send_log.warning(f"recv{k}", f"plane {k + 1}: receive error: {err}")
                    break
                if not self._lost():
                    self._send(k, self.planes[k].receive(data), sender, sock)

    def run(self, stop: threading.Event, duration_s: float | None = None) -> None:
        """Fly until ``stop`` is set (or ``duration_s`` of plane time has passed)."""
        wall0 = time.monotonic() - self.t / self.speed
        behind = ThrottledLog("simplane:")
        while not stop.is_set():
            target = (time.monotonic() - wall0) * self.speed
            # catching up after a stall never runs past the duration
            limit = target if duration_s is None else min(target, duration_s)
            steps = 0
            while self.t + PHYSICS_DT_S <= limit + 1e-9 and steps < MAX_CATCH_UP:
                self.step()
                steps += 1
            if steps == MAX_CATCH_UP:
                behind.warning("lag", f"behind the clock by {target - self.t:.2f} s plane time")
            if duration_s is not None and self.t + PHYSICS_DT_S > duration_s + 1e-9:
                return  # no whole physics step left before the duration
            wake = wall0 + (self.t + PHYSICS_DT_S) / self.speed
            self._receive(wake - time.monotonic())


def _udp_socket(host: str) -> socket.socket:
    """A non-blocking UDP socket on an ephemeral port of the interface that reaches host."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        sock.bind((host, 0))
    except OSError:  # host is not one of ours: any interface
        sock.bind(("0.0.0.0", 0))
    sock.setblocking(False)
    return sock
