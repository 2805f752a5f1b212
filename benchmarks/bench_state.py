"""What running every case to its decided state costs and saves (issue 25).

    python benchmarks/bench_state.py [--model spoint] [--threads 1] [--repeats 3] [--baseline-tree DIR]

* **Saved case-seconds on the demo grid** (sweeps/demo.toml's 8 mu x 10 gy SPOINT map, cap 3 s): the time
  simulated per case when each stops once decided, against the cap and against the paper's fixed 0.5 s,
  with the states reached.
* **The kernel's throughput with per-lane stopping**: CPU seconds (``time.process_time``, all threads) per
  simulated case-step of ``simulate_batch`` on the demo grid run to the cap (``run_until = "duration"``,
  every lane busy to the end) and run to the decided state (a lane takes its group's next case when its
  case stops), min of ``--repeats``, alternated in the same process.
* **The kernel alone**: the same, timed around the model's batch runner only (packing, the kernel, the
  read-back; no metrics after it, whose share per case-step is larger in the shorter decided runs).
* **Where a decided run's case-steps/s go** (issue 25): the lanes' schedule of the decided run, rebuilt from
  each case's stop (:func:`lane_schedule`): the share of lane-steps idle (a group's queue empty, its last
  cases still running: the tail's imbalance), and the share of block steps in which some lane is in its
  analysis window (``n_window`` steps after the decision, and the step before), against the cap's, where
  the windows of a block's lanes coincide. A block does the window's sound work for all its lanes whenever
  one lane needs it.
* ``--baseline-tree DIR``: the same fixed-duration batch through another checkout (e.g. a worktree of the
  commit before issue 25, whose kernel has no envelope, decision or ring-buffer tail), run in a child process
  alternately with this tree's, so the cost of the state logic per case-step is a ratio measured in one run.
  The child times each batch twice and keeps the faster (the first run of a fresh process pays for the first
  touch of its memory, which this process's later repeats do not).

Compilation is outside the timing (a warm-up call first).
"""

import argparse
import json
import os
import platform
import subprocess
import sys
import time

os.environ.setdefault("TI_SKIP_VERSION_CHECK", "ON")

import numpy as np  # noqa: E402

DEMO_MU = [0.25, 0.3, 0.35, 0.4, 0.45, 0.5, 0.55, 0.6]
DEMO_GY = [0.0, -0.0025, -0.005, -0.0075, -0.01, -0.0125, -0.015, -0.02, -0.025, -0.03]

_CHILD = r"""
import json, sys, time, os
os.environ.setdefault("TI_SKIP_VERSION_CHECK", "ON")
import dataclasses
import numpy as np
from kernels import default_case, simulate_batch
from kernels.params import Case
from kernels.registry import CONTACT_MODELS
args = json.loads(sys.argv[1])
out = {}
# the batch runner timed alone, as in this tree (_RunnerClock)
mod_name, _, attr = CONTACT_MODELS[args["model"]].batch.partition(":")
module = __import__(mod_name, fromlist=[attr])
inner, clock = getattr(module, attr), {}
def timed(*a, **k):
    t0 = time.process_time()
    r = inner(*a, **k)
    clock["t"] = time.process_time() - t0
    return r
setattr(module, attr, timed)
for ru in ("decided", "duration"):
    # a tree from before issue 25 has no run_until: every case runs to the cap
    if "run_until" not in {f.name for f in dataclasses.fields(Case)}:
        if ru == "decided":
            continue
        extra = {}
    else:
        extra = {"run_until": ru}
    cases = [default_case(mu=mu, gy=gy, duration=args["duration"], **extra)
             for mu in args["mu"] for gy in args["gy"]] * args["copies"]
    simulate_batch(cases[:8], args["model"], threads=args["threads"])  # compile
    best, steps, kern = float("inf"), 0.0, float("inf")
    for _ in range(args["repeats"]):
        t0 = time.process_time()
        r = simulate_batch(cases, args["model"], threads=args["threads"])
        best = min(best, time.process_time() - t0)
        kern = min(kern, clock["t"])
        steps = float(np.sum(np.round(np.asarray(r["simulated_time"]) / cases[0].dt)))
    out[ru] = [best, steps, kern]
print(json.dumps(out))
"""


def lane_schedule(stop, group, lanes: int, blocks_per_group: int, n_window: int, key=None):
    """The lanes' schedule of a batch whose cases run ``stop`` steps each (the kernel's queue,
    :mod:`kernels.batch.common`): each of a group's ``blocks_per_group`` blocks of ``lanes`` lanes takes the
    group's next case (:func:`kernels.batch.common.pack_queue`'s order by ``key``, the runner's: the step
    cap) whenever one of its lanes is free, lower lanes first, blocks assumed equally fast.

    Returns a dict: ``block_steps`` (sum over blocks of their time loops' iterations), ``lane_use`` (case-steps
    over lanes x block steps; 1 - lane_use is the tail's idle share), ``window_steps`` (the share of block
    steps in which some lane is in its last ``n_window`` steps or the step before, the window's sound work).
    """
    import heapq

    from kernels.batch.common import pack_queue

    stop = np.asarray(stop, np.int64)
    queue, group_start, group_end, _ = pack_queue(group, lanes, key, blocks_per_group)
    total = window = 0
    for g in np.unique(group):
        heap = [(0, b, l) for b in range(blocks_per_group) for l in range(lanes)]
        ends = {}
        for c in queue[group_start[g]:group_end[g]]:
            t, b, l = heapq.heappop(heap)
            ends.setdefault(b, []).append((t, t + stop[c]))
            heapq.heappush(heap, (t + stop[c], b, l))
        for b, spans in ends.items():
            T = max(e for _, e in spans)
            total += T
            inwin = np.zeros(T + 1, np.int64)  # +1 / -1 at each window's start / end
            for t0, t1 in spans:
                inwin[max(t0, t1 - n_window - 1)] += 1
                inwin[t1] -= 1
            window += int(np.count_nonzero(np.cumsum(inwin)[:T]))
    return {"block_steps": total, "lane_use": float(stop.sum() / (lanes * total)),
            "window_steps": window / total}


class _RunnerClock:
    """Times the model's batch runner inside ``simulate_batch`` (process CPU seconds of its last call) and
    keeps its :class:`kernels.batch.simulate.BatchRun`."""

    def __init__(self, model):
        import importlib

        from kernels.registry import CONTACT_MODELS

        module, _, attr = CONTACT_MODELS[model].batch.partition(":")
        self.module, self.attr = importlib.import_module(module), attr
        self.inner = getattr(self.module, attr)
        self.seconds, self.run = None, None
        setattr(self.module, attr, self)

    def __call__(self, *args, **kwargs):
        t0 = time.process_time()
        self.run = self.inner(*args, **kwargs)
        self.seconds = time.process_time() - t0
        return self.run


def _cases(duration, run_until, copies=1):
    from kernels import default_case
    return [default_case(mu=mu, gy=gy, duration=duration, run_until=run_until)
            for mu in DEMO_MU for gy in DEMO_GY] * copies


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", default="spoint")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--cap", type=float, default=3.0)
    ap.add_argument("--baseline-tree", default=None)
    ap.add_argument("--copies", type=int, default=1, help="the demo grid this many times over (a larger batch)")
    args = ap.parse_args()

    from kernels import simulate_batch
    from kernels.squeal.state import STATE_NAMES

    decided, fixed = _cases(args.cap, "decided", args.copies), _cases(args.cap, "duration", args.copies)
    clock = _RunnerClock(args.model)
    simulate_batch(decided[:8], args.model, threads=args.threads)  # compile
    t_dec, t_fix, t_base, k_dec, k_fix = [], [], [], [], []
    for r in range(args.repeats):
        t0 = time.process_time()
        out = simulate_batch(decided, args.model, threads=args.threads)
        t_dec.append(time.process_time() - t0)
        k_dec.append(clock.seconds)
        run_dec = clock.run
        t0 = time.process_time()
        simulate_batch(fixed, args.model, threads=args.threads)
        t_fix.append(time.process_time() - t0)
        k_fix.append(clock.seconds)
        if args.baseline_tree:
            child = json.dumps({"mu": DEMO_MU, "gy": DEMO_GY, "duration": args.cap, "model": args.model,
                                "threads": args.threads, "repeats": 2, "copies": args.copies})
            res = subprocess.run([sys.executable, "-c", _CHILD, child], cwd=args.baseline_tree, text=True,
                                 capture_output=True, env={**os.environ, "PYTHONPATH": args.baseline_tree})
            if res.returncode:
                sys.exit(f"baseline tree failed:\n{res.stderr[-2000:]}")
            t_base.append(json.loads(res.stdout.strip().splitlines()[-1]))

    n = len(decided)
    dt = decided[0].dt
    sim = np.asarray(out["simulated_time"])
    steps_dec = float(np.sum(np.round(sim / dt)))
    steps_fix = n * decided[0].n_steps
    states = {STATE_NAMES[int(s)]: int(np.sum(out["state"] == s)) for s in np.unique(out["state"])}
    print(f"machine: {platform.machine()} {platform.processor() or ''}, {os.cpu_count()} cores, "
          f"load {os.getloadavg()[0]:.2f}; model {args.model}, {args.threads} thread(s), {n} demo cases")
    print(f"states: {states}")
    print(f"simulated case-seconds: decided {sim.sum():.1f} s (per case {sim.min():.2f}..{sim.max():.2f} s, "
          f"median {np.median(sim):.2f}); cap {n * args.cap:.0f} s; paper's fixed 0.5 s {n * 0.5:.0f} s")
    print(f"early stop saves {1 - sim.sum() / (n * args.cap):.1%} of the cap's case-seconds")
    cps_dec = steps_dec / min(t_dec)
    cps_fix = steps_fix / min(t_fix)
    print(f"CPU per run: decided {min(t_dec):.2f} s, to the cap {min(t_fix):.2f} s (min of {args.repeats}); "
          f"simulated case-steps per CPU-second: decided {cps_dec / 1e6:.2f} M, to the cap {cps_fix / 1e6:.2f} M "
          f"(decided / cap {cps_dec / cps_fix:.2f}; the metrics after the kernel weigh more per step in the shorter "
          f"decided runs)")
    kps_dec, kps_fix = steps_dec / min(k_dec), steps_fix / min(k_fix)
    print(f"the kernel alone (the batch runner: packing, kernel, read-back): decided {min(k_dec):.3f} s, to the cap "
          f"{min(k_fix):.3f} s; {kps_dec / 1e6:.2f} M and {kps_fix / 1e6:.2f} M case-steps per CPU-second, "
          f"decided / cap {kps_dec / kps_fix:.3f}")
    from kernels.batch.common import pack_dynamics
    from kernels.batch.runtime import taichi_config
    from kernels.dynamics.case import case_dynamics
    from kernels.registry import CONTACT_MODELS, load
    from kernels.squeal.metrics import N_WINDOW

    lanes = load(CONTACT_MODELS[args.model].batch.replace(":run_batch", ":LANES"))
    cfg = taichi_config()
    group = pack_dynamics([case_dynamics(c) for c in decided])[0]
    per_group = cfg["threads"] if cfg["arch"] == "cpu" and lanes > 1 else -(-len(decided) // lanes)
    sched = lane_schedule(run_dec.stop, group, lanes, per_group, N_WINDOW, [c.n_steps for c in decided])
    cap_window = (N_WINDOW + 1) / decided[0].n_steps
    print(f"decided run's schedule ({lanes} lanes, {per_group} block(s) per group): lanes idle "
          f"{1 - sched['lane_use']:.1%} of lane-steps (the queue's tail); some lane in its analysis window in "
          f"{sched['window_steps']:.1%} of block steps (to the cap {cap_window:.1%}); the windows are "
          f"{N_WINDOW * n / steps_dec:.1%} of the decided case-steps ({N_WINDOW * n / steps_fix:.1%} to the cap)")
    if t_base:
        fix_b = min(t["duration"][0] for t in t_base)
        line = (f"baseline tree: to the cap {fix_b:.2f} s CPU, {steps_fix / fix_b / 1e6:.2f} M case-steps per CPU-second; "
                f"this tree / baseline per case-step to the cap {min(t_fix) / fix_b:.3f}")
        if all("decided" in t for t in t_base):
            dec_b = min(t["decided"][0] for t in t_base)
            steps_b = t_base[0]["decided"][1]
            line += (f"; decided {dec_b:.2f} s CPU, {steps_b / dec_b / 1e6:.2f} M, decided / cap "
                     f"{(steps_b / dec_b) / (steps_fix / fix_b):.2f}")
        print(line)
        kfix_b = min(t["duration"][2] for t in t_base)
        print(f"the kernel alone, baseline tree: to the cap {kfix_b:.3f} s, {steps_fix / kfix_b / 1e6:.2f} M case-steps per "
              f"CPU-second; this tree's decided / the baseline's to the cap {kps_dec / (steps_fix / kfix_b):.3f}, "
              f"this tree's to the cap / the baseline's {kps_fix / (steps_fix / kfix_b):.3f}")

if __name__ == "__main__":
    main()
