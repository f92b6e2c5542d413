"""The one executor of every batch command, on Dask (`distributed`).

By default an embedded `LocalCluster` sized to the machine (one single-threaded worker process per
CPU); with a scheduler address (`--scheduler tcp://HOST:PORT`, or `DASK_SCHEDULER_ADDRESS`), the
cells go to a running cluster. Each row is stored the moment its run completes, so an interrupted
study started again computes only what is missing, and a worker lost mid-run costs only its
cells: the scheduler gives them to another worker.
"""

from __future__ import annotations

import contextlib
import importlib.util
import logging
import os
import signal
import sys
from collections.abc import Iterator
from typing import Any

import dask
from distributed import Client, LocalCluster, as_completed

from etc_cosim.outputs.progress import Bar
from etc_cosim.outputs.store import Store
from etc_cosim.shell.batch import Cell, ExecutorError, run_cell

SCHEDULER_ENV = "DASK_SCHEDULER_ADDRESS"
CONNECT_TIMEOUT_S = 5.0       # an unreachable scheduler fails this fast
TASK_RETRIES = 2              # a cell whose worker raised is tried this many more times
# The embedded workers are forked, not spawned: a spawned worker imports Dask and numpy again, 2 s
# of every study's start on a 2-core machine (docs/choices.md); Dask's own setting still decides
# where the environment names one. Their statistical profiler is off: it takes the GIL from the
# run every 10 ms to walk its stack, for a dashboard panel nobody reads here.
METHOD_ENV = "DASK_DISTRIBUTED__WORKER__MULTIPROCESSING_METHOD"
_START: dict[str, Any] = {"distributed.worker.profile.enabled": False}
if METHOD_ENV not in os.environ:
    _START["distributed.worker.multiprocessing-method"] = "fork"


@contextlib.contextmanager
def cluster(scheduler: str | None, workers: int | None, quiet: bool = False) -> Iterator[Client]:
    """A client of the given scheduler, or of an embedded local cluster of `workers` processes."""
    for name in ("distributed", "tornado"):   # the scheduler of a local cluster runs here
        logging.getLogger(name).setLevel(logging.ERROR)
    if scheduler:
        try:
            client = Client(scheduler, timeout=f"{CONNECT_TIMEOUT_S}s", set_as_default=False)
        except (OSError, TimeoutError, ValueError) as exc:
            raise ExecutorError(f"cannot reach the Dask scheduler at {scheduler}: {exc}") from None
        with client:
            _say(client, f"on the Dask cluster at {scheduler}", quiet)
            yield client
        return
    n = workers or (len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity")
                    else os.cpu_count() or 1)
    # Ctrl-C on a terminal reaches the whole process group: the workers ignore it (the
    # disposition survives their exec) and this process alone stops the study, in order.
    old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        with dask.config.set(_START):
            local = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                 dashboard_address=":0", silence_logs=logging.ERROR)
    finally:
        signal.signal(signal.SIGINT, old)
    with local, Client(local, set_as_default=False) as client:
        _say(client, f"on an embedded Dask cluster of {n} worker{'s' * (n > 1)}", quiet)
        yield client


def _say(client: Client, where: str, quiet: bool) -> None:
    if quiet:
        return
    served = client.scheduler_info().get("services", {}).get("dashboard")
    link = client.dashboard_link if served and importlib.util.find_spec("bokeh") else None
    print(f"running {where}" + (f"; dashboard {link}" if link else ""), file=sys.stderr,
          flush=True)


class Lazy:
    """A cluster started the first time a batch needs one, and kept for the next batches
    (a search that runs round after round); `close` stops it."""

    def __init__(self, scheduler: str | None, workers: int | None, quiet: bool = False):
        self.args = (scheduler, workers, quiet)
        self._stack = contextlib.ExitStack()
        self._client: Client | None = None

    def client(self) -> Client:
        if self._client is None:
            self._client = self._stack.enter_context(cluster(*self.args))
        return self._client

    def close(self) -> None:
        self._stack.close()
        self._client = None


def compute(cells: list[Cell], store: Store, scheduler: str | None, workers: int | None,
            fresh: bool = False, progress: bool = True,
            lazy: Lazy | None = None) -> tuple[list[dict[str, Any]], int]:
    """Every cell's row, in the order of `cells`, and how many runs were computed now.

    The store is read first: only the cells it lacks go to the cluster, which is not even started
    when none does (`lazy`: the cluster of a sequence of batches, started on first need).
    """
    done = store.open(fresh)
    unique = {c.key: c for c in cells}
    todo = [c for k, c in unique.items() if k not in done]
    if todo:
        with (contextlib.nullcontext(lazy.client()) if lazy is not None
              else cluster(scheduler, workers, quiet=not progress)) as client:
            bar = Bar(len(unique), enabled=progress, already=len(unique) - len(todo))
            futures = client.map(run_cell, todo, key=[f"etc-cosim-{c.key}" for c in todo],
                                 pure=False, retries=TASK_RETRIES)
            try:
                for fut in as_completed(futures, loop=client.loop):
                    row = fut.result()
                    series = row.pop("series", None)     # a compare run's arrays
                    store.append(row, series)
                    done[row["key"]] = row
                    bar.advance(failed=bool(row["error"]))
            finally:
                bar.close()
                client.cancel(futures)
    rows = [done[c.key] for c in cells]
    store.write_parquet(list({r["key"]: r for r in rows}.values()),
                        {c.key: c.settings for c in cells})
    return rows, len(todo)
