"""The ``fmon`` command line (typer). Errors a user can cause end in one line, exit != 0."""

from __future__ import annotations

import contextlib
import json
import signal
import sys
from pathlib import Path
from typing import Annotated

import numpy as np
import typer

from fmon import cli_data, cli_flight, cli_ground, cli_sweeps
from fmon.cli_common import (
    EXIT_BAD_INPUT,
    JsonOpt,
    MissionOpt,
    PaperOpt,
    SeedOpt,
    SpeedOpt,
    TeamOpt,
    add_commands,
    die_with_parent,
    fail,
    load_mission,
    parse_losses,
    plural,
    report,
    run_stem,
)  # fmt: skip

app = typer.Typer(
    name="fmon",
    help="Persistent wildfire monitoring with a team of fixed-wing UAVs.",
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    add_completion=False,
)
fire_app = typer.Typer(help="The true fire world (cellular automaton, paper sec. 3.3).")
app.add_typer(fire_app, name="fire")


def _version(value: bool) -> None:
    if value:
        import fmon

        commit = fmon.commit()
        typer.echo(f"fmon {fmon.__version__}" + (f" (commit {commit})" if commit else ""))
        raise typer.Exit()


@app.callback()
def _main(
    version: Annotated[
        bool,
        typer.Option("--version", callback=_version, is_eager=True,
                     help="Print fmon's version (and the git commit of a checkout) and exit."),
    ] = False,
) -> None:  # fmt: skip
    """Persistent wildfire monitoring with a team of fixed-wing UAVs."""


@fire_app.command("preview")
def fire_preview(
    mission: MissionOpt = "exp1",
    seed: SeedOpt = None,
    out: Annotated[Path | None, typer.Option(help="PNG to write.")] = None,
    json_out: JsonOpt = False,
) -> None:
    """Grow the mission's fire, run its fire updates and draw it (like the paper's fig. 2)."""
    from fmon import plots
    from fmon.core import fire_spread

    m = load_mission(mission)
    seed = m.mission.seed if seed is None else seed
    try:
        world = fire_spread.initial_fire(m.grid, m.fire_start, np.random.default_rng(seed))
    except fire_spread.FireGrowthError as err:
        raise fail(f"{m.name}: {err}", EXIT_BAD_INPUT) from None
    initial_state = world.state.copy()
    initial = world.fire_cells
    for _ in range(m.mission.fire_updates):
        world.step()
    out = out or Path(f"fire_{m.name}_seed{seed}.png")
    try:
        plots.fire_states(
            m.grid,
            [(f"start: {initial} cells", initial_state),
             (f"after {world.steps} updates: {world.fire_cells} cells", world.state)],
            out,
            f"{m.name} (seed {seed}): burning red, burned black",
        )  # fmt: skip
    except OSError as err:
        raise fail(f"cannot write {out}: {err}") from None
    record = {
        "mission": m.name,
        "seed": seed,
        "initial_cells": initial,
        "final_cells": world.fire_cells,
        "updates": world.steps,
    }
    if json_out:
        typer.echo(json.dumps(record))
    else:
        typer.echo(
            f"{m.name} seed {seed}: {initial} -> {world.fire_cells} cells on fire "
            f"after {world.steps} updates; picture: {out}"
        )


def _preparing(quiet: bool) -> contextlib.AbstractContextManager:
    """A note on stderr while the engine is made: on a first run (or after an upgrade) numba
    compiles fmon's kernels then, about half a minute before the progress bar."""
    if quiet:
        return contextlib.nullcontext()
    from rich.console import Console

    return Console(stderr=True).status(
        "preparing the fire and the brains (a first run also compiles fmon's kernels)"
    )


def _run_with_progress(engine, label: str):
    from rich.console import Console
    from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

    with Progress(
        TextColumn(label), BarColumn(), TextColumn("{task.completed:.0f}/{task.total:.0f} s"),
        TimeRemainingColumn(), console=Console(stderr=True),  # stdout: the results only
    ) as bar:  # fmt: skip
        task = bar.add_task("sim", total=engine.duration_s)
        return engine.run(lambda t: bar.update(task, completed=t))


@app.command("sim")
def sim(
    uavs: TeamOpt = None,
    mission: MissionOpt = "exp2_1",
    seed: SeedOpt = None,
    duration: Annotated[float | None, typer.Option(min=1.0, help="Simulated seconds.")] = None,
    out: Annotated[Path, typer.Option(help="Directory for the CSV and figures.")] = Path("out"),
    full: Annotated[
        bool,
        typer.Option(
            help="The distributed stack on loopback: ground base, simplane, "
            "world and N agents over MAVSDK and Zenoh (wall clock)."
        ),
    ] = False,
    speed: SpeedOpt = 1.0,
    lose: Annotated[
        list[str] | None,
        typer.Option(
            "--lose",
            metavar="UAV@SECONDS",
            help="That UAV leaves the mission then (repeatable; --full: its agent is killed).",
        ),
    ] = None,
    lost_plane: Annotated[
        str,
        typer.Option(
            help="What a lost UAV's plane does: vanish (it is gone), hold (PX4's Hold where it "
            "was, unseen by the team) or return (fmon's failsafe: home above the formation).",
        ),
    ] = "vanish",
    paper: PaperOpt = False,
    insecure: Annotated[
        bool,
        typer.Option(help="--full: an open mesh (no credentials, no TLS), to compare costs."),
    ] = False,
    json_out: JsonOpt = False,
) -> None:
    """Fly a whole mission offline (virtual clock) and report the paper's six metrics.

    --full flies the distributed stack with throw-away credentials: a secure mesh."""
    from fmon.core.fire_spread import FireGrowthError
    from fmon.sim.engine import LOST_PLANES, Engine

    m = load_mission(mission, paper)
    lost = parse_losses(lose, uavs or m.team.uavs)
    if insecure and not full:
        raise fail("--insecure is --full's: the offline engine has no mesh", EXIT_BAD_INPUT)
    if lost_plane not in LOST_PLANES:
        raise fail(f"--lost-plane {lost_plane!r}: one of {', '.join(LOST_PLANES)}",
                   EXIT_BAD_INPUT)  # fmt: skip
    if full and lost_plane != "vanish":
        raise fail("--lost-plane is the offline engine's: in --full a lost agent's plane "
                   "flies its autopilot's failsafe", EXIT_BAD_INPUT)  # fmt: skip
    if full:
        n = uavs or m.team.uavs
        seed = m.mission.seed if seed is None else seed
        engine_name, stem = "full", f"{run_stem(m, n, seed, duration, lost)}_full"
        result = _fly_full(mission, m, n, seed, duration, speed, out, json_out, lost,
                           not insecure, stem)  # fmt: skip
    else:
        try:
            with _preparing(json_out):
                engine = Engine(m, uavs=uavs, seed=seed, duration_s=duration, lost=lost,
                                lost_plane=lost_plane)  # fmt: skip
        except (ValueError, FireGrowthError) as err:
            raise fail(f"{m.name}: {err}", EXIT_BAD_INPUT) from None
        except RuntimeError as err:
            raise fail(f"{m.name}: {err}") from None
        n, seed = engine.n, engine.seed
        engine_name, stem = "offline", run_stem(m, n, seed, duration, lost, lost_plane)
        result = (
            engine.run()
            if json_out
            else _run_with_progress(engine, f"{m.name}, {plural(n, 'UAV')}")
        )
    extra = {"duration_s": duration, "lost_plane": lost_plane if lost else None}
    report(m, n, seed, engine_name, stem, result, out, json_out, mission, lost, extra)


def _fly_full(
    name: str, m, n: int, seed: int, duration: float | None, speed: float, out: Path,
    json_out: bool, lost: dict[int, float], secure: bool, stem: str,
):  # fmt: skip
    """``fmon sim --full``: the distributed stack on loopback; its run result."""
    from fmon.sim.full import FullRunError, run_full

    total = duration or m.mission.duration_s
    if json_out:
        bar = contextlib.nullcontext()
    else:
        from rich.console import Console
        from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

        mesh = "mutual TLS, throw-away credentials" if secure else "open mesh"
        typer.echo(
            f"{m.name}: full stack, {plural(n, 'agent')}, time x{speed:g}, {mesh} ...", err=True
        )
        bar = Progress(
            TextColumn(f"{m.name}, {plural(n, 'agent')}"), BarColumn(),
            TextColumn("{task.completed:.0f}/{task.total:.0f} s"), TimeRemainingColumn(),
            console=Console(stderr=True),
        )  # fmt: skip
    try:
        with bar:
            task = None if json_out else bar.add_task("full", total=total)
            tick = None if task is None else (lambda t: bar.update(task, completed=min(t, total)))
            result = run_full(name, m, n, seed, total, speed, out, lost, secure, stem, tick)
            if task is not None:
                bar.update(task, completed=total)
            return result
    except FullRunError as err:
        raise fail(str(err)) from None


cli_sweeps.register(app)  # after sim: the order of fmon --help
cli_flight.register(app)
cli_ground.register(app)
cli_data.register(app)
add_commands(app)


def main() -> None:
    # SIGTERM (a service manager, ``kill``, a CI runner's timeout) stops a command as Ctrl-C
    # does: its clean-up runs (``fmon sim --full`` stops its children, an agent lands).
    # Commands with their own handlers (agent, ground base, simplane) override it.
    signal.signal(signal.SIGTERM, signal.default_int_handler)
    die_with_parent()
    try:
        app()
    except KeyboardInterrupt:
        typer.echo("fmon: interrupted", err=True)
        sys.exit(130)


if __name__ == "__main__":
    main()
