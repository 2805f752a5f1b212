"""Throughput of the Taichi batch kernels against the machine's limit.

    python benchmarks/bench_batch.py [--model spoint|spoint-t|fastsim] [--baseline spoint] [--cases 2000]
                                     [--duration 0.5] [--threads 2] [--rail wfe] [--repeats 3]
                                     [--reference-cases 1] [--scaling 100 1000] [--modes 0 8 16 31]
                                     [--sound on|off|both]
    python benchmarks/bench_batch.py --thread-scan [1 2 ...] [--model ...] [--cases 1000] [--duration 0.5]
                                     [--repeats 3] [--scan-repeats 2] [--models spoint spoint-t fastsim:200]

Prints, for the batch kernel of ``--model`` on the default dynamics (mu x gy grid, 4 friction
coefficients, so 4 CONTACT-derived friction curves):

* the machine-limit probe: a Taichi kernel of independent f64 FMA chains on the same threads (GFLOP/s);
* the kernel's flop count per case-step (counted from the kernel code, see ``flops_per_step``) and
  the fraction of the probe it reaches;
* case-steps per second (wall and per CPU-second, ``time.process_time`` of all threads) of the batch
  kernel, min of ``--repeats`` (the pre-issue-20 kernels were 4.7x (SPOINT) and 3.35x (FASTSIM) slower in
  CPU time, measured alternated in the same run before they were removed: README);
* the load average (the machine may be shared) and the speed-up over the numpy reference;
* with ``--baseline MODEL``: that model's batch kernel on the same cases, timed alternately with the
  kernel in the same process (repeat by repeat, the order flipped every repeat), and the ratio of their
  CPU times (min of the repeats, and per repeat): e.g. ``--model spoint-t --baseline spoint``, the cost
  of SPOINT-T's calibrated step;
* ``--sound``: the kernel with (``on``, default, as ``simulate_batch`` runs it) or without (``off``) the
  accumulation of the wheel's modal velocities and powers over the window (issue 21,
  :mod:`kernels.squeal.wheel_power`); ``both`` times the two variants alternately in the same process and
  prints their CPU-time ratio (min of the repeats, and per repeat) per case-step.

The kernels are timed through their runners (``run_batch``: packing + kernel + reading), the same path
``simulate_batch`` takes; compilation is outside the timing (offline cache).

``--thread-scan`` (issue 32): Taichi's thread count is fixed per process, so every thread count (default
1, 2, ... up to the core count) runs in a fresh process, the counts alternated (order flipped every one of
``--scan-repeats``), and inside each the end-to-end and the runner timings alternated over ``--repeats``.
Per thread count, min of all repeats, wall and CPU seconds of:

* the probe (fixed work: 16 blocks per core), GFLOP/s and its speed-up over 1 thread (it must scale, or it
  is no limit);
* ``launch``: the Taichi kernel call alone (the launch, timed inside ``run_model``);
* ``kernel``: the runner (packing + launch + reading: the "kernel only" of the tables);
* ``e2e``: ``simulate_batch`` end to end (runner + friction curves, checks, metrics, sound);

with the speed-up over 1 thread, the parallel efficiency (speed-up / threads), CPU / wall, the share of
the kernel's CPU time the busiest and the second busiest of Taichi's threads did (psutil; the main thread
excluded), and the throughput of e2e over kernel and over launch. The load average before and after is
printed: on a shared machine wall times are only comparable within one run.

``--models spoint spoint-t fastsim:200`` (with ``--thread-scan``): the scan of every model in turn (``:N``
sets that model's case count, default ``--cases``), each model's table, then one summary table over the
models: per thread count kernel-only and e2e wall and CPU seconds and CPU / wall (best of all repeats), e2e
over kernel-only throughput, and the speed-ups over the first thread count of launch, kernel and e2e (best,
and the range over the processes: process k of one count against process k of the first), each marked
against issue 32's targets (>= 1.8x at 2 threads end to end, e2e >= 85 % of kernel-only).
"""

import argparse
import functools
import json
import os
import platform
import subprocess
import sys
import time

os.environ.setdefault("TI_SKIP_VERSION_CHECK", "ON")
os.environ.setdefault("CURVE_SQUEAL_TI_DEBUG", "0")
# this tree's kernels, not an installed copy's (a worktree's run timed the main checkout's code before)
sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import numpy as np  # noqa: E402

from kernels import (Dynamics, ModalWheel, case_dynamics, default_case, default_wheel,  # noqa: E402
                     friction_curve_for, simulate)
from kernels.params import RAIL_MODELS  # noqa: E402
from kernels.registry import CONTACT_MODELS, load  # noqa: E402

#: flops of one recursion channel per case-step (kernels.batch.common.advance_lanes): the state update
#: z s + v . dF (6 mul + 4 add) and the history Re(w s) for two outputs (2 x (2 mul + 2 add))
FLOPS_PER_CHANNEL = 18
#: flops of one SPOINT residual evaluation with its Newton correction per lane (kernels.batch.spoint.step,
#: counted line by line: trial point 6, displacement 10, slip 14, friction look-up and PCHIP 14, mu/s and
#: directions 8, D 8, residual 7, |r|^2 and the line-search test 9, Jacobian 24, solve 28, step length 1;
#: sqrt and division counted as 1; selections, compares and integer bookkeeping not counted)
FLOPS_PER_SPOINT_PASS = 129
#: SPOINT-T's pass (kernels.batch.spoint_t.step): SPOINT's plus the load term of the slip, e3 = T3 - F3' and
#: beta f_t' e3 in both directions 5, and the Jacobian's extra column d s_t / d F3 in J02 and J12 4
FLOPS_PER_SPOINT_T_PASS = FLOPS_PER_SPOINT_PASS + 9
#: SPOINT-T's per-step constants (outside the Newton passes): f' = F'/F3' 2, utilisation 6, two table
#: look-ups with stored slopes 5, a = K/dt 1, beta f' 2, d s_1/d F3 1, d s_2/d F3 2; the full-slip utilisation 5
FLOPS_PER_SPOINT_T_STEP = 24
#: flops per element of a transient FASTSIM step (kernels.batch.fastsim._march): bound shape 2, travel 1,
#: rigid slip 4, trial traction 6, bound 1, |p*| 4, projection 3, u = L p 2, force sums 2 (per-row
#: terms not counted)
FLOPS_PER_FASTSIM_ELEMENT = 25
#: flops per element of the load normalisation sum (kernels.batch.fastsim._march, first loop)
FLOPS_PER_FASTSIM_TOTAL = 3


def grid(n, duration, rail_model, model):
    mus = (0.3, 0.4, 0.5, 0.6)
    gys = np.linspace(-0.05, -0.001, int(np.ceil(n / len(mus))))
    return [default_case(mu=mu, gy=float(gy), duration=duration, rail_model=rail_model, model=model)
            for mu in mus for gy in gys][:n]


PROBE_A, PROBE_C = 0.999999, 1e-7


def probe_kernel():
    """The machine-limit probe: per block 64 independent chains x <- x a + c (FMA), f64."""
    import taichi as ti

    @ti.kernel
    def fma_chains(out: ti.types.ndarray(dtype=ti.f64, ndim=1), n: ti.i32, a: ti.f64, c: ti.f64):
        # a and c are arguments, not constants: with constants the compiler folds x <- a x + c over
        # unrolled iterations into fewer FMAs (measured: 8 iterations into one); one block per task
        # (Taichi's default is 32 per task, so 32 blocks would run on one thread)
        ti.loop_config(block_dim=1)
        for b in range(out.shape[0]):
            x0 = ti.Vector([1.0 + 1e-3 * j + b for j in ti.static(range(16))])
            x1 = x0 + 0.1
            x2 = x0 + 0.2
            x3 = x0 + 0.3
            for _ in range(n):
                x0 = x0 * a + c
                x1 = x1 * a + c
                x2 = x2 * a + c
                x3 = x3 * a + c
            out[b] = x0.sum() + x1.sum() + x2.sum() + x3.sum()

    return fma_chains


def run_probe(threads, repeats):
    """GFLOP/s of the probe per wall second and per CPU-second (min times over ``repeats``; 2 flops per
    FMA)."""
    fma_chains = probe_kernel()
    out = np.zeros(16 * max(threads, os.cpu_count() or 1))  # the same work for every thread count
    n = 2_000_000
    fma_chains(out, 10, PROBE_A, PROBE_C)
    wall, cpu = np.inf, np.inf
    for _ in range(repeats):
        t0, w0 = time.process_time(), time.perf_counter()
        fma_chains(out, n, PROBE_A, PROBE_C)
        wall, cpu = min(wall, time.perf_counter() - w0), min(cpu, time.process_time() - t0)
    flops = 2 * 64 * n * len(out)
    return flops / wall / 1e9, flops / cpu / 1e9


def spoint_passes(cases, dyn, model="spoint"):
    """Mean residual evaluations per step of the numpy reference (= kernel passes per lane) on ``cases``
    (``model``: ``"spoint"`` or ``"spoint-t"``)."""
    import kernels.contact.spoint as sp
    import kernels.contact.spoint_t as spt

    mod = sp if model == "spoint" else spt
    count = {"res": 0}
    original = mod._residual

    def counted(*args):
        count["res"] += 1
        return original(*args)

    mod._residual = counted
    try:
        steps = 0
        for c in cases:
            simulate(c, model, dynamics=dyn)
            steps += c.n_steps
    finally:
        mod._residual = original
    return count["res"] / steps


def fastsim_elements(case):
    """(grid elements, computed elements) per step of the FASTSIM kernel at the preload (rows and
    4-strip chunks that touch the contact ellipse are computed, the rest cleared)."""
    from kernels.batch.fastsim import _CHUNKS, NY
    from kernels.squeal.steppers import fastsim_grid

    hz, _, xmax, ymax, nx = fastsim_grid(case)
    x = xmax - (np.arange(nx) + 0.5) * case.dx
    dy = 2 * ymax / NY
    y = -ymax + (np.arange(NY) + 0.5) * dy
    xa2 = (x / hz.a) ** 2
    computed = 0
    for j0, j1, jc in _CHUNKS:
        computed += (j1 - j0) * np.count_nonzero((xa2 < 1) & (xa2 + (y[jc] / hz.b) ** 2 < 1))
    return nx * NY, computed, np.count_nonzero(xa2 < 1) * NY


def flops_per_step(model, cases, dyn, reference_cases):
    """(flops per case-step, how it was counted)."""
    from kernels.batch.common import channels

    terms = len(channels(dyn.total))
    rec = FLOPS_PER_CHANNEL * terms
    if model in ("spoint", "spoint-t"):
        sample = [c.replace(duration=min(c.duration, 0.1)) for c in cases[:: max(1, len(cases) // 4)][:4]]
        passes = spoint_passes(sample, dyn, model) if reference_cases else 2.7
        per_pass, per_step = ((FLOPS_PER_SPOINT_PASS, 0) if model == "spoint" else
                              (FLOPS_PER_SPOINT_T_PASS, FLOPS_PER_SPOINT_T_STEP))
        return (rec + per_pass * passes + per_step,
                f"{terms} recursion channels x {FLOPS_PER_CHANNEL} + {passes:.2f} residual evaluations x "
                f"{per_pass}" + (f" + {per_step} per step" if per_step else "")
                + (" (numpy reference, 4 cases x 0.1 s)" if reference_cases else " (assumed)"))
    full, computed, rows = fastsim_elements(cases[0])
    return (rec + FLOPS_PER_FASTSIM_ELEMENT * computed + FLOPS_PER_FASTSIM_TOTAL * rows,
            f"{terms} recursion channels x {FLOPS_PER_CHANNEL} + {computed} of {full} elements x "
            f"{FLOPS_PER_FASTSIM_ELEMENT} "
            f"+ {rows} x {FLOPS_PER_FASTSIM_TOTAL} (normalisation)")


def time_runner(runner, cases, dyns, frs, threads):
    t0, w0 = time.process_time(), time.perf_counter()
    run = runner(cases, dyns, frs, 1000, [], threads)
    return time.process_time() - t0, time.perf_counter() - w0, run


def thread_cpu() -> dict:
    """CPU seconds per thread of this process but the calling (main) one, by thread id (psutil)."""
    import threading

    import psutil

    me = threading.get_native_id()
    return {t.id: t.user_time + t.system_time for t in psutil.Process().threads() if t.id != me}


def scan_worker(args):
    """One thread count in this process (``--worker``): prints one JSON line of timings (``thread_scan``)."""
    import kernels.batch.common as common
    from kernels import simulate_batch
    from kernels.batch.runtime import ensure_taichi

    cases = grid(args.cases, args.duration, args.rail, args.model)
    dyn = case_dynamics(cases[0])
    dyns = [dyn] * len(cases)
    entry = CONTACT_MODELS[args.model]
    frs = [friction_curve_for(c) if entry.friction_curve else None for c in cases]
    kw = {}
    if entry.calibration:
        cal = load(entry.calibration)
        kw["calibrations"] = [cal(c) for c in cases]
    runner = load(entry.batch)
    ensure_taichi(args.threads)
    probe = run_probe(args.threads, args.repeats)
    runner(cases[:2], dyns[:2], frs[:2], 1000, [], args.threads, **{k: v[:2] for k, v in kw.items()})
    simulate_batch(cases[:2], args.model, threads=args.threads)  # compiled / loaded outside the timing
    (name, kernel), = common._KERNELS.items()
    launches = []

    def timed(*a, **k):
        before, t, w = thread_cpu(), time.process_time(), time.perf_counter()
        kernel(*a, **k)
        w, t, after = time.perf_counter() - w, time.process_time() - t, thread_cpu()
        launches.append((w, t, sorted((after[i] - before.get(i, 0.0) for i in after), reverse=True)))

    common._KERNELS[name] = timed
    times = {"kernel": [], "e2e": []}

    def run(what):
        t, w = time.process_time(), time.perf_counter()
        if what == "kernel":
            out = runner(cases, dyns, frs, 1000, [], args.threads, **kw)
            failed = int((out.status != 1).sum())
        else:
            out = simulate_batch(cases, args.model, threads=args.threads)
            failed = int((out["status"] != 1).sum())
        times[what].append((time.perf_counter() - w, time.process_time() - t))
        return failed

    load0 = os.getloadavg()[0]
    failed = 0
    for rep in range(args.repeats):
        for what in (("e2e", "kernel") if rep % 2 == 0 else ("kernel", "e2e")):
            failed = max(failed, run(what))
    busy = min(launches, key=lambda x: x[0])[2]
    print(json.dumps({"threads": args.threads, "probe": probe, "steps": sum(c.n_steps for c in cases),
                      "launch": [x[:2] for x in launches], "kernel": times["kernel"], "e2e": times["e2e"],
                      "busy": [b / max(sum(busy), 1e-12) for b in busy[:2]], "failed": failed,
                      "load": [load0, os.getloadavg()[0]]}))


def thread_scan(args):
    """Every thread count in its own process, alternated; the table of the module docstring. Returns the
    thread counts, the best timings per count and the raw results per count (one entry per process)."""
    counts = args.thread_scan or list(range(1, (os.cpu_count() or 1) + 1))
    res = {t: [] for t in counts}
    load0 = _load()
    for rep in range(args.scan_repeats):
        for t in (counts if rep % 2 == 0 else counts[::-1]):
            cmd = [sys.executable, __file__, "--worker", "--threads", str(t), "--model", args.model,
                   "--cases", str(args.cases), "--duration", str(args.duration), "--rail", args.rail,
                   "--repeats", str(args.repeats)]
            r = subprocess.run(cmd, capture_output=True, text=True, env={**os.environ, "CURVE_SQUEAL_TI_DEBUG": "0"})
            if r.returncode != 0:
                raise SystemExit(f"worker with {t} threads failed:\n{r.stderr[-3000:]}")
            res[t].append(json.loads(r.stdout.strip().splitlines()[-1]))
    steps = res[counts[0]][0]["steps"]
    best = {}
    for t, runs in res.items():
        b = {"probe": max(x["probe"][0] for x in runs)}
        for what in ("launch", "kernel", "e2e"):
            pairs = [p for x in runs for p in x[what]]
            b[what] = min(p[0] for p in pairs), min(p[1] for p in pairs)
        b["busy"] = max((x["busy"] for x in runs), key=lambda s: s[1] if len(s) > 1 else 0.0)
        b["failed"] = max(x["failed"] for x in runs)
        best[t] = b
    base = best[counts[0]]
    print(f"machine: {_cpu_name()}, {os.cpu_count()} cores; model = {args.model}; rail = {args.rail}; "
          f"{args.cases} cases x {args.duration} s ({steps / args.cases:.0f} steps); {args.scan_repeats} "
          f"processes x {args.repeats} alternated repeats per thread count; load average before {load0}, "
          f"after {_load()}")
    print("speed-up and efficiency against the first thread count; M = million case-steps/s (wall); "
          "cpu = CPU seconds of all threads")
    print(f"{'threads':>7} | {'probe GFLOP/s':>14} | {'launch: wall s   cpu  cpu/wall speed-up  eff':>45} | "
          f"{'kernel: wall s   cpu     M speed-up':>36} | {'e2e: wall s   cpu     M speed-up  eff':>38} | "
          f"{'e2e/kernel e2e/launch':>21} | busiest threads")
    for t, b in best.items():
        (lw, lc), (kw_, kc), (ew, ec) = b["launch"], b["kernel"], b["e2e"]
        su = {k: base[k][0] / b[k][0] * counts[0] for k in ("launch", "kernel", "e2e")}
        print(f"{t:7d} | {b['probe']:6.1f} ({b['probe'] / base['probe'] * counts[0]:4.2f}x) | "
              f"{lw:14.3f} {lc:5.2f} {lc / lw:8.2f} {su['launch']:8.2f} {su['launch'] / t:4.0%} | "
              f"{kw_:14.3f} {kc:5.2f} {steps / kw_ / 1e6:5.2f} {su['kernel']:8.2f} | "
              f"{ew:11.3f} {ec:5.2f} {steps / ew / 1e6:5.2f} {su['e2e']:8.2f} {su['e2e'] / t:4.0%} | "
              f"{kw_ / ew:10.1%} {lw / ew:10.1%} | "
              f"{' / '.join(f'{x:.0%}' for x in b['busy'])}" + (f"; failed {b['failed']}" if b["failed"] else ""))
    return counts, best, res


#: issue 32's targets: end-to-end speed-up of 2 threads over 1, and end-to-end over kernel-only throughput
TARGET_SPEEDUP, TARGET_E2E_SHARE = 1.8, 0.85


def scan_summary(scans):
    """One table over the models' scans (``[(model, cases, (counts, best, res)), ...]``, :func:`thread_scan`):
    per model and thread count the kernel-only and end-to-end seconds (wall and CPU, best of all repeats),
    e2e / kernel-only throughput, and the speed-ups over the first thread count (best, and the range over the
    processes), each against issue 32's target."""
    print(f"\nsummary (issue 32). kernel = the runner alone (packing + Taichi launch + reading back); e2e = "
          f"simulate_batch (the runner + friction curves, checks, metrics, sound). Seconds are the best of all "
          f"repeats, wall and CPU (all threads); cpu/wall ~ the threads kept busy. e2e/kernel = throughput of e2e "
          f"over kernel-only = kernel wall / e2e wall (target >= {TARGET_E2E_SHARE:.0%}); speed-up = wall at the "
          f"first thread count / wall here x that count (target >= {TARGET_SPEEDUP}x at 2 threads, e2e). "
          f"[a-b]: the range over the processes (process k of a count against process k of the first); "
          f"ok / SHORT: against the target.")
    print(f"{'model':>9} {'cases':>6} {'thr':>3} | {'kernel: wall s  cpu s cpu/wall':>31} | "
          f"{'e2e: wall s  cpu s cpu/wall':>28} | {'e2e/kernel [range]':>25} | "
          f"{'speed-up: launch':>16} {'kernel [range]':>20} {'e2e [range]':>25}")
    for model, cases, (counts, best, res) in scans:
        base, t0 = best[counts[0]], counts[0]

        def per_process(t, what):
            return [min(p[0] for p in a[what]) for a in res[t]]

        for t in counts:
            b = best[t]
            (kw_, kc), (ew, ec) = b["kernel"], b["e2e"]
            share = kw_ / ew
            ratio = [k / e for k, e in zip(per_process(t, "kernel"), per_process(t, "e2e"))]
            su = {what: base[what][0] / b[what][0] * t0 for what in ("launch", "kernel", "e2e")}
            rng = {what: [w0 / w * t0 for w0, w in zip(per_process(t0, what), per_process(t, what))]
                   for what in ("kernel", "e2e")}
            mark_share = "ok" if share >= TARGET_E2E_SHARE else "SHORT"
            mark_su = "" if t == t0 else (" ok" if t != 2 or su["e2e"] >= TARGET_SPEEDUP else " SHORT")
            print(f"{model:>9} {cases:6d} {t:3d} | {kw_:12.3f} {kc:6.2f} {kc / kw_:8.2f} | "
                  f"{ew:9.3f} {ec:6.2f} {ec / ew:8.2f} | {share:6.1%} [{min(ratio):.0%}-{max(ratio):.0%}] "
                  f"{mark_share:>5} | {su['launch']:15.2f}x "
                  f"{su['kernel']:5.2f}x [{min(rng['kernel']):4.2f}-{max(rng['kernel']):4.2f}] "
                  f"{su['e2e']:5.2f}x [{min(rng['e2e']):4.2f}-{max(rng['e2e']):4.2f}]{mark_su}")
    print(f"load average at the end: {_load()}")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    batch_models = tuple(name for name, m in CONTACT_MODELS.items() if m.batch)
    ap.add_argument("--model", default="spoint", choices=batch_models)
    ap.add_argument("--baseline", default=None, choices=batch_models,
                    help="also time this model's kernel on the same cases, alternated, and print the CPU ratio")
    ap.add_argument("--cases", type=int, default=2000)
    ap.add_argument("--duration", type=float, default=0.5)
    ap.add_argument("--threads", type=int, default=os.cpu_count())
    ap.add_argument("--rail", default=default_case().rail_model, choices=RAIL_MODELS)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--reference-cases", type=int, default=1)
    ap.add_argument("--scaling", type=int, nargs="*", default=[])
    ap.add_argument("--modes", type=int, nargs="*", default=[],
                    help="also time the whole batch with only the first K wheel modes (rail unchanged)")
    ap.add_argument("--sound", default="on", choices=("on", "off", "both"),
                    help="kernel with/without the wheel's modal velocity accumulation; both: alternated, ratio")
    ap.add_argument("--thread-scan", type=int, nargs="*", default=None,
                    help="thread counts, each in a fresh process (default 1 .. core count): the scaling table")
    ap.add_argument("--scan-repeats", type=int, default=2, help="processes per thread count (--thread-scan)")
    ap.add_argument("--models", nargs="*", default=None,
                    help="--thread-scan of these models in turn (MODEL or MODEL:CASES) and one summary table")
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.worker:
        return scan_worker(args)
    if args.thread_scan is not None:
        if not args.models:
            return thread_scan(args)
        scans = []
        for spec in args.models:
            model, _, n = spec.partition(":")
            if model not in batch_models or (n and not n.isdigit()):
                raise SystemExit(f"--models {spec!r} is not allowed: must be MODEL or MODEL:CASES, MODEL one of "
                                 f"{list(batch_models)}")
            sub = argparse.Namespace(**{**vars(args), "model": model, "cases": int(n) if n else args.cases})
            scans.append((model, sub.cases, thread_scan(sub)))
            print()
        return scan_summary(scans)

    from kernels.batch.runtime import ensure_taichi, taichi_config

    cases = grid(args.cases, args.duration, args.rail, args.model)
    dyn = case_dynamics(cases[0])
    curves = {mu: friction_curve_for(default_case(mu=mu)) for mu in sorted({c.mu for c in cases})}
    dyns = [dyn] * len(cases)

    def frictions(model):
        return [curves[c.mu] if CONTACT_MODELS[model].friction_curve else None for c in cases]

    frs = frictions(args.model)
    steps = sum(c.n_steps for c in cases)
    ensure_taichi(args.threads)
    print(f"machine: {platform.processor() or platform.machine()} ({_cpu_name()}), {os.cpu_count()} cores; "
          f"threads = {args.threads}; arch = {taichi_config()['arch']}; model = {args.model}; "
          f"rail = {args.rail}: wheel {dyn.wheel.n_terms} + rail {dyn.rail.n_terms} terms; "
          f"{len(cases)} cases x {cases[0].n_steps} steps; sound {args.sound}; load average {_load()}")

    probe, probe_cpu = run_probe(args.threads, args.repeats)
    flops, how = flops_per_step(args.model, cases, dyn, args.reference_cases)
    print(f"probe (independent f64 FMA chains, {args.threads} threads): {probe:.1f} GFLOP/s wall, "
          f"{probe_cpu:.1f} GFLOP per CPU-second")
    print(f"flops per case-step: {flops:.0f} ({how})")

    kernel = load(CONTACT_MODELS[args.model].batch)
    runners = {"kernel": functools.partial(kernel, sound=args.sound != "off")}
    runner_frs = {"kernel": frs}
    if args.sound == "both":
        runners["sound-off"] = functools.partial(kernel, sound=False)
        runner_frs["sound-off"] = frs
    if args.baseline:
        runners[args.baseline] = load(CONTACT_MODELS[args.baseline].batch)
        runner_frs[args.baseline] = frictions(args.baseline)
    for name, r in runners.items():  # compile (or load from the offline cache) outside the timing
        r(cases[:2], dyns[:2], runner_frs[name][:2], 1000, [], args.threads)
    times = {name: [] for name in runners}
    runs = {}
    for rep in range(args.repeats):
        # the order flips every repeat: on this shared machine the first of a pair ran up to 10 % slower
        for name, r in (list(runners.items()) if rep % 2 == 0 else list(runners.items())[::-1]):
            cpu, wall, runs[name] = time_runner(r, cases, dyns, runner_frs[name], args.threads)
            times[name].append((cpu, wall))
    best = {}
    for name, t in times.items():
        cpu, wall = min(x[0] for x in t), min(x[1] for x in t)
        best[name] = cpu, wall
        rate, rate_cpu = steps / wall, steps / cpu
        frac = (f"; {flops * rate / 1e9:.2f} GFLOP/s = {flops * rate / 1e9 / probe:.1%} of the probe (per "
                f"CPU-second: {flops * rate_cpu / 1e9:.2f} = {flops * rate_cpu / 1e9 / probe_cpu:.1%})"
                if name == "kernel" else "")
        print(f"{name:8s}: wall {wall:7.2f} s  cpu {cpu:7.2f} s  {rate / 1e6:6.2f} M case-steps/s "
              f"({rate_cpu / 1e6:.2f} M per CPU-second){frac}; failed {int((runs[name].status != 1).sum())}")
    if args.baseline:
        pairs = [k[0] / b[0] for k, b in zip(times["kernel"], times[args.baseline])]
        print(f"CPU time {args.model} / {args.baseline}: {best['kernel'][0] / best[args.baseline][0]:.3f} "
              f"(min of {args.repeats} alternated repeats; per repeat {' '.join(f'{p:.3f}' for p in pairs)}); "
              f"wall {best['kernel'][1] / best[args.baseline][1]:.3f}")
    if args.sound == "both":
        pairs = [k[0] / b[0] for k, b in zip(times["kernel"], times["sound-off"])]
        print(f"CPU time per case-step, sound on / off: {best['kernel'][0] / best['sound-off'][0]:.3f} "
              f"(min of {args.repeats} alternated repeats; per repeat {' '.join(f'{p:.3f}' for p in pairs)}); "
              f"wall {best['kernel'][1] / best['sound-off'][1]:.3f}; window 1000 of {cases[0].n_steps} steps")
    print(f"load average after: {_load()}")

    for n in sorted(set(args.scaling)):
        sub = cases[:n]
        cpu, wall, _ = time_runner(runners["kernel"], sub, dyns[:n], frs[:n], args.threads)
        k = sum(c.n_steps for c in sub)
        print(f"batch {n:6d} cases: wall {wall:7.2f} s  {k / wall / 1e6:6.2f} M case-steps/s")

    for k in args.modes:
        wheel = default_wheel()
        keep = np.flatnonzero(np.any(wheel.shape[:, 1:] != 0, axis=1))[:k]  # modes seen in (2, 3)
        sub_wheel = ModalWheel(wheel.frequency_hz[keep], wheel.damping_ratio[keep], wheel.shape[keep])
        d = Dynamics(sub_wheel.exponential(cases[0].dt), dyn.rail)
        runners["kernel"](cases[:2], [d] * 2, frs[:2], 1000, [], args.threads)  # compile this term count
        cpu, wall, _ = time_runner(runners["kernel"], cases, [d] * len(cases), frs, args.threads)
        print(f"wheel modes {len(keep):3d} (+ rail {dyn.rail.n_terms} terms): wall {wall:7.2f} s  cpu {cpu:7.2f} s  "
              f"{steps / wall / 1e6:6.2f} M case-steps/s ({steps / cpu / 1e6:.2f} M per CPU-second)")

    if args.reference_cases > 0:
        t0 = time.process_time()
        for c in cases[: args.reference_cases]:
            simulate(c, args.model, dynamics=dyn)
        ref = (time.process_time() - t0) / args.reference_cases
        kc = best["kernel"][0]
        print(f"numpy reference: {ref:.2f} CPU-s per case ({cases[0].n_steps / ref / 1e3:.1f} k steps/s); "
              f"kernel speed-up {ref / (kc / len(cases)):.0f}x per CPU-second")


def _cpu_name():
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return "unknown CPU"


def _load():
    return " ".join(f"{x:.1f}" for x in os.getloadavg())


if __name__ == "__main__":
    main()
