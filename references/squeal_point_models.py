"""SPOINT and SPOINT-T in the squeal loop on the waveguide rail, implicit and with the paper's one-step lag.

The paper couples CONTACT and FASTSIM to the dynamics one step late (g(0) neglected, eqs. 3.1-3.2,
``kernels/squeal/steppers.py``); SPOINT is implicit (g(0) included). This script runs both point models
both ways (``kernels.simulate(case, model, lag_dynamics=...)``), 0.5 s per case, and at dx = 0.25 mm for
the two cases of issue 15, and
writes ``references/squeal_point_models.json`` (metrics over the last 36 ms). About 3 min on one core (plus the
dx = 0.25 mm friction curves the first time). Run from the repository root:

    OMP_NUM_THREADS=1 python -m references.squeal_point_models
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

import numpy as np

OUT = Path(__file__).resolve().parent / "squeal_point_models.json"
CASES = ((0.3, -0.01), (0.4, -0.01), (0.3, -0.03), (0.4, -0.03), (0.6, -0.03), (0.6, -0.01), (0.4, -0.005))
FINE = ((0.3, -0.01), (0.4, -0.01))


def run_one(case, model, implicit):
    from scipy import signal

    from kernels import simulate

    t0 = time.process_time()
    th = simulate(case, model, lag_dynamics=not implicit)
    n = int(round(1000 * 0.5e-3 / case.dx))  # the same 36 ms window at every dx
    m = th.metrics(n)
    f, P = signal.periodogram(th.F2[-n:], fs=1.0 / case.dt, window="hann", detrend="constant")
    peaks = f[1:][np.argsort(P[1:])[::-1][:3]]
    return {"mu": case.mu, "gy": case.gy, "dx": case.dx, "model": model, "implicit": implicit,
            "L_F2": m["L_F2"], "dominant_frequency": m["dominant_frequency"], "squeal": m["squeal"],
            "stick_fraction": m["stick_fraction"], "peaks": [float(p) for p in peaks],
            "cpu_s": time.process_time() - t0}


def main(argv=None):
    argparse.ArgumentParser(description=__doc__.splitlines()[0]).parse_args(argv)  # --help, before a 3 min run
    from threadpoolctl import threadpool_limits

    from references.contact_references import reference_case  # the paper protocol: 0.5 s, 100 N for one step

    rows = []
    with threadpool_limits(1):
        for dx, cases in ((0.5e-3, CASES), (0.25e-3, FINE)):
            for mu, gy in cases:
                case = reference_case("wfe", mu, gy, dx)
                for model in ("spoint", "spoint-t") if dx == 0.5e-3 else ("spoint",):
                    for implicit in (True, False):
                        r = run_one(case, model, implicit)
                        rows.append(r)
                        print({k: (round(x, 2) if isinstance(x, float) else x) for k, x in r.items()}, flush=True)
    OUT.write_text(json.dumps({"machine": platform.machine(), "rows": rows}, indent=1))


if __name__ == "__main__":
    main()
