"""The zarr store: schema, chunk writes (also concurrent, from several processes), extend, gridded view.

These tests write known values (no kernels run), so every stored number can be checked exactly.
"""

import json
import multiprocessing as mp
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pytest
import xarray as xr

from kernels.squeal.metrics import METRICS
from services import store as st
from kernels.params import case_key
from sweeps import parse_spec

SPEC = """
[sweep]
name = "store-test"

[axes]
mu = [0.3, 0.4, 0.5]
gy = [0.0, -0.01, -0.02, -0.03]

[[reference]]
model = "contact"
gy = [-0.01]

[run]
duration = 0.1
tail = 7
chunk = 4
"""


@pytest.fixture
def made(tmp_path):
    spec = parse_spec(SPEC, "store-test.toml")
    cases = spec.cases()
    url = str(tmp_path / "s.zarr")
    st.create(url, cases, spec)
    return url, spec, cases


def _values(k):
    """Distinct known results of case k (what a worker 'computes')."""
    return {**{m: 1000.0 * k + j for j, m in enumerate(METRICS)}, "runtime": 0.5 + k}


def _results(idx, tail):
    idx = np.asarray(idx)
    res = {n: np.array([_values(k)[n] for k in idx]) for n in list(METRICS) + ["runtime"]}
    res["status"] = np.where(idx % 5 == 4, st.FAILED, st.DONE).astype(np.int8)
    res["reason"] = np.array([f"reason {k}" if k % 5 == 4 else "" for k in idx], dtype=object)
    res["F2_tail"] = idx[:, None] + np.arange(tail)[None, :] / 10.0
    res["F3_tail"] = -res["F2_tail"]
    res["sound_power_mode"] = idx[:, None] * 1e-6 + np.arange(st._wheel_modes()["wheel_mode"][1].size)[None, :] * 1e-9
    res["F2_envelope"] = idx[:, None] + np.arange(3)[None, :] / 10.0  # three windows, NaN after them in the store
    return res


def _check_all(ds, tail):
    n = ds.sizes["case"]
    want = _results(np.arange(n), tail)
    for name in list(METRICS) + ["runtime", "F2_tail", "F3_tail", "sound_power_mode"]:
        np.testing.assert_array_equal(ds[name].values, want[name], err_msg=name)
    np.testing.assert_array_equal(ds.status.values, want["status"])
    assert [str(r) for r in ds.reason.values] == list(want["reason"])
    assert np.isfinite(ds.written_at.values).all()


def test_schema(made):
    url, spec, cases = made
    ds = xr.open_zarr(url)  # plain xarray, no project code
    n = len(cases)
    assert ds.sizes["case"] == n == 3 * 4 + 3
    np.testing.assert_array_equal(ds.case.values, np.arange(n))
    assert [str(k) for k in ds.case_key.values] == [case_key(c) for c in cases]
    for field in ("mu", "gy", "gx", "gw", "speed", "preload", "contact_offset", "model", "rail_model",
                  "dx", "duration", "tangential_stiffness_factor", "material_E", "geometry_wheel_radius"):
        assert field in ds.coords and ds[field].dims == ("case",), field
    assert [str(m) for m in ds.model.values] == [c.model for c in cases]
    np.testing.assert_array_equal(ds.mu.values, [c.mu for c in cases])
    for name, (units, long_name) in METRICS.items():
        assert ds[name].attrs["units"] == units and ds[name].attrs["long_name"] == long_name
        assert np.isnan(ds[name].values).all()
    assert ds.status.dtype == np.int8 and (ds.status.values == st.PENDING).all()
    assert list(ds.status.attrs["flag_values"]) == [0, 1, 2]
    assert ds.status.attrs["flag_meanings"] == "pending done failed"
    assert ds.F2_tail.dims == ("case", "tail_step") and ds.F2_tail.shape == (n, 7)
    np.testing.assert_allclose(ds.tail_time.values[0], np.arange(-6, 1) * cases[0].dt)
    for name in ds.variables:
        assert "units" in ds[name].attrs and "long_name" in ds[name].attrs, name
    for key in ("spec_name", "spec_text", "spec_hash", "code_version", "created", "machine", "Conventions"):
        assert ds.attrs[key], key
    assert ds.attrs["spec_text"] == SPEC and ds.attrs["spec_hash"] == spec.hash
    assert json.loads(ds.attrs["axes"]) == ["mu", "gy"]
    assert ds.F2_tail.encoding["chunks"] == (4, 7) and ds.L_F2.encoding["chunks"] == (4,)
    assert list(st.pending(ds)) == list(range(n))


def test_create_refuses_existing(made):
    url, spec, cases = made
    with pytest.raises(ValueError, match="already exists"):
        st.create(url, cases, spec)


def test_partial_chunk_write_keeps_the_other_cases(made):
    url, spec, cases = made
    st.write_chunk(url, slice(4, 8), _results([4, 5, 6, 7], 7))
    st.write_chunk(url, slice(4, 8), {"L_F2": np.array([-1.0]), "status": np.array([st.DONE], np.int8),
                                      "reason": np.array([""], object)}, index=[6])
    ds = st.open_dataset(url)
    want = _results(np.arange(4, 8), 7)
    want["L_F2"][2] = -1.0
    np.testing.assert_array_equal(ds.L_F2.values[4:8], want["L_F2"])
    np.testing.assert_array_equal(ds.tonality.values[4:8], want["tonality"])
    np.testing.assert_array_equal(ds.F2_tail.values[4:8], want["F2_tail"])
    assert list(ds.status.values[4:8]) == [st.FAILED, st.DONE, st.DONE, st.DONE]
    assert np.isnan(ds.L_F2.values[:4]).all() and np.isnan(ds.L_F2.values[8:]).all()
    assert list(st.pending(ds)) == [0, 1, 2, 3] + list(range(8, ds.sizes["case"]))
    assert list(st.pending(ds, retry_failed=True))[:5] == [0, 1, 2, 3, 4]
    with pytest.raises(ValueError, match="outside region"):
        st.write_chunk(url, slice(4, 8), _results([9], 7), index=[9])


def _write_chunks(url, chunks, tail):
    for start, stop in chunks:
        st.write_chunk(url, slice(start, stop), _results(np.arange(start, stop), tail))
    return len(chunks)


@pytest.mark.slow
def test_concurrent_chunk_writes_from_several_processes(made):
    url, spec, cases = made
    regions = [(s.start, s.stop) for s in st.chunk_slices(len(cases), spec.chunk)]
    assert len(regions) == 4
    # each process owns different chunks, all write at once (spawn: as dask workers do)
    owners = [regions[i::2] for i in range(2)]
    with ProcessPoolExecutor(2, mp_context=mp.get_context("spawn")) as pool:
        assert sum(pool.map(_write_chunks, [url] * 2, owners, [7] * 2)) == 4
    ds = st.open_dataset(url)
    _check_all(ds, 7)
    assert sorted(str(k) for k in ds.case_key.values) == sorted(case_key(c) for c in cases)
    assert st.pending(ds).size == 0


def test_gridded_view(made):
    url, spec, cases = made
    for s in st.chunk_slices(len(cases), spec.chunk):
        st.write_chunk(url, s, _results(np.arange(s.start, s.stop), 7))
    ds = st.open_dataset(url)
    g = st.gridded(ds)
    assert dict(g.L_F2.sizes) == {"mu": 3, "gy": 4, "model": 2}
    for k, c in enumerate(cases):
        cell = g.sel(mu=c.mu, gy=c.gy, model=c.model)
        assert float(cell.L_F2) == _values(k)["L_F2"]
        assert int(cell.status) == (st.FAILED if k % 5 == 4 else st.DONE)
    # contact only at gy = -0.01: the rest of its grid is empty
    assert np.isnan(g.L_F2.sel(model="contact").values).sum() == 3 * 3
    assert g.F2_tail.dims == ("mu", "gy", "model", "tail_step")
    assert float(g.preload) == cases[0].preload  # constant parameters become scalars


def test_extend_appends_new_cases_only(made, tmp_path):
    url, spec, cases = made
    for s in st.chunk_slices(len(cases), spec.chunk):
        st.write_chunk(url, s, _results(np.arange(s.start, s.stop), 7))
    bigger = parse_spec(SPEC.replace("mu = [0.3, 0.4, 0.5]", "mu = [0.3, 0.4, 0.5, 0.6]"), "bigger.toml")
    added = st.extend(url, bigger.cases(), bigger)
    assert added == 4 + 1
    ds = st.open_dataset(url)
    n0 = len(cases)
    assert ds.sizes["case"] == n0 + added
    want = _results(np.arange(n0), 7)
    np.testing.assert_array_equal(ds.L_F2.values[:n0], want["L_F2"])
    assert (ds.status.values[n0:] == st.PENDING).all()
    assert set(float(m) for m in ds.mu.values[n0:]) == {0.6}
    assert ds.attrs["spec_hash"] == bigger.hash
    assert json.loads(ds.attrs["spec_history"]) == [spec.hash]
    assert ds.attrs["created"] and ds.attrs["chunk_size"] == 4
    assert len(set(str(k) for k in ds.case_key.values)) == ds.sizes["case"]
    other_tail = parse_spec(SPEC.replace("tail = 7", "tail = 8"), "tail8.toml")
    with pytest.raises(ValueError, match=r"tail8.toml: cannot extend .*tail"):
        st.extend(url, other_tail.cases(), other_tail)


class _Curve:
    def __init__(self, mu, n):
        self.s, self.mu, self.coulomb_mu, self.source = np.linspace(0, 1, n), mu * np.ones(n), mu, "test"


def test_friction_curves_at_creation_and_appended_by_extend(tmp_path):
    spec = parse_spec(SPEC, "store-test.toml")
    cases = spec.cases()
    url = str(tmp_path / "f.zarr")
    st.create(url, cases, spec, friction=([_Curve(0.3, 5)], np.zeros(len(cases), int)))
    ds = xr.open_zarr(url)
    assert ds.friction_mu.shape == (1, 5) and (ds.friction_curve.values == 0).all()
    assert ds.friction_source.values[0] == "test"
    bigger = parse_spec(SPEC.replace("mu = [0.3, 0.4, 0.5]", "mu = [0.3, 0.4, 0.5, 0.6]"), "bigger.toml")
    n0 = len(cases)
    new = [c for c in bigger.cases() if case_key(c) not in {case_key(k) for k in cases}]
    index = np.r_[np.zeros(n0, int), np.ones(len(new), int)]
    # the stored curve keeps its row; the new one (longer) is appended, the stored row NaN-padded
    assert st.extend(url, bigger.cases(), bigger, friction=([_Curve(0.3, 5), _Curve(0.6, 7)], index)) == 5
    ds = xr.open_zarr(url)
    assert ds.friction_mu.shape == (2, 7)
    np.testing.assert_array_equal(ds.friction_coulomb_mu.values, [0.3, 0.6])
    assert np.isnan(ds.friction_mu.values[0, 5:]).all() and (ds.friction_mu.values[0, :5] == 0.3).all()
    assert (ds.friction_mu.values[1] == 0.6).all()
    np.testing.assert_array_equal(ds.friction_curve.values, index)
    assert ds.attrs["spec_name"] == "store-test" and ds.attrs["spec_hash"] == bigger.hash
    with pytest.raises(ValueError, match="must not change"):
        st.extend(url, bigger.cases(), bigger, friction=([_Curve(0.3, 5)], np.ones(len(index), int)))


def test_envelope_schema_writes_and_verify(made):
    """F2_envelope (issue 25): float32 dB re 1 N along ``envelope_window``, as many windows as the cap holds
    (0.1 s of 12 ms windows: 8), the windows' centres in s; a batch's narrower envelope is NaN-padded, a done
    case's NaN after its stop is no damage but an all-NaN envelope is (a lost chunk); a case running past the
    store's windows is refused, and so is an extension to a longer cap."""
    from kernels.squeal.state import envelope_steps, envelope_windows
    url, spec, cases = made
    ds = xr.open_zarr(url)
    n, W = len(cases), envelope_windows(cases[0].n_steps, cases[0].dt)
    assert W == cases[0].n_steps // envelope_steps(cases[0].dt) == st.envelope_width(cases) == 8
    # a cap under one 12 ms window holds no envelope value (verify asks none of it)
    assert list(st.schema.holds_envelope([0.01, 0.012, 0.1], [5e-4] * 3, [50 / 3.6] * 3)) == [False, True, True]
    env = ds.F2_envelope
    assert env.dims == ("case", "envelope_window") and env.shape == (n, W) and env.dtype == np.float32
    assert (env.attrs["units"], env.attrs["long_name"]) == st.ENVELOPES["F2_envelope"]
    assert env.attrs["units"] == "dB re 1 N" and env.attrs["window_length"] == 0.012
    assert ds.envelope_time.attrs["units"] == "s" and ds.envelope_time.attrs["long_name"]
    T = envelope_steps(cases[0].dt) * cases[0].dt
    np.testing.assert_allclose(ds.envelope_time.values[0], (np.arange(W) + 0.5) * T, rtol=1e-12)
    assert np.isnan(env.values).all()
    res = _results(np.arange(4), 7)
    res["status"][:] = st.DONE
    res["F2_envelope"] = np.array([[10.0, 20.5, 30.25]] * 4) + np.arange(4)[:, None]  # three windows: a short run
    st.write_chunk(url, slice(0, 4), res)
    got = st.open_dataset(url).F2_envelope.values
    np.testing.assert_array_equal(got[:4, :3], res["F2_envelope"])  # exact in float32
    assert np.isnan(got[:4, 3:]).all() and np.isnan(got[4:]).all()
    assert not [d for d in st.verify(url).damage if d.variable == "F2_envelope"]
    res["F2_envelope"][:] = np.nan  # done cases that hold no window: their chunk was lost
    st.write_chunk(url, slice(0, 4), res)
    assert [(d.variable, d.start, d.stop) for d in st.verify(url).damage if d.variable == "F2_envelope"] == [
        ("F2_envelope", 0, 4)]
    res["F2_envelope"] = np.full((4, W + 1), 1.0)
    with pytest.raises(ValueError, match=r"F2_envelope holds 9 envelope windows, store .* 8"):
        st.write_chunk(url, slice(0, 4), res)
    longer = parse_spec(SPEC.replace("duration = 0.1", "duration = 0.2").replace("mu = [0.3, 0.4, 0.5]", "mu = [0.6]"),
                        "longer.toml")
    with pytest.raises(ValueError, match=r"longer.toml: cannot extend .* 16 envelope windows .* holds 8"):
        st.extend(url, longer.cases(), longer)


def test_a_store_without_envelope_takes_writes_and_opens(made):
    """A store made before the envelope was stored (here: its envelope variables removed) opens, and a write
    holding an envelope writes the rest (upgrade does not add the envelope)."""
    import zarr
    url, spec, cases = made
    g = zarr.open_group(url, mode="r+", use_consolidated=False)
    for name in ("F2_envelope", "envelope_time", "envelope_window"):
        del g[name]
    st._commit(url)
    res = _results(np.arange(4), 7)
    res["F2_envelope"] = np.full((4, 8), 30.0)
    st.write_chunk(url, slice(0, 4), res)
    ds = st.open_dataset(url)
    assert "F2_envelope" not in ds and "envelope_window" not in ds.dims
    np.testing.assert_array_equal(ds.L_F2.values[:4], res["L_F2"])
    assert st.upgrade(url) == [] and "F2_envelope" not in st.open_dataset(url)
