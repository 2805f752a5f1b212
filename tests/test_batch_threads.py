"""The batch kernels run on every thread they are given (issue 32).

Taichi 1.7 cut the kernels' outermost loop (a few hundred blocks of cases) into serial chunks of at least 512
iterations, so a batch ran on one thread whatever the thread count (:mod:`kernels.batch.runtime`). These
tests run the kernel in a fresh process with two threads and read each thread's CPU time (psutil): a
second thread that did no share of the work fails them. How fast the threads are is not tested (a shared
machine), only that both work; speed is measured by ``benchmarks/bench_batch.py``.
"""

import json
import os
import subprocess
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

_RUN = """
import json, threading, time
import psutil
from kernels import default_case
from kernels.dynamics.case import case_dynamics
from kernels.contact.global_friction import friction_curve_for
from kernels.registry import CONTACT_MODELS, load

def cpu():  # CPU seconds per thread, but this (the main) one: it packs and reads, Taichi's threads compute
    main = threading.get_native_id()
    return {{t.id: t.user_time + t.system_time for t in psutil.Process().threads() if t.id != main}}

cases = [default_case(mu=0.3 + 0.1 * (i % 4), gy=-0.001 - 0.0005 * i, duration={duration})
         for i in range({n})]
dyn = case_dynamics(cases[0])
runner = load(CONTACT_MODELS["spoint"].batch)
frs = [friction_curve_for(c) for c in cases]
runner(cases[:2], [dyn] * 2, frs[:2], 1000, [], {threads})  # compile / load outside the measurement
a, w0, c0 = cpu(), time.perf_counter(), time.process_time()
run = runner(cases, [dyn] * len(cases), frs, 1000, [], {threads})
wall, total = time.perf_counter() - w0, time.process_time() - c0
b = cpu()
busy = sorted((b[k] - a.get(k, 0.0) for k in b), reverse=True)
print(json.dumps({{"wall": wall, "cpu": total, "busy": busy, "done": int((run.status == 1).sum())}}))
"""


def _thread_times(threads: int, n: int, duration: float) -> dict:
    env = {**os.environ, "TI_SKIP_VERSION_CHECK": "ON", "CURVE_SQUEAL_TI_DEBUG": "0", "PYTHONPATH": ROOT}
    env.pop("CURVE_SQUEAL_TI_THREADS", None)
    script = _RUN.format(threads=threads, n=n, duration=duration)
    r = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, env=env, cwd=ROOT,
                       timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    return json.loads(r.stdout.strip().splitlines()[-1])


@pytest.mark.skipif((os.cpu_count() or 1) < 2, reason="needs two cores")
def test_two_threads_share_the_batch_kernel():
    """SPOINT, 256 cases (32 blocks) x 0.5 s on the default waveguide rail, two threads: each of the two
    busiest of Taichi's threads did at least 20 % of their CPU time (before the fix: one thread did all of
    it, the second none). The work is taken block by block, so on an idle machine the split is about even; the
    20 % leaves room for a loaded one, where one thread may be held off the CPU for a while."""
    t = _thread_times(2, 256, 0.5)
    assert t["done"] == 256
    busy = t["busy"]
    share = busy[1] / sum(busy)
    assert share >= 0.2, (f"second busiest thread did {share:.1%} of the CPU time; per thread "
                          f"{[round(x, 3) for x in busy[:4]]} s, wall {t['wall']:.2f} s, cpu {t['cpu']:.2f} s, "
                          f"load {os.getloadavg()}")
