"""The ``fmon`` command line (typer). Errors a user can cause end in one line, exit != 0."""

from __future__ import annotations

import json
import re
import sys
from pathlib import Path
from typing import Annotated

import numpy as np
import typer

from fmon import mission as mission_mod

app = typer.Typer(
    name="fmon",
    help="Persistent wildfire monitoring with a team of fixed-wing UAVs.",
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    add_completion=False,
)
fire_app = typer.Typer(help="The true fire world (cellular automaton, paper sec. 3.3).")
app.add_typer(fire_app, name="fire")

EXIT_BAD_INPUT = 2

MissionOpt = Annotated[
    str, typer.Option("--mission", "-m", help="Bundled mission name or path to a .toml file.")
]
SeedOpt = Annotated[int | None, typer.Option(help="Random seed (default: the mission's).")]
JsonOpt = Annotated[bool, typer.Option("--json", help="Print one JSON object on stdout.")]
ZenohOpt = Annotated[
    list[str] | None,
    typer.Option(help="Zenoh endpoint to connect to (repeatable; default tcp/127.0.0.1:7447)."),
]


def fail(message: str, code: int = 1) -> typer.Exit:
    """Print one error line on stderr; return the Exit to raise."""
    typer.echo(f"fmon: error: {message}", err=True)
    return typer.Exit(code)


def load_mission(name: str) -> mission_mod.Mission:
    try:
        return mission_mod.load(name)
    except mission_mod.MissionError as err:
        raise fail(str(err), EXIT_BAD_INPUT) from None


@fire_app.command("preview")
def fire_preview(
    mission: MissionOpt = "exp1",
    seed: SeedOpt = None,
    out: Annotated[Path | None, typer.Option(help="PNG to write.")] = None,
    json_out: JsonOpt = False,
) -> None:
    """Grow the mission's fire, run its fire updates and draw it (like the paper's fig. 2)."""
    from fmon import plots
    from fmon.simplane import fire_world

    m = load_mission(mission)
    seed = m.mission.seed if seed is None else seed
    try:
        world = fire_world.from_mission(m, np.random.default_rng(seed))
    except RuntimeError as err:
        raise fail(f"{m.name}: {err}") from None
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


def _write_series(path: Path, series: list[dict[str, float]]) -> None:
    import csv

    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(series[0]))
        writer.writeheader()
        writer.writerows(series)


def _run_with_progress(engine, label: str):
    from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

    with Progress(
        TextColumn(label), BarColumn(), TextColumn("{task.completed:.0f}/{task.total:.0f} s"),
        TimeRemainingColumn(),
    ) as bar:  # fmt: skip
        task = bar.add_task("sim", total=engine.duration_s)
        return engine.run(lambda t: bar.update(task, completed=t))


def _summary(name: str, n: int, result, series: Path, figures: list[Path]) -> str:
    f = result.final
    return (
        f"{name}: {n} UAVs, {result.sim_seconds:.0f} s simulated in "
        f"{result.wall_seconds:.1f} s ({result.sim_seconds / result.wall_seconds:.0f}x real time)\n"
        f"  VA coverage {f['va_coverage']:.3f}  UAV coverage {f['uav_coverage']:.3f}  "
        f"efficiency {f['uav_coverage_efficiency']:.3f}\n"
        f"  conflicts {f['conflicts']:.0f}  collisions {f['collisions']:.0f}  "
        f"fire inaccuracy {f['fire_inaccuracy']:.1f} cells "
        f"(of {result.series[-1]['fire_cells']:.0f})\n"
        f"  series {series}\n  figures {' '.join(str(p) for p in figures)}"
    )


@app.command("sim")
def sim(
    uavs: Annotated[
        int | None, typer.Option(min=1, max=256, help="Team size (default: the mission's).")
    ] = None,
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
    speed: Annotated[
        float, typer.Option(min=0.1, max=20.0, help="--full: mission time per wall second.")
    ] = 1.0,
    json_out: JsonOpt = False,
) -> None:
    """Fly a whole mission offline (virtual clock) and report the paper's six metrics."""
    from fmon.sim.engine import Engine

    m = load_mission(mission)
    if full:
        from fmon.sim.full import FullRunError, run_full

        n = uavs or m.team.uavs
        seed = m.mission.seed if seed is None else seed
        if not json_out:
            typer.echo(f"{m.name}: full stack, {n} agents, time x{speed:g} ...", err=True)
        try:
            result = run_full(mission, m, n, seed, duration or m.mission.duration_s, speed, out)
        except FullRunError as err:
            raise fail(str(err)) from None
        engine_name, stem = "full", f"{m.name}_{n}uav_seed{seed}_full"
    else:
        try:
            engine = Engine(m, uavs=uavs, seed=seed, duration_s=duration)
        except RuntimeError as err:
            raise fail(f"{m.name}: {err}") from None
        n, seed = engine.n, engine.seed
        engine_name, stem = "offline", f"{m.name}_{n}uav_seed{seed}"
        result = engine.run() if json_out else _run_with_progress(engine, f"{m.name}, {n} UAVs")
    _report(m, n, seed, engine_name, stem, result, out, json_out)


def _report(m, n: int, seed: int, engine_name: str, stem: str, result, out: Path,
            json_out: bool) -> None:  # fmt: skip
    """Series CSV, figures, and the JSON object or the human summary of a run."""
    from fmon import plots

    try:
        series = out / f"{stem}.csv"
        _write_series(series, result.series)
        title = f"{m.name}: {n} UAVs, seed {seed} ({engine_name})"
        figures = [
            plots.run_tracks(m.grid, result, out / f"{stem}_tracks.png", title),
            plots.metric_curves({stem: result.series}, out / f"{stem}_metrics.png", m.name),
        ]
    except OSError as err:
        raise fail(f"cannot write to {out}: {err}") from None
    if json_out:
        record = {
            "mission": m.name, "uavs": n, "seed": seed, "engine": engine_name,
            "sim_seconds": result.sim_seconds, "wall_seconds": round(result.wall_seconds, 3),
            "metrics": result.final, "series": str(series),
        }  # fmt: skip
        typer.echo(json.dumps(record))
    else:
        typer.echo(_summary(m.name, n, result, series, figures))


@app.command("experiments")
def experiments(
    reps: Annotated[int, typer.Option(min=1, max=100, help="Repetitions (seeds 0..reps-1).")] = 3,
    out: Annotated[Path, typer.Option(help="Directory for the tables and figures.")] = Path(
        "out/experiments"
    ),
    only: Annotated[
        list[str] | None, typer.Option("--only", help="Run only these experiments.")
    ] = None,
    workers: Annotated[int, typer.Option(min=1, help="Worker processes.")] = 2,
    duration: Annotated[float | None, typer.Option(min=1.0, help="Simulated seconds.")] = None,
) -> None:
    """Run the paper's experiments (table 2) x repetitions: CSV, Markdown, figures 8-12."""
    from fmon import plots
    from fmon.sim import experiments as ex

    names = tuple(only) if only else ex.EXPERIMENTS
    for name in names:
        load_mission(name)  # fail early, one line, on a bad name
    done = 0

    def tick(r: ex.RunSummary) -> None:
        nonlocal done
        done += 1
        typer.echo(
            f"[{done}/{len(names) * reps}] {r.experiment} seed {r.seed}: VA coverage "
            f"{r.final['va_coverage']:.3f}, collisions {r.final['collisions']:.0f} "
            f"({r.wall_seconds:.0f} s)",
            err=True,
        )

    runs = ex.run_all(names, reps, workers, duration, tick)
    rows = ex.summary_rows(runs)
    try:
        table = ex.write_csv(rows, out / "summary.csv")
        md = out / "summary.md"
        md.write_text(ex.markdown(rows))
        curves = ex.mean_curves(runs)
        figs = [
            plots.metric_curves(curves, out / "metrics.png", f"mean of {reps} runs"),
            plots.safety_bars(rows, out / "safety.png", f"conflicts and collisions, {reps} runs"),
        ]
    except OSError as err:
        raise fail(f"cannot write to {out}: {err}") from None
    typer.echo(ex.markdown(rows))
    typer.echo(f"tables {table} {md}\nfigures {' '.join(str(f) for f in figs)}")


@app.command("tune")
def tune_cmd(
    population: Annotated[int, typer.Option(min=4, max=10_000)] = 50,
    generations: Annotated[int, typer.Option(min=1, max=100_000)] = 200,
    scenarios: Annotated[int, typer.Option(min=1, max=1000)] = 6,
    seed: Annotated[int, typer.Option(min=0)] = 0,
    workers: Annotated[int, typer.Option(min=1, help="Worker processes.")] = 2,
    out: Annotated[Path, typer.Option(help="Constants TOML to write.")] = Path(
        "constants/tuned.toml"
    ),
    resume: Annotated[Path | None, typer.Option(help="Continue from this checkpoint.")] = None,
    checkpoint: Annotated[
        Path | None, typer.Option(help="Checkpoint file (default: OUT.ckpt.json).")
    ] = None,
    held_out: Annotated[
        int, typer.Option(min=0, help="Held-out scenarios to score the best on.")
    ] = 6,
    json_out: JsonOpt = False,
) -> None:
    """Tune the eight formation constants with the paper's GA (sec. 5.2.6)."""
    from fmon.sim import tune as tuning

    ckpt = checkpoint or resume or out.with_suffix(".ckpt.json")
    if resume is not None:
        try:
            run = tuning.Run.load(resume)
        except ValueError as err:
            raise fail(str(err), EXIT_BAD_INPUT) from None
    else:
        run = tuning.Run.start(seed, population, generations, scenarios)
    try:
        run.save(ckpt)
    except OSError as err:
        raise fail(f"cannot write checkpoint {ckpt}: {err}") from None
    try:
        run, best = _tune_with_progress(tuning, run, ckpt, workers, quiet=json_out)
    except KeyboardInterrupt:
        raise fail(f"interrupted; resume with --resume {ckpt}", 130) from None
    held = tuning.held_out_fitness(best, run.seed, held_out) if held_out else float("nan")
    train = run.history[-1]["best"]
    note = (f"fmon tune: GA of sec. 5.2.6, population {run.population_size}, "
            f"{run.generations} generations, {run.scenarios} scenarios, seed {run.seed}\n"
            f"training fitness {train:.4f}, "
            f"held-out fitness ({held_out} scenarios) {held:.4f}")  # fmt: skip
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(tuning.constants_toml(best, note))
    except OSError as err:
        raise fail(f"cannot write {out}: {err}") from None
    record = {"constants": dict(zip(tuning.ga.GENES, best.tolist(), strict=True)),
              "training_fitness": train, "held_out_fitness": held, "out": str(out),
              "checkpoint": str(ckpt), "generations": run.generations}  # fmt: skip
    typer.echo(json.dumps(record) if json_out else f"{note}\nconstants {out}")


def _tune_with_progress(tuning, run, ckpt: Path, workers: int, quiet: bool):
    if quiet:
        return tuning.tune(run, ckpt, workers)
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn

    with Progress(
        TextColumn("GA"), BarColumn(), MofNCompleteColumn(),
        TextColumn("best {task.fields[best]:.4f} mean {task.fields[mean]:.4f}"),
    ) as bar:  # fmt: skip
        task = bar.add_task("ga", total=run.generations, completed=run.generation, best=0.0,
                            mean=0.0)  # fmt: skip

        def tick(r: dict[str, float]) -> None:
            bar.update(task, completed=r["generation"] + 1, best=r["best"], mean=r["mean"])

        return tuning.tune(run, ckpt, workers, tick)


@app.command("simplane")
def simplane(
    uavs: Annotated[
        int | None, typer.Option(min=1, max=256, help="Planes (default: the mission's team).")
    ] = None,
    mission: MissionOpt = "exp2_1",
    base_port: Annotated[
        int, typer.Option(min=1, max=65535, help="Plane k sends to UDP base-port + k.")
    ] = 14540,
    host: Annotated[str, typer.Option(help="Host the agents listen on.")] = "127.0.0.1",
    speed: Annotated[
        float, typer.Option(min=0.01, max=100.0, help="Plane time per wall second.")
    ] = 1.0,
    duration: Annotated[
        float | None, typer.Option(min=0.1, help="Stop after this much plane time (s).")
    ] = None,
    gps_fix_after: Annotated[
        float, typer.Option(min=0.0, help="Seconds from boot before GPS fix (not armable).")
    ] = 2.0,
    battery_mah: Annotated[float, typer.Option(min=1.0, help="Battery capacity.")] = 16000.0,
    world: Annotated[
        bool, typer.Option(help="Also run the world sim (true fire, cameras) on Zenoh.")
    ] = False,
    mission_id: Annotated[
        str | None, typer.Option(help="With --world: the ground base's mission id.")
    ] = None,
    zenoh: ZenohOpt = None,
    quiet: Annotated[bool, typer.Option(help="Log warnings only.")] = False,
) -> None:
    """Kinematic fixed-wing planes that speak MAVLink like PX4 SITL (a stand-in for it).

    With --world the mission, team size and clock come from the ground base (--mission-id).
    """
    from fmon.agent import mesh as mesh_mod
    from fmon.simplane import server
    from fmon.simplane.world import World

    _log_to_stderr("warning" if quiet else "info")
    mesh = announce = None
    if world:
        mesh = _open_mesh(mission_id or mission, zenoh or [mesh_mod.DEFAULT_ENDPOINT], [])
        try:
            announce, m = mesh_mod.wait_for_mission(mesh, 30.0)
        except mesh_mod.MeshError as err:
            mesh.close()
            raise fail(str(err)) from None
        n, speed = announce.uavs, announce.time_scale
    else:
        m = load_mission(mission)
        n = m.team.uavs if uavs is None else uavs
    if base_port + n - 1 > 65535:
        raise fail(f"--base-port {base_port} + {n} planes runs past port 65535", EXIT_BAD_INPUT)
    try:
        planes = server.Simplane(
            m, n, host=host, base_port=base_port, speed=speed,
            gps_fix_after_s=gps_fix_after, battery_mah=battery_mah,
        )  # fmt: skip
    except OSError as err:
        if mesh is not None:
            mesh.close()
        raise fail(f"cannot open UDP sockets for {host}: {err}") from None
    if mesh is not None and announce is not None:
        try:
            planes.world = World(announce, m, mesh)
        except ValueError as err:
            planes.close()
            mesh.close()
            raise fail(str(err)) from None
    with planes:
        for k, (h, port) in enumerate(planes.dests):
            lat, lon = m.origin.to_geo(*planes.planes[k].home_m)
            typer.echo(f"plane {k + 1}: sysid {k + 1} -> udp {h}:{port}, home {lat:.6f} {lon:.6f}")
        typer.echo(f"{n} planes of mission {m.name} flying at {speed:g}x real time; Ctrl-C stops")
        sys.stdout.flush()
        try:
            _run_until_signal(lambda stop: planes.run(stop, duration))
        finally:
            if mesh is not None:
                mesh.close()


def _open_mesh(mission_id: str, connect: list[str], listen: list[str]):
    from fmon.agent import mesh as mesh_mod

    try:
        return mesh_mod.Mesh(mission_id, connect, listen)
    except mesh_mod.MeshError as err:
        raise fail(str(err)) from None


def _log_to_stderr(level: str) -> None:
    import logging

    logging.basicConfig(
        level=level.upper(), stream=sys.stderr,
        format="%(asctime)s.%(msecs)03d %(name)s: %(message)s", datefmt="%H:%M:%S",
    )  # fmt: skip


def _run_until_signal(body) -> None:
    """Run ``body(stop_event)``; SIGINT and SIGTERM set the event (a clean stop, exit 0)."""
    import signal
    import threading

    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    body(stop)


autopilot_app = typer.Typer(help="The autopilot link (MAVSDK): pre-flight checks.")
app.add_typer(autopilot_app, name="autopilot")


@autopilot_app.command("check")
def autopilot_check(
    url: Annotated[
        str, typer.Option(help="MAVSDK connection URL of the autopilot.")
    ] = "udpin://0.0.0.0:14540",
    timeout: Annotated[
        float, typer.Option(min=0.1, max=600.0, help="Seconds to wait for the autopilot.")
    ] = 10.0,
    json_out: JsonOpt = False,
) -> None:
    """Connect to an autopilot (PX4, PX4 SITL, fmon simplane) and report whether it can fly.

    Exit 0 when it is ready (fixed wing, position, health and battery fine), 1 otherwise.
    """
    import asyncio

    from fmon.agent import autopilot

    autopilot.route_mavsdk_logs()
    try:
        snap = asyncio.run(autopilot.check(url, timeout, read_timeout_s=min(timeout, 3.0)))
    except autopilot.BadUrlError as err:
        raise fail(str(err), EXIT_BAD_INPUT) from None
    except autopilot.AutopilotError as err:
        raise fail(str(err)) from None
    typer.echo(json.dumps(snap.as_dict()) if json_out else autopilot.describe(snap))
    raise typer.Exit(0 if not snap.problems() else 1)


@app.command("agent")
def agent(
    uav: Annotated[int, typer.Option(min=0, max=255, help="This aircraft's UAV index (0-based).")],
    mission_id: Annotated[str, typer.Option(help="Mission id the ground base serves.")],
    autopilot: Annotated[
        str | None, typer.Option(help="MAVSDK URL (default udpin://0.0.0.0:<14540 + uav>).")
    ] = None,
    zenoh: ZenohOpt = None,
    listen: Annotated[
        list[str] | None, typer.Option(help="Zenoh endpoint to listen on (repeatable).")
    ] = None,
    mission_timeout: Annotated[
        float, typer.Option(min=0.1, help="Seconds to wait for the ground base.")
    ] = 30.0,
    autopilot_timeout: Annotated[
        float, typer.Option(min=0.1, help="Seconds to wait for the autopilot.")
    ] = 20.0,
    stats: Annotated[
        Path | None, typer.Option(help="Write the run report (JSON) here at exit.")
    ] = None,
    quiet: Annotated[bool, typer.Option(help="Log warnings only.")] = False,
) -> None:
    """Fly one aircraft in the formation: MAVSDK to its autopilot, Zenoh to the team."""
    import asyncio

    from fmon.agent import autopilot as autopilot_mod
    from fmon.agent import mesh as mesh_mod
    from fmon.agent import runtime

    _log_to_stderr("warning" if quiet else "info")
    autopilot_mod.route_mavsdk_logs()
    opts = runtime.AgentOptions(
        uav=uav, mission_id=mission_id,
        autopilot_url=autopilot or f"udpin://0.0.0.0:{14540 + uav}",
        zenoh_connect=tuple(zenoh or [mesh_mod.DEFAULT_ENDPOINT]), zenoh_listen=tuple(listen or []),
        mission_timeout_s=mission_timeout, autopilot_timeout_s=autopilot_timeout,
        stats_path=str(stats) if stats else None,
    )  # fmt: skip
    try:
        asyncio.run(runtime.run(opts))
    except (runtime.AgentError, mesh_mod.MeshError) as err:
        raise fail(str(err)) from None


groundbase_app = typer.Typer(help="The ground base: issues the mission, watches, records.")
app.add_typer(groundbase_app, name="groundbase")


@groundbase_app.command("start")
def groundbase_start(
    mission: MissionOpt = "exp2_1",
    mission_id: Annotated[
        str | None, typer.Option(help="Id agents ask for (default: the mission's name).")
    ] = None,
    listen: Annotated[str, typer.Option(help="Zenoh endpoint agents connect to.")] = (
        "tcp/127.0.0.1:7447"
    ),
    uavs: Annotated[int | None, typer.Option(min=1, max=256, help="Team size.")] = None,
    seed: SeedOpt = None,
    speed: Annotated[
        float, typer.Option(min=0.01, max=100.0, help="Mission time per wall second.")
    ] = 1.0,
    log: Annotated[Path | None, typer.Option(help="Mission log file.")] = None,
    duration: Annotated[
        float | None, typer.Option(min=0.1, help="Stop after this much mission time.")
    ] = None,
    quiet: Annotated[bool, typer.Option(help="No live table.")] = False,
) -> None:
    """Issue the mission and the first fire map over Zenoh; show a live table; record all."""
    from fmon.agent import mesh as mesh_mod
    from fmon.groundbase.base import GroundBase
    from fmon.groundbase.monitor import live_table

    m = load_mission(mission)
    mid = mission_id or m.name
    if not re.fullmatch(r"[\w.-]{1,64}", mid):
        raise fail(f"--mission-id {mid!r}: letters, digits, '.', '-', '_' only", EXIT_BAD_INPUT)
    log_path = log or Path(f"{mid}.fmonlog")
    try:
        base = GroundBase(
            m, mid, m.mission.seed if seed is None else seed, uavs or m.team.uavs, listen,
            log_path, speed,
        )  # fmt: skip
    except mesh_mod.MeshError as err:
        raise fail(str(err)) from None
    except OSError as err:
        raise fail(f"cannot write the mission log {log_path}: {err}") from None
    end = m.mission.duration_s if duration is None else duration
    typer.echo(f"ground base: mission {mid!r} ({m.name}, {base.announce.uavs} UAVs) on {listen}, "
               f"log {log_path}", err=True)  # fmt: skip
    with base:
        _run_until_signal(lambda stop: live_table(base, stop, end, quiet))
    typer.echo(f"ground base: {base.log.records} messages recorded in {log_path}", err=True)


@app.command("monitor")
def monitor(
    mission_id: Annotated[str, typer.Option(help="Mission id to watch.")],
    zenoh: ZenohOpt = None,
) -> None:
    """A live terminal view of a running mission (any machine on the mesh)."""
    from fmon.agent import mesh as mesh_mod
    from fmon.groundbase import monitor as monitor_mod

    try:
        _run_until_signal(
            lambda stop: monitor_mod.monitor(mission_id, zenoh or [mesh_mod.DEFAULT_ENDPOINT], stop)
        )
    except mesh_mod.MeshError as err:
        raise fail(str(err)) from None


@app.command("replay")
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
    _report(m, result.uavs, result.seed, "replay", stem, result, out, json_out)


@app.command("missions")
def list_missions() -> None:
    """List the bundled missions."""
    for name in mission_mod.bundled_names():
        m = mission_mod.load(name)
        typer.echo(f"{name:8s} {m.mission.description}")


def main() -> None:
    try:
        app()
    except KeyboardInterrupt:
        typer.echo("fmon: interrupted", err=True)
        sys.exit(130)


if __name__ == "__main__":
    main()
