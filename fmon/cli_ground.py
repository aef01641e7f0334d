"""``fmon`` commands of the ground: keys, groundbase start, monitor, replay.
``cli_common.add_commands`` adds the commands to the main app (``fmon/cli.py``),
``register(app)`` the ``groundbase`` group."""

from __future__ import annotations

import re
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from fmon.cli_common import (
    EXIT_BAD_INPUT,
    CredentialsOpt,
    InsecureOpt,
    JsonOpt,
    MissionOpt,
    PaperOpt,
    SeedOpt,
    SpeedOpt,
    TeamOpt,
    ZenohOpt,
    command,
    fail,
    load_mission,
    member_credentials,
    plural,
    report,
    stop_on_signals,
)  # fmt: skip

if TYPE_CHECKING:
    from fmon.core import messages
    from fmon.mission import Mission


@command("keys")
def keys(
    out: Annotated[Path, typer.Argument(help="New folder for the team's credentials.")],
    uavs: TeamOpt = None,
    mission: MissionOpt = "exp2_1",
    days: Annotated[
        float, typer.Option(min=0.01, max=3650.0, help="Days the credentials are valid.")
    ] = 30.0,
    relays: Annotated[
        int, typer.Option(min=0, max=16, help="Relays to make (fmon relay, docs/relays.md).")
    ] = 0,
) -> None:
    """Make a team's mesh credentials (docs/security.md).

    An authority and one folder per member (the ground base, the world sim, a monitor,
    each UAV, each relay) to pass as --credentials, and a MAVLink signing key."""
    from fmon.ports import credentials

    n = uavs or load_mission(mission).team.uavs
    try:
        made = credentials.make_team(out, n, days, relays=relays)
    except credentials.CredentialError as err:
        raise fail(str(err), EXIT_BAD_INPUT) from None
    for c in made:
        typer.echo(f"{c.name}: --credentials {c.directory}")
    team = plural(n, "UAV") + (f" and {plural(relays, 'relay')}" if relays else "")
    typer.echo(f"team of {team}, valid {days:g} days; keep {out / 'ca.key'} off the "
               "aircraft: it makes new members")  # fmt: skip


@command("relay")
def relay(
    listen: Annotated[
        list[str],
        typer.Option(
            help="Zenoh endpoint to listen on (repeatable), e.g. "
            "tls/0.0.0.0:7448: where agents and other relays connect."
        ),
    ],
    connect: Annotated[
        list[str] | None,
        typer.Option(
            help="Zenoh endpoint to connect to (repeatable): the ground base, or the "
            "relay nearer to it."
        ),
    ] = None,
    credentials: CredentialsOpt = None,
    insecure: InsecureOpt = False,
) -> None:
    """A Zenoh router between agents and the ground base, for a team spread beyond one
    radio's range (docs/relays.md): it forwards the team's messages, and applies the team's
    access rules to what each link brings in.

    It is one of the team's ``relay-<k>`` members (fmon keys --relays)."""
    from fmon.ports import zenoh_mesh as mesh_mod
    from fmon.ports.credentials import relay_names

    creds = member_credentials(credentials, insecure, relay_names())
    stop = stop_on_signals()
    try:
        router = mesh_mod.Mesh("", connect or [], listen, creds, mode="router")
    except mesh_mod.MeshError as err:
        raise fail(str(err)) from None
    name = creds.name if creds else "relay"
    to = f", connected to {', '.join(connect)}" if connect else ""
    typer.echo(f"{name}: routing on {', '.join(listen)}{to}; Ctrl-C stops", err=True)
    with router:
        while not stop.wait(0.5):
            pass


groundbase_app = typer.Typer(help="The ground base: issues the mission, watches, records.")


@groundbase_app.command("start")
def groundbase_start(
    mission: MissionOpt = "exp2_1",
    mission_id: Annotated[
        str | None, typer.Option(help="Id agents ask for (default: the mission's name).")
    ] = None,
    listen: Annotated[
        str | None,
        typer.Option(
            help="Zenoh endpoint agents connect to (default tls/127.0.0.1:7447, "
            "tcp/ with --insecure)."
        ),
    ] = None,
    uavs: Annotated[int | None, typer.Option(min=1, max=256, help="Team size.")] = None,
    seed: SeedOpt = None,
    speed: SpeedOpt = 1.0,
    log: Annotated[Path | None, typer.Option(help="Mission log file.")] = None,
    duration: Annotated[
        float | None,
        typer.Option(
            min=1.0,
            max=86_400.0,
            help="The mission's length (mission s), announced to the team (default: the file's).",
        ),
    ] = None,
    resume: Annotated[
        bool,
        typer.Option(
            help="Continue the mission recorded in --log (a restarted ground base): its "
            "announcement, team and clock again, new records appended; the mission options "
            "are the log's."
        ),
    ] = False,
    force: Annotated[bool, typer.Option(help="Replace an existing --log.")] = False,
    fire: Annotated[
        Path | None,
        typer.Option(
            help="The first fire as it is known now: a GeoJSON perimeter (WGS84 polygons, "
            "holes allowed), in place of the mission's."
        ),
    ] = None,
    cot: Annotated[
        str | None,
        typer.Option(
            help="Send the team to TAK clients as Cursor-on-Target every 3 s: UAV tracks, "
            "VAs, the known fire (udp://HOST:PORT; ATAK's SA multicast: udp://239.2.3.1:6969)."
        ),
    ] = None,
    quiet: Annotated[bool, typer.Option(help="No live table.")] = False,
    paper: PaperOpt = False,
    credentials: CredentialsOpt = None,
    insecure: InsecureOpt = False,
) -> None:
    """Issue the mission and the first fire map over Zenoh; show a live table; record all.

    The ground base is the team's ``base`` member (--credentials made by `fmon keys`).
    Each mission has a log of its own: an existing one is resumed (--resume), replaced
    (--force), or refused."""
    from fmon.core.fire_spread import FireGrowthError
    from fmon.groundbase.base import GroundBase
    from fmon.groundbase.cot import CotUrlError
    from fmon.groundbase.cot import parse_url as parse_cot_url
    from fmon.groundbase.monitor import live_table
    from fmon.ports import zenoh_mesh as mesh_mod

    creds = member_credentials(credentials, insecure, "base")
    listen = listen or mesh_mod.default_endpoint(creds)
    announce, m, mid = _to_issue(mission, paper, mission_id, log, resume, fire)
    if not re.fullmatch(r"[\w.-]{1,64}", mid):
        raise fail(f"--mission-id {mid!r}: letters, digits, '.', '-', '_' only", EXIT_BAD_INPUT)
    log_path = log or Path(f"{mid}.mcap")
    if cot is not None:
        try:
            parse_cot_url(cot)
        except CotUrlError as err:
            raise fail(str(err), EXIT_BAD_INPUT) from None
    try:
        base = GroundBase(
            m, mid, m.mission.seed if seed is None else seed, uavs or m.team.uavs, listen,
            log_path, speed, creds, None if resume else duration, resume=announce,
            replace_log=force, cot_url=cot,
        )  # fmt: skip
    except mesh_mod.MeshError as err:
        raise fail(str(err)) from None
    except FireGrowthError as err:
        raise fail(f"{m.name}: {err}", EXIT_BAD_INPUT) from None
    except FileExistsError:
        raise fail(
            f"the mission log {log_path} exists: --resume continues its mission, "
            "--force replaces it, or choose another --log",
            EXIT_BAD_INPUT,
        ) from None
    except OSError as err:
        raise fail(f"cannot write the mission log {log_path}: {err}") from None
    end = base.m.mission.duration_s
    stop = stop_on_signals()
    how = "resumed" if resume else "mission"
    team = plural(base.announce.uavs, "UAV")
    typer.echo(f"ground base: {how} {mid!r} ({m.name}, {team}) on {listen}, "
               f"log {log_path}", err=True)  # fmt: skip
    with base:
        live_table(base, stop, end, quiet)
    typer.echo(
        f"ground base: {plural(base.log.records, 'message')} recorded in {log_path}", err=True
    )
    if base.log.error is not None:  # the mission flew on; the recording is short
        raise fail(f"the mission log lost {base.log.lost} messages after a write error "
                   f"({base.log.error})")  # fmt: skip


def _to_issue(
    mission: str, paper: bool, mission_id: str | None, log: Path | None, resume: bool,
    fire: Path | None,
) -> tuple[messages.MissionAnnounce | None, Mission, str]:  # fmt: skip
    """The mission a ground base issues and its id: from the mission file (its first fire
    replaced by the perimeter in ``fire``), or with ``resume`` the announcement its log
    starts with (then returned too)."""
    from fmon.groundbase.base import ResumeError, resumable
    from fmon.mission import MissionError, with_perimeter

    if not resume:
        m = load_mission(mission, paper)
        if fire is not None:
            try:
                m = with_perimeter(m, fire)
            except MissionError as err:
                raise fail(str(err), EXIT_BAD_INPUT) from None
        return None, m, mission_id or m.name
    if fire is not None:
        raise fail("--fire: a resumed mission keeps the fire it was announced with",
                   EXIT_BAD_INPUT)  # fmt: skip
    if log is None:
        raise fail("--resume needs the --log of the mission to continue", EXIT_BAD_INPUT)
    try:
        announce, m = resumable(log)
    except ResumeError as err:
        raise fail(str(err), EXIT_BAD_INPUT) from None
    if mission_id is not None and mission_id != announce.mission_id:
        raise fail(f"--mission-id {mission_id!r}: {log} holds mission "
                   f"{announce.mission_id!r}", EXIT_BAD_INPUT)  # fmt: skip
    return announce, m, announce.mission_id


@command("monitor")
def monitor(
    mission_id: Annotated[str, typer.Option(help="Mission id to watch.")],
    zenoh: ZenohOpt = None,
    credentials: CredentialsOpt = None,
    insecure: InsecureOpt = False,
) -> None:
    """A live terminal view of a running mission (any machine on the mesh).

    It is the team's read-only ``monitor`` member."""
    from fmon.groundbase import monitor as monitor_mod
    from fmon.ports import zenoh_mesh as mesh_mod

    creds = member_credentials(credentials, insecure, "monitor")
    try:
        stop = stop_on_signals()
        monitor_mod.monitor(mission_id, zenoh or [mesh_mod.default_endpoint(creds)], stop, creds)
    except mesh_mod.MeshError as err:
        raise fail(str(err)) from None


@command("dashboard")
def dashboard(
    mission_id: Annotated[str, typer.Option(help="Mission id to watch.")],
    zenoh: ZenohOpt = None,
    host: Annotated[
        str, typer.Option(help="Address to serve the page on (loopback: this machine only).")
    ] = "127.0.0.1",
    port: Annotated[int, typer.Option(min=1, max=65535, help="TCP port of the page.")] = 8080,
    credentials: CredentialsOpt = None,
    insecure: InsecureOpt = False,
) -> None:
    """The live operations picture in a browser: the fire, the UAVs, their VAs and the
    team's figures, from the mesh (http://HOST:PORT/; no internet needed).

    It is the team's read-only ``monitor`` member."""
    import asyncio

    from fmon.groundbase import dashboard as dashboard_mod
    from fmon.ports import zenoh_mesh as mesh_mod

    creds = member_credentials(credentials, insecure, "monitor")
    stop = stop_on_signals()
    try:
        asyncio.run(dashboard_mod.serve(
            mission_id, zenoh or [mesh_mod.default_endpoint(creds)], host, port, stop, creds,
        ))  # fmt: skip
    except (mesh_mod.MeshError, dashboard_mod.DashboardError) as err:
        raise fail(str(err)) from None


@command("replay")
def replay_log(
    log: Annotated[Path, typer.Argument(help="Mission log written by the ground base.")],
    out: Annotated[Path, typer.Option(help="Directory for the CSV and figures.")] = Path("out"),
    duration: Annotated[
        float | None, typer.Option(min=1.0, help="Mission seconds to replay.")
    ] = None,
    json_out: JsonOpt = False,
) -> None:
    """A recorded mission -> the six metrics, the per-second CSV and the figures of fmon sim."""
    from fmon.groundbase.replay import ReplayError, replay_mission

    try:
        m, result = replay_mission(log, duration)
    except ReplayError as err:
        raise fail(str(err), EXIT_BAD_INPUT) from None
    stem = f"{log.stem}_replay"
    from fmon.cli_outputs import file_sha256

    extra = {"log": str(log), "log_sha256": file_sha256(log), "duration_s": duration}
    report(m, result.uavs, result.seed, "replay", stem, result, out, json_out, extra=extra)


log_app = typer.Typer(help="Mission logs: the MCAP files the ground base records.")


@log_app.command("convert")
def convert_log(
    old: Annotated[Path, typer.Argument(help="A mission log of fmon 0.1 (.fmonlog).")],
    new: Annotated[Path | None, typer.Argument(help="The MCAP log to write [OLD.mcap].")] = None,
) -> None:
    """An old mission log -> MCAP (docs/mission-log.md); the old file is left as it is."""
    from fmon.core import messages
    from fmon.groundbase import foxglove
    from fmon.groundbase import log as mission_log
    from fmon.groundbase.base import announced

    new = new or old.with_suffix(".mcap")
    if not old.is_file():
        raise fail(f"{old}: no such file", EXIT_BAD_INPUT)
    if new.exists():
        raise fail(f"{new} exists: give another name, or remove it", EXIT_BAD_INPUT)
    found = announced(mission_log.read(old))
    if found is None:
        raise fail(f"{old}: no mission announcement in the log", EXIT_BAD_INPUT)
    announce, m = found
    first = messages.unpack_map(announce.fire_bits, m.grid.shape)
    view = foxglove.derive_for(m, first, announce.start_unix_s, announce.time_scale)
    try:
        n = mission_log.convert(old, new, view)
    except OSError as err:
        raise fail(f"cannot write {new}: {err}") from None
    typer.echo(f"{new}: {plural(n, 'record')} of mission {announce.mission_id}")


def register(app: typer.Typer) -> None:
    app.add_typer(groundbase_app, name="groundbase")
    app.add_typer(log_app, name="log")
