"""The operators' view: a live table of the team (ground base and ``fmon monitor``)."""

from __future__ import annotations

import contextlib
import threading
import time

from rich.console import Console
from rich.live import Live
from rich.table import Table

from fmon.core import messages
from fmon.core.admission import Gate
from fmon.groundbase.base import GroundBase, Watch
from fmon.mission import Mission
from fmon.ports import zenoh_mesh as mesh_mod
from fmon.ports.clock import WallClock
from fmon.ports.credentials import Credentials

COLUMNS = ("UAV", "mode", "lat lon", "VA east north (m)", "alt (m)", "thrust", "age (s)")


def _coverage(cov: float | None) -> str:
    return "?" if cov is None else f"{cov:.3f}"


def caption(watch: Watch, m: Mission, t: float) -> str:
    """The team's figures, each saying what it is measured against: the fire the team
    knows (the first fire and the UAVs' maps: a real flight has it), and the true fire
    only where a world sim publishes one."""
    parts = [f"t {t:.0f} s"]
    known = watch.known(m)
    if known is not None:
        parts.append(f"known fire {known[0]} cells, VA coverage {_coverage(known[1])} "
                     "(the team's maps)")  # fmt: skip
    fire = watch.fire_cells(m)
    if fire is None:
        parts.append("true fire and coverage: need a world sim")
    else:
        parts.append(f"true fire {fire} cells, VA coverage {_coverage(watch.va_coverage(m))} "
                     "(world sim)")  # fmt: skip
    parts.append(f"{watch.messages} messages, {watch.rejected} rejected")
    return "   ".join(parts)


def render(title: str, watch: Watch, m: Mission, t: float) -> Table:
    table = Table(*COLUMNS, title=title, caption=caption(watch, m, t))
    for row in watch.rows(m.origin):
        table.add_row(*row)
    return table


def live_table(base: GroundBase, stop: threading.Event, end_s: float, quiet: bool) -> None:
    """Until ``stop`` or the mission's end: flush the log, refresh the table, once a second."""
    title = f"fmon ground base: {base.announce.mission_id}"
    console = Console(stderr=True)
    view = contextlib.nullcontext() if quiet else Live(console=console, auto_refresh=False)
    with view as live:
        while not stop.is_set() and base.mission_time() < end_s:
            stop.wait(min(1.0, max(0.05, (end_s - base.mission_time()) / base.announce.time_scale)))
            base.log.flush()
            if live is not None:
                live.update(render(title, base.watch, base.m, base.mission_time()), refresh=True)
    base.log.flush()


def monitor(
    mission_id: str, connect: list[str], stop: threading.Event, creds: Credentials | None = None
) -> None:
    """``fmon monitor``: join the mesh, fetch the mission, show the table until ``stop``."""
    mesh = mesh_mod.Mesh(mission_id, connect, [], creds)
    try:
        where = ", ".join(connect) or "the default endpoint"
        Console(stderr=True).print(f"fmon monitor: waiting for mission {mission_id!r} on "
                                   f"{where} (up to 30 s) ...", highlight=False)  # fmt: skip
        announce, m = mesh_mod.wait_for_mission(mesh, 30.0, stop.is_set)
        clock = WallClock(announce.start_unix_s, announce.time_scale)
        first = messages.unpack_map(announce.fire_bits, m.grid.shape)
        watch = Watch(announce.time_scale, Gate(m.admission(announce.uavs)), clock, m.grid.shape,
                      first=first)  # fmt: skip
        mesh.subscribe("**", watch.see)
        title = f"fmon monitor: {mission_id}"
        with Live(console=Console(), auto_refresh=False) as live:
            while not stop.is_set():
                t = (time.time() - announce.start_unix_s) * announce.time_scale
                live.update(render(title, watch, m, t), refresh=True)
                stop.wait(1.0)
    finally:
        mesh.close()
