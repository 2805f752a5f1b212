"""The linear pre-screen in sweeps (issue 25, items 5 and 7): the spec's [prescreen], its cases in the store
(Case.analysis = "linear"), the runner, resume and extend, integrity, the report's map."""

from __future__ import annotations

import json
import os

import numpy as np
import pytest

from kernels import default_case, friction_curve_for, linear_stability
from kernels.errors import SolveError
from kernels.params import case_key
from kernels.squeal.metrics import METRICS
from kernels.squeal.state import STATE_NAMES
from kernels.stability import LINEAR_METRICS, LINEAR_MODELS
from kernels.params import MODELS
from services import prescreen as ps
from services import runner
from services import store as st
from sweeps import parse_spec

# two time-domain cases, decided or grown within the cap: mu = 0.4, gy = -0.005 decays (decided at 0.19 s),
# gy = -0.01 grows (linearly 19.2 1/s; still growing at a 0.3 s cap); the pre-screen 2 x 9 around them
BASE = """
[sweep]
name = "prescreen-test"

[axes]
mu = [0.4]
gy = [-0.005, -0.01]

[fixed]
model = "spoint"
speed_kmh = 50

[run]
duration = 0.3
chunk = 8
"""
PRESCREEN = """
[prescreen]
mu = [0.3, 0.4]
gy = {start = 0.0, stop = -0.02, num = 9}
"""
SPEC = BASE + PRESCREEN


def _linear(cases):
    return [c for c in cases if c.analysis == "linear"]


# -- spec ---------------------------------------------------------------------------------------------

def test_prescreen_expands_to_linear_cases_on_its_own_grid():
    spec = parse_spec(SPEC)
    cases = spec.cases()
    lin = _linear(cases)
    assert len(lin) == 2 * 9 and len(cases) == 2 + 18
    assert spec.prescreen.model == "spoint"
    assert sorted({c.mu for c in lin}) == [0.3, 0.4]
    assert sorted({c.gy for c in lin}) == sorted(np.round(np.linspace(0.0, -0.02, 9), 12).tolist())
    assert all(c.model == "spoint" and c.speed == default_case().speed for c in lin)  # [fixed] applies
    # the time-domain cases are those of the spec without a pre-screen, keys and all
    plain = parse_spec(BASE).cases()
    assert [case_key(c) for c in cases if c.analysis == "time"] == [case_key(c) for c in plain]
    # a linear case is another case than the time loop at the same point
    assert case_key(default_case(analysis="linear")) != case_key(default_case())
    assert case_key(default_case()) == "2e2746441a280e2f"


def test_prescreen_takes_the_axes_it_does_not_give_and_its_own_model():
    spec = parse_spec(BASE + '\n[prescreen]\ngy = [0.0, -0.02]\nmodel = "spoint-t"\n')
    lin = _linear(spec.cases())
    assert [(c.mu, c.gy, c.model) for c in lin] == [(0.4, 0.0, "spoint-t"), (0.4, -0.02, "spoint-t")]
    assert set(LINEAR_MODELS) == set(MODELS)  # every contact model has a linearisation


@pytest.mark.parametrize("extra, words", [
    ('[prescreen]\nmodel = "kalker"\n', ["[prescreen] model = 'kalker'", "spoint-t"]),
    ('[prescreen]\npreload = [1e3]\n', ["unknown key 'preload' in [prescreen]", "allowed keys: model, mu, gy"]),
    ('[prescreen]\ngy = {start = 0.0, stop = -0.02, num = 0}\n', ["[prescreen] gy.num = 0", ">= 1"]),
    ('[prescreen]\ngy = {start = 0.0, stop = -0.02}\n', ["[prescreen] gy =", "exactly one of num or step"]),
    ('[prescreen]\nmu = [3.0]\n', ["[prescreen] mu = 3.0 is not allowed", "Case.mu"]),
    ('[prescreen]\ngy = [-0.01, -0.01]\n', ["[prescreen] gy", "distinct"]),
    ('[[prescreen]]\ngy = [-0.01]\n', ["prescreen", "must be a table [prescreen]"]),
])
def test_prescreen_mistakes_are_refused_naming_section_key_and_value(extra, words):
    with pytest.raises(ValueError) as e:
        parse_spec(BASE + extra)
    for w in words:
        assert w in str(e.value)


def test_prescreen_cases_count_against_max_cases():
    text = BASE.replace("chunk = 8", "chunk = 8\nmax_cases = 19") + PRESCREEN  # 2 + 18 = 20 cases
    with pytest.raises(ValueError, match=r"\[run\] max_cases = 19 .*\[prescreen\] have 20 cases"):
        parse_spec(text)
    big = BASE.replace("chunk = 8", "chunk = 8\nmax_cases = 10") + PRESCREEN  # the prescreen alone: 18
    with pytest.raises(ValueError, match=r"\[prescreen\] .*18 cases, more than \[run\] max_cases = 10"):
        parse_spec(big)


def test_linear_results_are_named_apart_from_the_time_metrics():
    """``squeal show`` tells them apart by the prefix (without importing the kernels)."""
    assert all(n.startswith("linear_") for n in LINEAR_METRICS)
    assert not any(n.startswith("linear_") for n in METRICS)


def test_analysis_is_set_by_prescreen_only():
    with pytest.raises(ValueError, match="unknown key 'analysis' in \\[fixed\\]"):
        parse_spec(BASE.replace('model = "spoint"', 'model = "spoint"\nanalysis = "linear"'))
    with pytest.raises(ValueError, match="Case.analysis = 'eigen' is not allowed"):
        default_case(analysis="eigen")


# -- the runner and the store ---------------------------------------------------------------------------

@pytest.fixture(scope="module")
def swept(tmp_path_factory):
    """The SPEC run into a store (one worker for the pre-screen's tasks)."""
    url = str(tmp_path_factory.mktemp("prescreen") / "s.zarr")
    summary = runner.run_sweep(parse_spec(SPEC), url, workers=1, progress=None)
    return url, summary


def test_stored_linear_results_equal_a_direct_linear_stability_call(swept):
    url, summary = swept
    assert (summary.total, summary.done, summary.failed) == (20, 20, 0)
    ds = st.open_dataset(url)
    lin = st.values(ds, "analysis") == "linear"
    assert lin.sum() == 18
    for i in np.flatnonzero(lin):
        c = st.case_of(ds, int(i))
        direct = linear_stability(c, c.model, friction=friction_curve_for(c))
        assert ds["linear_growth_rate"].values[i] == direct.growth_rate  # bitwise: the same recursion's roots
        assert ds["linear_frequency"].values[i] == direct.frequency
        assert ds["linear_wheel_mode"].values[i] == direct.wheel_mode.index
        assert ds["linear_wheel_mode_frequency"].values[i] == direct.wheel_mode.frequency
        assert ds["linear_unstable"].values[i] == float(direct.growth_rate > 0)
    # no time loop ran for them: no level, state or verdict; and the time cases hold no linear result
    for name in METRICS:
        assert np.isnan(ds[name].values[lin]).all(), name
    for name in LINEAR_METRICS:
        assert np.isnan(ds[name].values[~lin]).all() and np.isfinite(ds[name].values[lin]).all(), name
        assert ds[name].attrs["units"] == LINEAR_METRICS[name][0] and ds[name].attrs["long_name"]
    assert not st.flags(ds)[lin].any()  # never called squeal (nor quiet: state NaN)
    assert st.verify(url).ok and st.lost_values(ds) == []


def test_a_linearly_unstable_case_grows_in_the_time_loop_and_a_stable_one_decays(swept):
    url, _ = swept
    ds = st.open_dataset(url)
    lin = st.values(ds, "analysis") == "linear"
    mu, gy = st.values(ds, "mu").astype(float), st.values(ds, "gy").astype(float)
    seen = set()
    for t in np.flatnonzero(~lin):
        twin = np.flatnonzero(lin & (mu == mu[t]) & (gy == gy[t]))
        assert twin.size == 1
        sigma = float(ds["linear_growth_rate"].values[twin[0]])
        state = STATE_NAMES[int(ds["state"].values[t])]
        envelope = float(ds["growth_rate"].values[t])
        if sigma > 0:
            assert state in ("growing", "limit_cycle", "irregular") and envelope > 0, (gy[t], sigma, state)
        else:
            assert state == "decaying" and envelope < 0, (gy[t], sigma, state)
        seen.add(sigma > 0)
    assert seen == {True, False}  # both verdicts tested


def test_resume_recomputes_only_the_lost_linear_chunk(swept, tmp_path):
    import shutil
    url, _ = swept
    copy = str(tmp_path / "copy.zarr")
    shutil.copytree(url, copy)
    before = st.open_dataset(copy)
    g0 = before["linear_growth_rate"].values.copy()
    assert runner.run_sweep(parse_spec(SPEC), copy, progress=None).ran == 0  # nothing redone
    # lose the first chunk's growth rates (the linear cases come first in the store): verify names them,
    # the resume recomputes exactly that chunk, to the same numbers
    os.remove(f"{copy}/linear_growth_rate/c/0")
    ver = st.verify(copy)
    assert not ver.ok and {d.variable for d in ver.damage} == {"linear_growth_rate"}
    again = runner.run_sweep(parse_spec(SPEC), copy, workers=1, progress=None)
    assert again.ran == 8 and again.done == 20
    after = st.open_dataset(copy)
    np.testing.assert_array_equal(after["linear_growth_rate"].values, g0)
    assert st.verify(copy).ok


def test_extend_adds_a_prescreen_to_a_store_without_rerunning_its_time_cases(swept, tmp_path):
    url = str(tmp_path / "base.zarr")
    first = runner.run_sweep(parse_spec(BASE), url, progress=None)
    assert first.ran == 2
    ds0 = st.open_dataset(url)
    t0 = ds0["written_at"].values.copy()
    more = runner.run_sweep(parse_spec(SPEC), url, extend=True, workers=1, progress=None)
    assert more.ran == 18 and more.done == 20
    ds = st.open_dataset(url)
    np.testing.assert_array_equal(ds["written_at"].values[:2], t0)  # the time cases kept as they were
    ref = st.open_dataset(swept[0])
    by_key = dict(zip(st.values(ref, "case_key"), ref["linear_growth_rate"].values))
    for k, g in zip(st.values(ds, "case_key"), ds["linear_growth_rate"].values):
        assert g == by_key[k] or (np.isnan(g) and np.isnan(by_key[k]))
    assert st.verify(url).ok


def test_a_done_linear_case_without_its_growth_rate_is_damage_a_time_case_is_not(swept, tmp_path):
    import shutil
    copy = str(tmp_path / "d.zarr")
    shutil.copytree(swept[0], copy)
    ds = st.open_dataset(copy)
    lin = st.values(ds, "analysis") == "linear"
    i = int(np.flatnonzero(lin)[0])
    region = next(r for r in st.chunk_slices(ds.sizes["case"], 8) if r.start <= i < r.stop)
    st.write_chunk(copy, region, {"linear_frequency": np.array([np.nan])}, index=np.array([i]))
    ver = st.verify(copy)
    assert [d.variable for d in ver.damage] == ["linear_frequency"]
    assert ver.damage[0].start <= i < ver.damage[0].stop


def test_a_failed_linear_case_is_recorded_failed_with_its_reason(monkeypatch):
    import kernels.stability.linear as kl
    real = kl.linear_stability

    def flaky(case, model=None, **kw):
        if case.gy == -0.01:
            raise SolveError("no friction curve for this case")
        return real(case, model, **kw)
    monkeypatch.setattr(kl, "linear_stability", flaky)
    cases = [default_case(gy=g, analysis="linear") for g in (-0.005, -0.01)]
    res = runner.run_linear(cases)
    assert res["status"].tolist() == [st.DONE, st.FAILED]
    assert res["reason"][1] == "SolveError: no friction curve for this case" and res["reason"][0] == ""
    assert np.isnan(res["linear_growth_rate"][1]) and np.isfinite(res["linear_growth_rate"][0])
    assert not set(METRICS) & set(res)  # no time-domain metric written: the store keeps its NaN


# -- the report ------------------------------------------------------------------------------------------

def test_the_report_draws_the_prescreen_map_with_the_time_cases_on_top(swept, tmp_path):
    from services.report import write_report
    url, _ = swept
    out = tmp_path / "rep"
    write_report(url, out)
    man = json.loads((out / "report.json").read_text())
    assert "figures/prescreen_growth_rate.png" in man["figures"]
    assert (out / "figures" / "prescreen_growth_rate.csv").is_file()
    [panel] = man["prescreen"]
    assert panel["shape"] == [2, 9] and panel["done"] == 18 and panel["failed"] == 0
    ds = st.open_dataset(url)
    g = ds["linear_growth_rate"].values
    assert panel["unstable"] == int(np.nansum(g > 0))
    # the boundary on the mu = 0.4 row: between gy = -0.0075 (unstable) and -0.005 (stable), interpolated
    row = [b for b in panel["boundary"] if b[0] == 0.4]
    assert len(row) == 1 and -0.0075 < row[0][1] < -0.005
    gy = st.values(ds, "gy").astype(float)
    mu = st.values(ds, "mu").astype(float)
    lin = st.values(ds, "analysis") == "linear"
    a = g[np.flatnonzero(lin & (mu == 0.4) & (gy == -0.0075))[0]]
    b = g[np.flatnonzero(lin & (mu == 0.4) & (gy == -0.005))[0]]
    assert row[0][1] == pytest.approx(-0.0075 - a * 0.0025 / (b - a), rel=1e-12)
    assert {m["category"] for m in panel["markers"]} == {"decaying", "growing"}
    assert panel["compared"] == 2 and panel["agree"] == 2
    # the time-domain maps hold the two time cases only
    assert sum(p["n_cells"] for p in man["stability_L_F2"]) == 2
    html = (out / "index.html").read_text()
    assert "Linear pre-screen" in html and "2 of 2 decided time-domain cases" in html
    assert "<td>spoint linear</td><td>18</td><td>18</td><td>0</td>" in html  # counted apart, no verdict


def test_zero_crossings_interpolate_linearly():
    x = np.array([0.0, 1.0, 2.0, 3.0])
    assert ps.zero_crossings(x, np.array([-1.0, 1.0, np.nan, 2.0])) == [0.5]
    assert ps.zero_crossings(x, np.array([2.0, -2.0, -1.0, 3.0])) == [0.5, 2.25]
    assert ps.zero_crossings(x, np.array([1.0, 2.0, 3.0, 4.0])) == []


def test_prescreen_panels_split_like_the_other_maps_and_place_the_boundary_exactly(tmp_path):
    """A store written as a sweep does (no kernels): two preloads, a made-up growth rate linear in gy whose
    zero the boundary must find exactly, made-up time-domain states; one linear case failed, one pending."""
    from kernels.squeal.state import DECAYING, LIMIT_CYCLE
    spec = parse_spec(BASE.replace("mu = [0.4]", "mu = [0.3, 0.4]")
                      .replace("gy = [-0.005, -0.01]", "gy = [-0.005, -0.01]\npreload = [40e3, 50e3]")
                      + "\n[prescreen]\ngy = {start = 0.0, stop = -0.02, num = 9}\nmu = [0.3, 0.4]\n")
    cases = runner.plan(spec.cases())
    url = str(tmp_path / "m.zarr")
    st.create(url, cases, spec)
    gy0 = {40e3: -0.0062, 50e3: -0.0071}  # the made-up stability boundary per preload
    lin = np.array([c.analysis == "linear" for c in cases])
    g = np.array([-1000.0 * (c.gy - gy0[c.preload]) for c in cases])
    status = np.full(len(cases), st.DONE, np.int8)
    gys, mus = np.array([c.gy for c in cases]), np.array([c.mu for c in cases])
    failed = int(np.flatnonzero(lin & (gys == -0.02))[0])  # away from the boundary: it stays found
    pending = int(np.flatnonzero(lin & (gys == 0.0) & (mus == 0.4))[0])
    status[failed], status[pending] = st.FAILED, st.PENDING
    for s in st.chunk_slices(len(cases), spec.chunk):
        idx = np.arange(s.start, s.stop)
        res = {"status": status[s], "reason": np.array(["SolveError: made up" if x == st.FAILED else ""
                                                        for x in status[s]], dtype=object)}
        for name in LINEAR_METRICS:
            res[name] = np.where(lin[s], 1.0, np.nan)
        res["linear_growth_rate"] = np.where(lin[s] & (status[s] == st.DONE), g[s], np.nan)
        for name in METRICS:
            res[name] = np.where(lin[s], np.nan, 1.0)
        res["state"] = np.where(lin[s], np.nan, [LIMIT_CYCLE if cases[i].gy < gy0[cases[i].preload] else DECAYING
                                                 for i in idx])
        res["squeal"] = np.where(lin[s], np.nan, [float(cases[i].gy == -0.01 and cases[i].mu == 0.4) for i in idx])
        st.write_chunk(url, s, res)
    ds = st.open_dataset(url)
    panels = ps.prescreen_panels(ds)
    assert [p.key["preload"] for p in panels] == [40e3, 50e3]
    for p in panels:
        assert p.growth.shape == (2, 9)
        b = [x for y, x in p.boundary]
        assert len(b) == 2 and b == pytest.approx([gy0[p.key["preload"]]] * 2, rel=1e-9)  # exact: linear in gy
        cats = sorted((o["y"], o["x"], o["category"]) for o in p.overlay)
        assert cats == [(0.3, -0.01, "quiet"), (0.3, -0.005, "decaying"), (0.4, -0.01, "squeal"),
                        (0.4, -0.005, "decaying")]
        assert all(o["agree"] is True for o in p.overlay)
    assert (panels[0].status == st.FAILED).sum() + (panels[1].status == st.FAILED).sum() == 1
    assert sum((p.status == st.PENDING).sum() for p in panels) == 1
    drawn = ps.prescreen_maps(ds, tmp_path / "p.png")
    assert (tmp_path / "p.png").stat().st_size > 0 and [p.title for p in drawn] == ["N0 = 40 kN", "N0 = 50 kN"]
    import pandas as pd
    csv = pd.read_csv(tmp_path / "p.csv")
    assert set(csv["layer"]) == {"linear", "boundary", "time"} and (csv["layer"] == "time").sum() == 8
    assert (csv["layer"] == "linear").sum() == 36


@pytest.mark.slow
def test_a_dask_scheduler_runs_the_prescreen_to_the_local_results(swept, tmp_path):
    from distributed import LocalCluster
    url_local, _ = swept
    url = str(tmp_path / "dist.zarr")
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        summary = runner.run_sweep(parse_spec(SPEC), url, scheduler=cluster.scheduler_address, threads=1,
                                   progress=None)
    assert (summary.done, summary.failed, summary.pending) == (20, 0, 0)
    a, b = st.open_dataset(url), st.open_dataset(url_local)
    assert list(st.values(a, "case_key")) == list(st.values(b, "case_key"))
    for name in list(LINEAR_METRICS) + ["state", "status"]:
        np.testing.assert_array_equal(a[name].values, b[name].values, err_msg=name)


def test_status_counts_the_linear_cases_apart_and_show_prints_what_a_case_computed(swept, capsys):
    from services import cli
    url, _ = swept
    ds = st.open_dataset(url)
    lin = st.values(ds, "analysis") == "linear"
    unstable = int(np.count_nonzero(ds["linear_growth_rate"].values[lin] > 0))
    assert cli.main(["status", url]) == 0
    out = capsys.readouterr().out
    import re
    assert re.search(r"\n  spoint +2 cases, 2 done", out) and re.search(r"\n  spoint linear +18 cases, 18 done", out)
    assert "of the 2 done time-domain cases" in out
    assert f"pre-screen 18 linear cases, 18 done: {unstable} linearly unstable, {18 - unstable} stable" in out
    assert cli.main(["show", url, "--case", str(int(np.flatnonzero(lin)[0]))]) == 0
    out = capsys.readouterr().out
    assert "\n  linear_growth_rate " in out and "a pre-screen case" in out
    assert "\n  L_F2 " not in out and "\n  squeal " not in out and "\n  state " not in out
    assert cli.main(["show", url, "--case", str(int(np.flatnonzero(~lin)[0]))]) == 0
    out = capsys.readouterr().out
    assert "\n  L_F2 " in out and "\n  linear_" not in out
