"""Time per FASTSIM evaluation (numpy reference): steady at 20 x 20 and 40 x 40, and one transient step.

Run: ``OMP_NUM_THREADS=1 python benchmarks/bench_fastsim.py``. Prints a small table.
"""

from __future__ import annotations

import os
import platform
import timeit

from kernels.contact.fastsim import fastsim, fastsim_transient
from kernels.contact.hertz import hertz
from kernels.contact.kalker import kalker_coefficient


def main(repeat: int = 5, number: int = 200):
    h = hertz(1 / 0.78, 1 / 0.6, 50e3, 80e9, 0.3)  # seed-like metro contact, a = 5.3 mm, b = 4.4 mm
    a, b, N, G, nu, mu = h.a, h.b, h.N, h.G, h.nu, 0.4
    coeffs = tuple(kalker_coefficient(c, a / b, nu) for c in ("C11", "C22", "C23"))
    dx = 0.5e-3
    state = fastsim_transient(a, b, N, G, nu, mu, 0.0, -0.01, 0.0, dx, None, ny=20).u
    cases = [
        ("steady 20 x 20", lambda: fastsim(a, b, N, G, nu, mu, gy=-0.01, nx=20, ny=20)),
        ("steady 40 x 40", lambda: fastsim(a, b, N, G, nu, mu, gy=-0.01, nx=40, ny=40)),
        ("steady 40 x 40, coeffs given", lambda: fastsim(a, b, N, G, nu, mu, gy=-0.01, nx=40, ny=40,
                                                         coeffs=coeffs)),
        (f"transient step, dx = 0.5 mm ({state.shape[1]} x 20)",
         lambda: fastsim_transient(a, b, N, G, nu, mu, 0.0, -0.01, 0.0, dx, state, ny=20, coeffs=coeffs)),
    ]
    threads = os.environ.get("OMP_NUM_THREADS", "unset")
    print(f"machine: {platform.processor() or platform.machine()}, python {platform.python_version()}, "
          f"OMP_NUM_THREADS={threads}")
    print(f"{'figure':48s} {'time per call':>14s}")
    for name, fn in cases:
        t = min(timeit.repeat(fn, repeat=repeat, number=number)) / number
        print(f"{name:48s} {t * 1e6:11.0f} us")


if __name__ == "__main__":
    main()
