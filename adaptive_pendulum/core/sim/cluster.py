"""Sweeps on Dask (`adaptive-pendulum sweep --workers N | --scheduler tcp://HOST:PORT`): the grid's points in
tasks of several points each, every task evaluated by core.sweep.evaluate (batched) in a worker process.

`--workers N` starts a LocalCluster of N single-threaded worker processes on this machine; `--scheduler` sends the
tasks to a running cluster (`dask scheduler`, `dask worker tcp://HOST:PORT` on each machine; every worker needs
adaptive_pendulum installed). The core never imports dask: only this module does.
"""

from __future__ import annotations

import logging
import math
import time

from ..errors import BadInput
from . import sweep

TASKS_PER_WORKER = 4


def _task(scenario, points: list[dict], memory_mb: float, monitors: bool = True) -> tuple[list[dict], float]:
    """One task in a worker: the points' metrics flattened, and the task's compute time in s."""
    import numba


    numba.set_num_threads(1)  # one thread per Dask worker thread: the workers share the cores
    t0 = time.perf_counter()
    rows = [sweep.flatten(m) for m in sweep.evaluate(scenario, points, memory_mb, monitors=monitors)]
    return rows, time.perf_counter() - t0


def connect(workers: int | None, scheduler: str | None):
    """(client, cluster or None): a LocalCluster of `workers` processes, or the running cluster at `scheduler`."""
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise BadInput("--workers and --scheduler need dask and distributed (pip install dask distributed)") from None
    if scheduler:
        try:
            client = Client(scheduler, timeout="5s")
        except (OSError, TimeoutError) as exc:
            raise BadInput(f"--scheduler {scheduler}: cannot reach a Dask scheduler there ({exc})") from None
        try:
            client.wait_for_workers(1, timeout=10)
        except TimeoutError:
            client.close()
            raise BadInput(f"--scheduler {scheduler}: the scheduler has no workers (start `dask worker "
                           f"{scheduler}`)") from None
        return client, None
    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None,
                           silence_logs=logging.WARNING)
    return Client(cluster), cluster


def evaluate(scenario, points: list[dict], *, workers: int | None = None, scheduler: str | None = None,
             memory_mb: float = 256.0, progress=None, connection=None, monitors: bool = True,
             close: bool = True) -> tuple[list[dict], dict]:
    """Flat metric rows of every point, in order, and the engine's figures (workers, tasks, compute s);
    `connection` a (client, cluster) of connect() to use (and close, unless close is False), else one is made;
    `monitors` as in sweep.evaluate."""
    from distributed import as_completed

    client, cluster = connection or connect(workers, scheduler)
    try:
        n_workers = len(client.scheduler_info()["workers"])
        n_tasks = max(1, min(len(points), TASKS_PER_WORKER * n_workers))
        size = math.ceil(len(points) / n_tasks)
        chunks = [list(range(a, min(a + size, len(points)))) for a in range(0, len(points), size)]
        sc = client.scatter(scenario, broadcast=True)
        futures = {client.submit(_task, sc, [points[i] for i in idx], memory_mb, monitors, pure=False): idx
                   for idx in chunks}
        rows: list[dict | None] = [None] * len(points)
        done, compute = 0, 0.0
        for fut in as_completed(futures):
            task_rows, secs = fut.result()
            compute += secs
            for i, row in zip(futures[fut], task_rows):
                rows[i] = row
            done += len(futures[fut])
            if progress:
                progress(done, len(points))
        return rows, {"workers": n_workers, "tasks": len(chunks), "compute_s": compute}
    finally:
        if close:
            client.close()
            if cluster is not None:
                cluster.close()
