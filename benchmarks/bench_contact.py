"""Benchmark CONTACT (kernels.contact.contact): per-step transient NORM+TANG and one friction curve.

Run: ``OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 python benchmarks/bench_contact.py``
Prints a small table (figure, value, machine, threads).
"""

from __future__ import annotations

import os
import platform
import tempfile
import time

import numpy as np

from kernels.contact.contact import TransientContact, hertz_window
from kernels.contact.global_friction import _cached as _friction_curve_cached, friction_curve_from_contact
from kernels.contact.hertz import hertz

A, B, N, G, NU, MU = 1 / (2 * 0.39), 1 / (2 * 0.30), 50e3, 207e9 / 2.6, 0.3, 0.4
V, DX = 50 / 3.6, 0.5e-3


def _steps(s, n, vary_load):
    rng = np.random.default_rng(0)
    h = hertz(A, B, N, G, NU)
    s.step(load=N, gy=-0.01)
    t = []
    for k in range(n):
        kw = dict(approach=h.delta * (1 + 0.01 * np.sin(0.3 * k))) if vary_load else dict(load=N)
        t0 = time.perf_counter()
        s.step(gy=-0.01, shift2=rng.normal(0, 1e-7), **kw)
        t.append(time.perf_counter() - t0)
    return 1e3 * np.median(t)


def main():
    rows = []
    win = hertz_window(A, B, N, G, NU)
    s = TransientContact(A, B, G, NU, MU, DX, DX, win)
    g = s.grid
    rows.append((f"step, default contact {g.nx}x{g.ny} dense, constant load (NORM reused)",
                 f"{_steps(s, 200, False):.2f} ms"))
    s = TransientContact(A, B, G, NU, MU, DX, DX, win)
    rows.append((f"step, default contact {g.nx}x{g.ny} dense, approach varies every step",
                 f"{_steps(s, 200, True):.2f} ms"))
    h = hertz(A, B, N, G, NU)
    dx, dy = 2 * 1.15 * h.a / 100, 2 * 1.15 * h.b / 100
    s = TransientContact(A, B, G, NU, MU, dx, dy, win, dense=False)
    t0 = time.perf_counter()
    s.solve_normal(load=N)
    rows.append(("NORM, 100x100 FFT products + CG, prescribed load", f"{1e3 * (time.perf_counter() - t0):.0f} ms"))
    rows.append(("step, 100x100 FFT products (GMRES), constant load", f"{_steps(s, 2, False):.0f} ms"))
    with tempfile.TemporaryDirectory() as tmp:
        os.environ["CURVE_SQUEAL_CACHE"] = tmp
        _friction_curve_cached.cache_clear()
        t0 = time.perf_counter()
        friction_curve_from_contact(MU, A, B, N, G, NU, V)
        rows.append(("friction curve (48 steady states, dx = 0.5 mm), uncached", f"{time.perf_counter() - t0:.2f} s"))
    machine = f"{platform.processor() or platform.machine()}, {os.cpu_count()} cpus"
    threads = os.environ.get("OPENBLAS_NUM_THREADS", os.environ.get("OMP_NUM_THREADS", "default"))
    w = max(len(r[0]) for r in rows)
    print(f"{'figure':<{w}}  {'value':>10}")
    for name, val in rows:
        print(f"{name:<{w}}  {val:>10}")
    print(f"machine: {machine}; BLAS threads: {threads}")


if __name__ == "__main__":
    main()
