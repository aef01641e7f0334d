"""``fmon sim --full``: the whole distributed stack on loopback, supervised.

Starts, as child processes of this one: the ground base (Zenoh listener on a free loopback
port, mission log), ``fmon simplane --world`` (N planes on free UDP ports + the true fire
and cameras), and one ``fmon agent`` per plane. Their logs go to files in the output
directory. It stops every child when the mission ends (the ground base exits at its
duration), on Ctrl-C, and as soon as one child dies with a non-zero code (then
``FullRunError`` says which, with the last line it logged). The metrics come from the
mission log (``groundbase/replay.py``), so they are what the operators' recording says.

The mesh is secure by default: the run makes throw-away team credentials
(``ports/credentials.py``) in a private temporary folder, gives each child its member's
folder, and deletes them all when the children stop (``secure=False``: an open mesh).
"""

from __future__ import annotations

import contextlib
import math
import os
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import IO

from fmon.core.run_result import RunResult
from fmon.groundbase.replay import replay
from fmon.mission import Mission
from fmon.ports.credentials import BASE, WORLD, CredentialError, make_team, uav_name


class FullRunError(RuntimeError):
    """A child of the full stack failed; one line naming it."""


@dataclass
class Child:
    name: str
    proc: subprocess.Popen[bytes]
    log_path: Path
    log: IO[bytes]
    tier: int = 0  #: stopped after every child of a higher tier

    def last_line(self) -> str:
        self.log.flush()
        lines = [x for x in self.log_path.read_text(errors="replace").splitlines() if x.strip()]
        return lines[-1].strip() if lines else "(no output)"


class Supervisor:
    """Child processes that live and die together."""

    def __init__(self, log_dir: Path) -> None:
        self.log_dir = log_dir
        self.children: list[Child] = []
        self._scratch: Path | None = None

    def scratch(self) -> Path:
        """A private folder (mode 0700) that lives until ``stop_all``: throw-away secrets."""
        if self._scratch is None:
            self._scratch = Path(tempfile.mkdtemp(prefix="fmon-run-"))
        return self._scratch

    def start(self, name: str, args: list[str], tier: int = 0) -> Child:
        path = self.log_dir / f"{name}.log"
        log = open(path, "wb")  # noqa: SIM115 - closed in stop_all
        # the child stops when this process is gone, even killed (cli_common.die_with_parent)
        env = {**os.environ, PARENT_ENV: str(os.getpid())}
        proc = subprocess.Popen(args, stdout=log, stderr=subprocess.STDOUT,
                                stdin=subprocess.DEVNULL, env=env)  # fmt: skip
        child = Child(name, proc, path, log, tier)
        self.children.append(child)
        return child

    def forget(self, child: Child) -> None:
        """Stop watching a child that was ended on purpose (its exit is not a failure)."""
        self.children.remove(child)
        child.log.close()

    def failed(self) -> Child | None:
        """The first child that exited with a non-zero code, if any."""
        for c in self.children:
            if c.proc.poll() not in (None, 0):
                return c
        return None

    def check(self) -> None:
        """``FullRunError`` naming the first child that exited with a non-zero code."""
        bad = self.failed()
        if bad is not None:
            raise FullRunError(f"{bad.name} exited with code {bad.proc.returncode}: "
                               f"{bad.last_line()}")  # fmt: skip

    def wait_for_line(self, child: Child, text: str, timeout_s: float) -> None:
        deadline = time.monotonic() + timeout_s
        while text not in child.log_path.read_text(errors="replace"):
            self.check()
            if time.monotonic() > deadline:
                raise FullRunError(f"{child.name} did not say {text!r} within {timeout_s:g} s: "
                                   f"{child.last_line()}")  # fmt: skip
            time.sleep(0.05)

    def wait_for_exit(self, child: Child, timeout_s: float = math.inf) -> None:
        """Until ``child`` exits (0, else ``FullRunError``); fail fast if any other dies."""
        if not self.wait(child, timeout_s):
            raise FullRunError(f"{child.name} still running after {timeout_s:g} s")

    def wait(self, child: Child, timeout_s: float) -> bool:
        """``wait_for_exit`` for at most ``timeout_s``: whether ``child`` has exited."""
        deadline = time.monotonic() + timeout_s
        while child.proc.poll() is None:
            self.check()
            if time.monotonic() > deadline:
                return False
            time.sleep(0.2)
        self.check()
        return True

    def kill(self, child: Child) -> None:
        """End ``child`` at once (SIGKILL, as a crash) and stop watching it."""
        child.proc.kill()
        child.proc.wait(timeout=10)
        self.forget(child)

    def stop_all(self, grace_s: float = 15.0) -> None:
        """SIGINT tier by tier, highest first (agents land their planes while the planes
        still fly), then SIGKILL whoever outlives ``grace_s``."""
        deadline = time.monotonic() + grace_s
        for tier in sorted({c.tier for c in self.children}, reverse=True):
            group = [c for c in self.children if c.tier == tier]
            for c in group:
                if c.proc.poll() is None:
                    with contextlib.suppress(ProcessLookupError):
                        c.proc.send_signal(signal.SIGINT)
            for c in group:
                try:
                    c.proc.wait(timeout=max(0.1, deadline - time.monotonic()))
                except subprocess.TimeoutExpired:
                    c.proc.kill()
                    c.proc.wait(timeout=5)
        for c in self.children:
            c.log.close()
        if self._scratch is not None:
            shutil.rmtree(self._scratch, ignore_errors=True)
            self._scratch = None


def free_tcp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def free_udp_range(n: int) -> int:
    """A base port with ``n`` consecutive free UDP ports on loopback."""
    for _ in range(200):
        base = 20000 + secrets.randbelow(40000 - n)
        socks: list[socket.socket] = []
        try:
            for k in range(n):
                s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                socks.append(s)
                s.bind(("127.0.0.1", base + k))
            return base
        except OSError:
            continue
        finally:
            for s in socks:
                s.close()
    raise FullRunError("no free UDP port range on 127.0.0.1")


FMON = [sys.executable, "-m", "fmon"]
PARENT_ENV = "FMON_PARENT_PID"  #: the parent a child watches (``cli_common.die_with_parent``)


@dataclass(frozen=True, slots=True)
class Stack:
    """Where one loopback stack listens: the ground base's Zenoh endpoint, the planes' ports,
    and the run's team credentials (None: an open mesh)."""

    mission_id: str
    zenoh: str
    base_port: int
    team_dir: Path | None = None
    #: where the planes stream their ground-station link (``fmon simplane --gcs``)
    gcs: str = "127.0.0.1:14550"

    def member(self, name: str) -> list[str]:
        """The command-line options that make a child the team's member ``name``."""
        if self.team_dir is None:
            return ["--insecure"]
        return ["--credentials", str(self.team_dir / name)]

    def agent_args(self, k: int, *extra: str) -> list[str]:
        return [*FMON, "agent", "--uav", str(k), "--mission-id", self.mission_id,
                "--zenoh", self.zenoh, "--autopilot", f"udpin://127.0.0.1:{self.base_port + k}",
                *self.member(uav_name(k)), *extra]  # fmt: skip

    def simplane_args(self) -> list[str]:
        """The emulated planes and the world sim, joining the ground base's mission."""
        return [*FMON, "simplane", "--world", "--mission-id", self.mission_id, "--zenoh",
                self.zenoh, "--base-port", str(self.base_port), "--host", "127.0.0.1",
                "--gcs", self.gcs, "--quiet", *self.member(WORLD)]  # fmt: skip


def start_stack(
    sup: Supervisor, mission_arg: str, mission_id: str, uavs: int, log_path: Path,
    duration_s: float, *ground_base_args: str, secure: bool = True,
    gcs: str = "127.0.0.1:14550",
) -> tuple[Child, Child, Stack]:  # fmt: skip
    """Ground base (tier 0) then simplane + world (tier 1) on free loopback ports, each
    waited for; the agents (tier 2, ``Stack.agent_args``) are the caller's. ``secure``:
    throw-away credentials for the team (in ``sup.scratch()``), mutual TLS on the mesh."""
    team_dir = None
    if secure:
        team_dir = sup.scratch() / "team"
        try:
            make_team(team_dir, uavs, days=2.0)
        except CredentialError as err:
            raise FullRunError(str(err)) from None
    scheme = "tls" if secure else "tcp"
    stack = Stack(mission_id, f"{scheme}/127.0.0.1:{free_tcp_port()}", free_udp_range(uavs),
                  team_dir, gcs)  # fmt: skip
    base = sup.start("groundbase", [
        *FMON, "groundbase", "start", "--mission", mission_arg, "--mission-id", mission_id,
        "--listen", stack.zenoh, "--uavs", str(uavs), "--log", str(log_path),
        "--duration", str(duration_s), "--quiet", "--force", *stack.member(BASE),
        *ground_base_args,
    ])  # fmt: skip
    sup.wait_for_line(base, "ground base: mission", 30)
    planes = sup.start("simplane", stack.simplane_args(), tier=1)
    sup.wait_for_line(planes, "flying at", 30)
    return base, planes, stack


def _fly(
    sup: Supervisor,
    base: Child,
    agents: list[Child],
    lost: dict[int, float],
    speed: float,
    progress: Callable[[float], None] | None = None,
) -> None:
    """Until the ground base ends the mission, killing the ``lost`` agents on the way;
    ``progress`` is told the mission time (from the wall since the planes came up) each
    second."""
    t0 = time.monotonic()
    kills = sorted(lost.items(), key=lambda loss: loss[1])
    while True:
        due = t0 + kills[0][1] / speed if kills else math.inf
        if sup.wait(base, min(1.0, max(0.0, due - time.monotonic()))):
            return  # the mission has ended
        if kills and time.monotonic() >= due:
            sup.kill(agents[kills.pop(0)[0]])
        if progress is not None:
            progress((time.monotonic() - t0) * speed)


def run_full(
    mission_arg: str, m: Mission, uavs: int, seed: int, duration_s: float, speed: float,
    out: Path, lost: dict[int, float] | None = None, secure: bool = True,
    stem: str | None = None, progress: Callable[[float], None] | None = None,
) -> RunResult:  # fmt: skip
    """Fly ``m`` with the full stack; the metrics as the offline engine reports them.

    ``secure``: throw-away credentials and mutual TLS (``start_stack``); False: an open mesh.
    ``stem``: the name of the mission log in ``out`` (default from mission, team and seed);
    ``progress``: told the mission time once a second while the team flies.
    ``lost``: agent -> mission time (s) it is killed (SIGKILL, a crash: its plane falls into
    the autopilot's offboard-loss Hold, as PX4's does), a second or two after the time asked
    (the clock is read from the wall since the planes came up). Not a failure of the run.
    """
    out.mkdir(parents=True, exist_ok=True)
    mission_id = f"{m.name}-{os.getpid()}-{secrets.token_hex(3)}"
    log_path = out / f"{stem or f'{m.name}_{uavs}uav_seed{seed}_full'}.mcap"
    log_path.unlink(missing_ok=True)
    sup = Supervisor(out)
    wall0 = time.monotonic()
    try:
        profile = ["--paper"] if m.mission.profile == "paper" else []
        base, _, stack = start_stack(sup, mission_arg, mission_id, uavs, log_path, duration_s,
                                  "--seed", str(seed), "--speed", str(speed),
                                  *profile, secure=secure)  # fmt: skip
        agents = [
            sup.start(f"agent-{k}", stack.agent_args(k, "--stats", str(out / f"agent-{k}.json")),
                      tier=2)
            for k in range(uavs)
        ]  # fmt: skip
        _fly(sup, base, agents, lost or {}, speed, progress)
    finally:
        sup.stop_all()
    result = replay(log_path, duration_s)
    result.wall_seconds = time.monotonic() - wall0
    result.stats["log"] = str(log_path)  # type: ignore[assignment]
    return result
