"""The dask cluster a sweep runs on: an existing scheduler, or a LocalCluster of spawned processes.

Workers are processes started with the ``spawn`` method (Taichi state is not fork-safe) and one
thread each: a worker runs one task at a time, and a Taichi batch task uses its own thread pool.
"""

from __future__ import annotations

import contextlib
import logging
import os


def security(ca_file: str | None = None, cert: str | None = None, key: str | None = None):
    """A ``distributed.Security`` for TLS to a remote scheduler, or None for dask's configuration.

    Dask pickles task arguments across the wire, so a scheduler outside this machine should be reached
    over TLS (``tls://`` addresses) with client certificates. Without arguments dask's own configuration
    applies (``distributed.comm.tls.*``, e.g. ``DASK_DISTRIBUTED__COMM__TLS__CA_FILE``).

    Parameters
    ----------
    ca_file : str
        PEM file of the certificate authority that signed the scheduler's certificate.
    cert, key : str
        PEM files of this client's certificate and private key (``key`` may be omitted when ``cert``
        holds both).

    Raises
    ------
    ValueError
        A named file does not exist, or a certificate is given without a CA (or the reverse).
    """
    if not (ca_file or cert or key):
        return None
    from pathlib import Path  # noqa: PLC0415
    for flag, path in (("--tls-ca-file", ca_file), ("--tls-cert", cert), ("--tls-key", key)):
        if path and not Path(path).is_file():
            raise ValueError(f"{flag} {path!r} is not allowed: no such file")
    if not (ca_file and cert):
        raise ValueError("--tls-ca-file and --tls-cert go together (and --tls-key unless the certificate "
                         "file holds the key): TLS needs the CA to check the scheduler and a client "
                         "certificate to show it")
    from distributed.security import Security  # noqa: PLC0415
    return Security(tls_ca_file=ca_file, tls_client_cert=cert, tls_client_key=key, require_encryption=True)


class InsecureSchedulerWarning(UserWarning):
    """A dask scheduler reached over plain ``tcp://`` beyond this machine (pickles travel unencrypted)."""


#: how to start a scheduler that only this machine reaches, or one with TLS (the hints of this module)
SAFE_SCHEDULER_HINT = ("start one that only this machine reaches with `dask scheduler --host 127.0.0.1` (a bare "
                       "`dask scheduler` listens on every interface), or one with TLS (`dask scheduler "
                       "--tls-ca-file ca.pem --tls-cert server.pem --tls-key server.key`, then --scheduler "
                       "tls://HOST:8786 with --tls-ca-file/--tls-cert/--tls-key)")


def is_loopback(host: str) -> bool:
    """Whether ``host`` (an IP address or a name) is this machine's loopback interface."""
    import ipaddress  # noqa: PLC0415
    import socket  # noqa: PLC0415
    host = host.strip("[]")
    if host in ("localhost", "localhost.localdomain", "ip6-localhost"):
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        pass
    try:  # a name: loopback only if every address it resolves to is
        addrs = {ai[4][0] for ai in socket.getaddrinfo(host, None)}
    except OSError:
        return False
    return bool(addrs) and all(ipaddress.ip_address(a.split("%")[0]).is_loopback for a in addrs)


def check_scheduler(address: str, security=None) -> None:
    """Warn (:class:`InsecureSchedulerWarning`) about a scheduler reached without TLS beyond loopback.

    dask pickles task arguments and results: whoever can talk to a plain ``tcp://`` scheduler can run
    code on its workers and send this process objects to unpickle. On 127.0.0.1 (or through an SSH
    tunnel to it) that is this machine's users only; anywhere else, use ``tls://`` with certificates.
    """
    import warnings  # noqa: PLC0415
    scheme, sep, rest = str(address).partition("://")
    if not sep:
        scheme, rest = "tcp", str(address)
    if scheme not in ("tcp", "ws") or (security is not None and getattr(security, "require_encryption", False)):
        return
    host = rest.rsplit(":", 1)[0] if rest.count(":") == 1 or rest.startswith("[") else rest
    if is_loopback(host):
        return
    warnings.warn(f"--scheduler {address!r} is reached over plain {scheme}:// beyond this machine: dask sends "
                  "pickled task arguments and results unencrypted and unauthenticated, so anyone who can reach "
                  "that port can run code on the workers and in this process; use tls:// with "
                  "--tls-ca-file/--tls-cert/--tls-key, or reach the scheduler through an SSH tunnel to "
                  f"127.0.0.1; {SAFE_SCHEDULER_HINT}", InsecureSchedulerWarning, stacklevel=3)


@contextlib.contextmanager
def dask_client(scheduler: str | None = None, workers: int | None = None, security=None):
    """Yield a ``distributed.Client``; close it (and any cluster started here) on exit.

    Parameters
    ----------
    scheduler : str, optional
        Address of a running scheduler, e.g. ``tls://10.0.0.5:8786``. Default: start a LocalCluster.
    workers : int, optional
        Worker processes of the LocalCluster (default: the CPU count). Ignored with ``scheduler``.
    security : distributed.Security, optional
        TLS credentials for ``scheduler`` (:func:`security`); the LocalCluster needs none (it listens
        on 127.0.0.1 only).
    """
    import dask  # noqa: PLC0415
    from distributed import Client, LocalCluster  # noqa: PLC0415

    if scheduler:
        check_scheduler(scheduler, security)
        before = dask.config.get("scheduler", None)
        try:
            client = Client(scheduler, timeout="20s", security=security)
        except (TypeError, OSError, TimeoutError) as e:
            dask.config.set(scheduler=before)  # a Client that failed to start stays the default otherwise
            if isinstance(e, TypeError):  # distributed's word for a tls:// address without credentials
                raise ValueError(f"--scheduler {scheduler!r}: cannot connect to a dask scheduler there "
                                 f"without TLS credentials ({e}); give --tls-ca-file/--tls-cert/--tls-key") \
                    from None
            raise ValueError(f"--scheduler {scheduler!r}: cannot connect to a dask scheduler there "
                             f"({type(e).__name__}: {e}); {SAFE_SCHEDULER_HINT}; or leave --scheduler out "
                             "(a local cluster on 127.0.0.1)") from None
        with client:
            _forward_kernel_logs(client)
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
            _forward_kernel_logs(client)
            yield client


def _kernels_at_info():
    logging.getLogger("kernels").setLevel(logging.INFO)


def _forward_kernel_logs(client):
    """The kernels' records on the workers (a CONTACT case's progress every 10 %, at INFO) reach this
    process' ``kernels`` logger, where the CLI's ``-v``/``--log-file`` handlers are."""
    client.run(_kernels_at_info)
    client.forward_logging("kernels", level=logging.INFO)


def lost_worker_errors() -> tuple:
    """Exceptions of a task whose worker died or whose connection was lost (not of the task's code):
    the runner records its cases as failed with the reason; any other task exception propagates."""
    from distributed import CancelledError, KilledWorker  # noqa: PLC0415
    from distributed.comm.core import CommClosedError  # noqa: PLC0415
    return (KilledWorker, CommClosedError, CancelledError)
