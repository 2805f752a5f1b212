"""Benchmark: build and solve the axisymmetric FE wheel (all n up to the frequency limit).

Run: ``OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 python benchmarks/bench_wheel_fe.py``. Prints a small
table: figure, value, machine, thread count. Each figure is the best of ``--repeat`` runs (the FE cache
is cleared between runs).
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import numpy as np

from kernels.params import Material
from kernels.dynamics.wheel_fe import DEFAULT_ELEMENT_SIZE, _solve_wheel, assemble, free_dofs, solve_modes
from kernels.dynamics.wheel_profile import WheelProfile


def _best(fun, repeat):
    times = []
    for _ in range(repeat):
        _solve_wheel.cache_clear()
        t0 = time.perf_counter()
        out = fun()
        times.append(time.perf_counter() - t0)
    return min(times), out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--f-max", type=float, default=6000.0)
    args = ap.parse_args(argv)
    profile, steel = WheelProfile(), Material()
    machine = f"{platform.processor() or platform.machine()} ({os.cpu_count()} cores)"
    threads = os.environ.get("OMP_NUM_THREADS", "unset")
    rows = []
    for h in (0.011, DEFAULT_ELEMENT_SIZE):
        t, fe = _best(lambda: _solve_wheel(profile, steel, None, args.f_max, h), args.repeat)
        rows.append((f"build + solve wheel, h = {h * 1e3:.1f} mm, {fe.mesh.n_nodes} nodes, "
                     f"n = 0..{fe.n.max()}, {len(fe.n)} modes <= {args.f_max:g} Hz", f"{t:.2f} s"))
    mesh = profile.mesh(DEFAULT_ELEMENT_SIZE)
    t0 = time.perf_counter()
    for _ in range(args.repeat):
        K, M = assemble(mesh, steel, 3)
    rows.append(("assemble K, M for one n (default mesh)", f"{(time.perf_counter() - t0) / args.repeat:.3f} s"))
    free = free_dofs(mesh, [(mesh.groups["bore"], (0, 1, 2))])
    t0 = time.perf_counter()
    for _ in range(args.repeat):
        f, _ = solve_modes(K, M, free, args.f_max)
    rows.append((f"shift-invert eigensolve n = 3 ({len(f)} modes, {len(free)} dofs)",
                 f"{(time.perf_counter() - t0) / args.repeat:.3f} s"))
    width = max(len(r[0]) for r in rows)
    print(f"{'figure':<{width}}  {'value':>8}  machine / threads")
    for name, value in rows:
        print(f"{name:<{width}}  {value:>8}  {machine} / OMP_NUM_THREADS={threads}")
    return np.array([r[1] for r in rows])


if __name__ == "__main__":
    main()
