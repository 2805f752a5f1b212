"""The dask cluster a sweep runs on: an existing scheduler, or a LocalCluster of spawned processes.

Workers are processes started with the ``spawn`` method (Taichi state is not fork-safe) and one
thread each: a worker runs one task at a time, and a Taichi batch task uses its own thread pool.
"""

from __future__ import annotations

import contextlib
import os


@contextlib.contextmanager
def dask_client(scheduler: str | None = None, workers: int | None = None):
    """Yield a ``distributed.Client``; close it (and any cluster started here) on exit.

    Parameters
    ----------
    scheduler : str, optional
        Address of a running scheduler, e.g. ``tcp://10.0.0.5:8786``. Default: start a LocalCluster.
    workers : int, optional
        Worker processes of the LocalCluster (default: the CPU count). Ignored with ``scheduler``.
    """
    import dask  # noqa: PLC0415
    from distributed import Client, LocalCluster  # noqa: PLC0415

    if scheduler:
        try:
            client = Client(scheduler, timeout="20s")
        except OSError as e:
            raise ValueError(f"--scheduler {scheduler!r}: cannot connect to a dask scheduler there "
                             f"({e}); start one with `dask scheduler` or leave --scheduler out") from None
        with client:
            yield client
        return
    n = workers or os.cpu_count() or 1
    env = {"OMP_NUM_THREADS": os.environ.get("OMP_NUM_THREADS", "1"),
           "TI_SKIP_VERSION_CHECK": "ON"}
    with dask.config.set({"distributed.worker.multiprocessing-method": "spawn",
                          "distributed.worker.daemon": False}):
        with LocalCluster(n_workers=n, threads_per_worker=1, processes=True, host="127.0.0.1",
                          dashboard_address=None, env=env, silence_logs=50) as cluster, \
                Client(cluster) as client:
            yield client


def lost_worker_errors() -> tuple:
    """Exceptions of a task whose worker died or whose connection was lost (not of the task's code):
    the runner records its cases as failed with the reason; any other task exception propagates."""
    from distributed import CancelledError, KilledWorker  # noqa: PLC0415
    from distributed.comm.core import CommClosedError  # noqa: PLC0415
    return (KilledWorker, CommClosedError, CancelledError)
