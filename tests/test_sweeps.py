"""Sweeps on a Dask cluster (``sim/pool.py``): the same results as on this machine's
processes, for the same seeds; a cluster that cannot be used is one line."""

from __future__ import annotations

import csv
import json
import socket
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from fmon.sim import experiments, pool, tune
from tests.conftest import run_fmon, stop_processes

pytest.importorskip("distributed")


def _comparable(runs: list[experiments.RunSummary]) -> list[tuple]:
    return [(r.experiment, r.seed, r.final, r.stats, r.columns, r.series.tolist())
            for r in runs]  # not the walls  # fmt: skip


def test_experiments_on_a_local_dask_cluster_equal_the_process_pool() -> None:
    args = (("exp1", "exp3_1"), 2, 2, 90.0)
    here = experiments.run_all(*args)
    seen: list[str] = []
    there = experiments.run_all(*args, progress=lambda r: seen.append(r.experiment),
                                cluster="local")  # fmt: skip
    assert [(r.experiment, r.seed) for r in there] == [
        ("exp1", 0), ("exp1", 1), ("exp3_1", 0), ("exp3_1", 1)]  # fmt: skip
    assert sorted(seen) == ["exp1", "exp1", "exp3_1", "exp3_1"]
    assert _comparable(there) == _comparable(here)
    assert here[0].final != here[1].final  # two seeds, two different runs: the check can fail


def test_the_ga_on_a_local_dask_cluster_equals_the_inline_run() -> None:
    def run(cluster: str | None) -> tuple[tune.Run, np.ndarray]:
        return tune.tune(tune.Run.start(5, 6, 3, 2), None, 2 if cluster else 1,
                         cluster=cluster)  # fmt: skip

    here, best_here = run(None)
    there, best_there = run("local")
    assert [h["best"] for h in there.history] == [h["best"] for h in here.history]
    assert [h["mean"] for h in there.history] == [h["mean"] for h in here.history]
    np.testing.assert_array_equal(best_there, best_here)
    np.testing.assert_array_equal(there.population, here.population)


@pytest.fixture
def scheduler(tmp_path: Path) -> Iterator[str]:
    """A Dask cluster as a researcher starts one: ``dask scheduler`` and ``dask worker``
    processes (here on loopback, two single-threaded workers); stopped on the way out."""
    dask = str(Path(sys.executable).with_name("dask"))
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    address = f"tcp://127.0.0.1:{port}"
    procs = []
    try:
        for args in (["scheduler", "--host", "127.0.0.1", "--port", str(port)],
                     ["worker", address, "--nworkers", "2", "--nthreads", "1",
                      "--host", "127.0.0.1"]):  # fmt: skip
            log = (tmp_path / f"dask-{args[0]}.log").open("w")
            procs.append(subprocess.Popen([dask, *args, "--no-dashboard"], stdout=log,
                                          stderr=subprocess.STDOUT))  # fmt: skip
        from distributed import Client

        with Client(address, timeout=30) as client:
            client.wait_for_workers(2, timeout=60)
        yield address
    finally:
        stop_processes(procs[::-1])  # the workers before their scheduler


def test_experiments_on_a_dask_scheduler_write_the_same_tables(tmp_path: Path,
                                                               scheduler: str) -> None:  # fmt: skip
    def tables(cluster: list[str], out: Path) -> tuple[str, list[dict[str, str]]]:
        r = run_fmon(["experiments", "--only", "exp1", "--reps", "3", "--duration", "60",
                      "--out", str(out), *cluster], timeout=180)  # fmt: skip
        assert r.returncode == 0, r.stderr[-2000:]
        with (out / "runs.csv").open() as f:
            runs = [{k: v for k, v in row.items() if k != "wall_seconds"}
                    for row in csv.DictReader(f)]  # fmt: skip
        return (out / "summary.csv").read_text(), runs

    there = tables(["--cluster", scheduler], tmp_path / "a")
    here = tables([], tmp_path / "b")
    assert there == here
    assert [(r["experiment"], r["seed"]) for r in there[1]] == [
        ("exp1", "0"), ("exp1", "1"), ("exp1", "2")]  # fmt: skip


def test_an_unusable_cluster_is_one_line(monkeypatch: pytest.MonkeyPatch) -> None:
    r = run_fmon(["tune", "--cluster", "example.org:8786", "--json"])
    assert r.returncode == 2
    assert r.stderr.strip().splitlines() == [
        "fmon: error: --cluster 'example.org:8786': 'local' or a scheduler address tcp://HOST:PORT"
    ]
    monkeypatch.setattr(pool, "CONNECT_TIMEOUT_S", 2.0)
    with socket.socket() as s:  # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    with (
        pytest.raises(
            pool.ClusterError, match=f"cannot reach the Dask scheduler at tcp://127.0.0.1:{port}"
        ),
        pool.executor(1, f"tcp://127.0.0.1:{port}"),
    ):
        pass


def test_a_checkpoint_from_a_cluster_run_resumes_here(tmp_path: Path) -> None:
    ckpt = tmp_path / "c.json"
    tune.tune(tune.Run.start(7, 4, 2, 1), ckpt, 2, cluster="local")
    body = json.loads(ckpt.read_text())
    assert body["generation"] == 1
    assert len(body["history"]) == 2
    body["generations"] = 3
    ckpt.write_text(json.dumps(body))
    resumed, _ = tune.tune(tune.Run.load(ckpt), ckpt, 1)
    straight, _ = tune.tune(tune.Run.start(7, 4, 3, 1), None, 1)
    assert [h["best"] for h in resumed.history] == [h["best"] for h in straight.history]


@pytest.mark.parametrize("cluster", [None, "local"])
def test_a_run_that_fails_where_it_ran_is_one_line(cluster: str | None) -> None:
    with pytest.raises(pool.RunError) as caught:
        experiments.run_all(("nowhere",), 1, 1, 30.0, cluster=cluster)
    message = str(caught.value)
    assert message.startswith("nowhere seed 0 failed: MissionError: ")
    assert "no such mission" in message
    assert "\n" not in message
