"""Issue 17, inputs: every bad input refused before any work -- no kernel call, no store written --
with the file, key and value (or path) named; caps with an explicit override; relative store paths
made absolute; the cost of a case-by-case CONTACT run made visible; TLS to a remote scheduler."""

from __future__ import annotations

import os
import time
import warnings
from pathlib import Path

import numpy as np
import pytest

from kernels import simulate_batch, default_case
from kernels._validate import ExpensiveRunWarning, warn_expensive
from kernels.registry import CONTACT_MODELS
from services import cli, runner
from services import store as st
from sweeps import parse_spec
from test_reliability_lock import SPEC, fake  # noqa: F401  (fake is a fixture)


def _bad(spec_text, change):
    old, new = change
    assert old in spec_text
    return spec_text.replace(old, new)


BAD = [
    # (id, change to SPEC, fragments of the message) -- each once passed validation and failed late
    ("preload 1e300", ('model = "fastsim"', 'model = "fastsim"\npreload = 1e300'),
     ["[fixed] preload = 1e+300", "<= 1e+06"]),
    ("mu 0", ("mu = [0.3, 0.4]", "mu = [0.0]"), ["[axes] mu = 0.0", "must be > 0"]),
    ("duration 1e6", ("duration = 0.1", "duration = 1e6"), ["[run] duration = 1000000.0", "<= 60"]),
    ("steps over the cap", ("duration = 0.1", "duration = 40.0"),
     ["[run] duration = 40.0", "1111111 time steps", "max_steps = 1000000"]),
    ("axis of 1e8 values", ("gy = [-0.01, -0.02, -0.03]", "gy = {start = 0.0, stop = -0.05, num = 100000000}"),
     ["[axes] gy.num = 100000000", "max_cases = 100000"]),
    ("1e4 x 1e4 grid", ("mu = [0.3, 0.4]\ngy = [-0.01, -0.02, -0.03]",
                        "mu = {start = 0.3, stop = 0.6, num = 10000}\ngy = {start = 0.0, stop = -0.05, num = 10000}"),
     ["has 100000000 cases, more than [run] max_cases = 100000"]),
    ("string in a float field", ('model = "fastsim"', 'model = "fastsim"\npreload = "50e3"'),
     ["[fixed] preload = '50e3'", "finite number"]),
    ("speed in km/h too high", ('model = "fastsim"', 'model = "fastsim"\nspeed_kmh = 700'),
     ["[fixed] speed_kmh = 700.0", "Case.speed"]),
]


@pytest.mark.parametrize("change, fragments", [b[1:] for b in BAD], ids=[b[0] for b in BAD])
def test_bad_spec_refused_before_any_work(tmp_path, fake, capsys, change, fragments):  # noqa: F811
    spec = tmp_path / "bad.toml"
    spec.write_text(_bad(SPEC, change))
    store = tmp_path / "s.zarr"
    t0 = time.perf_counter()
    assert cli.main(["sweep", str(spec), "--store", str(store)]) == 2
    assert time.perf_counter() - t0 < 10.0  # no hang on a huge grid
    err = capsys.readouterr().err
    assert err.startswith(f"squeal sweep: error: {spec}: "), err
    for f in fragments:
        assert f in err, (f, err)
    assert fake == [] and not store.exists()


def test_caps_have_an_explicit_override():
    big = SPEC.replace("mu = [0.3, 0.4]", "mu = [0.3, 0.4, 0.5]")  # 9 cases
    with pytest.raises(ValueError, match=r"has 9 cases, more than \[run\] max_cases = 8; .* raise"):
        parse_spec(big.replace("chunk = 2", "chunk = 2\nmax_cases = 8"), "cap.toml")
    assert len(parse_spec(big.replace("chunk = 2", "chunk = 2\nmax_cases = 9"), "cap.toml").cases()) == 9
    refs = big + '\n[[reference]]\nmodel = "contact"\nmu = [0.4]\n'  # 9 + 3 cases
    with pytest.raises(ValueError, match=r"\[run\] max_cases = 10 is not allowed: .* 12 cases"):
        parse_spec(refs.replace("chunk = 2", "chunk = 2\nmax_cases = 10"), "cap.toml")
    long = SPEC.replace("duration = 0.1", "duration = 40.0")
    assert parse_spec(long.replace("chunk = 2", "chunk = 2\nmax_steps = 2000000"), "s.toml").cases()[0].n_steps \
        == 1111111


@pytest.mark.parametrize("kw, fragment", [
    (dict(mu="0.4"), "Case.mu = '0.4' is not allowed: must be a real number, not a string"),
    (dict(preload=np.True_), "Case.preload = np.True_ is not allowed: must be a real number, not a bool"),
    (dict(preload=1e300), "Case.preload = 1e+300 is not allowed: must be > 0 and <= 1e+06"),
    (dict(mu=0.0), "Case.mu = 0.0 is not allowed: must be > 0"),
    (dict(duration=1e6), "Case.duration = 1000000.0 is not allowed"),
    (dict(dx=0.05), "Case.dx = 0.05 is not allowed"),
    (dict(seed_impulse=6e4 * 3.6e-5), "Case.seed_impulse = 2.16 is not allowed"),
])
def test_case_refuses_strings_and_unphysical_values(kw, fragment):
    with pytest.raises(ValueError) as info:
        default_case(**kw)
    assert fragment in str(info.value)


@pytest.mark.parametrize("kind", ["store is a file", "store below a file", "store in a foreign folder",
                                  "store is another zarr group", "demo --out is a file",
                                  "report --out is a file", "nightly --out is a file"])
def test_paths_checked_before_the_kernels_run(tmp_path, fake, capsys, kind):  # noqa: F811
    """Was: `--store` at a file or `--out` at a file: a traceback after the kernels ran."""
    spec = tmp_path / "s.toml"
    spec.write_text(SPEC)
    f = tmp_path / "a-file"
    f.write_text("precious")
    store = str(tmp_path / "s.zarr")
    argv = {"store is a file": ["sweep", str(spec), "--store", str(f)],
            "store below a file": ["sweep", str(spec), "--store", str(f / "s.zarr")],
            "store in a foreign folder": ["sweep", str(spec), "--store", str(tmp_path)],
            "store is another zarr group": ["sweep", str(spec), "--store", store],
            "demo --out is a file": ["demo", "--store", store, "--out", str(f)],
            "report --out is a file": ["report", store, "--out", str(f)],
            "nightly --out is a file": ["nightly", "--baseline", store, "--out", str(f)]}[kind]
    if kind == "store is another zarr group":
        import zarr
        zarr.open_group(store, mode="w").attrs["x"] = 1
        zarr.consolidate_metadata(store)
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    want = {"store in a foreign folder": "is a folder holding other files",
            "store is another zarr group": "it is not a sweep store"}.get(kind, "is a file")
    assert want in err, err
    assert fake == [] and f.read_text() == "precious"


def test_relative_store_made_absolute(tmp_path, monkeypatch, fake):  # noqa: F811
    monkeypatch.chdir(tmp_path)
    s = runner.run_sweep(parse_spec(SPEC, "s.toml"), "rel.zarr", progress=None)
    assert s.store == str(tmp_path / "rel.zarr") and s.done == 6


def test_expensive_contact_run_is_announced(monkeypatch):
    """simulate_batch(cases, "contact") ran CONTACT for minutes without a word; now the estimate
    (kernels._validate.warn_expensive) is what it says first, before any step runs."""
    import kernels.squeal.simulate as sim

    def no_step(*a, **k):
        raise AssertionError("a CONTACT case started before the warning")

    monkeypatch.setattr(sim, "simulate", no_step)
    with warnings.catch_warnings():
        warnings.simplefilter("error", ExpensiveRunWarning)
        with pytest.raises(ExpensiveRunWarning, match="3 cases"):
            simulate_batch([default_case(model="contact")] * 3, "contact")
    cases = [default_case(model="contact", duration=0.5)] * 3  # 3 x 13 889 steps at ~5 ms
    with pytest.warns(ExpensiveRunWarning, match=r"3 cases, 41667 time steps .* about 3 min"):
        est = warn_expensive(cases, "contact")
    assert est == pytest.approx(41667 * CONTACT_MODELS["contact"].step_seconds)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert warn_expensive([default_case(model="contact", duration=0.05)], "contact") < 60
        assert warn_expensive(cases, "spoint") is None  # the Taichi batch models are fast


# ------------------------------------------------------------------------- remote scheduler ----

def test_scheduler_with_tls(tmp_path, fake):  # noqa: F811
    """--scheduler over TLS: dask's Security (client certificates) reaches the cluster; without it the
    connection is refused with a clear message."""
    pytest.importorskip("cryptography")
    from distributed import LocalCluster
    from distributed.security import Security

    from services.cluster import security
    sec = Security.temporary()
    pem = {}
    for name in ("tls_ca_file", "tls_client_cert", "tls_client_key"):
        pem[name] = tmp_path / f"{name}.pem"
        pem[name].write_text(getattr(sec, name))
    cli_sec = security(str(pem["tls_ca_file"]), str(pem["tls_client_cert"]), str(pem["tls_client_key"]))
    assert cli_sec.require_encryption and cli_sec.tls_ca_file == str(pem["tls_ca_file"])
    with pytest.raises(ValueError, match="--tls-key .* no such file"):
        security(str(pem["tls_ca_file"]), str(pem["tls_client_cert"]), str(tmp_path / "none.pem"))
    with pytest.raises(ValueError, match="go together"):
        security(None, str(pem["tls_client_cert"]))
    with LocalCluster(n_workers=1, processes=False, threads_per_worker=1, protocol="tls://", host="127.0.0.1",
                      security=sec, dashboard_address=None) as cluster:
        addr = cluster.scheduler_address
        assert addr.startswith("tls://")
        s = runner.run_sweep(parse_spec(SPEC, "s.toml"), str(tmp_path / "tls.zarr"), scheduler=addr,
                             security=cli_sec, progress=None)
        assert (s.done, s.pending) == (6, 0)
        import dask
        before = dask.config.get("scheduler", None)
        with pytest.raises(ValueError, match="cannot connect to a dask scheduler there"):
            runner.run_sweep(parse_spec(SPEC, "s.toml"), str(tmp_path / "plain.zarr"), scheduler=addr,
                             progress=None)
        # the failed Client does not stay dask's default scheduler (it did: every later compute failed)
        assert dask.config.get("scheduler", None) == before


@pytest.mark.slow
def test_store_the_workers_cannot_see_is_refused(tmp_path, fake):  # noqa: F811
    """Was: workers in another folder wrote nowhere, all cases 'failed', exit 0. A store URL the
    workers do not reach (here: memory://, private to each process) is refused before any work."""
    import subprocess
    import sys

    from distributed import Client
    from test_runner import _env, _free_port, _stop
    port = _free_port()
    addr = f"tcp://127.0.0.1:{port}"
    other = tmp_path / "elsewhere"
    other.mkdir()
    preload = tmp_path / "fake_kernel.py"  # the worker computes known values too
    preload.write_text("from test_runner import _fake_kernel\nimport kernels, kernels.batch.simulate as kb\n"
                       "kernels.simulate_batch = kb.simulate_batch = _fake_kernel()\n")
    env = _env()
    env["PYTHONPATH"] = f"{Path(__file__).parent}{os.pathsep}{env['PYTHONPATH']}"
    procs = [subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_scheduler", "--host", "127.0.0.1",
                               "--port", str(port), "--no-dashboard"], env=env, cwd=other,
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    try:
        procs.append(subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_worker", addr, "--nthreads",
                                       "1", "--no-dashboard", "--memory-limit", "0", "--preload", str(preload)],
                                      env=env, cwd=other, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        with Client(addr, timeout="60s") as c:
            c.wait_for_workers(1, timeout=120)
        with pytest.raises(ValueError, match=r"the dask workers \['tcp://.*'\] do not see this store"):
            runner.run_sweep(parse_spec(SPEC, "s.toml"), "memory://private/s.zarr", scheduler=addr,
                             progress=None)
        assert fake == []
        # a relative path is made absolute, so the worker started in another folder writes the same store
        rel = Path("rel-dist.zarr")
        cwd = Path.cwd()
        try:
            os.chdir(tmp_path)
            s = runner.run_sweep(parse_spec(SPEC, "s.toml"), str(rel), scheduler=addr, progress=None)
        finally:
            os.chdir(cwd)
        assert s.store == str(tmp_path / rel) and (s.done, s.failed) == (6, 0)
        assert not (other / rel).exists() and st.verify(s.store).ok
    finally:
        _stop(procs[1:])
        _stop(procs[:1])
