"""The commands for what a run leaves and what a mission is: ``fmon export`` (GeoJSON,
KML) and ``fmon missions`` (list, show)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from fmon import mission as mission_mod
from fmon.cli_common import (
    EXIT_BAD_INPUT,
    PaperOpt,
    command,
    fail,
    load_mission,
    plural,
)  # fmt: skip


@command("export")
def export(
    kind: Annotated[str, typer.Argument(help="geojson or kml.")],
    source: Annotated[Path, typer.Argument(
        help="A mission log (.mcap) or an offline run's *_manifest.json.")],
    out: Annotated[Path | None, typer.Option(
        help="File to write [out/<source>.geojson|.kml].")] = None,
) -> None:  # fmt: skip
    """A run for GIS tools, in WGS84: the fire's perimeter each minute, UAV and VA tracks,
    loiter circles and coverage discs (an offline run is flown again from its manifest)."""
    from fmon.sim import export as ex

    if kind not in ("geojson", "kml"):
        raise fail(f"export {kind!r}: geojson or kml", EXIT_BAD_INPUT)
    if not source.is_file():
        raise fail(f"{source}: no such file", EXIT_BAD_INPUT)
    try:
        m, result = ex.load_run(source)
    except ex.ExportError as err:
        raise fail(str(err), EXIT_BAD_INPUT) from None
    stem = source.name.removesuffix("_manifest.json")
    stem = stem.removesuffix(".mcap").removesuffix(".fmonlog")
    out = out or Path("out") / f"{stem}.{kind}"
    text = ex.geojson(m, result) if kind == "geojson" else ex.kml(m, result)
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(text)
    except OSError as err:
        raise fail(f"cannot write {out}: {err}") from None
    typer.echo(
        f"{out}: {m.name}, {plural(result.uavs, 'UAV')}, {result.sim_seconds:.0f} s ({kind})"
    )


missions_app = typer.Typer(
    help="The bundled missions: list them (no command), or show one as a mission file.",
    invoke_without_command=True,
)


@missions_app.callback()
def list_missions(ctx: typer.Context) -> None:
    """The bundled missions: list them (no command), or show one as a mission file."""
    if ctx.invoked_subcommand is None:
        for name in mission_mod.bundled_names():
            m = mission_mod.load(name)
            typer.echo(f"{name:9s} {m.mission.description}")


@missions_app.command("show")
def show_mission(
    mission: Annotated[str, typer.Argument(help="A bundled mission's name or a mission file.")],
    paper: PaperOpt = False,
) -> None:
    """Print a mission as a self-contained file (the files it names inlined): `fmon missions
    show exp2_1 > my.toml` is a copy to edit and fly from anywhere."""
    import fmon

    m = load_mission(mission, paper)
    typer.echo(f"# fmon missions show {mission}{' --paper' if paper else ''} (fmon "
               f"{fmon.__version__}): self-contained, the files it names inlined\n")  # fmt: skip
    typer.echo(mission_mod.to_toml(m), nl=False)


def register(app: typer.Typer) -> None:
    app.add_typer(missions_app, name="missions")
