"""Throughput of the Taichi batch kernels (issue 7) against the single-case numpy reference.

    python benchmarks/bench_batch.py [--cases 10000] [--duration 0.5] [--threads 2] [--model spoint] [--rail wfe]

Prints case-steps per second, the wall time of the whole batch, the speed-up over the numpy reference
measured in the same run (on a few cases), and the scaling with batch size. Cases form a mu x gy grid
(4 friction coefficients, so 4 CONTACT-derived friction curves) at the default dynamics.
"""

import argparse
import os
import platform
import time

os.environ.setdefault("TI_SKIP_VERSION_CHECK", "ON")
os.environ.setdefault("CURVE_SQUEAL_TI_DEBUG", "0")

import numpy as np  # noqa: E402

from kernels import (Dynamics, ModalWheel, case_dynamics, default_case, default_wheel,  # noqa: E402
                     friction_curve_for, simulate, simulate_batch)
from kernels.params import RAIL_MODELS  # noqa: E402


def grid(n, duration, rail_model):
    mus = (0.3, 0.4, 0.5, 0.6)
    gys = np.linspace(-0.05, -0.001, int(np.ceil(n / len(mus))))
    return [default_case(mu=mu, gy=float(gy), duration=duration, rail_model=rail_model)
            for mu in mus for gy in gys][:n]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=10000)
    ap.add_argument("--duration", type=float, default=0.5)
    ap.add_argument("--threads", type=int, default=os.cpu_count())
    ap.add_argument("--model", default="spoint", choices=("spoint", "fastsim"))
    ap.add_argument("--rail", default=default_case().rail_model, choices=RAIL_MODELS)
    ap.add_argument("--reference-cases", type=int, default=2)
    ap.add_argument("--scaling", type=int, nargs="*", default=[100, 1000])
    ap.add_argument("--modes", type=int, nargs="*", default=[],
                    help="also time the whole batch with only the first K wheel modes (rail unchanged)")
    args = ap.parse_args()

    cases = grid(args.cases, args.duration, args.rail)
    dyn = case_dynamics(cases[0])
    for c in cases[:: max(1, len(cases) // 4)]:
        friction_curve_for(c)  # derived once and cached: not kernel time
    steps = cases[0].n_steps
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores; "
          f"threads = {args.threads}; model = {args.model}; rail = {args.rail}; modes/terms: wheel {dyn.wheel.n_terms}, "
          f"rail {dyn.rail.n_terms}; steps per case = {steps}")
    simulate_batch(cases[:2], args.model, threads=args.threads)  # compile (offline cache afterwards)

    for n in sorted(set(args.scaling + [len(cases)])):
        sub = cases[:n]
        t0 = time.perf_counter()
        out = simulate_batch(sub, args.model, threads=args.threads)
        wall = time.perf_counter() - t0
        print(f"batch {n:6d} cases: {wall:8.2f} s  {n * steps / wall / 1e6:7.2f} M case-steps/s  "
              f"squeal {int(out['squeal'].sum())}/{n}  failed {int((out['status'] != 1).sum())}")
    rate_batch = n * steps / wall

    for k in args.modes:
        wheel = default_wheel()
        keep = np.flatnonzero(np.any(wheel.shape[:, 1:] != 0, axis=1))[:k]  # modes seen in (2, 3)
        sub_wheel = ModalWheel(wheel.frequency_hz[keep], wheel.damping_ratio[keep], wheel.shape[keep])
        d = Dynamics(sub_wheel.exponential(cases[0].dt), dyn.rail)
        t0 = time.perf_counter()
        simulate_batch(cases, args.model, threads=args.threads, dynamics=d)
        wall = time.perf_counter() - t0
        print(f"wheel modes {len(keep):3d} (+ rail {dyn.rail.n_terms} terms): {wall:8.2f} s  "
              f"{len(cases) * steps / wall / 1e6:7.2f} M case-steps/s")

    if args.reference_cases < 1:
        return
    t0 = time.perf_counter()
    for c in cases[: args.reference_cases]:
        simulate(c, args.model, dynamics=dyn)
    ref = (time.perf_counter() - t0) / args.reference_cases
    print(f"numpy reference: {ref:.2f} s per case ({steps / ref / 1e3:.1f} k steps/s); "
          f"batch speed-up {rate_batch / (steps / ref):.0f}x")


if __name__ == "__main__":
    main()
