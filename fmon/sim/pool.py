"""Where a sweep's runs go: this machine's worker processes, or a Dask distributed cluster.

``fmon experiments`` and ``fmon tune`` hand their runs to a ``concurrent.futures``
executor and never ask which one: each run is a pure function of its arguments (a
mission, a seed, a population), so where it runs cannot change what it returns, and
results are put back in the order they were asked for.

- no cluster: a ``ProcessPoolExecutor`` of ``workers`` processes on this machine;
- ``--cluster local``: a Dask ``LocalCluster`` of ``workers`` single-threaded worker
  processes (the same thing through Dask: how the cluster path is tested);
- ``--cluster tcp://HOST:PORT``: the scheduler of a running Dask cluster
  (``dask scheduler`` and ``dask worker`` on the machines, each with fmon installed at
  the same version: docs/sweeps.md). Its workers, not ``workers``, set the parallelism.

Dask ships as the optional extra ``fmon[cluster]``; without it ``--cluster`` is one error.
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
from collections.abc import Iterator

#: how long to wait for a cluster's scheduler to answer (s)
CONNECT_TIMEOUT_S = 20.0
#: the address schemes of a Dask scheduler
SCHEMES = ("tcp://", "tls://", "ucx://")


class ClusterError(Exception):
    """The cluster asked for cannot be used (one line for the user)."""


class RunError(ClusterError):
    """A run failed where it ran (a worker's import error, a killed process): which run,
    and the error, in one line."""

    @classmethod
    def of(cls, what: str, err: BaseException) -> RunError:
        return cls(f"{what} failed: {type(err).__name__}: {_first_line(err)}".rstrip(": "))


def _first_line(err: BaseException) -> str:
    text = str(err).strip()
    return text.splitlines()[0] if text else ""


def check(cluster: str | None) -> None:
    """``ClusterError`` unless ``cluster`` is None, 'local' or a scheduler's address."""
    if cluster not in (None, "local") and not cluster.startswith(SCHEMES):
        raise ClusterError(f"--cluster {cluster!r}: 'local' or a scheduler address tcp://HOST:PORT")


@contextlib.contextmanager
def executor(workers: int, cluster: str | None = None) -> Iterator[cf.Executor]:
    """An executor for a sweep's runs (see the module's text); shut down on the way out,
    runs not yet started cancelled."""
    check(cluster)
    if cluster is None:
        pool = cf.ProcessPoolExecutor(max_workers=workers)
        try:
            yield pool
        finally:
            pool.shutdown(cancel_futures=True)
        return
    with _dask_client(workers, cluster) as client:
        pool = client.get_executor(pure=False)
        try:
            yield pool
        finally:
            pool.shutdown(wait=False)


@contextlib.contextmanager
def _dask_client(workers: int, cluster: str) -> Iterator[object]:
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise ClusterError(
            "--cluster needs Dask distributed: pip install 'fmon[cluster]'"
        ) from None
    if cluster == "local":
        local = LocalCluster(
            n_workers=workers, threads_per_worker=1, processes=True,
            host="127.0.0.1", dashboard_address="127.0.0.1:0",  # loopback, any free port
        )  # fmt: skip
        try:
            with Client(local) as client:
                yield client
        finally:
            local.close()
        return
    try:
        client = Client(cluster, timeout=CONNECT_TIMEOUT_S)
    except (OSError, TimeoutError, ValueError) as err:
        reason = _first_line(err) or type(err).__name__
        raise ClusterError(f"cannot reach the Dask scheduler at {cluster}: {reason}") from None
    with client:
        yield client
