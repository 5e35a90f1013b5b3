"""Runs of a sweep on an existing Dask distributed cluster (``--cluster ADDRESS``), beyond one machine.

    pip install '.[cluster]'                                   # on the launcher's machine and every worker's
    dask scheduler --host 10.0.0.5                             # one scheduler: tcp://10.0.0.5:8786
    dask worker tcp://10.0.0.5:8786 --nworkers 2 --nthreads 1  # on each worker machine: one process per core
    fleet stress scenarios/case1.toml --out DIR --cluster tcp://10.0.0.5:8786 ...

Dask distributed rather than Ray (docs/deployment.md has the measurements): a pure-Python
install of about 42 MB against Ray's several hundred, a local cluster up in seconds, tasks that are
plain picklable calls of importable functions, and worker processes it spawns itself, so numba's
compiled kernels and zenoh's runtime threads are never forked. A worker imports this project's
packages, so each worker machine has the same version installed (and the scenario files at the same
absolute paths: a shared or identical checkout). The local fork pool (fleet/pool.py) stays the
default.

:func:`run_on_cluster` is the one entry point, for any sweep (``fleet stress``, ``fleet study``): it
submits ``function(item)`` for every item and hands each result, or the exception its task ended with
(a worker that died more often than the scheduler's ``allowed-failures``: KilledWorker), to
``on_result`` as it comes; :func:`cluster_sweep` is the sweeps' use of it, with a progress bar and a
failed record for each task that failed, as the local pool gives.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any, TypeVar

from fleet.progress import ProgressBar

from scenario.errors import FleetError

def run_on_cluster(function: Callable[[Any], Any], items: Sequence[Any], address: str,
                   on_result: Callable[[Any, Any, BaseException | None], None]) -> None:
    """``function(item)`` for every item on the cluster whose scheduler is at ``address``;
    ``on_result(item, result, None)`` or ``on_result(item, None, exception)`` for each, as each ends."""
    try:
        from distributed import Client, as_completed
    except ImportError:
        raise FleetError("--cluster runs on Dask distributed, which is not installed: pip install '.[cluster]'") \
            from None
    try:
        client = Client(address)  # waits Dask's distributed.comm.timeouts.connect (30 s unless configured)
    except (OSError, TimeoutError) as exc:
        raise FleetError(f"--cluster {address}: cannot reach a Dask scheduler there: {exc}") from None
    with client:
        futures = {client.submit(function, item, pure=False): item for item in items}
        for future in as_completed(futures):
            item = futures[future]
            try:
                result = future.result()
            except Exception as exc:  # the task's own failure, or its worker's: that item's result
                on_result(item, None, exc)
            else:
                on_result(item, result, None)


Item = TypeVar("Item")
Record = TypeVar("Record")


def cluster_sweep(work: Callable[[Item], Record], items: Sequence[Item], address: str,
                  failed: Callable[[Item, str], Record], label: str = "runs") -> list[Record]:
    """``work(item)`` for every item on the cluster at ``address``, with a progress bar; records in the items'
    order, ``failed(item, reason)`` for a task that failed (the local pool's ``run_pool`` contract)."""
    records: dict[int, Record] = {}
    index = {id(item): i for i, item in enumerate(items)}
    with ProgressBar(label, unit="run") as bar:
        def filed(item: Item, record: Record | None, error: BaseException | None) -> None:
            records[index[id(item)]] = record if error is None else failed(
                item, f"its task failed on the cluster: {type(error).__name__}: {error}")
            bar.update(len(records), len(items))

        bar.update(0, len(items))
        run_on_cluster(work, items, address, filed)
    return [records[i] for i in range(len(items))]
