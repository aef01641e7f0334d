"""The sweeps: ``fmon experiments`` (the paper's table 2 x repetitions) and ``fmon tune``
(the GA of sec. 5.2.6), on this machine's processes or a Dask cluster (``sim/pool.py``)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from fmon import cli_outputs
from fmon.cli_common import (
    EXIT_BAD_INPUT,
    ClusterOpt,
    JsonOpt,
    PaperOpt,
    fail,
    load_mission,
    plural,
)


def experiments(
    reps: Annotated[
        int, typer.Option(min=1, max=100_000, help="Repetitions (seeds 0..reps-1).")
    ] = 3,
    out: Annotated[
        Path | None,
        typer.Option(help="Directory for the tables and figures [out/experiments(-paper)]."),
    ] = None,
    only: Annotated[
        list[str] | None, typer.Option("--only", help="Run only these experiments.")
    ] = None,
    workers: Annotated[int, typer.Option(min=1, help="Worker processes.")] = 2,
    duration: Annotated[float | None, typer.Option(min=1.0, help="Simulated seconds.")] = None,
    paper: PaperOpt = False,
    cluster: ClusterOpt = None,
) -> None:
    """Run the paper's experiments (table 2) x repetitions: CSV, Markdown, figures 8-12."""
    from fmon import plots
    from fmon.sim import experiments as ex
    from fmon.sim.pool import ClusterError

    out = out or Path("out/experiments-paper" if paper else "out/experiments")
    names = tuple(only) if only else ex.EXPERIMENTS
    _check_cluster(cluster)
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

    try:
        runs = ex.run_all(names, reps, workers, duration, tick, paper, cluster)
    except ClusterError as err:
        raise fail(str(err)) from None
    rows = ex.summary_rows(runs)
    try:
        table = ex.write_csv(rows, out / "summary.csv")
        per_run = ex.write_runs_csv(runs, out / "runs.csv")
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
    typer.echo(f"tables {table} {md} {per_run}\nfigures {' '.join(str(f) for f in figs)}")


def tune_cmd(
    population: Annotated[
        int,
        typer.Option(
            min=4,
            max=10_000,
            help="Individuals (sets of the eight constants) per generation.",
        ),
    ] = 50,
    generations: Annotated[
        int,
        typer.Option(
            min=1,
            max=100_000,
            help="Generations to evolve (each scores the whole population).",
        ),
    ] = 200,
    scenarios: Annotated[
        int,
        typer.Option(
            min=1,
            max=1000,
            help="Training scenarios (missions flown) each individual is scored on.",
        ),
    ] = 6,
    seed: Annotated[
        int,
        typer.Option(
            min=0,
            help="Random seed of the GA and of its scenarios.",
        ),
    ] = 0,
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
    cluster: ClusterOpt = None,
) -> None:
    """Tune the eight formation constants with the paper's GA (sec. 5.2.6)."""
    from fmon.sim import tune as tuning
    from fmon.sim.pool import ClusterError

    _check_cluster(cluster)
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
        run, best = _tune_with_progress(tuning, run, ckpt, workers, cluster, quiet=json_out)
    except ClusterError as err:
        raise fail(str(err)) from None
    except KeyboardInterrupt:
        raise fail(f"interrupted; resume with --resume {ckpt}", 130) from None
    held = tuning.held_out_fitness(best, run.seed, held_out) if held_out else float("nan")
    train = run.history[-1]["best"]
    note = (f"fmon tune: GA of sec. 5.2.6, population {run.population_size}, "
            f"{plural(run.generations, 'generation')}, {plural(run.scenarios, 'scenario')}, "
            f"seed {run.seed}\n"
            f"training fitness {train:.4f}, "
            f"held-out fitness ({plural(held_out, 'scenario')}) {held:.4f}")  # fmt: skip
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(tuning.constants_toml(best, note))
    except OSError as err:
        raise fail(f"cannot write {out}: {err}") from None
    record = {"constants": dict(zip(tuning.ga.GENES, best.tolist(), strict=True)),
              "training_fitness": train, "held_out_fitness": held, "out": str(out),
              "checkpoint": str(ckpt), "generations": run.generations}  # fmt: skip
    typer.echo(cli_outputs.strict_json(record) if json_out else f"{note}\nconstants {out}")


def _tune_with_progress(tuning, run, ckpt: Path, workers: int, cluster: str | None,
                        quiet: bool):  # fmt: skip
    if quiet:
        return tuning.tune(run, ckpt, workers, cluster=cluster)
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn

    with Progress(
        TextColumn("GA"), BarColumn(), MofNCompleteColumn(),
        TextColumn("best {task.fields[best]:.4f} mean {task.fields[mean]:.4f}"),
        console=Console(stderr=True),
    ) as bar:  # fmt: skip
        task = bar.add_task("ga", total=run.generations, completed=run.generation, best=0.0,
                            mean=0.0)  # fmt: skip

        def tick(r: dict[str, float]) -> None:
            bar.update(task, completed=r["generation"] + 1, best=r["best"], mean=r["mean"])

        return tuning.tune(run, ckpt, workers, tick, cluster)


def _check_cluster(cluster: str | None) -> None:
    """One error line, before any run, for a --cluster that is no cluster's address."""
    from fmon.sim.pool import ClusterError, check

    try:
        check(cluster)
    except ClusterError as err:
        raise fail(str(err), EXIT_BAD_INPUT) from None


def register(app: typer.Typer) -> None:
    app.command("experiments")(experiments)
    app.command("tune")(tune_cmd)
