"""Shared fixtures: small grids and the bundled missions."""

from __future__ import annotations

import contextlib
import math
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import IO

import numpy as np
import pytest

from fmon import mission
from fmon.sim.full import FMON, Supervisor, free_udp_range

# Tests send SIGINT to fmon children as a user's Ctrl-C at a terminal. A shell that starts
# a job in the background (``.ci/run &``, nohup, a CI runner without a terminal) hands it
# SIGINT *ignored*; children inherit that, and Python then never raises KeyboardInterrupt:
# the child runs to the end and exits 0. A handled signal is reset to the default on exec,
# so with one installed here every child starts with Ctrl-C working as it does for a user.
if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)


@pytest.fixture(scope="session")
def exp1() -> mission.Mission:
    return mission.load("exp1")


@pytest.fixture(scope="session")
def small() -> mission.Mission:
    return mission.load("small")


@pytest.fixture(scope="session")
def team(tmp_path_factory) -> Path:
    """A team of 4's credentials and two relays' (``fmon keys --relays 2``): ``team /
    "uav-0"`` is UAV 0's folder, ``team / "relay-1"`` relay 1's."""
    from fmon.ports.credentials import make_team

    out = tmp_path_factory.mktemp("team") / "creds"
    make_team(out, 4, days=1.0, relays=2)
    return out


def fast_fire_mission(folder: Path) -> Path:
    """The small mission as a file whose fire spreads ten times as fast: the base's first
    map holds the fire at t = 0, so a camera has news to report soon after it gets there."""
    import msgspec

    small = mission.load("small")
    fast = msgspec.structs.replace(small, fire=msgspec.structs.replace(small.fire, p_spread=0.25))
    path = folder / "fast.toml"
    path.write_text(mission.to_toml(fast))
    return path


def start_secure_base(
    sup: Supervisor, mission_file: Path, mission_id: str, listen: str, uavs: int,
    log_path: Path, duration_s: float, speed: float, credentials: Path,
) -> subprocess.Popen:  # fmt: skip
    """A ground base on the team's mesh (``credentials``: its own), started through ``sup``
    and up: its mission announced."""
    base = sup.start("groundbase", [
        *FMON, "groundbase", "start", "--mission", str(mission_file), "--mission-id", mission_id,
        "--listen", listen, "--uavs", str(uavs), "--log", str(log_path), "--duration",
        f"{duration_s:g}", "--quiet", "--speed", f"{speed:g}", "--credentials", str(credentials),
    ])  # fmt: skip
    sup.wait_for_line(base, "ground base: mission", 30)
    return base


def stop_processes(procs: Sequence[subprocess.Popen], grace_s: float = 15.0) -> None:
    """SIGTERM every process, then wait for each; SIGKILL whoever outlives ``grace_s``."""
    for p in procs:
        if p.poll() is None:
            p.terminate()
    for p in procs:
        try:
            p.wait(timeout=grace_s)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait(timeout=10)


class Heard:
    """What one Zenoh session received, thread-safe; ``wait_for`` a payload, bounded."""

    def __init__(self) -> None:
        self.items: list[tuple[str, bytes]] = []
        self._cv = threading.Condition()

    def __call__(self, key: str, payload: bytes) -> None:
        with self._cv:
            self.items.append((key, payload))
            self._cv.notify_all()

    def wait_for(self, payload: bytes, timeout_s: float = 10.0) -> None:
        deadline = time.monotonic() + timeout_s
        with self._cv:
            while not any(p == payload for _, p in self.items):
                left = deadline - time.monotonic()
                assert left > 0, f"{payload!r} never arrived; heard {self.items}"
                self._cv.wait(left)

    def payloads(self) -> set[bytes]:
        with self._cv:
            return {p for _, p in self.items}


def eq1_arc(
    east: float, north: float, yaw: float, speed: float, omega: float, t: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Positions at the times ``t`` of a plane flying a constant-rate turn, eq. 1 in closed
    form with numpy: the reference the compiled arcs (``avoidance``) are held to."""
    if abs(omega) < 1e-6:
        return east + speed * np.cos(yaw) * t, north + speed * np.sin(yaw) * t
    rad = speed / omega
    heading = yaw + omega * t
    return (east + rad * (np.sin(heading) - math.sin(yaw)),
            north - rad * (np.cos(heading) - math.cos(yaw)))  # fmt: skip


def disc_fire(m: mission.Mission, radius_cells: float = 12.0) -> np.ndarray:
    """A round fire of ``radius_cells`` at the centre of the mission's grid."""
    return m.grid.disc(radius_cells * m.grid.cell_m)


def run_fmon(args: Sequence[str], timeout: float = 120.0) -> subprocess.CompletedProcess[str]:
    """Run the CLI in a child process (``python -m fmon``), bounded by a timeout."""
    return subprocess.run(
        [sys.executable, "-m", "fmon", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        check=False,
    )


@contextlib.contextmanager
def fmon_child(*args: str) -> Iterator[subprocess.Popen[str]]:
    """``python -m fmon ARGS`` with piped output; killed on the way out if still running."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "fmon", *args],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        yield proc
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=10)


free_udp_base = free_udp_range  #: the stack's own helper (fmon/sim/full.py)


class SimplaneProcess:
    """A running ``fmon simplane`` child on loopback (see the ``simplane`` fixture)."""

    def __init__(
        self, proc: subprocess.Popen[str], log: IO[str], base_port: int, n: int, speed: float
    ) -> None:
        self.proc, self.log, self.base_port, self.n, self.speed = proc, log, base_port, n, speed

    def url(self, k: int = 0) -> str:
        return f"udpin://127.0.0.1:{self.base_port + k}"

    def stop(self) -> str:
        """Stop the child (SIGTERM, then SIGKILL) and return what it logged on stderr."""
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(timeout=5)
        self.log.seek(0)
        return self.log.read()


@pytest.fixture
def simplane():
    """Factory: ``simplane(n, speed=2.0, *extra_args)`` starts planes on free loopback ports
    (no ground-station stream unless ``extra_args`` ask for one with ``--gcs``).

    Every child started is stopped when the test ends, whatever happens.
    """
    import time

    started: list[SimplaneProcess] = []

    def start(n: int = 1, speed: float = 2.0, *extra: str) -> SimplaneProcess:
        base = free_udp_base(n)
        if "--gcs" not in extra:  # no stream to a real ground station's port from a test
            extra = (*extra, "--gcs", "off")
        # a file, not a pipe: a chatty child never blocks; closed in the fixture's finally
        log = tempfile.TemporaryFile("w+")  # noqa: SIM115
        proc = subprocess.Popen(
            [sys.executable, "-m", "fmon", "simplane", "--uavs", str(n), "--mission", "small",
             "--base-port", str(base), "--host", "127.0.0.1", "--speed", str(speed), *extra],
            stdout=subprocess.PIPE, stderr=log, text=True,
        )  # fmt: skip
        sp = SimplaneProcess(proc, log, base, n, speed)
        started.append(sp)
        deadline = time.monotonic() + 30
        assert proc.stdout is not None
        for line in proc.stdout:  # the banner ends with the "flying" line
            if "flying" in line or time.monotonic() > deadline:
                break
        assert proc.poll() is None, sp.stop()
        return sp

    try:
        yield start
    finally:
        for sp in started:
            sp.stop()
            sp.log.close()


#: modules whose tests start processes, bind loopback ports or fly in real time: under
#: pytest-xdist they share one worker (``--dist loadgroup``), one at a time, so their ports
#: never race and their clocks are not starved by one another; the offline tests fill the
#: other workers
LIVE_MODULES = frozenset({
    "test_cot", "test_dashboard", "test_groundbase", "test_mesh_security", "test_simplane_cli",
    "test_simplane_gcs", "test_simplane_mavsdk", "test_stack", "test_state_world",
    "test_relays",
})  # fmt: skip


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    for item in items:
        if item.module is not None and item.module.__name__.rpartition(".")[2] in LIVE_MODULES:
            item.add_marker(pytest.mark.xdist_group("live"))
