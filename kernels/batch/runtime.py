r"""Lazy, once-per-process Taichi initialisation.

Taichi is initialised in the thread that first runs a kernel (never at import), f64 by default, with a
settable thread count and an offline cache folder. A process that has initialised Taichi must not fork
(LLVM/threads state is not fork-safe): run dask workers with the ``spawn`` start method.

Environment:
``CURVE_SQUEAL_TI_THREADS`` (CPU threads, default the CPU count), ``CURVE_SQUEAL_TI_ARCH`` (``cpu`` default,
``cuda`` where present), ``CURVE_SQUEAL_TI_DEBUG`` (``1`` for bounds-checked kernels, as the tests use),
``CURVE_SQUEAL_CACHE`` (cache folder root).

Threads (issue 32). Taichi 1.7's CPU backend by default rewrites every outermost range-for into one task per
thread, each a serial run of at least 512 iterations (``make_cpu_multithreading_loop``, pass
``make_cpu_multithreaded_range_for``: chunk :math:`\max(\lceil n/T \rceil, 512)`). Our outermost loop runs
over blocks of cases, a few hundred at most (1000 cases = 125 blocks), so the whole kernel ran in one thread
whatever ``cpu_max_num_threads`` was (measured: one busy thread of two, CPU time = wall time). That pass is
switched off here; the loop is then split into tasks of ``block_dim`` iterations
(:func:`kernels.batch.common.batch_kernel`: one block per task) that the threads take one by one, so they
also balance blocks of unequal length. The offline cache's key does not contain that switch (it contains
the thread count): kernels compiled with the pass would be loaded again, so the cache folder is named after
the setting (:data:`CACHE_TAG`).
"""

from __future__ import annotations

import os
import threading

from ..cache import cache_dir

os.environ.setdefault("TI_SKIP_VERSION_CHECK", "ON")

#: compile settings that Taichi's offline-cache key lacks, in the cache folder's name (a change of them must
#: not load kernels compiled without it)
CPU_MULTITHREADING_LOOP = False
CACHE_TAG = f"mtloop{int(CPU_MULTITHREADING_LOOP)}"

_lock = threading.Lock()
_state: dict = {}


def ensure_taichi(threads: int | None = None, arch: str | None = None, debug: bool | None = None):
    """Initialise Taichi once in this process and return the module.

    A later call with a different thread count or arch raises: Taichi cannot be re-initialised safely
    while kernels of another configuration are compiled in the same process.
    """
    with _lock:
        want = {
            "threads": threads or int(os.environ.get("CURVE_SQUEAL_TI_THREADS", os.cpu_count() or 1)),
            "arch": arch or os.environ.get("CURVE_SQUEAL_TI_ARCH", "cpu"),
            "debug": bool(int(os.environ.get("CURVE_SQUEAL_TI_DEBUG", "0"))) if debug is None else debug,
        }
        if _state:
            got = _state["config"]
            if (threads is not None and got["threads"] != want["threads"]) or \
                    (arch is not None and got["arch"] != want["arch"]):
                raise ValueError(f"Taichi already initialised in this process with {got}; requested {want}: "
                                 "use one configuration per process (e.g. one dask worker per setting)")
            return _state["ti"]
        if want["arch"] not in ("cpu", "cuda"):
            raise ValueError(f"CURVE_SQUEAL_TI_ARCH = {want['arch']!r} is not allowed: must be 'cpu' or 'cuda'")
        import taichi as ti

        arch_obj = ti.cpu if want["arch"] == "cpu" else ti.cuda
        folder = cache_dir() / f"taichi-{CACHE_TAG}"  # beside, not in, the folders of other settings
        folder.mkdir(parents=True, exist_ok=True)
        ti.init(arch=arch_obj, default_fp=ti.f64, default_ip=ti.i32, cpu_max_num_threads=want["threads"],
                make_cpu_multithreading_loop=CPU_MULTITHREADING_LOOP,
                debug=want["debug"], offline_cache=True, offline_cache_file_path=str(folder),
                log_level=ti.WARN)
        _state["ti"] = ti
        _state["config"] = want
        _state["thread"] = threading.get_ident()
        return ti


def taichi_config() -> dict | None:
    """The configuration Taichi was initialised with in this process, or None."""
    return dict(_state["config"]) if _state else None
