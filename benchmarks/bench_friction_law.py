"""Benchmark the cost of a falling friction law in CONTACT and FASTSIM against Coulomb (issue 28).

    OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 python benchmarks/bench_friction_law.py [--repeats 5]

Default contact (kernels.default_case: A = 1/0.78, B = 1/0.6 1/m, 50 kN, mu_s = 0.4), exponential law
0.4 -> 0.3 at v = 1 m/s, V = 50 km/h. Rows: CONTACT steady rolling on 24 x 22 elements (dense Newton
TANG) and 40 transient steps from rest, FASTSIM steady on 20 x 20; at gy = -0.003 (partial slip) and
-0.01 (full slip). Coulomb and the law run alternately in the same process, the minimum CPU time
(``time.process_time``) over the repeats is printed with their ratio, and the number of outer
(slip-velocity) passes that the law's CONTACT solve took (its TANG Newton iterations over Coulomb's).
"""

from __future__ import annotations

import argparse
import time

from kernels import default_case
from kernels.contact.contact import contact_rolling
from kernels.contact.fastsim import fastsim
from kernels.contact.friction_law import FrictionLaw


def _time(fn):
    t = time.process_time()
    out = fn()
    return time.process_time() - t, out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    c = default_case()
    g, m, h = c.geometry, c.material, c.hertz
    law = FrictionLaw("exponential", c.mu, 0.3, velocity=1.0)
    rows = {
        "CONTACT steady 24x22": lambda gy, f: contact_rolling(g.A, g.B, c.preload, m.G, m.nu, c.mu, gy=gy, nx=24,
                                                              ny=22, friction=f, speed=c.speed),
        "CONTACT 40 transient steps 24x22": lambda gy, f: contact_rolling(
            g.A, g.B, c.preload, m.G, m.nu, c.mu, gy=gy, nx=24, ny=22, steady=False, n_steps=40, friction=f,
            speed=c.speed),
        "FASTSIM steady 20x20": lambda gy, f: fastsim(h.a, h.b, c.preload, m.G, m.nu, c.mu, gy=gy, friction=f,
                                                      speed=c.speed),
    }
    print(f"{'row':34s} {'gy':>7s} {'Coulomb s':>10s} {'law s':>10s} {'ratio':>6s} {'iterations':>12s}")
    for name, fn in rows.items():
        for gy in (-0.003, -0.01):
            best = {None: float("inf"), law: float("inf")}
            its = {}
            for _ in range(args.repeats):
                for f in (None, law):  # alternated pairs
                    t, r = _time(lambda: fn(gy, f))
                    best[f] = min(best[f], t)
                    its[f] = getattr(r, "iterations", None)
            it = "" if its[None] is None else f"{its[law]}/{its[None]}"
            print(f"{name:34s} {gy:7.3f} {best[None]:10.4f} {best[law]:10.4f} {best[law] / best[None]:6.2f} "
                  f"{it:>12s}")


if __name__ == "__main__":
    main()
