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


# -- the state metrics, the periodogram and the rail's window FFT of many cases (issue 32, second round) -----

def _growth_polyfit(a, w, state, n_decided, M, dt):
    """The growth rate and frequency as kernels.squeal.state.growth took them case by case before issue 32's
    second round (np.polyfit per case): the independent reference of growth_many. Returns (rate, frequency,
    first, last)."""
    from kernels.squeal import state as st

    a = np.asarray(a, float)[:n_decided]
    w = np.asarray(w, float)[:n_decided]
    T = M * dt

    def freq(x):
        x = x[x > 0]
        return float(np.median(x)) / (2 * np.pi) if len(x) else 0.0

    def line(idx):
        return float(np.polyfit(idx.astype(float), a[idx], 1)[0] / T), freq(w[idx]), int(idx[0]), int(idx[-1])

    if len(a) < 2:
        return 0.0, 0.0, -1, -1
    audible = np.flatnonzero(a * st.DB > st.QUIET_FLOOR_DB)[-st.STATE_WINDOWS:]
    if len(audible) < 2:
        return float((st.QUIET_FLOOR_DB / st.DB - a[0]) / T), freq(w[:1]), 0, 0
    if state in (st.UNDECIDED, st.DECAYING, st.STATIONARY):
        return line(audible)
    sat = float(np.mean(a[-st.STATE_WINDOWS:])) if state in (st.LIMIT_CYCLE, st.IRREGULAR) else np.inf
    trough = int(np.argmin(a[:max(len(a) - st.STATE_WINDOWS, 1)]))
    reach = np.flatnonzero(a >= sat - st.EXP_END_DB / st.DB)
    reach = reach[reach > trough]
    i_sat = int(reach[0]) if len(reach) else len(a) - 1
    i_min = int(np.argmin(a[:i_sat + 1]))
    lo, hi = a[i_min] + st.EXP_START_DB / st.DB, sat - st.EXP_END_DB / st.DB
    idx = np.arange(i_min, i_sat + 1)
    idx = idx[(a[idx] >= lo) & (a[idx] <= hi)]
    if len(idx) < 3:
        idx = np.arange(i_min, i_sat + 1)
        if len(idx) < 3:
            return line(audible)
    slope = np.polyfit(idx.astype(float), a[idx], 1)[0]
    return float(slope / T), freq(w[idx[len(idx) // 2:]]), int(idx[0]), int(idx[-1])


def _envelopes(rng):
    """Envelopes (ln N per window) of every kind growth distinguishes, with their window frequencies, states
    and decided window counts: decaying to silence, limit cycles (rising from a trough, saturating), still
    growing, flat (stationary / undecided), fewer windows than STATE_WINDOWS, too short (< 2), silent from the
    second window, no frequency measured, a phase too short to fit (< 3 windows)."""
    from kernels.squeal import state as st

    J = 60
    rows = []
    for k in range(40):
        j = np.arange(J, dtype=float)
        kind = k % 8
        noise = rng.normal(0.0, 0.02, J)
        if kind == 0:  # decaying, down to numerical silence at its end
            a, state = 2.0 - rng.uniform(0.05, 0.6) * j + noise, st.DECAYING
        elif kind in (1, 2):  # trough, exponential growth, saturation
            r, top = rng.uniform(0.1, 0.5), rng.uniform(3.0, 9.0)
            if k == 1:  # the seed's window within EXP_END_DB of the saturation: it is sought after the trough
                top = -1.0 + 6 * r + 0.5
            a, state = np.minimum(-1.0 + np.abs(j - 6) * r, top) + noise, (st.LIMIT_CYCLE, st.IRREGULAR)[kind - 1]
        elif kind == 3:  # growing to the cap
            a, state = -3.0 + rng.uniform(0.05, 0.3) * j + noise, st.GROWING
        elif kind == 4:  # flat
            a, state = 1.0 + noise, (st.STATIONARY, st.UNDECIDED)[k % 2]
        elif kind == 5:  # silent from the second window on
            a, state = np.r_[1.0, np.full(J - 1, -40.0)], st.DECAYING
        elif kind == 6:  # a step: the exponential phase has fewer than three windows
            a, state = np.where(j < 20, -2.0, 6.0) + noise, st.LIMIT_CYCLE
        else:  # slow rise, frequency never measured in half the windows
            a, state = 0.5 + 0.01 * j + noise, st.GROWING
        w = 2 * np.pi * rng.uniform(400.0, 460.0, J)
        w[rng.uniform(size=J) < (0.5 if kind == 7 else 0.1)] = 0.0
        n_dec = int(rng.choice([J, J - 7, 30, 5, 1])) if k >= 8 else J
        rows.append((a, w, state, n_dec))
    return rows


def test_growth_many_equals_the_per_case_polyfit_and_ignores_the_batch():
    """growth_many (one call, closed-form slope) against the per-case np.polyfit it replaces on envelopes of
    every kind (_envelopes): the same windows (first, last), the same frequency (bitwise: the same median), the
    rate within 1e-12 of the envelope's level per window (np.polyfit solves the line by SVD, so the last bits
    differ: measured 2e-14 relative on 1 400 batch cases); and each case's values bitwise the same whatever
    the other cases of the call, i.e. the array's width (NaN after the case's windows), and through growth."""
    from kernels.squeal import state as st

    rng = np.random.default_rng(32)
    rows = _envelopes(rng)
    M, dt = 432, 0.5e-3 / (50 / 3.6)
    T = M * dt
    width = 80
    a = np.full((len(rows), width), np.nan)
    w = np.full((len(rows), width), np.nan)
    for i, (ai, wi, _, nd) in enumerate(rows):
        a[i, :nd], w[i, :nd] = ai[:nd], wi[:nd]
    states = [r[2] for r in rows]
    many = st.growth_many(a, w, states, [r[3] for r in rows], M, dt)
    kinds = set()
    for i, (ai, wi, state, nd) in enumerate(rows):
        rate, freq, first, last = _growth_polyfit(ai, wi, state, nd, M, dt)
        assert (many["first"][i], many["last"][i]) == (first, last), i
        assert many["frequency"][i] == freq, i
        scale = np.max(np.abs(ai[:nd]), initial=0.0) / T
        assert abs(many["rate"][i] - rate) <= 1e-12 * max(abs(rate), scale), (i, many["rate"][i], rate)
        one = st.growth(ai, wi, state, nd, M, dt)
        assert (one.rate, one.frequency, one.first, one.last) == (many["rate"][i], many["frequency"][i],
                                                                  many["first"][i], many["last"][i]), i
        kinds.add((state, first == -1, first == last == 0))
    # every branch is exercised: too short, silent, a line, a phase
    assert {k[1] for k in kinds} == {True, False} and any(k[2] for k in kinds)
    # the same cases in another batch: reversed, in a wider array
    wide = st.growth_many(np.pad(a[::-1], ((0, 0), (0, 37)), constant_values=np.nan),
                          np.pad(w[::-1], ((0, 0), (0, 37)), constant_values=np.nan), states[::-1],
                          [r[3] for r in rows][::-1], M, dt)
    for k in many:
        np.testing.assert_array_equal(wide[k][::-1], many[k], err_msg=k)


def test_periodogram_is_scipys_bitwise():
    """kernels.squeal.metrics.periodogram against scipy.signal.periodogram (Hann, constant detrend, density):
    bitwise equal, frequencies and powers, for even and odd windows, three time steps, a strided batch (the
    kernel's records) and one row."""
    from scipy import signal

    from kernels.squeal.metrics import periodogram

    rng = np.random.default_rng(7)
    for n in (1000, 999, 64):
        for dt in (3.6e-5, 1.8e-5, 1e-5 / 3):
            x = 1e4 + rng.normal(0.0, 50.0, (20, 3 * n)) + 300 * np.sin(0.05 * np.arange(3 * n))
            for rows in (x[:, ::3], x[0, :n]):
                f0, P0 = signal.periodogram(rows, fs=1.0 / dt, window="hann", detrend="constant", axis=-1)
                f1, P1 = periodogram(rows, dt)
                np.testing.assert_array_equal(f1, f0)
                np.testing.assert_array_equal(P1, P0)


def test_rail_velocity_spectrum_bitwise_as_the_mean_over_the_window_axis():
    """rail_velocity_spectrum (the window's mean summed on a transposed copy) bitwise equal to the same
    formula with the mean and the FFT taken along the window axis of the forces as given (before issue 32's
    second round), on the batch's strided records, a gathered copy and one case, waveguide and beam rail."""
    from kernels import default_case
    from kernels.dynamics.case import case_dynamics
    from kernels.sound import rail_velocity as rv

    rng = np.random.default_rng(3)
    for rail in ("wfe", "beam"):
        case = default_case(rail_model=rail)
        green = case_dynamics(case).rail
        records = rng.normal(0.0, 1e3, (6, 1000, 7)) + 5e4
        for F in (records[:, :, 1:3], records[[0, 3, 5], :, 1:3], records[2, :, 1:3]):
            f, ms = rv.rail_velocity_spectrum(green, F, case.dt)
            n = F.shape[-2]
            _, H = rv.transfer_function(green, n)
            Fw = np.fft.rfft(F - F.mean(axis=-2, keepdims=True), axis=-2)
            V = ((1 - np.exp(-2j * np.pi * f * case.dt)) / case.dt)[:, None] * rv._apply(H, Fw)
            c = np.full(len(f), 2.0)
            c[0] = 1.0
            c[-1] = 1.0  # n even
            np.testing.assert_array_equal(ms, c[:, None] * np.abs(V) ** 2 / n ** 2)


# -- the dask path: a worker's batch runs on the worker's threads ------------------------------------------

def _in_worker(n: int, duration: float) -> dict:
    """In a dask worker: the thread count the runner gives a batch task there (services.runner), the Taichi
    configuration it initialised, and the per-thread CPU seconds (all threads but the task's own) of one
    SPOINT batch of ``n`` cases with that count."""
    import threading
    import time

    import psutil

    from kernels import default_case
    from kernels.batch.runtime import taichi_config
    from kernels.contact.global_friction import friction_curve_for
    from kernels.dynamics.case import case_dynamics
    from kernels.registry import CONTACT_MODELS, load
    from services.runner import _worker_threads

    threads = _worker_threads(None)
    cases = [default_case(mu=0.3 + 0.1 * (i % 4), gy=-0.001 - 0.0005 * i, duration=duration) for i in range(n)]
    dyn = case_dynamics(cases[0])
    frs = [friction_curve_for(c) for c in cases]
    runner = load(CONTACT_MODELS["spoint"].batch)
    runner(cases[:2], [dyn] * 2, frs[:2], 1000, [], threads)  # compile / load outside the measurement
    me = threading.get_native_id()

    def cpu():
        return {t.id: t.user_time + t.system_time for t in psutil.Process().threads() if t.id != me}

    a, w0, c0 = cpu(), time.perf_counter(), time.process_time()
    run = runner(cases, [dyn] * n, frs, 1000, [], threads)
    wall, total = time.perf_counter() - w0, time.process_time() - c0
    b = cpu()
    return {"threads": threads, "taichi": taichi_config(), "wall": wall, "cpu": total,
            "busy": sorted((b[k] - a.get(k, 0.0) for k in b), reverse=True), "done": int((run.status == 1).sum())}


@pytest.mark.slow  # a spawned worker: Taichi's start and the kernel's load, ~15 s
@pytest.mark.skipif((os.cpu_count() or 1) < 2, reason="needs two cores")
def test_a_dask_workers_batch_uses_the_workers_threads():
    """A LocalCluster worker with 2 threads (spawned, as services.cluster starts them): the runner gives its
    batch task 2 Taichi threads (the worker's, not the machine's core count nor 1), Taichi runs with 2, and
    each of the two busiest threads does at least 20 % of their CPU time (as
    test_two_threads_share_the_batch_kernel: CPU / wall itself depends on the machine's load; measured 0.4
    for 512 cases with load 6 on 2 cores, when the two threads still did 0.55 and 0.52 CPU-s)."""
    import dask
    from distributed import Client, LocalCluster

    env = {"TI_SKIP_VERSION_CHECK": "ON", "CURVE_SQUEAL_TI_DEBUG": "0"}
    with dask.config.set({"distributed.worker.multiprocessing-method": "spawn", "distributed.worker.daemon": False}):
        with LocalCluster(n_workers=1, threads_per_worker=2, processes=True, host="127.0.0.1",
                          dashboard_address=None, env=env, silence_logs=50) as lc, Client(lc) as client:
            t = client.submit(_in_worker, 256, 0.5, pure=False).result()
    assert t["done"] == 256
    assert t["threads"] == 2 and t["taichi"]["threads"] == 2, t
    busy = t["busy"]
    share = busy[1] / (busy[0] + busy[1])
    assert share >= 0.2, (f"second busiest thread did {share:.1%}; per thread {[round(x, 3) for x in busy[:4]]} s, "
                          f"wall {t['wall']:.2f} s, cpu {t['cpu']:.2f} s (cpu/wall {t['cpu'] / t['wall']:.2f}), "
                          f"load {os.getloadavg()}")
