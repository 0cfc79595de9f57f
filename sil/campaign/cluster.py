"""A campaign's tasks on a Dask cluster (``ctrlgen campaign FILE --scheduler ADDRESS``).

The same tasks as the local process pool (:func:`ctrlgen.sil.campaign.tasks.tasks`: one
controller, one scenario, a fixed chunk of plant variants), run by ``dask.distributed``
workers; each finished task is recorded by this process in the campaign folder as it arrives,
so a run is resumable the same way and its results do not depend on where a task ran. The
workers must see the campaign's files (its config and scenario files) at the same paths, as on
a cluster with a shared file system, and have ctrlgen installed in the same version.

``dask.distributed`` is an optional extra (``pip install 'ctrlgen[cluster]'``).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator

from ctrlgen.errors import ConfigError
from ctrlgen.sil.campaign import tasks as cr
from ctrlgen.sil.campaign.spec import Campaign

_READY: dict[str, Campaign] = {}
"""Per worker process: the campaign its caches were made for (by its digest)."""


def client_for(address: str):
    """A client of the scheduler at ``address`` (``tcp://host:8786``), or ConfigError in one line."""
    try:
        from distributed import Client
    except ImportError:
        raise ConfigError("--scheduler: needs dask.distributed (pip install 'ctrlgen[cluster]')") from None
    try:
        return Client(address, timeout="10s")
    except (OSError, TimeoutError, ValueError) as exc:
        raise ConfigError(f"--scheduler {address}: no Dask scheduler there ({exc})") from None


def run_on_worker(c: Campaign, task: tuple[str, str, int]) -> list[dict]:
    """One task in a worker: its records, as :func:`ctrlgen.sil.campaign.tasks.run_task` makes them."""
    if c.digest not in _READY:
        _READY.clear()
        cr.init_worker(c)
        _READY[c.digest] = c
    return cr.run_task(task)


def cluster_records(client, c: Campaign, todo: list) -> Iterator[list[dict]]:
    """The records of each task of ``todo``, in the order they finish."""
    from distributed import as_completed

    futures = [client.submit(run_on_worker, c, task, pure=False) for task in todo]
    try:
        for future in as_completed(futures):
            yield future.result()
    finally:
        client.cancel(futures)


def run_on_cluster(address: str, c: Campaign, todo: list, record: Callable[[list[dict]], int]) -> tuple[int, int]:
    """Run ``todo`` on the cluster at ``address``, handing each task's records to ``record``
    (which returns the closed-loop steps they ran); returns the steps run and the cluster's
    worker threads."""
    with client_for(address) as client:
        threads = sum(client.nthreads().values())
        steps = sum(record(records) for records in cluster_records(client, c, todo))
    return steps, threads
