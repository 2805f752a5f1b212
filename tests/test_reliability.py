"""Issue 17, store integrity: kills at chosen stages of creation and extension, damaged chunks and
metadata, and what every reader and the resume make of them.

The kills are real ``SIGKILL``s of a child process, placed by counting the child's object writes
(zarr's local store writes every chunk and metadata file through one function; the commit through
``services.store.urls._put_atomic``): "kill before write N" for N across the whole creation or extension.
No kernels run here (known values are written), so every stored number can be checked exactly.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from kernels.params import case_key
from kernels.squeal.metrics import METRICS
from services import cli
from services import store as st
from sweeps import parse_spec
from test_store import SPEC, _results

ROOT = Path(__file__).resolve().parents[1]
BIGGER = SPEC.replace("mu = [0.3, 0.4, 0.5]", "mu = [0.3, 0.4, 0.5, 0.6]")

# the child: kill itself (SIGKILL) just before its N-th object write, then create or extend a store
CHILD = textwrap.dedent("""
    import os, signal, sys
    import zarr.storage._local as local
    from services import store as st
    from sweeps import parse_spec
    n_kill, action, url, spec_path = int(sys.argv[1]), sys.argv[2], sys.argv[3], sys.argv[4]
    count = [0]

    def counted(fn):
        def wrapper(*a, **k):
            count[0] += 1
            if count[0] == n_kill:
                os.kill(os.getpid(), signal.SIGKILL)
            return fn(*a, **k)
        return wrapper

    local._put = counted(local._put)
    st.urls._put_atomic = counted(st.urls._put_atomic)
    spec = parse_spec(open(spec_path).read(), spec_path)
    if action == "create":
        st.create(url, spec.cases(), spec)
    else:
        st.extend(url, spec.cases(), spec)
    print("WRITES", count[0])
""")


def _child(tmp_path, n_kill, action, url, text):
    spec_path = tmp_path / f"{action}.toml"
    spec_path.write_text(text)
    env = {**os.environ, "PYTHONPATH": f"{ROOT}{os.pathsep}{os.environ.get('PYTHONPATH', '')}"}
    return subprocess.run([sys.executable, "-c", CHILD, str(n_kill), action, url, str(spec_path)],
                          env=env, cwd=ROOT, capture_output=True, text=True, timeout=120)


def _write_all(url, n, chunk, tail=7):
    for s in st.chunk_slices(n, chunk):
        st.write_chunk(url, s, _results(np.arange(s.start, s.stop), tail))


def _plain(url):
    """What a colleague with xarray alone sees."""
    return xr.open_zarr(url).load()


@pytest.fixture(scope="module")
def writes(tmp_path_factory):
    """Object writes of an uninterrupted creation and extension (where the kills are placed)."""
    tmp = tmp_path_factory.mktemp("count")
    url = str(tmp / "s.zarr")
    out = {}
    for action, text in (("create", SPEC), ("extend", BIGGER)):
        r = _child(tmp, 0, action, url, text)
        assert r.returncode == 0, r.stderr[-3000:]
        out[action] = int(r.stdout.split()[-1])
        assert st.state(url) == "committed"  # the kills below, at write N <= out[action], are before it
    return out


@pytest.mark.parametrize("where", ["zarr.json", "middle", "commit"])
def test_kill_during_creation_leaves_a_store_the_next_run_recreates(tmp_path, writes, where, capsys):
    """Was: resume failed with a traceback ('case_key') or 'sweep None from a different spec'; status a
    traceback. Now: readers say the store is incomplete; the next creation starts it again."""
    n = {"zarr.json": 2, "middle": writes["create"] // 2, "commit": writes["create"]}[where]
    url = str(tmp_path / "s.zarr")
    r = _child(tmp_path, n, "create", url, SPEC)
    assert r.returncode == -signal.SIGKILL, r.stderr[-2000:]
    assert st.state(url) == "incomplete"  # the root zarr.json is the first write
    assert cli.main(["status", url]) == 2
    assert "is incomplete: its creation was interrupted" in capsys.readouterr().err
    spec = parse_spec(SPEC, "s.toml")
    st.create(url, spec.cases(), spec)  # what the runner does with an uncommitted store
    _write_all(url, len(spec.cases()), spec.chunk)
    ref = str(tmp_path / "ref.zarr")
    st.create(ref, spec.cases(), spec)
    _write_all(ref, len(spec.cases()), spec.chunk)
    a, b = _plain(url), _plain(ref)
    for name in list(METRICS) + ["status", "F2_tail", "case_key", "mu", "gy"]:
        np.testing.assert_array_equal(a[name].values, b[name].values, err_msg=name)
    assert st.verify(url).ok


@pytest.mark.parametrize("where", ["middle", "commit"])
def test_kill_during_extend_keeps_the_old_dataset_and_the_extension_resumable(tmp_path, writes, where,
                                                                               capsys):
    """Was: status, another --extend and xr.open_zarr failed ('conflicting sizes for dimension case'),
    the finished cases unreadable. Now: every reader sees the old dataset, a rerun finishes the extension."""
    spec, bigger = parse_spec(SPEC, "s.toml"), parse_spec(BIGGER, "b.toml")
    url = str(tmp_path / "s.zarr")
    st.create(url, spec.cases(), spec)
    n0 = len(spec.cases())
    _write_all(url, n0, spec.chunk)
    before = _plain(url)
    n = {"middle": writes["extend"] // 2, "commit": writes["extend"]}[where]
    r = _child(tmp_path, n, "extend", url, BIGGER)
    assert r.returncode == -signal.SIGKILL, r.stderr[-2000:]
    after = _plain(url)  # xarray alone: the committed (old) dataset
    xr.testing.assert_identical(after, before)
    assert cli.main(["status", url]) == 0
    assert f"cases      {n0}: {n0 - 3} done, 3 failed, 0 pending" in capsys.readouterr().out
    ver = st.verify(url)
    assert ver.ok, [str(d) for d in ver.damage]
    assert st.extend(url, bigger.cases(), bigger) == 5  # the rerun
    ds = _plain(url)
    assert ds.sizes["case"] == n0 + 5 and len(set(ds.case_key.values.tolist())) == n0 + 5
    for name in list(METRICS) + ["status", "F2_tail", "written_at"]:
        np.testing.assert_array_equal(ds[name].values[:n0], before[name].values, err_msg=name)
    assert (ds.status.values[n0:] == st.PENDING).all() and np.isnan(ds.F2_tail.values[n0:]).all()
    assert sorted(ds.case_key.values.tolist()) == sorted(case_key(c) for c in bigger.cases())
    assert st.verify(url).ok


# ------------------------------------------------------------------------------ damage --------

@pytest.fixture
def full(tmp_path):
    """A store whose every case is finished (3 failed), with tails."""
    spec = parse_spec(SPEC, "s.toml")
    url = str(tmp_path / "s.zarr")
    st.create(url, spec.cases(), spec)
    _write_all(url, len(spec.cases()), spec.chunk)
    return url, spec, _plain(url)


def _truncate(path):
    b = path.read_bytes()
    path.write_bytes(b[:len(b) // 2])


def _rerun(url, spec, ds_before):
    """What a resume does: verify, set damaged cases pending, recompute them (here: rewrite the known
    values); then the store equals the undamaged one."""
    ver = st.verify(url)
    st.repair(url, ver.damage)
    ds = st.open_dataset(url)
    todo = st.pending(ds)
    for s in st.chunk_slices(ds.sizes["case"], spec.chunk):
        idx = todo[(todo >= s.start) & (todo < s.stop)]
        if idx.size:
            st.write_chunk(url, s, _results(idx, 7), index=idx)
    after = _plain(url)
    for name in list(METRICS) + ["status", "reason", "F2_tail", "F3_tail"]:
        np.testing.assert_array_equal(after[name].values, ds_before[name].values, err_msg=name)
    assert st.verify(url).ok
    return todo


def test_deleted_chunk_is_found_and_recomputed(full, capsys):
    """Was: cases shown done with L_F2 NaN, a resume did not redo them (silent loss)."""
    url, spec, before = full
    (Path(url) / "L_F2" / "c" / "1").unlink()
    ver = st.verify(url)
    assert [str(d) for d in ver.damage] == [
        "L_F2 cases 4..7: cases marked done have no value (NaN): a lost or overwritten chunk [L_F2/c/1]"]
    assert cli.main(["verify", url]) == 1
    out = capsys.readouterr().out
    assert "damaged    L_F2 cases 4..7" in out and "recomputes the damaged cases" in out
    assert cli.main(["status", url]) == 0
    assert "damaged    3 done cases have lost results (cases [5, 6, 7])" in capsys.readouterr().out
    assert list(_rerun(url, spec, before)) == [4, 5, 6, 7]  # only that chunk's cases


@pytest.mark.parametrize("target", ["tonality/c/2", "F2_tail/c/0/0", "status/c/3"])
def test_truncated_chunk_is_named_and_recomputed(full, target):
    """Was: a Zstd traceback naming no variable. Now: the variable, cases and file are named; the
    CRC-32C of every chunk catches the damage on read."""
    url, spec, before = full
    _truncate(Path(url) / target)
    name = target.split("/")[0]
    k = int(target.split("/")[2])
    a, b = 4 * k, min(4 * k + 4, 15)
    if name != "F2_tail":  # tails are loaded lazily (reports read a few): verify finds them
        with pytest.raises(st.StoreDamaged, match=rf"variable '{name}', cases {a}..{b - 1} \(file {target}\)"):
            st.open_dataset(url)
    ver = st.verify(url)
    assert [(d.variable, d.start, d.stop, d.repairable) for d in ver.damage] == [(name, a, b, True)]
    assert "checksum" in ver.damage[0].problem
    assert list(_rerun(url, spec, before)) == list(range(a, b))


def test_flipped_bit_fails_the_checksum(full):
    url, spec, before = full
    p = Path(url) / "L_F2" / "c" / "0"
    data = bytearray(p.read_bytes())
    data[len(data) // 2] ^= 0x01
    p.write_bytes(bytes(data))
    with pytest.raises(st.StoreDamaged, match="Stored and computed checksum do not match"):
        st.open_dataset(url)
    assert [str(d).split(":")[0] for d in st.verify(url).damage] == ["L_F2 cases 0..3"]
    _rerun(url, spec, before)


def test_truncated_root_zarr_json_is_named(full, capsys):
    """Was: a JSON error not naming the file. Now the file is named, and a resume refuses (the
    committed metadata and the sweep's attributes are gone: only a copy restores them)."""
    url, spec, _ = full
    _truncate(Path(url) / "zarr.json")
    for call in (lambda: st.open_dataset(url), lambda: st.state(url)):
        with pytest.raises(st.StoreDamaged, match=rf"{url}/zarr.json is damaged \(not valid JSON"):
            call()
    assert cli.main(["status", url]) == 2
    assert f"{url}/zarr.json is damaged" in capsys.readouterr().err
    ver = st.verify(url)
    assert not ver.ok and not ver.damage[0].repairable
    with pytest.raises(st.StoreDamaged, match="cannot be recomputed"):
        st.repair(url, ver.damage)


def test_truncated_array_zarr_json_is_restored_from_the_commit(full):
    url, spec, before = full
    _truncate(Path(url) / "L_F2" / "zarr.json")
    st.open_dataset(url)  # readers use the committed metadata
    with pytest.raises(st.StoreDamaged, match="L_F2/zarr.json cannot be read"):
        st.write_chunk(url, slice(0, 4), _results(np.arange(4), 7))
    ver = st.verify(url)
    assert [str(d) for d in ver.damage] == ["L_F2: L_F2/zarr.json is not valid JSON [L_F2/zarr.json]"]
    assert st.repair(url, ver.damage) == 0  # no case to recompute
    st.write_chunk(url, slice(0, 4), _results(np.arange(4), 7))
    assert st.verify(url).ok


def test_duplicated_cases_and_damaged_parameters_are_found(full):
    """What two unlocked --extend left (60 entries, 40 keys, all done) is now found, not accepted."""
    url, spec, _ = full
    import zarr
    g = zarr.open_group(url, mode="r+", use_consolidated=False)
    keys = np.asarray(g["case_key"][:], dtype=object)
    keys[9] = keys[2]
    g["case_key"][:] = keys
    mu = g["mu"][:]
    mu[13] = np.nan
    g["mu"][:] = mu
    found = {(d.variable, d.start, d.repairable) for d in st.verify(url).damage}
    assert ("case_key", 0, False) in found  # key 9 no longer hashes its parameters, and occurs twice
    assert ("mu", 0, False) in found
    assert any("stored twice" in d.problem for d in st.verify(url).damage)


def test_uncommitted_store_with_results_is_not_thrown_away(full):
    """A store that lost its commit but holds results is not mistaken for an interrupted creation."""
    url, spec, _ = full
    doc = json.loads((Path(url) / "zarr.json").read_text())
    doc.pop("consolidated_metadata")
    (Path(url) / "zarr.json").write_text(json.dumps(doc))
    with pytest.raises(st.StoreDamaged, match="holds 15 results: refusing to recreate it"):
        st.create(url, spec.cases(), spec)
