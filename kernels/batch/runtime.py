"""Lazy, once-per-process Taichi initialisation.

Taichi is initialised in the thread that first runs a kernel (never at import), f64 by default, with a
settable thread count and an offline cache folder. A process that has initialised Taichi must not fork
(LLVM/threads state is not fork-safe): run dask workers with the ``spawn`` start method.

Environment:
``CURVE_SQUEAL_TI_ARCH`` (``cpu`` default, ``cuda`` where present), ``CURVE_SQUEAL_TI_DEBUG`` (``1`` for
bounds-checked kernels, as the tests use), ``CURVE_SQUEAL_CACHE`` (cache folder root).
"""

from __future__ import annotations

import os
import threading

from ..cache import cache_dir

os.environ.setdefault("TI_SKIP_VERSION_CHECK", "ON")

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
        folder = cache_dir() / "taichi"
        folder.mkdir(parents=True, exist_ok=True)
        ti.init(arch=arch_obj, default_fp=ti.f64, default_ip=ti.i32, cpu_max_num_threads=want["threads"],
                debug=want["debug"], offline_cache=True, offline_cache_file_path=str(folder),
                log_level=ti.WARN)
        _state["ti"] = ti
        _state["config"] = want
        _state["thread"] = threading.get_ident()
        return ti


def taichi_config() -> dict | None:
    """The configuration Taichi was initialised with in this process, or None."""
    return dict(_state["config"]) if _state else None
