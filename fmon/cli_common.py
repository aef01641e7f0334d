"""Shared pieces of the ``fmon`` command line: options, one-line errors, run reports."""

from __future__ import annotations

import signal
import sys
import threading
from collections.abc import Callable
from pathlib import Path
from typing import Annotated

import typer

from fmon import mission as mission_mod

EXIT_BAD_INPUT = 2

MissionOpt = Annotated[
    str, typer.Option("--mission", "-m", help="Bundled mission name or path to a .toml file.")
]
TeamOpt = Annotated[
    int | None, typer.Option(min=1, max=256, help="Team size (default: the mission's).")
]
SeedOpt = Annotated[
    int | None,
    typer.Option(min=0, max=2**63 - 1, help="Random seed (default: the mission's)."),
]
PaperOpt = Annotated[
    bool,
    typer.Option(
        "--paper",
        help="Fly the paper as written: every beyond-the-paper option off (docs/results).",
    ),
]
JsonOpt = Annotated[bool, typer.Option("--json", help="Print one JSON object on stdout.")]
ClusterOpt = Annotated[
    str | None,
    typer.Option(
        "--cluster",
        help="Run on a Dask cluster: 'local' (a LocalCluster of --workers processes) or a "
        "scheduler's tcp://HOST:PORT (docs/sweeps.md; needs fmon[cluster]).",
    ),
]
#: how fast mission time runs, the same range for every command that has a clock: above 20x
#: an agent's control loop no longer keeps up on one core (docs/results)
SpeedOpt = Annotated[
    float,
    typer.Option(min=0.1, max=20.0,
                 help="Mission seconds per wall second (0.1-20; 1: real time)."),
]  # fmt: skip
ZenohOpt = Annotated[
    list[str] | None,
    typer.Option(
        help="Zenoh endpoint to connect to (repeatable; default tls/127.0.0.1:7447, "
        "tcp/ with --insecure)."
    ),
]


ZenohModeOpt = Annotated[
    str,
    typer.Option(
        "--zenoh-mode",
        help="peer: one of the flat mesh; client: reach the team through the one relay "
        "--zenoh names (fmon relay, docs/relays.md).",
    ),
]
CredentialsOpt = Annotated[
    Path | None,
    typer.Option(
        "--credentials", envvar="FMON_CREDENTIALS",
        help="This process's credentials (a member's folder made by `fmon keys`).",
    ),
]  # fmt: skip
InsecureOpt = Annotated[
    bool,
    typer.Option("--insecure", help="No credentials: an open mesh anyone on the network can join."),
]


def member_credentials(path: Path | None, insecure: bool, name: str | list[str]):
    """The checked credentials of member ``name`` (or one of the names) at ``path``; None
    with ``--insecure``; one error line if neither or both are given, or the folder is not
    ``name``'s."""
    if insecure:
        if path is not None:
            raise fail("--credentials and --insecure: choose one", EXIT_BAD_INPUT)
        return None
    if path is None:
        raise fail("the mesh needs credentials: --credentials DIR (made by `fmon keys`), or "
                   "--insecure for an open mesh anyone on the network can join",
                   EXIT_BAD_INPUT)  # fmt: skip
    from fmon.ports import credentials

    try:
        creds = credentials.load(path)
    except credentials.CredentialError as err:
        raise fail(str(err), EXIT_BAD_INPUT) from None
    names = [name] if isinstance(name, str) else name
    if creds.name not in names:
        who = repr(name) if isinstance(name, str) else f"one of {names[0]!r}..{names[-1]!r}"
        raise fail(f"credentials {path} belong to {creds.name!r}; this process is {who}",
                   EXIT_BAD_INPUT)  # fmt: skip
    return creds


_COMMANDS: list[tuple[str, Callable]] = []


def command(name: str) -> Callable[[Callable], Callable]:
    """Mark a function as the top-level command ``name`` (``add_commands`` adds it)."""

    def mark(fn: Callable) -> Callable:
        _COMMANDS.append((name, fn))
        return fn

    return mark


def add_commands(app: typer.Typer) -> None:
    """Add every function marked with ``command`` to ``app``."""
    for name, fn in _COMMANDS:
        app.command(name)(fn)


def fail(message: str, code: int = 1) -> typer.Exit:
    """Print one error line on stderr; return the Exit to raise."""
    typer.echo(f"fmon: error: {message}", err=True)
    return typer.Exit(code)


def parse_losses(items: list[str] | None, n: int) -> dict[int, float]:
    """``UAV@SECONDS`` items -> {uav: mission time it leaves}; one error line if malformed."""
    lost: dict[int, float] = {}
    for item in items or []:
        uav, _, at = item.partition("@")
        try:
            i, t = int(uav), float(at)
        except ValueError:
            raise fail(
                f"--lose {item!r}: expected UAV@SECONDS, e.g. 3@600", EXIT_BAD_INPUT
            ) from None
        if not 0 <= i < n or not t >= 0:
            raise fail(f"--lose {item!r}: UAV must be 0..{n - 1} and SECONDS >= 0", EXIT_BAD_INPUT)
        lost[i] = t
    return lost


def plural(n: int, word: str) -> str:
    """``1 UAV``, ``2 UAVs``: a count and its noun."""
    return f"{n} {word}" if n == 1 else f"{n} {word}s"


def load_mission(name: str, paper: bool = False) -> mission_mod.Mission:
    """The mission, in the paper's profile if ``paper``; one error line if it is bad."""
    try:
        m = mission_mod.load(name)
    except mission_mod.MissionError as err:
        raise fail(str(err), EXIT_BAD_INPUT) from None
    return mission_mod.paper_profile(m) if paper else m


def run_stem(
    m: mission_mod.Mission, n: int, seed: int, duration_s: float | None = None,
    lost: dict[int, float] | None = None, lost_plane: str = "vanish",
) -> str:  # fmt: skip
    """The file stem of a run's outputs: mission, team, seed, and whatever else makes this
    run differ from the mission's own (the profile if not fmon's, a duration, losses and
    what a lost plane does), so no two kinds of run share a name."""
    profile = "" if m.mission.profile == "fmon" else f"_{m.mission.profile}"
    stem = f"{m.name}{profile}_{n}uav_seed{seed}"
    if duration_s is not None:
        stem += f"_{duration_s:g}s"
    for uav, at in sorted((lost or {}).items()):
        stem += f"_lose{uav}at{at:g}"
    if lost and lost_plane != "vanish":
        stem += f"_{lost_plane}"
    return stem


def write_series(path: Path, series: list[dict[str, float]]) -> None:
    import csv

    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(series[0]))
        writer.writeheader()
        writer.writerows(series)


def summary(name: str, n: int, result, series: Path, figures: list[Path]) -> str:
    f = result.final
    lost = int(result.stats.get("uavs_lost", 0))
    wall = result.wall_seconds
    rate = f" ({result.sim_seconds / wall:.0f}x real time)" if wall > 0 else ""
    return (
        f"{name}: {plural(n, 'UAV')}{f' ({lost} lost on the way)' if lost else ''}, "
        f"{result.sim_seconds:.0f} s of mission in {wall:.1f} s{rate}\n"
        f"  VA coverage {f['va_coverage']:.3f}  UAV coverage {f['uav_coverage']:.3f}  "
        f"efficiency {f['uav_coverage_efficiency']:.3f}\n"
        f"  conflicts {f['conflicts']:.0f}  collisions {f['collisions']:.0f}  "
        f"fire inaccuracy {f['fire_inaccuracy']:.1f} cells "
        f"(of {result.series[-1]['fire_cells']:.0f})\n"
        f"  series {series}\n  figures {' '.join(str(p) for p in figures)}"
    )


def report(
    m, n: int, seed: int, engine_name: str, stem: str, result, out: Path, json_out: bool,
    source: str | None = None, lost: dict[int, float] | None = None,
    extra: dict[str, object] | None = None,
) -> None:  # fmt: skip
    """Series CSV, trajectory table, manifest, figures, and the JSON object or the human
    summary of a run. ``source``: the mission as given (a name or a file), ``lost``: the
    UAVs taken out and when, ``extra``: more for the manifest (``cli_outputs``)."""
    from fmon import cli_outputs, plots

    lost = lost or {}
    run = {"engine": engine_name, "mission": cli_outputs.mission_identity(m, source),
           "uavs": n, "seed": seed, "sim_seconds": result.sim_seconds,
           "lost": {str(k): v for k, v in sorted(lost.items())}, **(extra or {})}  # fmt: skip
    try:
        series = out / f"{stem}.csv"
        write_series(series, result.series)
        trajectory = cli_outputs.write_trajectory(out / f"{stem}_trajectory.csv", m, result.tracks)
        title = f"{m.name}: {plural(n, 'UAV')}, seed {seed} ({engine_name})"
        figures = [
            plots.run_tracks(m.grid, result, out / f"{stem}_tracks.png", title),
            plots.metric_curves({stem: result.series}, out / f"{stem}_metrics.png", m.name),
        ]
        manifest = cli_outputs.write_manifest(out / f"{stem}_manifest.json", {
            **run, "outputs": [str(p) for p in (series, trajectory, *figures)],
        })  # fmt: skip
    except OSError as err:
        raise fail(f"cannot write to {out}: {err}") from None
    if json_out:
        record = {
            "mission": m.name, "profile": m.mission.profile, "uavs": n, "seed": seed,
            "engine": engine_name,
            "sim_seconds": result.sim_seconds, "wall_seconds": round(result.wall_seconds, 3),
            "lost": run["lost"], "metrics": result.final, "stats": result.stats,
            "series": str(series), "trajectory": str(trajectory), "manifest": str(manifest),
        }  # fmt: skip
        typer.echo(cli_outputs.strict_json(record))
    else:
        typer.echo(summary(m.name, n, result, series, figures))
        typer.echo(f"  trajectory {trajectory}\n  manifest {manifest}")


def log_to_stderr(level: str) -> None:
    import logging

    logging.basicConfig(
        level=level.upper(), stream=sys.stderr,
        format="%(asctime)s.%(msecs)03d %(name)s: %(message)s", datefmt="%H:%M:%S",
    )  # fmt: skip


PARENT_ENV = "FMON_PARENT_PID"  #: set by ``fmon sim --full`` in each child's environment
ORPHAN_GRACE_S = 30.0  #: after the SIGTERM an orphan sends itself, the most it may take


def die_with_parent() -> None:
    """A child of ``fmon sim --full`` (``PARENT_ENV`` names its parent) stops when its parent
    is gone, however the parent died: it sends itself SIGTERM (its own clean stop: an agent
    lands its plane) and, if still running ``ORPHAN_GRACE_S`` later, exits. The variable is
    taken out of the environment so its own children do not inherit it."""
    import os
    import time

    parent = os.environ.pop(PARENT_ENV, "")
    if not parent.isdigit():
        return

    def watch() -> None:
        while os.getppid() == int(parent):
            time.sleep(0.5)
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(ORPHAN_GRACE_S)
        os._exit(1)

    threading.Thread(target=watch, daemon=True, name="fmon-parent-watch").start()


def stop_on_signals() -> threading.Event:
    """An event that SIGINT and SIGTERM set from now on: a clean stop, exit 0. Call it
    before printing a ready banner, so a Ctrl-C right after the banner stops cleanly too
    (a signal in between used to end the process with Python's KeyboardInterrupt, 130)."""
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    return stop
