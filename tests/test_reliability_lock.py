"""Issue 17, concurrent writers: one writer per store (services.lock), a second one refused with a
clear message before it computes anything; a lock left by a killed writer taken over; the remote
lease. Also the sweep-level kills (the CLI killed at its commit). The kernels are replaced by known
values (test_runner's fake): the store logic is under test, not the physics."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from services import cli, lock
from services import store as st
from test_runner import _fake_kernel, _patch

ROOT = Path(__file__).resolve().parents[1]
SPEC = """
[sweep]
name = "lock-test"

[axes]
mu = [0.3, 0.4]
gy = [-0.01, -0.02, -0.03]

[fixed]
model = "fastsim"

[run]
duration = 0.1
chunk = 2
"""
BIGGER = SPEC.replace("mu = [0.3, 0.4]", "mu = [0.3, 0.4, 0.5]")


def _env():
    return {**os.environ, "PYTHONPATH": f"{ROOT}{os.pathsep}{ROOT / 'tests'}{os.pathsep}"
            f"{os.environ.get('PYTHONPATH', '')}", "TI_SKIP_VERSION_CHECK": "ON"}


@pytest.fixture
def holder():
    """Start a process that holds the lock of a store, as a running sweep does; yields start(url)."""
    procs = []

    def start(url):
        code = ("import sys, time; from services import lock; l = lock.acquire(sys.argv[1]); "
                "print('HELD', flush=True); time.sleep(300)")
        p = subprocess.Popen([sys.executable, "-c", code, url], env=_env(), cwd=ROOT, stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True)
        procs.append(p)
        assert p.stdout.readline().strip() == "HELD", p.stderr.read()
        return p

    yield start
    for p in procs:
        if p.poll() is None:
            p.kill()
            p.wait()


@pytest.fixture
def fake(monkeypatch):
    calls = []
    kernel = _fake_kernel()

    def counted(cases, model="spoint", **kw):
        calls.append(len(cases))
        return kernel(cases, model, **kw)
    _patch(monkeypatch, counted)
    return calls


def _spec_file(tmp_path, text, name="s.toml"):
    p = tmp_path / name
    p.write_text(text)
    return str(p)


def _snapshot(path):
    return {p: (p.read_bytes(), p.stat().st_mtime_ns) for p in sorted(Path(path).rglob("*")) if p.is_file()}


def test_second_writer_is_refused_then_takes_over_a_dead_writers_lock(tmp_path, holder, fake, capsys):
    """Was: two resumes of one store both ran all pending cases. Now the second is refused (exit 3)
    naming the writer, and once that writer is killed (-9) the lock it left is taken over."""
    spec = _spec_file(tmp_path, SPEC)
    url = str(tmp_path / "s.zarr")
    assert cli.main(["sweep", spec, "--store", url, "--quiet"]) == 0
    import zarr
    g = zarr.open_group(url, mode="r+", use_consolidated=False)
    g["status"][:] = np.zeros(6, np.int8)  # all pending again: a resume has work to do
    p = holder(url)
    before, n_calls = _snapshot(url), len(fake)
    capsys.readouterr()
    assert cli.main(["sweep", spec, "--store", url, "--quiet"]) == 3
    err = capsys.readouterr().err
    assert f"is being written by pid {p.pid} on host" in err and "one writer per store" in err
    assert len(fake) == n_calls and _snapshot(url) == before  # nothing computed, nothing written
    os.kill(p.pid, signal.SIGKILL)
    p.wait()
    assert cli.main(["sweep", spec, "--store", url, "--quiet"]) == 0
    err = capsys.readouterr().err
    assert f"took over the lock of {url} left by pid {p.pid}" in err
    assert (xr.open_zarr(url).status.values == st.DONE).all()


def test_two_fresh_sweeps_the_loser_is_refused_before_computing(tmp_path, holder, fake, capsys):
    """Was: the loser died with a FileExistsError after computing, having written a chunk into the
    winner's store. Now it is refused before anything runs and leaves no trace."""
    url = str(tmp_path / "new.zarr")
    holder(url)  # the winner has started: it holds the lock of the store it is creating
    assert cli.main(["sweep", _spec_file(tmp_path, SPEC), "--store", url]) == 3
    assert "is being written by" in capsys.readouterr().err
    assert fake == [] and not (Path(url) / "zarr.json").exists()


def test_two_extends_at_once_cannot_duplicate_cases(tmp_path, holder, fake, capsys):
    """Was: two --extend at once left 60 entries with 40 keys, all 'done'. Now the second is refused."""
    url = str(tmp_path / "s.zarr")
    assert cli.main(["sweep", _spec_file(tmp_path, SPEC), "--store", url, "--quiet"]) == 0
    holder(url)
    before = _snapshot(url)
    assert cli.main(["sweep", _spec_file(tmp_path, BIGGER, "b.toml"), "--store", url, "--extend"]) == 3
    assert _snapshot(url) == before
    assert st.verify(url).ok


def test_export_never_overwrites_a_store_being_written(tmp_path, holder, fake):
    src, dst = str(tmp_path / "a.zarr"), str(tmp_path / "b.zarr")
    spec = _spec_file(tmp_path, SPEC)
    assert cli.main(["sweep", spec, "--store", src, "--quiet"]) == 0
    assert cli.main(["sweep", spec, "--store", dst, "--quiet"]) == 0
    holder(dst)
    from services import export as ex
    with pytest.raises(ValueError, match="cannot be overwritten now: store .* is being written by pid"):
        ex.export(src, dst, overwrite=True)


def test_lease_lock_of_an_object_store(monkeypatch):
    """The remote lock (memory:// stands for s3://): refused while its lease is fresh, taken over when
    stale, and a holder whose lease was taken stops writing."""
    import fsspec
    monkeypatch.setattr(lock, "SETTLE_S", 0.05)
    url = "memory://lease-test/s.zarr"
    fs = fsspec.filesystem("memory")
    a = lock.acquire(url)
    with pytest.raises(lock.StoreLocked, match=rf"being written by pid {os.getpid()} on host"):
        lock.acquire(url)
    a.release()
    assert not fs.exists("/lease-test/s.zarr/.squeal-lock.json")
    stale = {"token": "dead", "host": "gone", "pid": 1, "started": 0.0, "heartbeat": time.time() - 1000,
             "lease_s": 120.0, "command": "squeal sweep"}
    fs.pipe_file("/lease-test/s.zarr/.squeal-lock.json", __import__("json").dumps(stale).encode())
    b = lock.acquire(url)
    assert b.taken_over["token"] == "dead"
    b.release()
    c = lock.acquire(url, lease_s=0.4)  # heartbeat every 0.1 s
    fs.pipe_file("/lease-test/s.zarr/.squeal-lock.json",
                 __import__("json").dumps({**stale, "token": "thief", "heartbeat": time.time()}).encode())
    time.sleep(0.5)
    with pytest.raises(lock.StoreLocked, match="lost its writer lock"):
        c.check()
    c.release()
    assert fs.exists("/lease-test/s.zarr/.squeal-lock.json")  # the thief's lock is left alone


# --------------------------------------------------------- the sweep killed at its commits ----

CHILD = textwrap.dedent("""
    import os, signal, sys
    from test_runner import _fake_kernel
    import kernels, kernels.batch.simulate as kb
    from services import cli, store as st
    kernels.simulate_batch = kb.simulate_batch = _fake_kernel()
    real = st.urls._put_atomic

    def commit(*a, **k):  # the first commit of this process: the creation's, or the extension's
        os.kill(os.getpid(), signal.SIGKILL)
    st.urls._put_atomic = commit
    sys.exit(cli.main(sys.argv[1:]))
""")


def _killed_child(*argv):
    r = subprocess.run([sys.executable, "-c", CHILD, *argv], env=_env(), cwd=ROOT, capture_output=True,
                       text=True, timeout=180)
    assert r.returncode == -signal.SIGKILL, r.stderr[-3000:]


def test_sweep_killed_before_its_commits_recovers(tmp_path, fake, capsys):
    """`squeal sweep` killed -9 just before the store's commit, then during `--extend` just before the
    extension's: status answers clearly each time, and the next run completes the store."""
    spec, bigger = _spec_file(tmp_path, SPEC), _spec_file(tmp_path, BIGGER, "b.toml")
    url = str(tmp_path / "s.zarr")
    _killed_child("sweep", spec, "--store", url, "--quiet")
    assert cli.main(["status", url]) == 2
    assert "is incomplete: its creation was interrupted" in capsys.readouterr().err
    assert cli.main(["sweep", spec, "--store", url, "--quiet"]) == 0
    done = xr.open_zarr(url).load()
    assert (done.status.values == st.DONE).all() and done.sizes["case"] == 6
    _killed_child("sweep", bigger, "--store", url, "--extend", "--quiet")
    assert cli.main(["status", url]) == 0
    assert "cases      6: 6 done" in capsys.readouterr().out
    xr.testing.assert_identical(xr.open_zarr(url).load(), done)
    assert cli.main(["sweep", bigger, "--store", url, "--extend", "--quiet"]) == 0
    ds = xr.open_zarr(url).load()
    assert ds.sizes["case"] == 9 and len(set(ds.case_key.values.tolist())) == 9
    assert (ds.status.values == st.DONE).all()
    np.testing.assert_array_equal(ds.written_at.values[:6], done.written_at.values)  # not recomputed
    assert st.verify(url).ok
