"""Issue 26's rows timed against Vollebregt's CONTACT built with MKL FFTs (benchmarks/build_vollebregt.sh).

    python benchmarks/bench_vollebregt.py [--exe build/vollebregt/bin/contact_linux64] [--repeats 3]
        [--rows 0,1,2] [--eps 1e-6] [--profile] [--against OTHER_TREE]

Both codes run the same sequence as whole processes, 1 thread each (OMP_NUM_THREADS = MKL_NUM_THREADS =
OPENBLAS_NUM_THREADS = 1, and this project's threadpoolctl limit), on the issue's rows: 24 x 22 elements
at 50 kN, the approach changing every step (1 %, ``bench_contact.py``'s sequence) with a random lateral
shift, 2000 steps, at eta = -0.01 (full slip) and -0.002 (partial slip); 100 x 100 at 40 kN, steps 2-5.
The first step prescribes the load; the others the approach. Vollebregt's CONTACT runs module 3 with
EPS (default 1e-6), TangCG (his default for transient rolling, with the MKL-FFT preconditioner), each
step starting from the previous solution (I = 3), no traction files, little output (O = 1).

Counted the same way for both codes, from the child processes' CPU time (``getrusage``, user + system):

* whole: the whole process (start, import or load, set-up, every step) over its n steps;
* marginal: (T(n steps) - T(1 step)) / (n - 1), the cost of steps 2..n; a run of the first step only
  is timed beside each full run.

The runs alternate (his, ours at the default ``tang_tol``, ours at ``tang_tol = 1e-6``, the next repeat
in the reverse order) so that each code sees the same machine state; the median over the repeats is
printed, and the same from the minima over the repeats (the least disturbed runs on a shared
machine). ``--against TREE``: another source tree of this project (e.g. ``git worktree add /tmp/old
HEAD~3``) timed as "previous" in the same alternation, so that old and new are compared in one run.
Forces: one untimed run of his code with traction files (6 significant digits per element, as
``tests/data/make_contact_vollebregt.py``) against ours, per step; printed: the largest |F1|, |F2|
difference over all steps of mu F3 and the largest relative F3 difference.
``--profile``: where our time goes, per step: NORM, TANG and the rest (own timers), and cProfile's top
functions for each row.
"""

from __future__ import annotations

import argparse
import cProfile
import glob
import io
import json
import os
import platform
import pstats
import re
import resource
import subprocess
import sys
import tempfile
import time

import numpy as np

HERE = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, HERE)  # this tree's kernels, not an installed copy's
A, B, G, NU, MU = 1 / 0.78, 1 / 0.6, 207e9 / 2.6, 0.3, 0.4
WINDOW = (-6e-3, 6e-3, -5.5e-3, 5.5e-3)
#: issue 26's rows: (label, nx, ny, load N, eta, steps)
ROWS = (("24x22, 50 kN, eta -0.01, approach changing, 2000 steps", 24, 22, 50e3, -0.01, 2000),
        ("24x22, 50 kN, eta -0.002 (partial slip), approach changing, 2000 steps", 24, 22, 50e3, -0.002, 2000),
        ("100x100, 40 kN, eta -0.01, steps 2-5", 100, 100, 40e3, -0.01, 5))
ENV = dict(os.environ, OMP_NUM_THREADS="1", MKL_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1",
           TI_SKIP_VERSION_CHECK="ON", PYTHONPATH=HERE)


def sequence(nx, ny, load, gy, n):
    """The n steps' inputs: the first at the load, then the approach changing (1 %) and a random
    lateral shift shift2 (1e-7 m), as ``bench_contact.py --issue26``'s workers."""
    from kernels.contact.hertz import hertz

    h = hertz(A, B, load, G, NU)
    rng = np.random.default_rng(0)
    steps = [dict(load=load, gy=gy, shift2=0.0)]
    steps += [dict(approach=h.delta * (1 + 0.01 * np.sin(0.3 * k)), gy=gy, shift2=rng.normal(0, 1e-7))
              for k in range(n - 1)]
    return steps


def _case(first, nx, ny, step, eps, matfil):
    """One step of Vollebregt's CONTACT (transient rolling, TangCG, each step from the last) written by the
    references' own writer (``tests/data/make_contact_vollebregt.py``): CETA = gy + shift2 / dx, dq = dx."""
    data = os.path.join(HERE, "tests", "data")
    if data not in sys.path:
        sys.path.insert(0, data)
    from make_contact_vollebregt import _case as write

    dx = (WINDOW[1] - WINDOW[0]) / nx
    fn, pen = (step["load"], None) if "load" in step else (None, step["approach"])
    return write(first, 2, fn=fn, pen=pen, ceta=step["gy"] + step["shift2"] / dx, eps=eps, matfil=matfil,
                 output=1, warm=True, grid=(nx, ny))


def _children_cpu():
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def run_vollebregt(exe, row, n, eps, matfil=0, keep=None):
    """CPU seconds of one whole process of his CONTACT on the first n steps of ``row``; with
    ``keep`` (a directory) its files stay there."""
    _, nx, ny, load, gy, _ = row
    seq = sequence(nx, ny, load, gy, n)
    text = "".join(_case(k == 0, nx, ny, s, eps, matfil) for k, s in enumerate(seq)) + " 0 MODULE\n"
    with tempfile.TemporaryDirectory() as tmp:
        d = keep or tmp
        with open(os.path.join(d, "b.inp"), "w") as f:
            f.write(text)
        c0 = _children_cpu()
        subprocess.run([exe, "2", "b"], cwd=d, check=True, capture_output=True, env=ENV)
        cpu = _children_cpu() - c0
        with open(os.path.join(d, "b.out"), errors="replace") as f:
            out = f.read()
    if out.count("FN/G ") != n:
        raise RuntimeError(f"Vollebregt's CONTACT printed {out.count('FN/G ')} cases of {n}")
    return cpu, out


def his_timers(out):
    """His own CPU timers from the .out table: {name: seconds} for Total, Algorithm Norm, Algorithm Tang."""
    t = {}
    for name in ("Total", "Algorithm Norm", "Algorithm Tang"):
        m = re.search(r"\|" + name + r"\s*\|\s*\d+\s*\|\s*([0-9.]+)", out)
        if m:
            t[name] = float(m.group(1))
    return t


def worker(nx, ny, load, gy, n, tol, forces_path):
    """One whole process of this project's CONTACT on the first n steps (``--ours``)."""
    from threadpoolctl import threadpool_limits

    from kernels.contact.contact import TransientContact

    with threadpool_limits(1):
        kw = {} if tol is None else {"tang_tol": tol}
        s = TransientContact(A, B, G, NU, MU, 12e-3 / nx, 11e-3 / ny, WINDOW, **kw)
        F = []
        for k, step in enumerate(sequence(nx, ny, load, gy, n)):
            if k == 1:
                t0 = time.process_time()
            r = s.step(**step)
            F.append((r.F1, r.F2, r.F3))
    # the in-process CPU time of steps 2..n (bench_contact.py's count), for the parent
    print(json.dumps({"steps_2_n_cpu": time.process_time() - t0 if n > 1 else 0.0}), flush=True)
    if forces_path != "-":
        np.save(forces_path, np.array(F))


def run_ours(row, n, tol, forces_path="-", tree=HERE):
    """CPU seconds of one whole process of this project's CONTACT (source tree ``tree``) on the first n
    steps of ``row``, and its in-process CPU time of steps 2..n."""
    _, nx, ny, load, gy, _ = row
    cmd = [sys.executable, os.path.join(tree, "benchmarks", "bench_vollebregt.py"), "--ours", str(nx), str(ny),
           repr(load), repr(gy), str(n), repr(tol), forces_path]
    c0 = _children_cpu()
    p = subprocess.run(cmd, cwd=tree, check=True, env=dict(ENV, PYTHONPATH=tree), capture_output=True, text=True)
    cpu = _children_cpu() - c0
    return cpu, json.loads(p.stdout.strip().splitlines()[-1])["steps_2_n_cpu"]


def his_forces(exe, row, eps):
    """Per step (F1, F2, F3), N, summed from his traction files (6 significant digits per element)."""
    sys.path.insert(0, os.path.join(HERE, "tests", "data"))
    from make_contact_vollebregt import _forces

    with tempfile.TemporaryDirectory() as tmp:
        run_vollebregt(exe, row, row[5], eps, matfil=1, keep=tmp)
        mats = sorted(glob.glob(os.path.join(tmp, "b.[0-9]*.mat")))
        F = [_forces(m) for m in mats]
    # his x axis points along the rolling direction as ours; forces in N
    return np.array([(f["F1"], f["F2"], f["F3"]) for f in F])


def profile(row):
    """Our time per step of steps 2..n: NORM, TANG and the rest (own timers, CPU), then cProfile's top
    12 functions by own time in a second run (cProfile's overhead inflates the many small calls)."""
    from threadpoolctl import threadpool_limits

    from kernels.contact.contact import TransientContact

    _, nx, ny, load, gy, n = row
    seq = sequence(nx, ny, load, gy, n)
    for use_cprofile in (False, True):
        with threadpool_limits(1):
            s = TransientContact(A, B, G, NU, MU, 12e-3 / nx, 11e-3 / ny, WINDOW)
            s.step(**seq[0])
            acc = {"NORM": 0.0, "TANG": 0.0}
            for name, attr in (("NORM", "solve_normal"), ("TANG", "_tangential")):
                inner = getattr(s, attr)

                def timed(*a, _inner=inner, _name=name, **k):
                    t0 = time.process_time()
                    out = _inner(*a, **k)
                    acc[_name] += time.process_time() - t0
                    return out

                setattr(s, attr, timed)
            pr = cProfile.Profile()
            t0 = time.process_time()
            if use_cprofile:
                pr.enable()
            for step in seq[1:]:
                s.step(**step)
            pr.disable()
            total = time.process_time() - t0
        m = n - 1
        if not use_cprofile:
            print(f"{row[0]}: {1e3 * total / m:.2f} ms/step; NORM {1e3 * acc['NORM'] / m:.2f}, TANG "
                  f"{1e3 * acc['TANG'] / m:.2f}, rest {1e3 * (total - acc['NORM'] - acc['TANG']) / m:.2f} ms/step")
    buf = io.StringIO()
    pstats.Stats(pr, stream=buf).sort_stats("tottime").print_stats(12)
    print(f"  cProfile ({1e3 * total / m:.2f} ms/step with its overhead), by own time:")
    print("\n".join(line.replace(HERE + "/", "") for line in buf.getvalue().splitlines()[6:] if line.strip()))


def main():
    if len(sys.argv) > 1 and sys.argv[1] == "--ours":
        nx, ny, load, gy, n, tol, path = sys.argv[2:9]
        worker(int(nx), int(ny), float(load), float(gy), int(n), None if tol == "None" else float(tol), path)
        return
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--exe", default=os.path.join(HERE, "build", "vollebregt", "bin", "contact_linux64"))
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--rows", default="0,1,2", help="indices into the issue's rows")
    ap.add_argument("--eps", type=float, default=1e-6, help="his EPS")
    ap.add_argument("--steps", type=int, help="steps of the 24 x 22 rows instead of 2000 (a loaded machine)")
    ap.add_argument("--profile", action="store_true", help="only: where our time goes (see above)")
    ap.add_argument("--against", help="another source tree of this project (e.g. the previous commit's worktree), "
                    "timed in the same alternation as 'previous'")
    args = ap.parse_args()
    rows = [ROWS[int(i)] for i in args.rows.split(",")]
    if args.steps:
        rows = [(r[0].replace("2000 steps", f"{args.steps} steps"),) + r[1:5] + (args.steps,) if r[1] == 24 else r
                for r in rows]
    if args.profile:
        for row in rows:
            profile(row)
        return
    if not os.path.exists(args.exe):
        raise SystemExit(f"--exe {args.exe}: no such file; build it with benchmarks/build_vollebregt.sh")
    codes = (("Vollebregt MKL", None, None), ("ours", None, HERE), ("ours tang_tol 1e-6", 1e-6, HERE))
    if args.against:
        codes += (("previous", None, os.path.abspath(args.against)),)
    t_start = time.time()
    loads = [os.getloadavg()[0]]
    results = []
    for row in rows:
        n = row[5]
        T = {name: {1: [], n: [], "in-process": []} for name, _, _ in codes}
        timers = []
        for rep in range(args.repeats):
            order = codes if rep % 2 == 0 else codes[::-1]
            for name, tol, tree in order:
                for k in (1, n):
                    if name.startswith("Vollebregt"):
                        cpu, out = run_vollebregt(args.exe, row, k, args.eps)
                        if k == n:
                            timers.append(his_timers(out))
                    else:
                        cpu, inproc = run_ours(row, k, tol, tree=tree)
                        if k == n:
                            T[name]["in-process"].append(inproc)
                    T[name][k].append(cpu)
            loads.append(os.getloadavg()[0])
        # forces, untimed
        Fh = his_forces(args.exe, row, args.eps)
        res = {"row": row[0], "n": n, "codes": {}}
        for name, tol, tree in codes:
            whole = 1e3 * np.median(T[name][n]) / n
            marg = 1e3 * (np.median(T[name][n]) - np.median(T[name][1])) / (n - 1)
            margs = [1e3 * (a - b) / (n - 1) for a, b in zip(T[name][n], T[name][1])]
            entry = {"whole_ms": whole, "marginal_ms": marg, "marginal_pairs_ms": margs,
                     "marginal_min_ms": 1e3 * (min(T[name][n]) - min(T[name][1])) / (n - 1)}
            if T[name]["in-process"]:
                entry["in_process_ms"] = 1e3 * float(np.median(T[name]["in-process"])) / (n - 1)
            if not name.startswith("Vollebregt"):
                with tempfile.TemporaryDirectory() as tmp:
                    p = os.path.join(tmp, "F.npy")
                    run_ours(row, n, tol, p, tree=tree)
                    Fo = np.load(p)
                scale = MU * Fh[:, 2]
                entry["dF12_muF3"] = float((np.abs(Fo[:, :2] - Fh[:, :2]) / scale[:, None]).max())
                entry["dF3_rel"] = float((np.abs(Fo[:, 2] - Fh[:, 2]) / Fh[:, 2]).max())
            else:
                med = {k: float(np.median([t.get(k, np.nan) for t in timers])) for k in timers[0]}
                entry["his_timers_ms_per_step"] = {k: 1e3 * v / n for k, v in med.items()}
            res["codes"][name] = entry
        results.append(res)
        _print_row(res)
    load = os.getloadavg()
    print(f"ms of CPU per step (child processes' user + system); median over {args.repeats} alternated "
          f"repeats; whole: the whole process over its n steps; marginal: (T(n) - T(1)) / (n - 1); min: the same from the minima over the repeats; ratio: "
          f"ours / his, marginal; in-proc: ours, the CPU time of steps 2..n inside the process (median); dF: largest |F1|, |F2| difference from his forces over all steps, of mu F3 "
          f"(his: 6 printed digits per element); his EPS {args.eps:g}")
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cpus, load average "
          f"during the runs {min(loads):.1f}-{max(loads):.1f} (now {load[0]:.1f} {load[1]:.1f} {load[2]:.1f}); "
          f"1 thread each; wall {time.time() - t_start:.0f} s; {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}")
    print(json.dumps(results))


def _print_row(res):
    his = res["codes"]["Vollebregt MKL"]
    print(f"\n{res['row']}")
    print(f"  {'code':<20} {'marginal':>9} {'whole':>8} {'ratio':>6} {'min':>6} {'ratio':>6} {'in-proc':>8} "
          f"{'dF/muF3':>8} {'dF3/F3':>8}  pairs")
    for name, e in res["codes"].items():
        ratio = e["marginal_ms"] / his["marginal_ms"]
        rmin = e["marginal_min_ms"] / his["marginal_min_ms"]
        dF = f"{e['dF12_muF3']:8.1e} {e['dF3_rel']:8.1e}" if "dF12_muF3" in e else f"{'':8} {'':8}"
        pairs = " ".join(f"{m:.2f}" for m in e["marginal_pairs_ms"])
        inproc = f"{e['in_process_ms']:8.2f}" if "in_process_ms" in e else f"{'':8}"
        print(f"  {name:<20} {e['marginal_ms']:9.2f} {e['whole_ms']:8.2f} {ratio:6.2f} {e['marginal_min_ms']:6.2f} "
              f"{rmin:6.2f} {inproc} {dF}  {pairs}")
    t = his.get("his_timers_ms_per_step", {})
    if t:
        print("  his own timers, ms/step over all steps: " + ", ".join(f"{k} {v:.2f}" for k, v in t.items()))
    sys.stdout.flush()


if __name__ == "__main__":
    main()
