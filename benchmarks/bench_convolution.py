"""Per-step cost of the recursive vs the direct convolution as the Green's function length grows.

Run: ``OMP_NUM_THREADS=1 python benchmarks/bench_convolution.py``. The recursion costs O(terms) per step,
independent of the length of g; the direct convolution costs O(len(g)) per step. Both are timed as the
squeal model uses them: one ``step`` per time step (2 directions, 2 x 2 Green's function).
"""

from __future__ import annotations

import os
import platform
import time

import numpy as np

from kernels.dynamics.greens import RecursiveConvolution
from kernels.dynamics.rail_beam import BeamRail


def direct_step_cost(g, n_steps=400):
    """Seconds per step of chi_k = sum_m g[m] F_{k-m} with a ring buffer of the last len(g) forces."""
    n = len(g)
    gf = g.transpose(1, 0, 2).reshape(2, 2 * n)        # chi = G_flat @ F_hist_flat
    hist = np.zeros((n, 2))
    rng = np.random.default_rng(0)
    t0 = time.perf_counter()
    for _ in range(n_steps):
        hist = np.roll(hist, 1, axis=0)
        hist[0] = rng.standard_normal(2)
        _ = gf @ hist.reshape(-1)
    return (time.perf_counter() - t0) / n_steps


def recursive_step_cost(green, n_steps=2000):
    conv = RecursiveConvolution(green)
    F = np.random.default_rng(0).standard_normal((n_steps, 2))
    t0 = time.perf_counter()
    for f in F:
        conv.step(f)
    return (time.perf_counter() - t0) / n_steps


def main():
    V = 50 / 3.6
    dt = 0.5e-3 / V
    rail = BeamRail()
    t0 = time.perf_counter()
    green = rail.moving_exponential(V, dt, tol=1e-3)
    t_fit = time.perf_counter() - t0
    threads = os.environ.get("OMP_NUM_THREADS", "unset")
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
          f"OMP_NUM_THREADS={threads}, numpy {np.__version__}")
    print(f"rail moving Green's function, V = {V:.3f} m/s, dt = {dt:.3g} s: fit {green.n_terms} terms, "
          f"error {green.fit_error.max():.2g}, {t_fit:.2f} s (green + fit)")
    print(f"{'len(g)':>8} {'direct us/step':>15} {'recursive us/step':>18} {'ratio':>7}")
    t_rec = recursive_step_cost(green) * 1e6
    for n in (250, 1000, 4000, 16000, 64000):
        g = green.sample(n)
        t_dir = direct_step_cost(g) * 1e6
        print(f"{n:8d} {t_dir:15.1f} {t_rec:18.1f} {t_dir / t_rec:7.1f}")


if __name__ == "__main__":
    main()
