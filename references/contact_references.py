"""CONTACT's squeal-loop results, stored: the references of ``tests/test_spoint_vs_contact.py`` (issue 15).

Runs CONTACT coupled to the dynamics one step late as in the paper (``"contact"``, g(0) neglected) and
implicitly (``"contact-implicit"``, g(0) in every step, :mod:`kernels.squeal.implicit`).

The paper's protocol (sets ``grid``, ``dx``, ``fastsim``): 0.5 s per case (``run_until = "duration"``), a
100 N seed for one step, metrics over the last 36 ms:

* ``grid``: the 3 x 3 grid mu in {0.3, 0.4, 0.6} x gy in {-0.005, -0.01, -0.03} on the waveguide rail
  (the default) and on the beam rail, dx = 0.5 mm;
* ``dx``: CONTACT's dx convergence where SPOINT and lagged CONTACT disagreed (issue 15 part 2): case 5
  and mu = 0.3, gy = -0.01 on the waveguide rail at dx = 0.25 mm (SPOINT and SPOINT-T there too);
* ``fastsim``: transient FASTSIM lagged and implicit (``"fastsim-implicit"``) on the waveguide grid, the
  same comparison of the two couplings with a cheaper multi-point contact.

Run to the decided state (issue 25; set ``limit``, keys ending ``/decided``): implicit CONTACT on the 3 x 3
grid of both rails, each case until its state is decided (:mod:`kernels.squeal.state`, cap 3 s, the default
seed impulse), metrics over the 1000 samples after the decision.

Falling friction (issue 28; set ``falling``, keys ending ``/decided/falling``): the same decided runs of
implicit CONTACT on the waveguide grid with the exponential local law :data:`FALLING` (mu_k = 3/4 mu, halved
at 1 m/s), against which SPOINT runs with its global curve derived from CONTACT with the same law.

Metrics over the same 36 ms window at every dx (1000 samples at 0.5 mm, 2000 at 0.25 mm); each row also
keeps F2 at every 25th of its first 500 steps (``prefix``), which the tests' staleness check reruns.
Rows are written to ``references/contact_references.json`` as each case finishes (a rerun skips the stored
ones; ``--redo`` recomputes them). One BLAS thread per process, ``--jobs`` processes. Cost on the
shared 2-core development machine: see each row's ``cpu_s``. Run from the repository root:

    OMP_NUM_THREADS=1 nice -n 10 python -m references.contact_references grid dx limit --jobs 2
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import platform
import subprocess
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

import numpy as np

OUT = Path(__file__).resolve().parent / "contact_references.json"
DURATION = 0.5
#: the cap of the decided runs (set ``limit``), s
CAP = 3.0
#: the paper protocol's seed: 100 N for one step, whatever the step
SEED_FORCE = 100.0
GRID = [(mu, gy) for mu in (0.3, 0.4, 0.6) for gy in (-0.005, -0.01, -0.03)]
DX_CASES = [(0.4, -0.01), (0.3, -0.01)]
#: the analysis window, s (1000 samples at the default dx = 0.5 mm, 50 km/h)
WINDOW_S = 1000 * 0.5e-3 / (50 / 3.6)
#: the staleness fingerprint: F2 at every PREFIX_EVERY-th of the first PREFIX_STEPS steps
PREFIX_STEPS, PREFIX_EVERY = 500, 25
N_PEAKS = 3
#: the falling local law of set ``falling``: mu(s) = mu_k + (mu - mu_k) 2^(-s/v), mu_k = KINETIC_RATIO mu
FALLING = {"friction_law": "exponential", "friction_velocity": 1.0}
KINETIC_RATIO = 0.75


def jobs(sets):
    """(rail, model, mu, gy, dx) of the requested sets, the longest (dx = 0.25 mm, implicit) first."""
    out = []
    if "dx" in sets:
        out += [("wfe", model, mu, gy, 0.25e-3) for model in ("contact-implicit", "contact", "spoint-t", "spoint")
                for mu, gy in DX_CASES]
    if "grid" in sets:
        out += [(rail, model, mu, gy, 0.5e-3) for model in ("contact-implicit", "contact")
                for rail in ("wfe", "beam") for mu, gy in GRID]
    if "fastsim" in sets:
        out += [("wfe", model, mu, gy, 0.5e-3) for model in ("fastsim", "fastsim-implicit") for mu, gy in GRID]
    if "limit" in sets:
        out += [(rail, "contact-implicit", mu, gy, 0.5e-3, True) for rail in ("wfe", "beam") for mu, gy in GRID]
    if "falling" in sets:
        out += [("wfe", "contact-implicit", mu, gy, 0.5e-3, True, True) for mu, gy in GRID]
    return out


def key(rail, model, mu, gy, dx, decided=False, falling=False) -> str:
    return f"{rail}/{model}/mu={mu:g}/gy={gy:g}/dx={dx:g}" + ("/decided" if decided else "") \
        + ("/falling" if falling else "")


def reference_case(rail, mu, gy, dx, decided=False, falling=False):
    """The Case of a row: the paper protocol (0.5 s, 100 N for one step) or run to its decided state, with
    Coulomb friction or (``falling``) the law :data:`FALLING`."""
    from kernels import default_case

    if falling:
        return default_case(mu=mu, gy=gy, dx=dx, duration=CAP, rail_model=rail, mu_kinetic=round(KINETIC_RATIO * mu, 12),
                            **FALLING)
    if decided:
        return default_case(mu=mu, gy=gy, dx=dx, duration=CAP, rail_model=rail)
    base = default_case(mu=mu, gy=gy, dx=dx, duration=DURATION, rail_model=rail, run_until="duration")
    return base.replace(seed_impulse=SEED_FORCE * base.dt)


def window(dx: float) -> int:
    return int(round(WINDOW_S / (dx / (50 / 3.6))))


def run_case(rail, model, mu, gy, dx, decided=False, falling=False) -> dict:
    """One case: metrics over the 36 ms window (after the decision for a decided run), the largest spectral
    peaks, the prefix, the envelope (dB per window) of a decided run, cost."""
    from threadpoolctl import threadpool_limits

    from kernels import simulate
    from kernels.squeal.metrics import spectrum
    from kernels.squeal.state import DB

    with threadpool_limits(1):
        case = reference_case(rail, mu, gy, dx, decided, falling)
        t0 = time.process_time()
        th = simulate(case, model)
        cpu = time.process_time() - t0
    n = window(dx)
    m = {k: x for k, x in th.metrics(n).items() if np.ndim(x) == 0}
    f, P = spectrum(th.F2, case.dt, n)
    top = np.argsort(P)[::-1][:N_PEAKS]
    row = {"rail": rail, "model": model, "mu": mu, "gy": gy, "dx": dx, "duration": case.duration,
           "friction_law": case.friction_law, "mu_kinetic": case.mu_kinetic, "friction_velocity": case.friction_velocity,
           "run_until": case.run_until, "seed_impulse": case.seed_impulse, "n_window": n,
           **{k: (bool(x) if k == "squeal" else float(x)) for k, x in m.items()},
           "peaks_hz": [float(f[i]) for i in top],
           "peaks_db": [float(10 * np.log10(P[i] / P[top[0]])) for i in top],
           "prefix": [float(x) for x in th.F2[:PREFIX_STEPS:PREFIX_EVERY]],
           "cpu_s": cpu, "steps": len(th.t)}
    if decided:
        row["envelope_db"] = [float(x * DB) for x in th.envelope]
    ev = th.extra.get("implicit_evaluations")
    if ev is not None:
        row["contact_solves_per_step"] = float(np.mean(ev))
        row["contact_solves_max"] = int(np.max(ev))
    return row


def _load() -> dict:
    return json.loads(OUT.read_text()) if OUT.exists() else {"rows": {}}


def _code_version() -> str:
    try:
        return subprocess.run(["git", "describe", "--always", "--dirty"], capture_output=True, text=True,
                              cwd=OUT.parent, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("sets", nargs="+", choices=("grid", "dx", "fastsim", "limit", "falling"))
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--redo", action="store_true", help="recompute rows already stored")
    ap.add_argument("--only", nargs="*", default=None, help="keys (or substrings of keys) to run")
    args = ap.parse_args()
    data = _load()
    todo = [j for j in jobs(args.sets) if args.redo or key(*j) not in data["rows"]]
    if args.only:
        todo = [j for j in todo if any(s in key(*j) for s in args.only)]
    print(f"{len(todo)} cases to run, {args.jobs} processes", flush=True)
    version = _code_version()
    with ProcessPoolExecutor(args.jobs, mp_context=mp.get_context("spawn")) as pool:
        futures = {pool.submit(run_case, *j): j for j in todo}
        for fut in as_completed(futures):
            j = futures[fut]
            try:
                row = fut.result()
            except Exception as exc:  # a failed case is recorded with its reason, the others go on
                row = {"rail": j[0], "model": j[1], "mu": j[2], "gy": j[3], "dx": j[4], "error": repr(exc)}
                if len(j) > 5:
                    row["run_until"] = "decided"
                if len(j) > 6:
                    row["friction_law"] = FALLING["friction_law"]
            row.update(code=version, machine=platform.machine(), blas_threads=1,
                       date=time.strftime("%Y-%m-%d %H:%M"))
            data = _load()  # other invocations may have added rows meanwhile
            data["rows"][key(*j)] = row
            data["rows"] = dict(sorted(data["rows"].items()))
            OUT.write_text(json.dumps(data, indent=1) + "\n")
            print(key(*j), {k: row.get(k) for k in ("L_F2", "dominant_frequency", "squeal", "state", "growth_rate",
                                                      "stick_fraction", "cpu_s", "contact_solves_per_step",
                                                      "simulated_time", "error")}, flush=True)


if __name__ == "__main__":
    main()
