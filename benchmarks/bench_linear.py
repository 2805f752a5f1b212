"""Milliseconds per case of the linear stability analysis (kernels.linear_stability), against the time loop.

    python benchmarks/bench_linear.py [--cases 64] [--td-cases 8] [--duration 0.5] [--repeats 2]
        [--rail wfe] [--models spoint spoint-t fastsim]

A grid of ``--cases`` cases (mu 0.3, 0.4, 0.6 x gy from -0.002 to -0.05, default waveguide rail, case 5's
contact and speed) sharing one Dynamics; the friction curves (and SPOINT-T's calibrations) are derived
before timing (cached), so the times are those of a sweep's pre-screen: per case the contact step's
linearisation, the loop Jacobian and its eigenvalues (one BLAS thread). FASTSIM and CONTACT run on an
eighth and a sixteenth of the cases. The time loop for comparison:
``simulate_batch`` (Taichi, one thread) on the first ``--td-cases`` cases for ``--duration`` s each. Each
of ``--repeats`` rounds times the linear analysis and the time loop alternately; the best of each is
reported, with the load average (the machine is shared).
"""

import argparse
import os
import platform
import time

os.environ.setdefault("TI_SKIP_VERSION_CHECK", "ON")

import numpy as np  # noqa: E402

from kernels import case_dynamics, default_case, friction_curve_for, linear_stability, simulate_batch  # noqa: E402
from kernels.contact.spoint_t_calibration import calibration_for  # noqa: E402


#: friction coefficients of the grid: those of the README's grid, whose friction curves and SPOINT-T
#: calibrations (CONTACT-derived, ~1 min each) a test run has cached
MUS = (0.3, 0.4, 0.6)


def grid(n, rail):
    k = max(int(np.ceil(n / len(MUS))), 1)
    return [default_case(mu=mu, gy=gy, rail_model=rail) for mu in MUS for gy in np.linspace(-0.002, -0.05, k)][:n]


def time_linear(cases, model, dyn):
    t0 = time.perf_counter()
    out = [linear_stability(c, model, dynamics=dyn) for c in cases]
    return (time.perf_counter() - t0) / len(cases), out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=64)
    ap.add_argument("--td-cases", type=int, default=8)
    ap.add_argument("--duration", type=float, default=0.5)
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--rail", default="wfe")
    ap.add_argument("--models", nargs="+", default=["spoint", "spoint-t", "fastsim", "contact-implicit"])
    args = ap.parse_args()
    cases = grid(args.cases, args.rail)
    dyn = case_dynamics(cases[0])
    for c in cases:
        friction_curve_for(c)
        if "spoint-t" in args.models:
            calibration_for(c)
    for m in args.models:  # warm-up: calibrations, caches
        linear_stability(cases[0], m, dynamics=dyn)
    td_cases = [c.replace(duration=args.duration) for c in cases[: args.td_cases]]
    simulate_batch(td_cases[:1], "spoint", threads=1, dynamics=dyn)  # compile
    load = os.getloadavg()
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, load average "
          f"{load[0]:.1f}; one BLAS thread, Taichi one thread; {args.rail} rail, wheel terms {dyn.wheel.n_terms}, "
          f"rail terms {dyn.rail.n_terms}; {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}")
    best = {m: np.inf for m in args.models}
    best_td = np.inf
    results = {}
    for _ in range(args.repeats):
        for m in args.models:
            # FASTSIM ~1 s per case (its displacement field is in the state), CONTACT a few s (its impulse response)
            n = len(cases) if m.startswith("spoint") else max(len(cases) // (8 if m.startswith("fastsim") else 16), 1)
            per, results[m] = time_linear(cases[:n], m, dyn)
            best[m] = min(best[m], per)
        t0 = time.perf_counter()
        simulate_batch(td_cases, "spoint", threads=1, dynamics=dyn)
        best_td = min(best_td, (time.perf_counter() - t0) / len(td_cases))
    for m in args.models:
        r = results[m]
        unstable = sum(not x.stable for x in r)
        print(f"linear {m:9s}: {best[m] * 1e3:8.2f} ms per case ({len(r)} cases, {unstable} unstable, "
              f"{r[0].n_states} states)")
    line = (f"time loop spoint (simulate_batch, {args.duration:g} s per case): {best_td * 1e3:8.2f} ms per case, "
            f"{best_td / args.duration * 1e3:.2f} ms per simulated second")
    if "spoint" in best:
        line += (f"; linear spoint costs as much as {best['spoint'] / best_td * args.duration:.2f} simulated s "
                 "of the batch loop")
    print(line)


if __name__ == "__main__":
    main()
