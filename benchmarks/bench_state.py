"""What running every case to its decided state costs and saves (issue 25).

    python benchmarks/bench_state.py [--model spoint] [--threads 1] [--repeats 3] [--baseline-tree DIR]

* **Saved case-seconds on the demo grid** (sweeps/demo.toml's 8 mu x 10 gy SPOINT map, cap 3 s): the time
  simulated per case when each stops once decided, against the cap and against the paper's fixed 0.5 s,
  with the states reached.
* **The kernel's throughput with per-lane stopping**: CPU seconds (``time.process_time``, all threads) per
  simulated case-step of ``simulate_batch`` on the demo grid run to the cap (``run_until = "duration"``,
  every lane busy to the end) and run to the decided state (lanes idle once they stop, until their block's
  last lane stops), min of ``--repeats``, alternated in the same process.
* ``--baseline-tree DIR``: the same fixed-duration batch through another checkout (e.g. a worktree of the
  commit before issue 25, whose kernel has no envelope, decision or ring-buffer tail), run in a child process
  alternately with this tree's, so the cost of the state logic per case-step is a ratio measured in one run.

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
args = json.loads(sys.argv[1])
out = {}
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
    best, steps = float("inf"), 0.0
    for _ in range(args["repeats"]):
        t0 = time.process_time()
        r = simulate_batch(cases, args["model"], threads=args["threads"])
        best = min(best, time.process_time() - t0)
        steps = float(np.sum(np.round(np.asarray(r["simulated_time"]) / cases[0].dt)))
    out[ru] = [best, steps]
print(json.dumps(out))
"""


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
    simulate_batch(decided[:8], args.model, threads=args.threads)  # compile
    t_dec, t_fix, t_base = [], [], []
    for r in range(args.repeats):
        t0 = time.process_time()
        out = simulate_batch(decided, args.model, threads=args.threads)
        t_dec.append(time.process_time() - t0)
        t0 = time.process_time()
        simulate_batch(fixed, args.model, threads=args.threads)
        t_fix.append(time.process_time() - t0)
        if args.baseline_tree:
            child = json.dumps({"mu": DEMO_MU, "gy": DEMO_GY, "duration": args.cap, "model": args.model,
                                "threads": args.threads, "repeats": 1, "copies": args.copies})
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
          f"(decided / cap {cps_dec / cps_fix:.2f}: lanes idle after they stop)")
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

if __name__ == "__main__":
    main()
