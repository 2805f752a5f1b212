"""The sweep runner with the real kernels: local run, resume, a real multi-process dask cluster,
kill -9 and resume, S3 through a local moto server, and the failure paths."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from kernels.errors import SolveError
from kernels.squeal.metrics import METRICS
from kernels.squeal.state import DECAYING
from services import runner
from services import store as st
from kernels.params import case_key
from sweeps import parse_spec

ROOT = Path(__file__).resolve().parents[1]
WINDOW = 200

# SPOINT 2 x 2, transient FASTSIM on 2 of them, CONTACT on one (short: CONTACT costs ~30 ms a step)
SPEC = f"""
[sweep]
name = "runner-test"

[axes]
mu = [0.3, 0.4]
gy = [-0.01, -0.03]

[fixed]
model = "spoint"

[[reference]]
model = "fastsim"
mu = [0.4]

[[reference]]
model = "contact"
cases = [{{mu = 0.4, gy = -0.01}}]
duration = 0.01

[run]
duration = 0.05
tail = 50
chunk = 2

[metrics]
window = {WINDOW}
"""
COMPARED = list(METRICS) + ["status", "F2_tail", "F3_tail"]


def _env():
    # the subprocesses import the working tree (an editable install may be stale)
    return {**os.environ, "PYTHONPATH": f"{ROOT}{os.pathsep}{os.environ.get('PYTHONPATH', '')}",
            "OMP_NUM_THREADS": "1", "TI_SKIP_VERSION_CHECK": "ON", "CURVE_SQUEAL_TI_THREADS": "1",
            "DASK_DISTRIBUTED__WORKER__MULTIPROCESSING_METHOD": "spawn"}


def _str(a):
    return np.array([str(x) for x in np.asarray(a, dtype=object).ravel()])


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _stop(procs):
    for p in procs:
        if p.poll() is None:
            p.terminate()
    for p in procs:
        try:
            p.wait(timeout=20)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()


def _direct(cases, tail):
    """The kernels called directly, model by model: what the store must hold."""
    import kernels.batch.simulate as kb
    out = {}
    for model in sorted({c.model for c in cases}):
        idx = [i for i, c in enumerate(cases) if c.model == model]
        res = kb.simulate_batch([cases[i] for i in idx], model, tail=tail, n_window=WINDOW)
        for j, i in enumerate(idx):
            out[case_key(cases[i])] = {n: np.asarray(res[n][j], float) for n in COMPARED + ["F2_envelope"]}
    return out


SPECTRAL = ("L_F2", "tonality", "dominant_frequency")


def _assert_store_equals(ds, want, rtol=1e-9):
    """Store equals direct kernel calls. A CONTACT case runs in a worker with another BLAS thread count,
    so its forces agree to round-off, not bitwise; in a quiet case (F2 oscillating by ~0.5 N on 20 kN)
    that round-off is a visible fraction of the rms, so L_F2 is compared as the rms in N against the
    force scale, and the spectral metrics only where there is an oscillation to speak of."""
    keys = [str(k) for k in ds.case_key.values]
    assert sorted(keys) == sorted(want), "every case exactly once"
    models = _str(ds.model.values)
    for k, key in enumerate(keys):
        w = want[key]
        # TANG's float32 LU steps depend on the BLAS thread count at round-off (its converged
        # tractions to ~1e-10): CONTACT agrees across processes to 1e-7 of the force, the rest bitwise
        tol = 1e-7 if models[k] == "contact" else rtol
        scale = np.abs(w["F2_tail"]).max()
        rms, rms_want = 10 ** (ds["L_F2"].values[k] / 20), 10 ** (w["L_F2"] / 20)
        assert abs(rms - rms_want) <= tol * scale, f"L_F2 of case {k} ({key})"
        for n in COMPARED:
            if n in SPECTRAL and (n == "L_F2" or w["L_F2"] < 20.0):
                continue
            np.testing.assert_allclose(ds[n].values[k], w[n], rtol=tol, atol=1e-9,
                                       err_msg=f"{n} of case {k} ({key})")


@pytest.fixture(scope="module")
def spec():
    return parse_spec(SPEC, "runner-test.toml")


@pytest.fixture(scope="module")
def local_run(spec, tmp_path_factory):
    url = str(tmp_path_factory.mktemp("local") / "local.zarr")
    summary = runner.run_sweep(spec, url, workers=1, progress=None)
    return url, summary


@pytest.mark.slow
def test_local_run_equals_direct_kernel_calls(spec, local_run):
    url, summary = local_run
    cases = spec.cases()
    assert (summary.total, summary.done, summary.failed, summary.pending, summary.ran) == (7, 7, 0, 0, 7)
    ds = xr.open_zarr(url).load()
    # batch models first, then by model; CONTACT (a dask task) last
    assert [str(m) for m in ds.model.values] == ["fastsim"] * 2 + ["spoint"] * 4 + ["contact"]
    want = _direct(cases, spec.tail)
    _assert_store_equals(ds, want)
    # the envelope (issue 25): the kernels' levels in float32, NaN-padded to the store's longest cap (0.05 s: 4
    # windows; CONTACT's 0.01 s holds none)
    assert ds.F2_envelope.shape == (7, 4) and ds.F2_envelope.dtype == np.float32
    for k, key in enumerate(str(x) for x in ds.case_key.values):
        w = np.full(4, np.nan)
        w[:want[key]["F2_envelope"].size] = want[key]["F2_envelope"]
        np.testing.assert_allclose(ds.F2_envelope.values[k], w.astype(np.float32), rtol=1e-6, err_msg=key)
    assert np.isfinite(ds.F2_envelope.values[:6]).all() and np.isnan(ds.F2_envelope.values[6]).all()
    assert st.verify(url).ok
    assert (ds.runtime.values > 0).all() and np.isfinite(ds.written_at.values).all()
    # SPOINT cases point at their friction curve, for their mu
    sp = np.flatnonzero(_str(ds.model.values) == "spoint")
    np.testing.assert_allclose(ds.friction_coulomb_mu.values[ds.friction_curve.values[sp]], ds.mu.values[sp])
    assert (ds.friction_curve.values[_str(ds.model.values) != "spoint"] == -1).all()
    t = summary.timings
    assert t["batch_kernel"] > 0 and t["case_kernel"] > 0 and t["write"] > 0


@pytest.mark.slow
def test_rerun_skips_finished_cases(spec, local_run):
    url, _ = local_run
    before = xr.open_zarr(url).load()
    again = runner.run_sweep(spec, url, progress=None)
    assert again.ran == 0 and again.done == 7
    after = xr.open_zarr(url).load()
    np.testing.assert_array_equal(after.written_at.values, before.written_at.values)
    xr.testing.assert_identical(after, before)


@pytest.mark.slow
def test_dask_scheduler_and_two_workers_give_the_local_results(spec, local_run, tmp_path):
    url_local, _ = local_run
    port = _free_port()
    addr = f"tcp://127.0.0.1:{port}"
    procs = [subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_scheduler", "--host",
                               "127.0.0.1", "--port", str(port), "--no-dashboard"],
                              env=_env(), cwd=tmp_path, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    try:
        for _ in range(2):
            procs.append(subprocess.Popen(
                [sys.executable, "-m", "distributed.cli.dask_worker", addr, "--nthreads", "1",
                 "--nworkers", "1", "--host", "127.0.0.1", "--no-dashboard", "--memory-limit", "0"],
                env=_env(), cwd=tmp_path, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        from distributed import Client
        with Client(addr, timeout="60s") as c:
            c.wait_for_workers(2, timeout=120)
            workers = c.scheduler_info()["workers"]
        assert len(workers) == 2 and all("127.0.0.1" in w for w in workers)
        url = str(tmp_path / "dist.zarr")
        summary = runner.run_sweep(spec, url, scheduler=addr, threads=1, progress=None)
        assert (summary.done, summary.failed, summary.pending) == (7, 0, 0)
    finally:
        _stop(procs[1:])
        _stop(procs[:1])
    a, b = xr.open_zarr(url).load(), xr.open_zarr(url_local).load()
    np.testing.assert_array_equal(_str(a.case_key.values), _str(b.case_key.values))
    for n in COMPARED + ["friction_curve", "friction_mu", "friction_s"]:
        np.testing.assert_array_equal(a[n].values, b[n].values, err_msg=n)


KILL_SPEC = """
[sweep]
name = "kill-test"

[axes]
mu = [0.3, 0.4]
gy = {start = -0.005, stop = -0.035, num = 10}

[run]
duration = 1.0
chunk = 1
"""


def _status(url):
    import zarr
    try:
        return np.asarray(zarr.open_group(url, mode="r", use_consolidated=False)["status"][:])
    except Exception:  # noqa: BLE001  (not created yet)
        return None


@pytest.mark.slow
def test_kill_9_then_resume_loses_nothing_and_redoes_nothing(tmp_path):
    spec_path = tmp_path / "kill.toml"
    spec_path.write_text(KILL_SPEC)
    url = str(tmp_path / "kill.zarr")
    proc = subprocess.Popen([sys.executable, "-m", "services.cli", "sweep", str(spec_path), "--store", url,
                             "--threads", "1", "--quiet"], env=_env(), cwd=ROOT,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        deadline = time.time() + 240
        while time.time() < deadline and proc.poll() is None:
            s = _status(url)
            if s is not None and np.count_nonzero(s == st.DONE) >= 3:
                break
            time.sleep(0.02)
        assert proc.poll() is None, f"sweep ended before the kill: {proc.stderr.read().decode()[-2000:]}"
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == -signal.SIGKILL
    before = xr.open_zarr(url).load()
    done = np.flatnonzero(before.status.values == st.DONE)
    n = before.sizes["case"]
    assert 3 <= done.size < n, done
    spec = parse_spec(KILL_SPEC, str(spec_path))
    summary = runner.run_sweep(spec, url, progress=None)
    after = xr.open_zarr(url).load()
    assert summary.ran == n - done.size and summary.done == n
    # nothing lost, nothing twice, nothing redone
    assert sorted(_str(after.case_key.values)) == sorted(case_key(c) for c in spec.cases())
    assert (after.status.values == st.DONE).all()
    np.testing.assert_array_equal(after.written_at.values[done], before.written_at.values[done])
    assert (after.written_at.values[np.setdiff1d(np.arange(n), done)] > before.written_at.values[done].max()).all()
    for name in METRICS:
        np.testing.assert_array_equal(after[name].values[done], before[name].values[done])
    # a few cases against the kernels directly, among them ones done before the kill
    import kernels.batch.simulate as kb
    pick = [int(done[0]), int(done[-1]), n - 1]
    res = kb.simulate_batch([st.case_of(after, k) for k in pick], "spoint")
    for name in METRICS:
        np.testing.assert_allclose(after[name].values[pick], np.asarray(res[name], float), rtol=1e-9, atol=1e-9)


@pytest.fixture
def moto(tmp_path, monkeypatch):
    """A moto S3 server on 127.0.0.1 (skipped when it cannot start) and s3fs options for it."""
    s3fs = pytest.importorskip("s3fs")
    port = _free_port()
    try:
        proc = subprocess.Popen([sys.executable, "-m", "moto.server", "-H", "127.0.0.1", "-p", str(port)],
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, cwd=tmp_path)
    except OSError as e:
        pytest.skip(f"moto server cannot start: {e}")
    monkeypatch.setenv("AWS_DEFAULT_REGION", "us-east-1")
    try:
        for _ in range(300):
            if proc.poll() is not None:
                pytest.skip(f"moto server exited at start (code {proc.returncode})")
            try:
                socket.create_connection(("127.0.0.1", port), timeout=0.5).close()
                break
            except OSError:
                time.sleep(0.1)
        else:
            pytest.skip("moto server did not listen on 127.0.0.1 within 30 s")
        opts = {"endpoint_url": f"http://127.0.0.1:{port}", "key": "test", "secret": "test"}
        s3fs.S3FileSystem(**opts).mkdir("sweeps")
        yield opts
    finally:
        _stop([proc])


@pytest.mark.slow
def test_s3_store_through_moto(spec, local_run, moto):
    url_local, _ = local_run
    # the SPOINT/FASTSIM part of the same sweep (no CONTACT: the local run covered the dask path)
    sub = parse_spec(SPEC.split("[[reference]]\nmodel = \"contact\"")[0] + "[run]\nduration = 0.05\ntail = 50\n"
                     f"chunk = 2\n\n[metrics]\nwindow = {WINDOW}\n", "s3-test.toml")
    url = "s3://sweeps/sub.zarr"
    summary = runner.run_sweep(sub, url, progress=None, storage_options=moto)
    assert (summary.done, summary.pending) == (6, 0)
    again = runner.run_sweep(sub, url, progress=None, storage_options=moto)
    assert again.ran == 0
    remote = xr.open_zarr(url, storage_options=moto).load()
    local = xr.open_zarr(url_local).load()
    pos = {str(k): i for i, k in enumerate(local.case_key.values)}
    rows = [pos[str(k)] for k in remote.case_key.values]
    for n in COMPARED:
        np.testing.assert_array_equal(remote[n].values, local[n].values[rows], err_msg=n)
    assert remote.attrs["spec_name"] == "runner-test" and remote.friction_mu.shape[0] == 2


# ---------------------------------------------------------------- failure paths --------------
# These replace the kernel on purpose: they test what the runner does with a failing kernel.

def _fake_kernel(fail_model=None, status_fail_mu=None, nan_mu=None, error=None):
    def fake(cases, model="spoint", *, threads=None, tail=0, n_window=1000, **kw):
        if model == fail_model:
            raise (error or SolveError)("kernel exploded")
        n = len(cases)
        out = {name: np.array([10.0 * c.mu + j for c in cases]) for j, name in enumerate(METRICS)}
        out["status"] = np.array([2 if c.mu == status_fail_mu else 1 for c in cases], np.int8)
        out["reason"] = np.array(["Newton iteration did not converge at step 7" if c.mu == status_fail_mu else ""
                                  for c in cases], dtype=object)
        if nan_mu is not None:
            out["tonality"] = np.where([c.mu == nan_mu for c in cases], np.nan, out["tonality"])
        if tail:
            out["F2_tail"] = np.zeros((n, tail))
            out["F3_tail"] = np.zeros((n, tail))
        out["sound_power_mode"] = np.full((n, 57), 1e-6)
        out["F2_envelope"] = np.full((n, 3), 20.0)  # three windows, NaN after them in the store
        out["kernel_seconds"] = 0.5
        return out
    return fake


def _patch(monkeypatch, fake):
    import kernels
    import kernels.batch.simulate
    monkeypatch.setattr(kernels, "simulate_batch", fake, raising=False)
    monkeypatch.setattr(kernels.batch.simulate, "simulate_batch", fake)


def test_run_cases_marks_failures_never_silent_nan(monkeypatch, spec):
    cases = [c for c in spec.cases() if c.model == "spoint"]
    _patch(monkeypatch, _fake_kernel(status_fail_mu=0.3))
    res = runner.run_cases(cases, "spoint")
    fail = np.array([c.mu == 0.3 for c in cases])
    assert list(res["status"]) == [2 if f else 1 for f in fail]
    assert all(r == "Newton iteration did not converge at step 7" for r in res["reason"][fail])
    assert np.isnan(res["L_F2"][fail]).all() and np.isfinite(res["L_F2"][~fail]).all()
    np.testing.assert_allclose(res["runtime"], 0.5 / len(cases))
    _patch(monkeypatch, _fake_kernel(nan_mu=0.4))
    res = runner.run_cases(cases, "spoint")
    nan = np.array([c.mu == 0.4 for c in cases])
    assert list(res["status"]) == [2 if f else 1 for f in nan]
    assert all("NaN for tonality" in r for r in res["reason"][nan])
    _patch(monkeypatch, _fake_kernel(fail_model="spoint"))
    res = runner.run_cases(cases, "spoint", tail=5)
    assert (res["status"] == 2).all() and set(res["reason"]) == {"SolveError: kernel exploded"}
    assert res["F2_tail"].shape == (len(cases), 5) and np.isnan(res["F2_tail"]).all()


def test_programming_error_in_a_case_is_not_stored_as_failed(monkeypatch, spec, tmp_path):
    """Only a kernels.errors.SolveError fails a case; a TypeError is a bug and stops the run loudly."""
    cases = [c for c in spec.cases() if c.model == "spoint"]
    _patch(monkeypatch, _fake_kernel(fail_model="spoint", error=TypeError))
    with pytest.raises(TypeError, match="kernel exploded"):
        runner.run_cases(cases, "spoint")
    url = str(tmp_path / "bug.zarr")
    with pytest.raises(TypeError, match="kernel exploded"):
        runner.run_sweep(spec, url, progress=None)
    assert not (st.case_status(st.open_dataset(url)) == st.FAILED).any()


def test_spec_thresholds_decide_the_squeal_flag(spec):
    """The spec's thresholds reach the kernel's one squeal verdict: level and tonality, both strict, and a
    decaying case is never squeal. At 0.4 s the four cases are still growing (22.9-53.0 dB); at the spec's
    0.05 s the seed's transient still decays in all four."""
    cases = [c.replace(duration=0.4) for c in spec.cases() if c.model == "spoint"]
    base = runner.run_cases(cases, "spoint", settings={"window": WINDOW})
    L, ton, state = base["L_F2"], base["tonality"], base["state"]
    assert not (state == DECAYING).any()
    Ls, ts = np.sort(L), np.sort(ton)
    # the median level, the level between the two loudest, and a tonality above the least tonal case's
    for level, tonal in ((float(np.median(L)), ts[0] - 1.0), (0.5 * (Ls[-2] + Ls[-1]), ts[0] - 1.0),
                         (Ls[0] - 1.0, 0.5 * (ts[0] + ts[1]))):
        res = runner.run_cases(cases, "spoint", settings={"window": WINDOW, "squeal_level_db": level,
                                                          "squeal_tonality_db": tonal})
        want = (L > level) & (ton > tonal)
        assert 0 < want.sum() < len(cases)
        np.testing.assert_array_equal(res["squeal"].astype(bool), want)
    short = [c.replace(duration=0.05) for c in cases]
    res = runner.run_cases(short, "spoint", settings={"window": WINDOW, "squeal_level_db": -1e3,
                                                      "squeal_tonality_db": -1e3})
    assert (res["state"] == DECAYING).all() and not res["squeal"].any()


def test_exception_in_a_chunk_fails_its_cases_in_the_store(monkeypatch, tmp_path):
    _patch(monkeypatch, _fake_kernel(fail_model="fastsim"))
    sub = parse_spec(SPEC.split("[[reference]]\nmodel = \"contact\"")[0] + "[run]\nduration = 0.05\nchunk = 2\n",
                     "fail.toml")
    url = str(tmp_path / "fail.zarr")
    summary = runner.run_sweep(sub, url, progress=None)
    assert (summary.done, summary.failed, summary.pending) == (4, 2, 0)
    ds = xr.open_zarr(url).load()
    fs = _str(ds.model.values) == "fastsim"
    assert (ds.status.values[fs] == st.FAILED).all() and (ds.status.values[~fs] == st.DONE).all()
    assert set(_str(ds.reason.values[fs])) == {"SolveError: kernel exploded"}
    assert np.isnan(ds.L_F2.values[fs]).all()
    # failed cases are finished: a rerun leaves them, --retry-failed runs them again
    assert runner.run_sweep(sub, url, progress=None).ran == 0
    _patch(monkeypatch, _fake_kernel())
    again = runner.run_sweep(sub, url, progress=None, retry_failed=True)
    assert again.ran == 2 and again.done == 6


def test_green_functions_are_computed_before_the_cases(tmp_path, monkeypatch):
    """The sets of Green's functions a sweep needs and that are neither shipped nor cached are computed
    first, as tasks of their own (two sets: on a local cluster), then the kernels read them from the cache."""
    from kernels.dynamics import case as dyn

    monkeypatch.setenv("CURVE_SQUEAL_CACHE", str(tmp_path / "cache"))
    dyn._case_dynamics.cache_clear()
    sub = parse_spec("[sweep]\nname = \"greens\"\n[axes]\nspeed_kmh = [40.0, 60.0]\n"
                     "[fixed]\nmodel = \"spoint\"\nrail_model = \"beam\"\n"
                     f"[run]\nduration = 0.05\nchunk = 2\n[metrics]\nwindow = {WINDOW}\n", "greens.toml")
    cases = sub.cases()
    assert not any(dyn.dynamics_ready(c) for c in cases)
    try:
        summary = runner.run_sweep(sub, str(tmp_path / "g.zarr"), progress=None, workers=2)
    finally:
        dyn._case_dynamics.cache_clear()
    assert summary.done == 2 and summary.timings["green_functions"] > 0
    assert all(dyn.dynamics_ready(c) for c in cases)


def test_spoint_t_calibrations_are_derived_once_stored_and_handed_on(tmp_path, monkeypatch):
    """SPOINT-T's calibration is derived per friction key, stored with the sweep (attribute, with units),
    read back on resume and handed to the kernels, which then derive none themselves."""
    from kernels.contact import spoint_t_calibration as stc

    sub = parse_spec("[sweep]\nname = \"spoint-t\"\n[axes]\ngy = [-0.005, -0.01]\n"
                     "[fixed]\nmodel = \"spoint-t\"\nmu = 0.4\nrail_model = \"beam\"\n"
                     f"[run]\nduration = 0.05\nchunk = 2\n[metrics]\nwindow = {WINDOW}\n", "spt.toml")
    url = str(tmp_path / "spt.zarr")
    calls = []
    real = stc.calibration_for

    def counting(case):
        calls.append(case.friction_key)
        return real(case)

    monkeypatch.setattr(stc, "calibration_for", counting)
    summary = runner.run_sweep(sub, url, progress=None)
    assert summary.done == 2 and len(calls) == 1  # one friction key: derived once, by the runner
    stored = st.calibrations(st.open_dataset(url))
    assert len(stored) == 1 and stored[0] == real(sub.cases()[0])
    ds = st.open_dataset(url)
    assert "m/N" in ds.attrs["calibrations"]
    cases = [st.case_of(ds, i) for i in range(ds.sizes["case"])]
    res = runner.run_cases(cases, "spoint-t", settings={"window": WINDOW}, calibration={stored[0].key: stored[0]})
    assert len(calls) == 1 and (res["status"] == 1).all()
    np.testing.assert_array_equal(res["L_F2"], ds.L_F2.values)  # the stored tables give the stored results


def test_a_store_from_before_a_metric_is_upgraded_on_resume(monkeypatch, tmp_path):
    """A store written when a metric did not exist yet (here: F3_mean removed from it, as an older version
    would have made it) gets the variable on resume: NaN for its finished cases (kept, not recomputed, not
    damage for verify), values for the cases computed afterwards (an --extend)."""
    import shutil
    _patch(monkeypatch, _fake_kernel())
    head = SPEC.split("[[reference]]\nmodel = \"contact\"")[0]
    sub = parse_spec(head + "[run]\nduration = 0.05\nchunk = 2\n", "old.toml")
    url = str(tmp_path / "old.zarr")
    assert runner.run_sweep(sub, url, progress=None).done == 6
    for name in ("F3_mean", "sound_power_mode", "wheel_mode", "wheel_mode_frequency", "wheel_mode_nodal_diameters"):
        shutil.rmtree(Path(url) / name)
    st._commit(url)
    assert "F3_mean" not in st.open_dataset(url) and "wheel_mode" not in st.open_dataset(url).dims
    wider = parse_spec(head.replace("mu = [", "mu = [0.55, ") + "[run]\nduration = 0.05\nchunk = 2\n", "old.toml")
    summary = runner.run_sweep(wider, url, progress=None, extend=True)
    assert summary.ran > 0 and summary.pending == 0
    ds = st.open_dataset(url)
    first = ds.written_at.values < ds.F3_mean.attrs["added_at"]
    assert first.sum() == 6 and np.isnan(ds.F3_mean.values[first]).all()
    assert np.isfinite(ds.F3_mean.values[~first]).all() and ds.F3_mean.attrs["units"] == METRICS["F3_mean"][0]
    assert np.isnan(ds.sound_power_mode.values[first]).all() and (ds.sound_power_mode.values[~first] == 1e-6).all()
    assert ds.wheel_mode_frequency.attrs["units"] == "Hz" and ds.sizes["wheel_mode"] == 57
    assert st.verify(url).ok
    assert not st.missing_result(ds, "F3_mean")[ds.status.values == st.DONE].any()
    assert runner.run_sweep(wider, url, progress=None).ran == 0  # nothing recomputed


def test_a_batch_whose_cases_all_failed_writes_no_mode_arrays(monkeypatch, spec):
    """The kernel's per-mode array has no modes when every case of the call failed: the runner widens it to
    the store's wheel modes (NaN), so the chunk still writes."""
    def failing(cases, model="spoint", **kw):
        n = len(cases)
        out = {name: np.full(n, np.nan) for name in METRICS}
        out.update(status=np.full(n, 2, np.int8), reason=np.array(["x"] * n, dtype=object),
                   sound_power_mode=np.full((n, 0), np.nan), kernel_seconds=0.1)
        return out
    _patch(monkeypatch, failing)
    res = runner.run_cases(spec.cases()[:3], "spoint")
    assert res["sound_power_mode"].shape == (3, st.n_wheel_modes()) and np.isnan(res["sound_power_mode"]).all()
    assert (res["status"] == st.FAILED).all()


def test_a_dask_worker_gives_taichi_its_own_thread_count():
    """Issue 32: without --threads, a worker's Taichi takes the worker's nthreads, not every core."""
    from distributed import Client, LocalCluster
    assert runner._worker_threads(None) is None and runner._worker_threads(2) == 2
    with LocalCluster(n_workers=1, threads_per_worker=3, processes=False, dashboard_address=None) as lc, \
            Client(lc) as client:
        assert client.submit(runner._worker_threads, None).result() == 3
        assert client.submit(runner._worker_threads, 1).result() == 1


def test_a_store_from_before_a_case_field_is_upgraded_and_extended(monkeypatch, tmp_path):
    """A store made before the pad, damper and friction-law fields existed (their arrays removed, as an older
    version made it): the --extend adds them as coordinates holding the defaults its cases ran with, keeps
    its cases (same keys: unused options stay out of the key), and the new cases store their own values."""
    import json
    import shutil
    _patch(monkeypatch, _fake_kernel())
    head = SPEC.split("[[reference]]\nmodel = \"contact\"")[0]
    sub = parse_spec(head + "[run]\nduration = 0.05\nchunk = 2\n", "old.toml")
    url = str(tmp_path / "old.zarr")
    assert runner.run_sweep(sub, url, progress=None).done == 6
    new = ("pad_modulus", "pad_loss_factor", "wheel_damper_zeta", "wheel_damper_n_min", "wheel_damper_family",
           "friction_law", "mu_kinetic", "friction_velocity", "friction_memory", "friction_amplitude2",
           "friction_velocity2", "traction_curve")
    keys = st.values(st.open_dataset(url), "case_key").tolist()
    for name in new:
        shutil.rmtree(Path(url) / name)
    for meta in Path(url).glob("*/zarr.json"):  # the older store's coordinate lists
        d = json.loads(meta.read_text())
        if "coordinates" in d.get("attributes", {}):
            d["attributes"]["coordinates"] = " ".join(c for c in d["attributes"]["coordinates"].split() if c not in new)
            meta.write_text(json.dumps(d))
    st._commit(url)
    assert "wheel_damper_zeta" not in st.open_dataset(url).variables
    damped = parse_spec(head + "[[measure]]\nname = \"damper\"\nwheel_damper_zeta = 0.01\n"
                        "[run]\nduration = 0.05\nchunk = 2\n", "old.toml")
    summary = runner.run_sweep(damped, url, progress=None, extend=True)
    assert summary.ran == 4 and summary.pending == 0  # the measure on the 2 x 2 grid, not the old six again
    ds = st.open_dataset(url)
    assert st.values(ds, "case_key").tolist()[:6] == keys and "wheel_damper_zeta" in ds.coords
    z = st.values(ds, "wheel_damper_zeta")
    assert (z[:6] == 0.0).all() and (z[6:] == 0.01).all()
    assert (st.values(ds, "wheel_damper_family") == "all").all() and (st.values(ds, "pad_modulus") == 4.8e6).all()
    assert ds.wheel_damper_zeta.attrs["units"] == "1" and "added_at" in ds.wheel_damper_zeta.attrs
    assert st.verify(url).ok
    assert runner.run_sweep(damped, url, progress=None).ran == 0


def test_a_store_from_before_a_state_code_gets_its_flag_meanings(monkeypatch, tmp_path):
    """A store made before the stationary state existed (its ``state`` naming codes 0..4): on resume its
    attributes name every code of today's (kernels.squeal.state.STATE_NAMES), its values are untouched, it
    verifies, and nothing is recomputed."""
    import json
    from kernels.squeal.state import STATE_FLAGS, STATE_NAMES
    _patch(monkeypatch, _fake_kernel())
    head = SPEC.split("[[reference]]\nmodel = \"contact\"")[0]
    sub = parse_spec(head + "[run]\nduration = 0.05\nchunk = 2\n", "old.toml")
    url = str(tmp_path / "old.zarr")
    assert runner.run_sweep(sub, url, progress=None).done == 6
    before = st.open_dataset(url).state.values.copy()
    meta = Path(url) / "state" / "zarr.json"
    d = json.loads(meta.read_text())
    d["attributes"].update(flag_values=[0, 1, 2, 3, 4], flag_meanings=" ".join(STATE_NAMES[:5]))
    meta.write_text(json.dumps(d))
    st._commit(url)
    assert "stationary" not in st.open_dataset(url).state.attrs["flag_meanings"]
    assert runner.run_sweep(sub, url, progress=None).ran == 0
    ds = st.open_dataset(url)
    assert ds.state.attrs["flag_meanings"] == STATE_FLAGS["flag_meanings"]
    assert list(ds.state.attrs["flag_values"]) == STATE_FLAGS["flag_values"] == list(range(len(STATE_NAMES)))
    np.testing.assert_array_equal(ds.state.values, before)
    assert st.verify(url).ok
