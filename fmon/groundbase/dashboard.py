"""``fmon dashboard``: the live operations picture in a browser, served from the Zenoh mesh.

The team's read-only ``monitor`` member joins the mesh, takes everything into a ``Watch``
and serves, with aiohttp, one page (``dashboard.html``: no internet at run time, so no
online tiles -- the area is drawn on a latitude/longitude grid) and its data,
``/picture.json`` (``groundbase.picture``), which the page fetches every second. Binds to
loopback unless told otherwise.
"""

from __future__ import annotations

import asyncio
import importlib.resources
import threading

from aiohttp import web

from fmon.core import messages
from fmon.core.admission import Gate
from fmon.groundbase.base import Watch
from fmon.groundbase.picture import History, picture
from fmon.ports import zenoh_mesh as mesh_mod
from fmon.ports.clock import WallClock
from fmon.ports.credentials import Credentials

SAMPLE_S = 1.0  #: wall seconds between samples of the trails and the team's figures


class DashboardError(RuntimeError):
    """The dashboard cannot serve; one line for the user."""


def page() -> bytes:
    return importlib.resources.files("fmon.groundbase").joinpath("dashboard.html").read_bytes()


async def serve(
    mission_id: str, connect: list[str], host: str, port: int, stop: threading.Event,
    creds: Credentials | None = None,
) -> None:  # fmt: skip
    """Serve the page at once (a port in use is one line, before any wait), then join the
    mesh and fetch the mission; until it arrives the data answers 503. Until ``stop``."""
    live: dict[str, object] = {}  # the mission's picture makers, once it is known
    html = page()

    async def index(_: web.Request) -> web.Response:
        return web.Response(body=html, content_type="text/html")

    async def data(_: web.Request) -> web.Response:
        if not live:
            return web.json_response({"waiting": f"for mission {mission_id!r}"}, status=503)
        m, watch, history, clock = live["m"], live["watch"], live["history"], live["clock"]
        body = picture(m, mission_id, watch, history, clock.now())
        return web.json_response(body, headers={"Cache-Control": "no-store"})

    app = web.Application()
    app.router.add_get("/", index)
    app.router.add_get("/picture.json", data)
    runner = web.AppRunner(app, access_log=None)
    await runner.setup()
    try:
        try:
            await web.TCPSite(runner, host, port).start()
        except OSError as err:
            raise DashboardError(f"cannot serve on {host}:{port}: {err.strerror}") from None
        mesh = mesh_mod.Mesh(mission_id, connect, [], creds)
        try:
            print(f"fmon dashboard: http://{host}:{port}/ waiting for mission {mission_id!r}",
                  flush=True)  # fmt: skip
            announce, m = await asyncio.to_thread(
                mesh_mod.wait_for_mission, mesh, 30.0, stop.is_set
            )  # fmt: skip
            clock = WallClock(announce.start_unix_s, announce.time_scale)
            first = messages.unpack_map(announce.fire_bits, m.grid.shape)
            watch = Watch(announce.time_scale, Gate(m.admission(announce.uavs)), clock,
                          m.grid.shape, first=first)  # fmt: skip
            mesh.subscribe("**", watch.see)
            history = History()
            live.update(m=m, watch=watch, history=history, clock=clock)
            print(f"fmon dashboard: mission {mission_id!r} ({m.name}) on http://{host}:{port}/",
                  flush=True)  # fmt: skip
            while not stop.is_set():
                history.sample(m, watch, clock.now())
                await asyncio.sleep(SAMPLE_S)
        finally:
            mesh.close()
    finally:
        await runner.cleanup()
