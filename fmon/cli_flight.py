"""``fmon`` commands of the flying stack: simplane, world, autopilot check, agent (the
ground's are in ``cli_ground.py``). ``cli_common.add_commands`` adds the commands to the
main app (``fmon/cli.py``), ``register(app)`` the ``autopilot`` group."""

from __future__ import annotations

import contextlib
import json
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from fmon.cli_common import (
    EXIT_BAD_INPUT,
    CredentialsOpt,
    InsecureOpt,
    JsonOpt,
    MissionOpt,
    SpeedOpt,
    ZenohModeOpt,
    ZenohOpt,
    command,
    fail,
    load_mission,
    log_to_stderr,
    member_credentials,
    plural,
    stop_on_signals,
)  # fmt: skip

if TYPE_CHECKING:
    from fmon.mission import Mission
    from fmon.simplane.server import Simplane


#: plane seconds ``simplane --world`` flies on after the mission's end (the agents' RTL)
WORLD_END_GRACE_S = 120.0


@command("simplane")
def simplane(
    uavs: Annotated[
        int | None, typer.Option(min=1, max=256, help="Planes (default: the mission's team).")
    ] = None,
    mission: MissionOpt = "exp2_1",
    base_port: Annotated[
        int, typer.Option(min=1, max=65535, help="Plane k sends to UDP base-port + k.")
    ] = 14540,
    host: Annotated[str, typer.Option(help="Host the agents listen on.")] = "127.0.0.1",
    speed: SpeedOpt = 1.0,
    duration: Annotated[
        float | None, typer.Option(min=0.1, help="Stop after this much plane time (s).")
    ] = None,
    gps_fix_after: Annotated[
        float, typer.Option(min=0.0, help="Seconds from boot before GPS fix (not armable).")
    ] = 2.0,
    battery_mah: Annotated[float, typer.Option(min=1.0, help="Battery capacity (mAh).")] = 16000.0,
    world: Annotated[
        bool, typer.Option(help="Also run the world sim (true fire, cameras) on Zenoh.")
    ] = False,
    mission_id: Annotated[
        str | None, typer.Option(help="With --world: the ground base's mission id.")
    ] = None,
    zenoh: ZenohOpt = None,
    credentials: CredentialsOpt = None,
    insecure: InsecureOpt = False,
    mavlink_key: Annotated[
        Path | None,
        typer.Option(
            help="MAVLink 2 signing: take only messages signed with this key "
            "(a team's mavlink.key from `fmon keys`), sign all sent."
        ),
    ] = None,
    drop: Annotated[
        float,
        typer.Option(
            min=0.0,
            max=0.9,
            help="Fault injection: the fraction of MAVLink "
            "datagrams lost each way (radio packet loss, seeded).",
        ),
    ] = 0.0,
    gcs: Annotated[
        str,
        typer.Option(
            help="Ground-station link: every plane also streams to UDP HOST:PORT and takes "
            "commands there, as PX4 SITL does (QGroundControl listens on 14550); 'off': none."
        ),
    ] = "127.0.0.1:14550",
    quiet: Annotated[bool, typer.Option(help="Log warnings only.")] = False,
) -> None:
    """Kinematic fixed-wing planes that speak MAVLink like PX4 SITL (a stand-in for it).

    With --world the mission, team size and clock come from the ground base (--mission-id);
    the world sim joins the mesh as the team's ``world`` member (--credentials), and the
    planes stop two minutes after the mission's end unless --duration says otherwise.
    """
    log_to_stderr("warning" if quiet else "info")
    gcs_addr = _gcs_address(gcs)
    signing_key = None
    if mavlink_key is not None:
        from fmon.ports import credentials as credentials_mod

        try:
            signing_key = credentials_mod.read_mavlink_key(mavlink_key)
        except credentials_mod.CredentialError as err:
            raise fail(str(err), EXIT_BAD_INPUT) from None
    with contextlib.ExitStack() as stack:
        mesh = announce = None
        if world:
            creds = member_credentials(credentials, insecure, "world")
            mesh, announce, m = _ground_base_mission(stack, mission_id or mission, zenoh, creds)
            n, speed = announce.uavs, announce.time_scale
        else:
            m = load_mission(mission)
            n = m.team.uavs if uavs is None else uavs
        planes = stack.enter_context(_open_planes(
            m, n, host=host, base_port=base_port, speed=speed,
            gps_fix_after_s=gps_fix_after, battery_mah=battery_mah, signing_key=signing_key,
            drop=drop, gcs=gcs_addr,
        ))  # fmt: skip
        if announce is not None:
            _attach_world(planes, announce, m, mesh)
            if duration is None:  # the mission's end, and time for the planes to get home
                now = (time.time() - announce.start_unix_s) * announce.time_scale
                duration = max(0.0, m.mission.duration_s - now) + WORLD_END_GRACE_S
        stop = stop_on_signals()
        _print_planes(planes, m, speed)
        try:
            planes.run(stop, duration)
        finally:
            for line in planes.airspeed_report():
                typer.echo(line, err=True)


@command("world")
def world(
    mission_id: Annotated[str, typer.Option(help="The ground base's mission id.")],
    zenoh: ZenohOpt = None,
    credentials: CredentialsOpt = None,
    insecure: InsecureOpt = False,
    quiet: Annotated[bool, typer.Option(help="Log warnings only.")] = False,
) -> None:
    """The true fire and the cameras for PX4 SITL or real aircraft, from the agents' states.

    The world sim for autopilots fmon does not emulate: each UAV's camera frames and the
    truth, from the states the agents publish. Runs until the mission's end or Ctrl-C."""
    from fmon.simplane.state_world import StateWorld

    log_to_stderr("warning" if quiet else "info")
    creds = member_credentials(credentials, insecure, "world")
    with contextlib.ExitStack() as stack:
        mesh, announce, m = _ground_base_mission(stack, mission_id, zenoh, creds)
        try:
            sim = StateWorld(announce, m, mesh)
        except ValueError as err:
            raise fail(str(err)) from None
        stop = stop_on_signals()
        team = plural(announce.uavs, "UAV")
        typer.echo(f"world: mission {mission_id!r} ({m.name}, {team}) from the "
                   "agents' states; Ctrl-C stops", err=True)  # fmt: skip
        sim.run(stop, m.mission.duration_s)


def _gcs_address(text: str) -> tuple[str, int] | None:
    """``--gcs HOST:PORT`` (or ``off``), or one clear line."""
    if text.strip().lower() == "off":
        return None
    host, _, port = text.rpartition(":")
    if not host or not port.isdigit() or not 1 <= int(port) <= 65535:
        raise fail(f"--gcs {text!r}: expected HOST:PORT (e.g. 127.0.0.1:14550) or off",
                   EXIT_BAD_INPUT)  # fmt: skip
    return host.strip("[]"), int(port)


def _open_planes(m: Mission, n: int, *, host: str, base_port: int, **options) -> Simplane:
    """``Simplane`` on its sockets, or one clear line: ports past 65535, sockets refused."""
    from fmon.simplane.server import Simplane

    if base_port + n - 1 > 65535:
        raise fail(f"--base-port {base_port} + {n} planes runs past port 65535", EXIT_BAD_INPUT)
    try:
        return Simplane(m, n, host=host, base_port=base_port, **options)
    except OSError as err:
        raise fail(f"cannot open UDP sockets for {host}: {err}") from None


def _attach_world(planes: Simplane, announce, m: Mission, mesh) -> None:
    """The world sim (true fire, cameras, truth) on the planes' clock, or one clear line."""
    from fmon.simplane.world import World

    try:
        planes.world = World(announce, m, mesh)
    except ValueError as err:
        raise fail(str(err)) from None


def _print_planes(planes: Simplane, m: Mission, speed: float) -> None:
    """Where each plane sends and where it starts: what a user wires the agents to."""
    for k, (h, port) in enumerate(planes.dests):
        lat, lon = m.origin.to_geo(*planes.planes[k].home_m)
        typer.echo(f"plane {k + 1}: sysid {k + 1} -> udp {h}:{port}, home {lat:.6f} {lon:.6f}")
    if planes.gcs is not None:
        h, port = planes.gcs
        typer.echo(f"ground station: every plane -> udp {h}:{port} (QGroundControl: a UDP link "
                   f"on port {port}, its default)")  # fmt: skip
    typer.echo(f"{len(planes.dests)} planes of mission {m.name} flying at {speed:g}x real time; "
               "Ctrl-C stops")  # fmt: skip
    sys.stdout.flush()


def _ground_base_mission(
    stack: contextlib.ExitStack, mission_id: str, zenoh: list[str] | None, creds
):
    """Join the mesh (closed with ``stack``) and take the mission the ground base serves."""
    from fmon.ports import zenoh_mesh as mesh_mod

    try:
        mesh = stack.enter_context(
            mesh_mod.Mesh(mission_id, zenoh or [mesh_mod.default_endpoint(creds)], [], creds)
        )
        announce, m = mesh_mod.wait_for_mission(mesh, 30.0)
    except mesh_mod.MeshError as err:
        raise fail(str(err)) from None
    return mesh, announce, m


autopilot_app = typer.Typer(help="The autopilot link (MAVSDK): pre-flight checks.")


@autopilot_app.command("check")
def autopilot_check(
    url: Annotated[
        str, typer.Option(help="MAVSDK connection URL of the autopilot.")
    ] = "udpin://127.0.0.1:14540",
    timeout: Annotated[
        float, typer.Option(min=0.1, max=600.0, help="Seconds to wait for the autopilot.")
    ] = 10.0,
    mission: Annotated[
        str | None,
        typer.Option("--mission", "-m", help="Also check it is at this mission's start point."),
    ] = None,
    uav: Annotated[int, typer.Option(min=0, max=255, help="With --mission: which UAV.")] = 0,
    uavs: Annotated[
        int | None, typer.Option(min=1, max=256, help="With --mission: the team size.")
    ] = None,
    json_out: JsonOpt = False,
) -> None:
    """Connect to an autopilot (PX4, PX4 SITL, fmon simplane) and report whether it can fly:
    type, mode, position, health, battery, its offboard-loss failsafe and airspeed limits,
    and with --mission how far it is from its UAV's start point.

    Exit 0 when it is ready (fixed wing, position, health and battery fine, at its start
    point), 1 otherwise.
    """
    import asyncio
    import dataclasses
    import math

    from fmon.ports import mavsdk_autopilot, preflight

    m = load_mission(mission) if mission else None
    n = (uavs or m.team.uavs) if m else 0
    if m is not None and uav >= n:
        raise fail(f"--uav {uav}: the team has UAVs 0..{n - 1}", EXIT_BAD_INPUT)
    mavsdk_autopilot.route_mavsdk_logs()
    try:
        snap = asyncio.run(mavsdk_autopilot.check(url, timeout, read_timeout_s=min(timeout, 3.0)))
    except mavsdk_autopilot.BadUrlError as err:
        raise fail(str(err), EXIT_BAD_INPUT) from None
    except mavsdk_autopilot.AutopilotError as err:
        raise fail(str(err)) from None
    if m is not None and math.isfinite(snap.lat_deg):
        east, north = m.origin.to_local(snap.lat_deg, snap.lon_deg)
        se, sn, _ = m.start_line(n)[uav]
        lat, lon = m.origin.to_geo(se, sn)
        snap = dataclasses.replace(
            snap, start_distance_m=math.hypot(east - se, north - sn),
            start_tolerance_m=m.team.start_tolerance_m, start_of=f"UAV {uav} of {m.name}",
            start_lat_deg=lat, start_lon_deg=lon,
        )  # fmt: skip
    typer.echo(json.dumps(snap.as_dict()) if json_out else preflight.describe(snap))
    raise typer.Exit(0 if not snap.problems() else 1)


@command("agent")
def agent(
    uav: Annotated[int, typer.Option(min=0, max=255, help="This aircraft's UAV index (0-based).")],
    mission_id: Annotated[str, typer.Option(help="Mission id the ground base serves.")],
    autopilot: Annotated[
        str | None,
        typer.Option(
            help="MAVSDK URL (default udpin://127.0.0.1:<14540 + uav>, loopback only; "
            "serial:///dev/ttyUSB0:57600 for a radio)."
        ),
    ] = None,
    gcs: Annotated[
        str | None,
        typer.Option(
            help="Forward the autopilot link to a ground station at this MAVSDK URL "
            "(udpout://HOST:PORT, e.g. QGroundControl's udpout://127.0.0.1:14550)."
        ),
    ] = None,
    zenoh: ZenohOpt = None,
    listen: Annotated[
        list[str] | None, typer.Option(help="Zenoh endpoint to listen on (repeatable).")
    ] = None,
    zenoh_mode: ZenohModeOpt = "peer",
    mission_timeout: Annotated[
        float, typer.Option(min=0.1, help="Seconds to wait for the ground base.")
    ] = 30.0,
    autopilot_timeout: Annotated[
        float, typer.Option(min=0.1, help="Seconds to wait for the autopilot.")
    ] = 20.0,
    stats: Annotated[
        Path | None, typer.Option(help="Write the run report (JSON) here at exit.")
    ] = None,
    credentials: CredentialsOpt = None,
    insecure: InsecureOpt = False,
    quiet: Annotated[bool, typer.Option(help="Log warnings only.")] = False,
) -> None:
    """Fly one aircraft in the formation: MAVSDK to its autopilot, Zenoh to the team.

    It is the team's member ``uav-<uav>`` (--credentials made by `fmon keys`)."""
    import asyncio

    from fmon.agent import runtime
    from fmon.ports import mavsdk_autopilot as autopilot_mod
    from fmon.ports import zenoh_mesh as mesh_mod
    from fmon.ports.credentials import uav_name

    creds = member_credentials(credentials, insecure, uav_name(uav))
    log_to_stderr("warning" if quiet else "info")
    autopilot_mod.route_mavsdk_logs()
    opts = runtime.AgentOptions(
        uav=uav, mission_id=mission_id,
        autopilot_url=autopilot or f"udpin://127.0.0.1:{14540 + uav}", gcs_url=gcs,
        zenoh_connect=tuple(zenoh or [mesh_mod.default_endpoint(creds)]),
        zenoh_listen=tuple(listen or []), zenoh_mode=zenoh_mode,
        mission_timeout_s=mission_timeout, autopilot_timeout_s=autopilot_timeout,
        stats_path=str(stats) if stats else None, credentials=creds,
    )  # fmt: skip
    try:
        asyncio.run(runtime.run(opts))
    except (runtime.AgentError, mesh_mod.MeshError) as err:
        raise fail(str(err)) from None


def register(app: typer.Typer) -> None:
    app.add_typer(autopilot_app, name="autopilot")
