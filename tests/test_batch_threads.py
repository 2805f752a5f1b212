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

import numpy as np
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


@pytest.mark.slow  # a fresh process: Taichi's start and the kernel's load, ~10 s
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


# -- the work around the kernel, vectorised: equal to the per-case functions -------------------------------

def _histories(rng, m, n):
    """Force histories of ``m`` cases: tonal, noisy, constant (L = -inf, no peak), with contact openings."""
    t = np.arange(n)
    F2 = 1e4 + rng.normal(0.0, 50.0, (m, n)) + 300.0 * np.sin(2 * np.pi * rng.uniform(0.01, 0.2, (m, 1)) * t)
    F2[1] = -2.5e4  # constant
    F2[2] = 1e4 + rng.normal(0.0, 1.0, n)  # quiet, broadband
    F3 = 5e4 + rng.normal(0.0, 500.0, (m, n))
    slip = (rng.uniform(size=(m, n)) < 0.3).astype(float)
    opened = (rng.uniform(size=(m, n)) < 0.05).astype(float)
    return F2, F3, slip, opened


def test_window_metrics_many_equals_window_metrics_per_case():
    """Every metric of every case equal to window_metrics (same keys; values to 1e-12 relative, flags and
    counts exactly), over two time steps in one call, a constant and a broadband force, and a tail longer
    than the window."""
    from kernels.squeal.metrics import window_metrics, window_metrics_many

    rng = np.random.default_rng(32)
    m, n_tail, n = 12, 1200, 1000
    F2, F3, slip, opened = _histories(rng, m, n_tail)
    dt = np.where(np.arange(m) % 3 == 0, 3.6e-5, 1.8e-5)
    n_open = rng.integers(0, 5, m)
    many = window_metrics_many(F2, F3, dt, slip, opened, n_open, n, level_db=45.0, tonality_db=15.0)
    for i in range(m):
        one = window_metrics(F2[i], F3[i], dt[i], slip[i], opened[i], int(n_open[i]), n, level_db=45.0,
                             tonality_db=15.0)
        assert set(one) == set(many)
        for k, v in one.items():
            if isinstance(v, (bool, int)):
                assert many[k][i] == v, (i, k)
            else:
                np.testing.assert_allclose(many[k][i], v, rtol=1e-12, atol=0, err_msg=f"case {i}, {k}")
    assert many["L_F2"][1] == -np.inf and many["dominant_frequency"][1] == 0.0
    assert many["squeal"].any() and not many["squeal"].all()  # both verdicts are exercised


@pytest.mark.parametrize("kwargs, match", [
    (dict(F2=np.zeros(1000)), "F2 has shape"),
    (dict(F3=np.zeros((3, 1000))), "F3 has 3 cases"),
    (dict(n_openings=np.zeros(3)), "n_openings"),
    (dict(dt=-1.0), "dt"),
    (dict(dt=np.ones(3)), "dt has shape"),
    (dict(n=2000), "fewer than the analysis window"),
])
def test_window_metrics_many_refuses_bad_input(kwargs, match):
    from kernels.squeal.metrics import window_metrics_many

    args = dict(F2=np.zeros((2, 1000)), F3=np.zeros((2, 1000)), dt=1e-5, full_slip=np.zeros((2, 1000)),
                contact_open=np.zeros((2, 1000)), n_openings=np.zeros(2, int), n=1000) | kwargs
    with pytest.raises(ValueError, match=match):
        window_metrics_many(**args)


def test_sound_metrics_many_equals_sound_metrics_per_case():
    """Rows with the default wheel's modes give sound_metrics' values (to 1e-12) and its sound_power_mode;
    a row without modal data (NaN) or with another number of modes gives NaN, as sound_metrics does."""
    from kernels.sound.radiation import default_radiation
    from kernels.squeal.metrics import sound_metrics, sound_metrics_many

    k = len(default_radiation().frequency_hz)
    rng = np.random.default_rng(5)
    ms = 10.0 ** rng.uniform(-12, -4, (5, k + 2))
    ms[:, k:] = np.nan
    ms[1] = np.nan  # no modal data
    ms[2, k - 1] = np.nan  # another wheel: k - 1 modes
    ms[3] = 0.0  # silent: -inf levels
    ms[3, k:] = np.nan
    many = sound_metrics_many(ms)
    for i in range(len(ms)):
        one = sound_metrics(ms[i][np.isfinite(ms[i])])
        for name, v in one.items():
            np.testing.assert_allclose(many[name][i], v, rtol=1e-12, atol=0, err_msg=f"row {i}, {name}")
        if "sound_power_mode" not in one:
            assert np.isnan(many["sound_power_mode"][i]).all()
    assert np.isnan(many["L_WA"][[1, 2]]).all() and np.isfinite(many["L_WA"][[0, 4]]).all()


def test_simulate_batch_metrics_equal_the_per_case_functions_on_its_records(monkeypatch):
    """simulate_batch (vectorised metrics) against window_metrics, sound_metrics and rail_metrics applied
    case by case to the runner's own records (the path before issue 32): SPOINT on the default rail, one
    case failed (a friction curve that overflows the forces, as in test_batch_kernels) and left out; the
    metrics in pieces of 2 cases after one warm case, so that the pieces on threads are exercised too, read as
    views (consecutive cases) and gathered (across the failed one)."""
    import kernels.batch.simulate as batch_simulate
    from kernels import FrictionCurve, default_case, simulate_batch
    from kernels.batch.spoint import run_batch
    from kernels.contact.global_friction import friction_curve_for
    from kernels.dynamics.case import case_dynamics
    from kernels.squeal.metrics import rail_metrics, sound_metrics, window_metrics
    from conftest import kalker_curve

    cases = [default_case(mu=mu, gy=gy, duration=0.06) for mu in (0.3, 0.4) for gy in (-0.005, -0.01, -0.03)]
    dyn = case_dynamics(cases[0])
    frs = [friction_curve_for(c) for c in cases]
    good = kalker_curve(cases[4])
    frs[4] = FrictionCurve(good.s, good.mu * 1e304, cases[4].mu)
    by_case = {(c.mu, c.gy): f for c, f in zip(cases, frs)}
    n = 1000
    monkeypatch.setattr(batch_simulate, "METRICS_PIECE", 2)
    monkeypatch.setattr(batch_simulate, "METRICS_WARM", 1)
    with np.errstate(over="ignore", invalid="ignore"):  # the packer's static state of the poisoned case
        out = simulate_batch(cases, "spoint", n_window=n, tail=n, friction=lambda c: by_case[c.mu, c.gy])
        run = run_batch(cases, [dyn] * len(cases), frs, n, [], None, n_window=n)
    assert list(out["status"]) == list(run.status) == [1, 1, 1, 1, 2, 1]
    assert out["reason"][4] == run.reason[4] != ""
    for k in ("L_F2", "L_WA", "L_W_rail_max", "sound_mode_frequency"):
        assert np.isnan(out[k][4]), k
    for i, c in enumerate(cases):
        if i == 4:
            continue
        tb = run.tail[i]
        ms = run.modal_velocity_ms[i][np.isfinite(run.modal_velocity_ms[i])]
        want = (window_metrics(tb[:, 1], tb[:, 2], c.dt, tb[:, 5], tb[:, 6], int(run.n_open[i]), n)
                | {"P_wheel": run.P_wheel[i], "P_wheel_damping": run.P_wheel_damping[i]}
                | sound_metrics(ms) | rail_metrics(c, dyn.rail, tb[:, 1], tb[:, 2], n))
        for k, v in want.items():
            np.testing.assert_allclose(out[k][i], v, rtol=1e-12, atol=0, err_msg=f"case {i}, {k}")
        np.testing.assert_array_equal(out["F2_tail"][i], tb[:, 1])
        np.testing.assert_array_equal(out["modal_velocity_ms"][i], ms)
