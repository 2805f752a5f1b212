"""Benchmark CONTACT (kernels.contact.contact): CPU time per transient step, new solver against the previous.

    OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 python benchmarks/bench_contact.py [--quick]
        [--vollebregt /path/to/contact_exe]

Issue 16's default contact (A = 1/0.78, B = 1/0.6 1/m, N = 40 kN, G = E/2.6, nu = 0.3, mu = 0.4) on the
window x in [-6, 6] mm, y in [-5.5, 5.5] mm. CPU time is ``time.process_time`` per step; the solvers
(``solver="krylov"``, the default, and ``"newton"``, the previous one) run alternately in the same
process, each from a fresh solver, and the minimum over the repeats is printed.

* issue 16's table condition: 200 steps of transient rolling from rest at eta = -0.01 on 24 x 22
  elements, the load unchanged (NORM skipped) or the approach changing every step (1 %, as the squeal
  loop's ``_Contact.step``) with a random lateral shift (1e-7 m);
* the same with the approach changing on 48 x 44 and 100 x 100 elements (fewer steps, steps 2 to n+1
  from rest), and at eta = -0.002 (partial slip, a large stick area); the TANG part of a step is
  printed separately (issue 16's goal: a 100 x 100 TANG step below 1 s).

``--issue26 [--against TREE]``: issue 26's rows, each as its own process (whole process and marginal
per step): 24 x 22 at 50 kN with the approach changing every step for 2000 steps, full slip
(eta = -0.01) and partial slip (eta = -0.002), and 100 x 100 at 40 kN, steps 2 to 5. ``--against``
names another source tree of this project (e.g. the previous commit, ``git worktree add /tmp/old
HEAD~3``). Each tree runs in its own worker process, all alive at once, and the steps are run in
``--bursts`` alternated bursts, so that each tree sees the same machine state (on a shared machine
separate runs differed by 2-3x); printed: the median and minimum CPU time per step of the bursts
(the marginal cost, after import, set-up and the first step), the whole process's CPU time (import,
set-up, every step) per step, the ratio of the medians, and the largest force difference between the
trees (of mu F3). Rows at
``tang_tol = 1e-6`` (the accuracy of Vollebregt's EPS = 1e-6, kernels.contact.contact's tolerance
policy) are added for this tree.

``--vollebregt`` also times Vollebregt's CONTACT (an executable of github.com/eve70a/CONTACT) on the
"from rest" sequence with the approach changing, from its child-process CPU time.
"""

from __future__ import annotations

import argparse
import glob
import json
import os
import platform
import resource
import subprocess
import sys
import tempfile
import time

import numpy as np

from kernels.contact.contact import TransientContact
from kernels.contact.global_friction import _cached as _friction_curve_cached, friction_curve_from_contact
from kernels.contact.hertz import hertz

A, B, N, G, NU, MU = 1 / 0.78, 1 / 0.6, 40e3, 207e9 / 2.6, 0.3, 0.4
WINDOW = (-6e-3, 6e-3, -5.5e-3, 5.5e-3)
H = hertz(A, B, N, G, NU)
#: issue 16's table, ms per step at 24 x 22 (its machine: 2 cores, 1 thread)
ISSUE = {"CONTACT TangCG": 5.6, "CONTACT ConvexGS": 4.6, "load unchanged": 5.5, "approach changing": 14.4}


def _solver(nx, ny, solver):
    return TransientContact(A, B, G, NU, MU, 12e-3 / nx, 11e-3 / ny, WINDOW, solver=solver)


def _inputs(n, gy, vary):
    rng = np.random.default_rng(0)
    return [dict(gy=gy, shift2=rng.normal(0, 1e-7) if vary else 0.0,
                 approach=H.delta * (1 + 0.01 * np.sin(0.3 * k)) if vary else None,
                 load=None if vary else N) for k in range(n)]


def _time_steps(s, inputs):
    """(ms per step, ms of TANG per step) over ``inputs``, CPU time."""
    tang = [0.0]
    inner = s._tangential

    def timed(*a, **k):
        t0 = time.process_time()
        out = inner(*a, **k)
        tang[0] += time.process_time() - t0
        return out

    s._tangential = timed
    t0 = time.process_time()
    for kw in inputs:
        s.step(**kw)
    total = time.process_time() - t0
    return 1e3 * total / len(inputs), 1e3 * tang[0] / len(inputs)


def from_rest(nx, ny, gy, vary, n_new, n_old, repeats):
    """Steps 2..n+1 of rolling from rest (the first, at the load, untimed): min over repeats, alternated.

    Returns {solver: (ms per step, TANG ms per step)}.
    """
    best = {}
    for _ in range(repeats):
        for solver, n in (("krylov", n_new), ("newton", n_old)):
            if n == 0:
                continue
            s = _solver(nx, ny, solver)
            s.step(gy=gy, load=N)
            r = _time_steps(s, _inputs(n, gy, vary))
            best[solver] = min(best.get(solver, (np.inf, np.inf)), r)
    return best


def vollebregt(exe, repeats, convexgs):
    """CPU ms per step of Vollebregt's CONTACT on the 200-step sequence with the approach changing.

    As issue 16's table: EPS = 1e-5, NORM solved every step; each step starts from the previous
    solution (I = 3); no traction files, little output.
    """
    sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "tests", "data"))
    from make_contact_vollebregt import _case

    kw = dict(eps=1e-5, convexgs=convexgs, matfil=0, output=1, warm=True)
    inputs = _inputs(199, -0.01, True)
    text = _case(True, 2, fn=N, ceta=-0.01, **kw) + "".join(
        _case(False, 2, pen=i["approach"], ceta=-0.01 + i["shift2"] / 0.5e-3, **kw) for i in inputs)
    best = np.inf
    for _ in range(repeats):
        with tempfile.TemporaryDirectory() as tmp:
            with open(os.path.join(tmp, "b.inp"), "w") as f:
                f.write(text + " 0 MODULE\n")
            r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
            subprocess.run([exe, "2", "b"], cwd=tmp, check=True, capture_output=True)
            r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
            with open(os.path.join(tmp, "b.out")) as f:
                assert f.read().count(" Case ") >= 200
        cpu = (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)
        best = min(best, 1e3 * cpu / 200)
    return best


#: issue 26's rows: (label, nx, ny, load N, eta, timed steps after the first)
ISSUE26 = (("24x22, 50 kN, eta -0.01, approach changing, 2000 steps", 24, 22, 50e3, -0.01, 1999),
           ("24x22, 50 kN, eta -0.002 (partial slip), approach changing, 2000 steps", 24, 22, 50e3, -0.002, 1999),
           ("100x100, 40 kN, eta -0.01, steps 2-5", 100, 100, 40e3, -0.01, 4),
           ("100x100, 40 kN, eta -0.002, steps 2-5", 100, 100, 40e3, -0.002, 4))


def worker(nx, ny, load, gy, n, tol):
    """One process of ``--issue26``: import, set-up and the first step at the load, then on each stdin line
    ``run k`` the next k of n steps with the approach changing (1 %) and a random lateral shift (one JSON
    line back: CPU s, forces), on ``quit`` its whole CPU time (import and set-up included)."""
    h = hertz(A, B, load, G, NU)
    kw = {} if tol is None else {"tang_tol": tol}
    s = TransientContact(A, B, G, NU, MU, 12e-3 / nx, 11e-3 / ny, WINDOW, **kw)
    s.step(gy=gy, load=load)
    rng = np.random.default_rng(0)
    inputs = [dict(gy=gy, shift2=rng.normal(0, 1e-7), approach=h.delta * (1 + 0.01 * np.sin(0.3 * k)))
              for k in range(n)]
    done = 0
    print("ready", flush=True)
    for line in sys.stdin:
        cmd = line.split()
        if cmd[0] == "run":
            F = []
            t0 = time.process_time()
            for i in inputs[done:done + int(cmd[1])]:
                r = s.step(**i)
                F.append((r.F1, r.F2, r.F3))
            cpu = time.process_time() - t0
            done += len(F)
            print(json.dumps({"cpu": cpu, "F": F}), flush=True)
        else:
            ru = resource.getrusage(resource.RUSAGE_SELF)
            print(json.dumps({"self_cpu_s": ru.ru_utime + ru.ru_stime}), flush=True)
            return


class _Worker:
    """A :func:`worker` process of a source tree."""

    def __init__(self, tree, row, tol):
        _, nx, ny, load, gy, n = row
        env = dict(os.environ, PYTHONPATH=tree, OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1",
                   MKL_NUM_THREADS="1", TI_SKIP_VERSION_CHECK="ON")
        cmd = [sys.executable, os.path.abspath(__file__), "--worker", str(nx), str(ny), repr(load), repr(gy), str(n),
               repr(tol)]
        self.n = n
        self.p = subprocess.Popen(cmd, cwd=tree, env=env, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
        if self.p.stdout.readline().strip() != "ready":
            raise RuntimeError(f"benchmark worker of {tree} did not start")

    def ask(self, line):
        self.p.stdin.write(line + "\n")
        self.p.stdin.flush()
        return json.loads(self.p.stdout.readline())

    def close(self):
        out = self.ask("quit")
        self.p.wait()
        return out["self_cpu_s"]


def issue26(against, bursts, steps=None):
    """Issue 26's rows: one worker process per tree, all alive at once, running their steps in alternated
    bursts (the same machine state for each); prints the table.

    ``steps``: timed steps of the 24 x 22 rows instead of the issue's 1999 (a loaded machine)."""
    here = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    trees = [("new", here, None)] + ([("old", os.path.abspath(against), None)] if against else [])
    trees.append(("new, tang_tol 1e-6", here, 1e-6))
    t_start = time.time()
    print(f"{'row':<72} {'tree':<20} {'median':>7} {'min':>7} {'whole':>8} {'old/new':>7} {'dF/muF3':>8}")
    for row in ISSUE26:
        if steps is not None and row[1] == 24:
            row = (row[0].replace("2000 steps", f"{steps + 1} steps"),) + row[1:5] + (steps,)
        n = row[5]
        workers = {name: _Worker(tree, row, tol) for name, tree, tol in trees}
        chunk = max(1, n // bursts)
        ms = {name: [] for name in workers}
        F = {name: [] for name in workers}
        for i0 in range(0, n, chunk):
            k = min(chunk, n - i0)
            for name, w in workers.items():
                d = w.ask(f"run {k}")
                ms[name].append(1e3 * d["cpu"] / k)
                F[name] += d["F"]
        whole = {name: 1e3 * w.close() / (n + 1) for name, w in workers.items()}
        ref = np.array(F["new"])
        med = {name: float(np.median(v)) for name, v in ms.items()}
        for name in workers:
            f = np.array(F[name])
            dF = np.abs(f[:, :2] - ref[:, :2]).max() / (MU * ref[:, 2].min())
            ratio = f"{med['old'] / med[name]:7.2f}" if "old" in med and name != "old" else f"{'':7}"
            print(f"{row[0]:<72} {name:<20} {med[name]:7.2f} {min(ms[name]):7.2f} {whole[name]:8.2f} {ratio} {dF:8.1e}",
                  flush=True)
    load = os.getloadavg()
    print(f"ms of CPU per step; median and min over {bursts} alternated bursts of steps 2..n+1 (the workers of "
          f"all trees alive at once); whole: the whole process (import, set-up, first step, all steps) over its "
          f"steps; old/new: ratio of the medians; dF: largest |F1|, |F2| difference from 'new' over all steps, "
          f"of mu F3")
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cpus, load average "
          f"{load[0]:.1f} {load[1]:.1f} {load[2]:.1f}; 1 thread; wall {time.time() - t_start:.0f} s; "
          f"{time.strftime('%Y-%m-%d')}")


def main():
    if len(sys.argv) > 1 and sys.argv[1] == "--worker":
        nx, ny, load, gy, n, tol = sys.argv[2:8]
        worker(int(nx), int(ny), float(load), float(gy), int(n), None if tol == "None" else float(tol))
        return
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer repeats, no 100 x 100 previous solver")
    ap.add_argument("--vollebregt", help="path to an executable of Vollebregt's CONTACT")
    ap.add_argument("--issue26", action="store_true", help="issue 26's rows, one process each (see above)")
    ap.add_argument("--against", help="with --issue26: another source tree of this project, timed alternately")
    ap.add_argument("--bursts", type=int, default=20, help="with --issue26: alternated bursts per row")
    ap.add_argument("--steps", type=int, help="with --issue26: timed steps of the 24 x 22 rows (default 1999)")
    args = ap.parse_args()
    if args.issue26:
        issue26(args.against, args.bursts, args.steps)
        return
    rep = 1 if args.quick else 3
    rows, tang_rows = [], []
    t_start = time.time()
    for vary, label in ((False, "load unchanged"), (True, "approach changing")):
        b = from_rest(24, 22, -0.01, vary, 199, 199, rep)
        rows.append((f"24x22, eta -0.01, 200 steps, {label}", b["krylov"][0], b["newton"][0], ISSUE[label]))
        if vary:
            tang_rows.append(("24x22, eta -0.01: TANG part of a step", b["krylov"][1], b["newton"][1]))
    if args.vollebregt:
        for convexgs, name in ((False, "TangCG"), (True, "ConvexGS")):
            rows.append((f"  Vollebregt's CONTACT here, {name}, EPS 1e-5", vollebregt(args.vollebregt, rep, convexgs),
                         np.nan, ISSUE[f"CONTACT {name}"]))
    grids = ((24, 22, 199, 199, rep), (48, 44, 40, 4, rep), (100, 100, 4, 0 if args.quick else 2, 1))
    for nx, ny, n_new, n_old, r in grids:
        for gy in (-0.01, -0.002):
            if nx == 24 and gy == -0.01:
                continue  # the row above
            b = from_rest(nx, ny, gy, True, n_new, n_old, r)
            old = b.get("newton", (np.nan, np.nan))
            rows.append((f"{nx}x{ny}, eta {gy:g}, {n_new + 1} steps, approach changing", b["krylov"][0], old[0],
                         np.nan))
            tang_rows.append((f"{nx}x{ny}, eta {gy:g}: TANG part of a step", b["krylov"][1], old[1]))
    with tempfile.TemporaryDirectory() as tmp:
        os.environ["CURVE_SQUEAL_CACHE"] = tmp
        _friction_curve_cached.cache_clear()
        t0 = time.process_time()
        friction_curve_from_contact(MU, 1 / 0.78, 1 / 0.6, 50e3, G, NU, 50 / 3.6)
        curve_s = time.process_time() - t0
    w = max(len(r[0]) for r in rows + tang_rows)
    print(f"{'CPU ms per step':<{w}}  {'new':>9}  {'previous':>9}  {'speed-up':>8}  {'issue':>6}  {'new/issue':>9}")
    for name, new, old, issue in rows:
        print(f"{name:<{w}}  {new:9.2f}  {old:9.2f}  {old / new:8.2f}  {issue:6.1f}  {new / issue:9.2f}")
    for name, new, old in tang_rows:
        print(f"{name:<{w}}  {new:9.2f}  {old:9.2f}  {old / new:8.2f}")
    print(f"friction curve (48 steady states, default contact at 50 kN, dx = 0.5 mm), uncached: {curve_s:.2f} s CPU")
    threads = os.environ.get("OPENBLAS_NUM_THREADS", os.environ.get("OMP_NUM_THREADS", "default"))
    load = os.getloadavg()
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cpus, load average "
          f"{load[0]:.1f} {load[1]:.1f} {load[2]:.1f}; BLAS threads {threads} (the solver caps BLAS at 1); "
          f"FFT workers 1; wall {time.time() - t_start:.0f} s")


if __name__ == "__main__":
    main()
