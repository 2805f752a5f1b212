"""Issue 31, the last integrity gaps of the store and the CLI (items 1, 4-10; item 2 in test_export.py,
the kill-point matrix in test_integrity_killpoints.py). Kernels and friction curves are replaced by known
values (test_runner's fake, killpoints.fake_curve): the store logic is under test, not the physics."""

from __future__ import annotations

import errno
import json
import os
import shutil
import signal
import subprocess
import sys
import textwrap
import time
import warnings
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from killpoints import fake_curve
from services import cli
from services import store as st
from test_reliability_lock import SPEC, _env, _spec_file, fake  # noqa: F401  (fake is a fixture)

ROOT = Path(__file__).resolve().parents[1]
FRICTION_SPEC = SPEC.replace('model = "fastsim"', 'model = "spoint"\nrail_model = "beam"')


@pytest.fixture
def curves(monkeypatch, fake):  # noqa: F811
    """Known friction curves instead of CONTACT's (and no Green's functions computed)."""
    from services import runner
    monkeypatch.setattr(runner, "task_friction_curve", fake_curve)
    monkeypatch.setattr(runner, "_prepare_dynamics", lambda *a, **k: None)
    return fake


def _sweep(tmp_path, text=SPEC, *extra):
    url = str(tmp_path / "s.zarr")
    assert cli.main(["sweep", _spec_file(tmp_path, text), "--store", url, "--quiet", *extra]) == 0
    return url


# ------------------------------------------------------------------ item 1: extend growing friction

def test_extend_rerun_after_friction_arrays_grew_commits_a_readable_store(tmp_path):
    """Item 1: killed after --extend had resized friction_s/friction_mu (not yet the `curve` coordinate),
    the rerun read the old size from the grown array, skipped the coordinate and committed a store no
    reader could open, while verify said "no damage"."""
    from killpoints import Curve
    from sweeps import parse_spec
    from test_store import SPEC as STORE_SPEC
    import zarr
    spec = parse_spec(STORE_SPEC, "s.toml")
    bigger = parse_spec(STORE_SPEC.replace("mu = [0.3, 0.4, 0.5]", "mu = [0.3, 0.4, 0.5, 0.6]"), "b.toml")
    url = str(tmp_path / "s.zarr")
    n0 = len(spec.cases())
    st.create(url, spec.cases(), spec, friction=([Curve(0.3, 5)], np.zeros(n0, int)))
    index = np.r_[np.zeros(n0, int), np.ones(5, int)]
    fr = ([Curve(0.3, 5), Curve(0.6, 7)], index)
    g = zarr.open_group(url, mode="r+", use_consolidated=False)
    for name in ("friction_s", "friction_mu"):  # where the kill left it: these two grown, nothing else
        g[name].resize((2, 7))
    assert st.verify(url).ok
    assert st.extend(url, bigger.cases(), bigger, friction=fr) == 5  # the documented rerun
    ds = xr.open_zarr(url).load()  # was: "conflicting sizes for dimension 'curve'"
    assert ds.sizes["curve"] == 2 and ds.sizes["curve_point"] == 7
    np.testing.assert_array_equal(ds.friction_coulomb_mu.values, [0.3, 0.6])
    assert st.verify(url).ok


def test_verify_and_commit_refuse_conflicting_dimension_sizes(tmp_path):
    """A store committed with arrays of different sizes along one dimension (what item 1's rerun left)
    is damage for verify, and a commit refuses to publish such arrays (the last commit stands)."""
    from killpoints import Curve
    from sweeps import parse_spec
    from test_store import SPEC as STORE_SPEC
    import zarr
    spec = parse_spec(STORE_SPEC, "s.toml")
    url = str(tmp_path / "s.zarr")
    st.create(url, spec.cases(), spec, friction=([Curve(0.3, 5)], np.zeros(len(spec.cases()), int)))
    g = zarr.open_group(url, mode="r+", use_consolidated=False)
    g["friction_s"].resize((2, 5))
    with pytest.raises(st.StoreDamaged, match=r"curve: 1 in curve, friction_coulomb_mu.*; 2 in friction_s"):
        st._commit(url)
    doc = json.loads((Path(url) / "zarr.json").read_text())  # as item 1's rerun committed it
    doc["consolidated_metadata"]["metadata"]["friction_s"]["shape"] = [2, 5]
    (Path(url) / "zarr.json").write_text(json.dumps(doc))
    ver = st.verify(url)
    assert any("disagree on the size of dimension curve" in str(d) for d in ver.damage), ver.damage
    assert not all(d.repairable for d in ver.damage)


# ------------------------------------------------------------------ item 4: friction arrays verified

def test_lost_friction_chunk_is_found_named_and_derived_again(tmp_path, curves, capsys):
    """Item 4: a deleted friction_mu chunk gave "no damage", then resume and report failed with
    "FrictionCurve.s has 0 nodes" naming no file. Now verify names it, readers name it, and the resume
    derives the curves again (equal to the lost ones) without recomputing any case."""
    url = _sweep(tmp_path, FRICTION_SPEC)
    before = xr.open_zarr(url).load()
    n_calls = len(curves)
    (Path(url) / "friction_mu" / "c" / "0" / "0").unlink()
    ver = st.verify(url)
    assert [d.variable for d in ver.damage] == ["friction_mu"], ver.damage
    assert "friction curves [0, 1] (used by cases 0..5) have lost their nodes" in str(ver.damage[0])
    assert "friction_mu/c/0/0" in str(ver.damage[0])
    assert cli.main(["verify", url]) == 1
    with pytest.raises(st.StoreDamaged, match="friction_mu: friction curves"):
        st.open_dataset(url)
    capsys.readouterr()
    assert cli.main(["sweep", _spec_file(tmp_path, FRICTION_SPEC), "--store", url, "--quiet"]) == 0
    assert "friction curves [0, 1] derived again" in capsys.readouterr().err
    after = xr.open_zarr(url).load()
    xr.testing.assert_identical(after, before)  # the same curves, no case recomputed
    assert len(curves) == n_calls and st.verify(url).ok


# ------------------------------------------------------------------ item 5: lost values named

def test_lost_result_values_are_named_by_every_reader(tmp_path, fake, capsys):  # noqa: F811
    """Item 5: a deleted L_F2 chunk gave a report (exit 0) listing the cases as done with blank values.
    Now open_dataset, open_grid, show and report name the variable, cases and file."""
    url = _sweep(tmp_path)
    (Path(url) / "L_F2" / "c" / "1").unlink()
    want = r"L_F2 cases 2\.\.3: cases marked done have no value \(NaN\): a lost chunk \[L_F2/c/1\]"
    for read in (st.open_dataset, st.open_grid):
        with pytest.raises(st.StoreDamaged, match=want):
            read(url)
    capsys.readouterr()
    assert cli.main(["show", url, "--case", "0"]) == 2
    assert "L_F2 cases 2..3" in capsys.readouterr().err
    assert cli.main(["report", url, "--out", str(tmp_path / "r")]) == 2
    assert "L_F2 cases 2..3" in capsys.readouterr().err and not (tmp_path / "r" / "index.html").exists()
    assert cli.main(["status", url]) == 0
    out = capsys.readouterr().out
    assert "damaged    2 done cases have lost results (cases [2, 3])" in out
    assert "damaged    L_F2 cases 2..3" in out


def test_lost_parameter_chunk_is_damage_in_status(tmp_path, fake, capsys):  # noqa: F811
    """Item 5: `status` said "6 done" for a deleted `mu` chunk. Now it names it, and that it cannot be
    recomputed; a resume refuses, naming the file."""
    url = _sweep(tmp_path)
    (Path(url) / "mu" / "c" / "0").unlink()  # a coordinate is one chunk
    assert cli.main(["status", url]) == 0
    out = capsys.readouterr().out
    assert "damaged    mu cases 0..5: case parameter has no value: a lost chunk [mu/c/0]" in out
    assert "cannot be recomputed" in out
    assert cli.main(["sweep", _spec_file(tmp_path, SPEC), "--store", url, "--quiet"]) == 2
    assert "mu" in capsys.readouterr().err


def test_removed_array_folder_is_restored_by_the_resume(tmp_path, fake, capsys):  # noqa: F811
    """Item 5: `rm -r` of a whole array folder crashed the resume (FileNotFoundError). Now its zarr.json
    is restored from the commit and its cases recomputed."""
    url = _sweep(tmp_path)
    before = xr.open_zarr(url).load()
    shutil.rmtree(Path(url) / "tonality")
    n_calls = len(fake)
    assert cli.main(["sweep", _spec_file(tmp_path, SPEC), "--store", url, "--quiet"]) == 0
    after = xr.open_zarr(url).load()
    for name in ("tonality", "L_F2", "status"):
        np.testing.assert_array_equal(after[name].values, before[name].values, err_msg=name)
    assert sum(fake[n_calls:]) == 6 and st.verify(url).ok  # every case of the lost array, once


# ------------------------------------------------------------------ item 6: disk full

def _disk_full_at(monkeypatch, k):
    """The k-th object write (and every later one) fails as a full disk does."""
    import zarr.storage._local as local
    real, count = local._put, [0]

    def put(*a, **kw):
        count[0] += 1
        if count[0] >= k:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real(*a, **kw)
    monkeypatch.setattr(local, "_put", put)
    return count


def test_disk_full_during_creation_and_mid_sweep(tmp_path, fake, monkeypatch, capsys):  # noqa: F811
    """Item 6: a full disk during creation was reported as "'L_F2' is not a variable of store", mid-sweep
    as a raw OSError traceback with exit 1 (verify's code for damage). Now: exit 4, the store and what
    was being written named, nothing half-made committed; the rerun after freeing space completes."""
    spec = _spec_file(tmp_path, SPEC)
    url = str(tmp_path / "s.zarr")
    count = _disk_full_at(monkeypatch, 10)
    assert cli.main(["sweep", spec, "--store", url, "--quiet"]) == 4
    err = capsys.readouterr().err
    assert f"store {url!r}: creating it failed: No space left on device (errno 28)" in err, err
    assert "not a variable" not in err and st.state(url) == "incomplete"
    monkeypatch.undo()
    _patch_fake(monkeypatch, fake)
    count = [0]
    creation = _writes_of(monkeypatch, count)
    assert cli.main(["sweep", spec, "--store", str(tmp_path / "probe.zarr"), "--quiet"]) == 0
    n_create, n_all = creation[0], count[0]
    monkeypatch.undo()
    _patch_fake(monkeypatch, fake)
    shutil.rmtree(url)
    _disk_full_at(monkeypatch, n_create + (n_all - n_create) // 2)  # half-way through the chunk writes
    assert cli.main(["sweep", spec, "--store", url, "--quiet"]) == 4
    err = capsys.readouterr().err
    assert "failed: No space left on device (errno 28)" in err and "writing the results of cases" in err
    assert "Traceback" not in err
    done = xr.open_zarr(url).status.values
    assert 0 < np.count_nonzero(done == st.DONE) < 6  # the chunks written before are kept
    monkeypatch.undo()
    _patch_fake(monkeypatch, fake)
    assert cli.main(["sweep", spec, "--store", url, "--quiet"]) == 0
    assert (xr.open_zarr(url).status.values == st.DONE).all() and st.verify(url).ok


def _patch_fake(monkeypatch, fake_calls):
    from test_runner import _fake_kernel, _patch
    kernel = _fake_kernel()
    _patch(monkeypatch, lambda cases, model="spoint", **kw: fake_calls.append(len(cases)) or kernel(cases, model, **kw))


def _writes_of(monkeypatch, count):
    """Count object writes; the returned list gets the count at the end of the store's creation."""
    import zarr.storage._local as local
    real_put, real_create, at = local._put, st.create, [0]

    def put(*a, **kw):
        count[0] += 1
        return real_put(*a, **kw)

    def create(*a, **kw):
        out = real_create(*a, **kw)
        at[0] = count[0]
        return out
    monkeypatch.setattr(local, "_put", put)
    monkeypatch.setattr(st, "create", create)
    return at


# ------------------------------------------------------------------ item 7: SIGTERM

TERM_CHILD = textwrap.dedent("""
    import sys, time
    from test_runner import _fake_kernel
    import kernels, kernels.batch.simulate as kb
    from services import cli, store as st
    fake, log = _fake_kernel(), sys.argv[1]

    def slow_kernel(cases, model="spoint", **kw):
        time.sleep(0.3)
        out = fake(cases, model, **kw)
        with open(log, "a") as f:
            f.write(f"{len(cases)}\\n")
        return out
    kernels.simulate_batch = kb.simulate_batch = slow_kernel
    real_write = st.write_chunk

    def slow_write(*a, **k):  # slower than the kernel: the writer's queue is full when SIGTERM comes
        time.sleep(0.6)
        return real_write(*a, **k)
    st.write_chunk = slow_write
    sys.exit(cli.main(sys.argv[2:]))
""")


def test_sigterm_is_handled_like_ctrl_c(tmp_path, fake):  # noqa: F811
    """Item 7: SIGTERM gave no message, exit 143, the lock left and up to two queued chunk writes lost.
    Now: a message, the queued writes flushed, the lock released, exit 143; the rerun completes."""
    text = SPEC.replace("mu = [0.3, 0.4]", "mu = [0.3, 0.4, 0.5, 0.6]").replace("chunk = 2", "chunk = 1")
    spec, url, log = _spec_file(tmp_path, text), str(tmp_path / "s.zarr"), tmp_path / "computed.txt"
    p = subprocess.Popen([sys.executable, "-c", TERM_CHILD, str(log), "sweep", spec, "--store", url, "--quiet"],
                         env=_env(), cwd=ROOT / "tests", stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    t0 = time.time()
    while (not log.exists() or len(log.read_text().split()) < 4) and time.time() - t0 < 120:
        time.sleep(0.05)
    p.send_signal(signal.SIGTERM)
    out, err = p.communicate(timeout=120)
    assert p.returncode == 143, err[-3000:]
    assert "squeal sweep: terminated (SIGTERM)" in err and "Traceback" not in err
    assert not (Path(url) / st.LOCK_NAME).exists()
    computed = sum(int(x) for x in log.read_text().split())
    done = int(np.count_nonzero(xr.open_zarr(url).status.values == st.DONE))
    assert 0 < computed < 12
    assert done >= computed - 1, (done, computed)  # the queued writes flushed (at most the chunk in flight lost)
    assert cli.main(["sweep", spec, "--store", url, "--quiet"]) in (0,)  # the rerun (fake kernels here)


# ------------------------------------------------------------------ item 8: derived sizes at spec time

def test_contact_grid_and_default_dependent_values_are_checked_at_spec_time():
    """Item 8: dx = 1e-6 (short duration) passed the spec checks and failed after the friction phase with
    "Grid.nx = 12116 ..." naming no file or key; preload = 1e-3 was reported as "seed_force = None"."""
    from sweeps import parse_spec
    base = '[sweep]\nname = "t"\n[axes]\nmu = [0.4]\n[fixed]\n{fixed}\n[run]\nduration = {duration}\n'
    with pytest.raises(ValueError, match=r"t\.toml: \[fixed\] dx = 1e-06 is not allowed .*CONTACT grid .* "
                                         r"12\d\d\d x \d+ elements.* more than the 4096 a side"):
        # (a seed impulse for that step: the default's 100 N at dx 0.5 mm would be a 50 kN force at 1 um)
        parse_spec(base.format(fixed="dx = 1e-6\nseed_impulse = 1e-6", duration=0.001), "t.toml").cases()
    with pytest.raises(ValueError, match=r"\[fixed\] preload = 0\.001 is not allowed .*default seed_impulse = "
                                         r"0\.0036 \(not set in the spec\)"):
        parse_spec(base.format(fixed="preload = 1e-3", duration=0.1), "t.toml").cases()
    parse_spec(base.format(fixed='dx = 1e-6\nseed_impulse = 1e-6\nmodel = "fastsim"', duration=0.001),
               "t.toml").cases()  # no grid


# ------------------------------------------------------------------ item 9: shipped data hashed

@pytest.fixture
def data_copy(tmp_path, monkeypatch):
    """kernels/data copied to a temporary folder the checks look at (the shipped files stay untouched)."""
    from kernels import shipped
    d = tmp_path / "data"
    shutil.copytree(shipped.DATA_DIR, d)
    monkeypatch.setattr(shipped, "DATA_DIR", d.resolve())
    monkeypatch.setattr(shipped, "MANIFEST", d.resolve() / "MANIFEST.json")
    shipped._check.cache_clear()
    yield d
    shipped._check.cache_clear()


def test_shipped_data_files_match_their_manifest():
    from kernels import shipped
    names = {p.name for p in shipped.DATA_DIR.iterdir() if p.suffix in (".npz", ".csv")}
    assert names == set(shipped.manifest())  # every shipped file is listed ...
    assert len(shipped.check_all()) == len(names)  # ... and matches its hash


def test_truncated_or_altered_shipped_file_is_refused_before_the_store(tmp_path, data_copy, fake, capsys):  # noqa: F811
    """Item 9: a truncated kernels/data file gave a BadZipFile traceback after the store was created; an
    altered one would have been used silently. Now both are named on load, and a sweep refuses first."""
    from kernels import shipped
    p = data_copy / "wheel_c20_modes.npz"
    raw = p.read_bytes()
    p.write_bytes(raw[: len(raw) // 2])
    with pytest.raises(shipped.ShippedDataError, match=r"wheel_c20_modes\.npz is damaged: \d+ bytes, its "
                                                        r"manifest .* says \d+ \(truncated or altered\)"):
        shipped.checked(p)
    url = tmp_path / "s.zarr"
    assert cli.main(["sweep", _spec_file(tmp_path, SPEC), "--store", str(url), "--quiet"]) == 2
    assert "wheel_c20_modes.npz is damaged" in capsys.readouterr().err
    assert not (url / "zarr.json").exists() and fake == []
    altered = bytearray(raw)
    altered[len(raw) // 2] ^= 0xFF
    p.write_bytes(bytes(altered))
    with pytest.raises(shipped.ShippedDataError, match="its SHA-256 .* differs from its manifest's"):
        shipped.checked(p)
    p.write_bytes(raw)
    assert shipped.checked(p) == p


# ------------------------------------------------------------------ item 10: tcp:// schedulers

def test_plain_tcp_scheduler_beyond_loopback_is_warned_about():
    """Item 10: --scheduler tcp:// to another host was accepted without a word though dask sends pickles;
    the hint suggested a bare `dask scheduler` (listening on every interface)."""
    from services import cluster
    with pytest.warns(cluster.InsecureSchedulerWarning, match="plain tcp:// beyond this machine.*tls://"):
        cluster.check_scheduler("tcp://10.0.0.5:8786")
    with pytest.warns(cluster.InsecureSchedulerWarning):
        cluster.check_scheduler("10.0.0.5:8786")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for addr in ("tcp://127.0.0.1:8786", "tcp://localhost:8786", "tcp://[::1]:8786", "tls://10.0.0.5:8786"):
            cluster.check_scheduler(addr)
    assert "dask scheduler --host 127.0.0.1" in cluster.SAFE_SCHEDULER_HINT
    assert "`dask scheduler`" not in cluster.SAFE_SCHEDULER_HINT.replace("a bare `dask scheduler`", "")
