"""Cases per second of the linear pre-screen through a sweep (``[prescreen]``, services.runner), 1 and 2 workers.

    python benchmarks/bench_prescreen.py [--gy-num 125] [--workers 1 2] [--chunk 64] [--model spoint]

A sweep of ``len(MUS) * --gy-num`` linear cases (the demo's eight friction coefficients, whose friction
curves a demo run has cached, x gy from 0 to -0.03; default waveguide rail at 50 km/h) and one time-domain
case (steady FASTSIM, 10 ms: a dask task of a fraction of a second, so that no Taichi kernel loads in this
process and competes with the workers) into a fresh store per worker count. Reported per run: the wall time
of the whole sweep (spec validation, plan, friction curves from the cache, store creation, the pre-screen's
tasks, writes), ``linear_wall`` (first task submitted to the last pre-screen result written), the analyses'
own seconds summed over workers (``linear_kernel``), and the cases per second of both walls. Before the sweeps,
the per-case cost in this process (kernels.stability.linear_batch over one chunk, one Dynamics) for
comparison, and the share of that cost that the cases of one Dynamics share (the realisation of its
Green's functions, kernels.stability.loop.realise, cached per Dynamics). The load average is printed: the
machine is shared.
"""

import argparse
import logging
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("TI_SKIP_VERSION_CHECK", "ON")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # this tree's packages first

import numpy as np  # noqa: E402

#: the demo's friction coefficients (sweeps/demo.toml): their friction curves are cached after a demo run
MUS = (0.25, 0.3, 0.35, 0.4, 0.45, 0.5, 0.55, 0.6)


def spec_text(gy_num: int, chunk: int, model: str) -> str:
    return f"""
[sweep]
name = "bench-prescreen"
[axes]
mu = [0.4]
gy = [-0.01]
[fixed]
model = "fastsim-steady"
speed_kmh = 50
[prescreen]
mu = {list(MUS)}
gy = {{start = 0.0, stop = -0.03, num = {gy_num}}}
model = "{model}"
[run]
duration = 0.01
chunk = {chunk}
[metrics]
window = 100
"""


def in_process(model: str, n: int):
    """(seconds per case of linear_batch over ``n`` cases of one Dynamics, seconds of the realisation that
    they share)."""
    from kernels import case_dynamics, default_case, friction_curve_for
    from kernels.stability import linear_batch
    from kernels.stability.loop import realise

    cases = [default_case(mu=MUS[k % len(MUS)], gy=g, model=model, analysis="linear")
             for k, g in enumerate(np.linspace(0.0, -0.03, n))]
    curves = {c.friction_key: friction_curve_for(c) for c in cases}
    linear_batch(cases[:1], friction=lambda c: curves[c.friction_key])  # warm-up: imports, caches
    t = time.perf_counter()
    linear_batch(cases, friction=lambda c: curves[c.friction_key])
    per = (time.perf_counter() - t) / n
    dyn = case_dynamics(cases[0])
    realise.cache_clear()
    t = time.perf_counter()
    realise(dyn.total)
    return per, time.perf_counter() - t


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--gy-num", type=int, default=125)
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--chunk", type=int, default=64)
    ap.add_argument("--model", default="spoint")
    args = ap.parse_args()
    logging.basicConfig(level=logging.WARNING)
    from services.runner import run_sweep
    from sweeps import parse_spec

    spec = parse_spec(spec_text(args.gy_num, args.chunk, args.model))
    n_lin = len(MUS) * args.gy_num
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, load average "
          f"{os.getloadavg()[0]:.1f}; {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}; {n_lin} linear "
          f"{args.model} cases + 1 time-domain case, chunk {args.chunk}")
    per, shared = in_process(args.model, min(n_lin, 256))
    print(f"in process (linear_batch, one Dynamics): {per * 1e3:.2f} ms per case, {1 / per:.0f} cases/s; "
          f"the shared realisation of the Green's functions {shared * 1e3:.1f} ms once per Dynamics")
    t = time.perf_counter()
    parse_spec(spec.text).cases()
    print(f"spec parse + validation + expansion: {time.perf_counter() - t:.2f} s")
    for w in args.workers:
        with tempfile.TemporaryDirectory() as d:
            t = time.perf_counter()
            r = run_sweep(spec, str(Path(d) / "s.zarr"), workers=w, progress=None)
            wall = time.perf_counter() - t
            tm = r.timings
            print(f"{w} worker(s): sweep {wall:.1f} s ({n_lin / wall:.0f} linear cases/s end to end), linear_wall "
                  f"{tm.get('linear_wall', float('nan')):.1f} s ({n_lin / tm.get('linear_wall', np.nan):.0f} "
                  f"cases/s), linear_kernel {tm.get('linear_kernel', float('nan')):.1f} s "
                  f"({tm.get('linear_kernel', np.nan) / n_lin * 1e3:.2f} ms per case), plan {tm.get('plan', 0):.1f} s, "
                  f"store_create {tm.get('store_create', 0):.1f} s, write {tm.get('write', 0):.1f} s, "
                  f"{r.done} done, {r.failed} failed; load {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
