"""Report generator: figures' data, HTML structure, partial and remote stores, Chromium screenshot."""

from __future__ import annotations

import json
import os
import shutil
import socket
import subprocess
import warnings
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from kernels.squeal.metrics import METRICS, spectrum_peak
from services import figures as fg
from services import report

ROOT = Path(__file__).resolve().parents[1]
CHROMIUM = "/usr/bin/chromium"

MUS = (0.3, 0.4, 0.5, 0.6)
GYS = (0.0, -0.005, -0.01, -0.02, -0.05)
N_TAIL = 400


def synthetic_results(models=("spoint", "contact"), speeds=(13.89,), *, pending=(), failed=(),
                      tails=True, seed=0, durations=None, envelopes=False) -> xr.Dataset:
    """A small results dataset with the store's schema (services/store/schema.py), metrics made up.

    L_F2 rises with |gy| and mu; squeal where L_F2 > 40 dB (tonality is set high there), so the
    boundary runs through the grid; quiet cases get a noise frequency of 150 Hz. ``pending`` /
    ``failed`` are case indices given that status; ``durations`` maps a model to its duration (s,
    default 0.5). SPOINT cases use friction curve 0 (mu <= 0.4) or 1 (mu > 0.4) of their speed.
    """
    rng = np.random.default_rng(seed)
    grid = [(m, s, mu, gy) for m in models for s in speeds for mu in MUS for gy in GYS]
    n = len(grid)
    model = np.array([g[0] for g in grid], dtype=object)
    speed = np.array([g[1] for g in grid])
    mu = np.array([g[2] for g in grid])
    gy = np.array([g[3] for g in grid])
    L = 20.0 + 1500.0 * np.abs(gy) * mu + rng.normal(0, 0.5, n) + (model == "contact") * 1.0
    ton = np.where(L > 40.0, 30.0, 5.0)
    status = np.ones(n, np.int8)
    status[list(pending)] = 0
    status[list(failed)] = 2
    reason = np.array(["" if s != 2 else "Newton iteration did not converge" for s in status], dtype=object)
    done = status == 1
    f_dom = np.where(ton > 20, 780.0 + 100 * mu, 150.0)

    def metric(x, fill=np.nan):
        return np.where(done, x, fill)

    data = {
        "L_F2": metric(L), "dominant_frequency": metric(f_dom), "tonality": metric(ton),
        # float with NaN until done, as the store keeps flags
        "squeal": metric(((L > 40) & (ton > 20)).astype(float)),
        "stick_fraction": metric(np.full(n, 0.3)),
        "slip_fraction": metric(np.full(n, 0.7)), "loss_of_contact": metric(np.zeros(n)),
        "F2_mean": metric(-mu * 6.5e4 * 0.5), "F3_mean": metric(np.full(n, 6.5e4)),
    }
    dur = np.array([(durations or {}).get(g[0], 0.5) for g in grid])
    ds = xr.Dataset(
        {k: ("case", v, {"units": METRICS[k][0], "long_name": METRICS[k][1]}) for k, v in data.items()},
        coords={"case": np.arange(n), "mu": ("case", mu), "gy": ("case", gy),
                "duration": ("case", dur, {"units": "s"}), "dx": ("case", np.full(n, 0.5e-3), {"units": "m"}),
                "gx": ("case", np.zeros(n)), "gw": ("case", np.zeros(n)),
                "speed": ("case", speed, {"units": "m/s"}), "preload": ("case", np.full(n, 6.5e4)),
                "contact_offset": ("case", np.zeros(n)), "model": ("case", model),
                "rail_model": ("case", np.full(n, "beam", dtype=object)),
                "case_key": ("case", np.array([f"{m}|v{s}|mu{u}|gy{g}" for m, s, u, g in grid],
                                              dtype=object))})
    ds["status"] = ("case", status)
    ds["reason"] = ("case", reason)
    ds["runtime"] = ("case", np.where(done, np.where(model == "contact", 2.0, 0.01), np.nan),
                     {"units": "s"})
    if tails:
        dt = 0.5e-3 / speed
        step = np.arange(N_TAIL)
        t = dt[:, None] * step[None, :]
        F2 = (-0.5 * 6.5e4 * mu[:, None] + 10 ** (L[:, None] / 20) * np.sqrt(2)
              * np.sin(2 * np.pi * f_dom[:, None] * t))
        F2[~done] = np.nan
        ds["F2_tail"] = (("case", "tail_step"), F2, {"units": "N"})
        ds["F3_tail"] = (("case", "tail_step"), np.where(done[:, None], 6.5e4 + 0 * F2, np.nan),
                         {"units": "N"})
        ds = ds.assign_coords(tail_time=(("case", "tail_step"), t, {"units": "s"}))
    if envelopes:
        ds = with_envelopes(ds, L)
    s = np.linspace(0, 0.7, 30)
    cmu = [m for _ in speeds for m in (0.3, 0.5)]  # one pair of curves per speed
    fmu = np.array([[m * np.tanh(x / 0.05) for x in s] for m in cmu])
    ds["friction_s"] = (("curve", "curve_point"), np.tile(s, (len(cmu), 1)), {"units": "m/s"})
    ds["friction_mu"] = (("curve", "curve_point"), fmu)
    ds["friction_coulomb_mu"] = ("curve", np.array(cmu))
    ds["friction_source"] = ("curve", np.array(["contact"] * len(cmu), dtype=object))
    sidx = np.array([list(speeds).index(v) for v in speed])
    ds["friction_curve"] = ("case", np.where(model == "spoint", 2 * sidx + (mu > 0.4), -1).astype(np.int32))
    ds.attrs.update(spec_name="synthetic", spec_text='[axes]\nmu = [0.3, 0.4]\n# <b>not html</b>\n',
                    spec_hash="abc123", code_version="test", created="2024-01-01T00:00:00Z",
                    machine="pytest", settings=json.dumps({"tail": N_TAIL, "window": 300}))
    return ds


#: the synthetic envelopes: growth at ENV_RATE (1/s) from 60 dB below each case's level to a limit cycle there
ENV_RATE = 20.0


def with_envelopes(ds: xr.Dataset, L) -> xr.Dataset:
    """``ds`` with the store's envelope (services/store/schema.py) for its done cases: a logistic growth at
    :data:`ENV_RATE` to a limit cycle at the case's level ``L`` (dB), decided once flat, and the state metrics
    the kernels derive from it (:func:`kernels.squeal.metrics.state_metrics`, window 1000 samples)."""
    from kernels.squeal import state as st
    from kernels.squeal.metrics import state_metrics
    n = ds.sizes["case"]
    dt = ds.dx.values / ds.speed.values
    W = max(st.envelope_windows(int(round(1.5 / d)), d) for d in dt)
    env = np.full((n, W), np.nan, np.float32)
    t_env = np.zeros((n, W))
    state = {k: np.full(n, np.nan) for k in ("state", "growth_rate", "growth_frequency", "window_start",
                                              "simulated_time")}
    for c in np.flatnonzero(ds.status.values == 1):
        M = st.envelope_steps(dt[c])
        t_env[c] = (np.arange(W) + 0.5) * M * dt[c]
        a = np.log(10 ** (L[c] / 20)) - np.log1p(np.exp(-4 * ENV_RATE * (t_env[c] - 0.4))) / 4  # knee at 0.4 s
        flat = np.flatnonzero(np.abs(np.diff(a)) * st.DB < 0.01)
        n_dec = int(flat[flat > 20][0]) + st.STATE_WINDOWS  # decided STATE_WINDOWS flat windows on
        n_run = n_dec * M + 1000  # the kernels' analysis window after the decision
        m = state_metrics(st.LIMIT_CYCLE, n_dec * M - 1, a[:n_run // M], np.zeros(n_run // M), M, dt[c], n_run, 1000)
        for k in state:
            state[k][c] = m[k]
        env[c, :n_run // M] = st.envelope_level_db(a[:n_run // M])
    ds = ds.assign({k: ("case", v, {"units": METRICS[k][0], "long_name": METRICS[k][1]}) for k, v in state.items()})
    ds["F2_envelope"] = (("case", "envelope_window"), env, {"units": "dB re 1 N", "long_name": "F2 envelope"})
    return ds.assign_coords(envelope_time=(("case", "envelope_window"), t_env, {"units": "s", "long_name": "centre"}))


def write_store(ds: xr.Dataset, path) -> str:
    """Write ``ds`` as the sweep service does (zarr v3, consolidated metadata); returns the path."""
    with warnings.catch_warnings():  # zarr: consolidated metadata is not in the v3 spec (intended)
        warnings.filterwarnings("ignore", message=".*[Cc]onsolidated metadata.*")
        ds.to_zarr(str(path), mode="w", consolidated=True, zarr_format=3)
    return str(path)


class _Collector(HTMLParser):
    """Images, links, element ids, the text of the page and of every table (rows of cell texts)."""

    def __init__(self):
        super().__init__()
        self.imgs, self.links, self.ids, self.tags = [], [], set(), []
        self.tables, self.text = {}, []
        self._table, self._row, self._cell, self._n = None, None, None, 0

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        self.tags.append(tag)
        if tag == "img":
            self.imgs.append(a.get("src"))
        if tag == "a" and a.get("href"):
            self.links.append(a["href"])
        if "id" in a:
            self.ids.add(a["id"])
        if tag == "table":
            self._n += 1
            self._table = self.tables.setdefault(a.get("id", f"table{self._n}"), [])
        elif tag == "tr" and self._table is not None:
            self._row = []
            self._table.append(self._row)
        elif tag in ("td", "th") and self._row is not None:
            self._cell = []

    def handle_endtag(self, tag):
        if tag in ("td", "th") and self._cell is not None:
            self._row.append("".join(self._cell).strip())
            self._cell = None
        elif tag == "table":
            self._table = self._row = None

    def handle_data(self, data):
        self.text.append(data)
        if self._cell is not None:
            self._cell.append(data)

    def table(self, key) -> list[dict]:
        """Table ``key`` as dicts keyed by its header row."""
        head, *rows = self.tables[key]
        return [dict(zip(head, r)) for r in rows]


def parse(index: Path) -> _Collector:
    p = _Collector()
    p.feed(index.read_text(encoding="utf-8"))
    p.close()
    return p


def expected_boundary(ds: xr.Dataset, panel: fg.MapPanel) -> set:
    """Independent check: adjacent (along mu or gy) done case pairs of the panel with differing verdicts."""
    sel = np.ones(ds.sizes["case"], bool)
    for k, v in panel.key.items():
        sel &= ds[k].values == v
    idx = np.nonzero(sel & (ds.status.values == 1))[0]
    # neighbours on the figure's whole grid (every panel has it), not on the panel's own values
    mu_u, gy_u = list(np.unique(ds.mu.values)), list(np.unique(ds.gy.values))
    pos = {c: (mu_u.index(ds.mu.values[c]), gy_u.index(ds.gy.values[c])) for c in idx}
    out = set()
    for a in idx:
        for b in idx:
            (i, j), (k, l) = pos[a], pos[b]
            if (k - i, l - j) in ((0, 1), (1, 0)) and ds.squeal.values[a] != ds.squeal.values[b]:
                assert np.isfinite(ds.squeal.values[[a, b]]).all()
                out.add((int(a), int(b)))
    return out


def test_map_panels_cells_and_boundary():
    ds = synthetic_results(speeds=(10.0, 13.89), failed=[3], pending=[7, 8])
    panels = fg.map_panels(ds)
    assert len(panels) == 2 * 2  # two models x two speeds
    assert [set(p.key) for p in panels] == [{"speed", "preload", "contact_offset", "model"}] * 4
    for p in panels:
        assert p.value.shape == (len(MUS), len(GYS)) and p.duplicates == 0
        assert (p.case >= 0).all()
        cells = ds.isel(case=p.case.ravel())
        np.testing.assert_array_equal(cells.mu.values.reshape(p.case.shape), np.array(MUS)[:, None]
                                      + 0 * np.array(GYS)[None, :])
        np.testing.assert_array_equal(p.status.ravel(), cells.status.values)
        done = p.status == 1
        np.testing.assert_array_equal(p.value[done], ds.L_F2.values[p.case[done]])
        assert np.isnan(p.value[~done]).all()
        got = {(int(p.case[a]), int(p.case[b])) for a, b in p.boundary}
        assert got == expected_boundary(ds, p)
        assert 0 < done[p.squeal].sum() < done.sum()  # boundary actually crosses the panel
    first = panels[0]
    assert first.key["model"] == "contact" and first.key["speed"] == 10.0
    assert (first.status == 2).sum() == 0  # failed case 3 is a spoint case
    spoint = [p for p in panels if p.key["model"] == "spoint" and p.key["speed"] == 10.0][0]
    assert (spoint.status == 2).sum() == 1 and (spoint.status == 0).sum() == 2


def test_boundary_ignores_cells_without_verdict():
    status = np.array([[1, 0, 1], [1, 2, 1]])
    squeal = np.array([[False, False, True], [True, False, True]])
    assert fg.squeal_boundary(status, squeal) == [((0, 0), (1, 0))]


def test_irregular_grid_leaves_absent_cells():
    ds = synthetic_results(models=("spoint",)).isel(case=slice(1, None))  # drop (mu 0.3, gy 0)
    (p,) = fg.map_panels(ds)
    j = list(p.x).index(0.0)  # columns sorted by gy: gy = 0 is the last
    assert p.status.shape == (4, 5) and p.status[0, j] == fg.ABSENT and p.case[0, j] == -1
    assert (p.status == fg.ABSENT).sum() == 1 and (p.status[p.case >= 0] == 1).all()


def test_model_agreement_statistics():
    ds = synthetic_results(pending=[0], failed=[25])  # spoint case 0 pending, contact case 25 failed
    ds["squeal"].values[39] = 1.0 - ds.squeal.values[39]  # one CONTACT verdict disagrees
    ag = fg.match_models(ds)
    assert ag.n_pairs == 18 and ag.n_incomplete == 2
    np.testing.assert_array_equal(ds.mu.values[ag.case_a], ds.mu.values[ag.case_b])
    np.testing.assert_array_equal(ds.gy.values[ag.case_a], ds.gy.values[ag.case_b])
    assert set(ds.model.values[ag.case_a]) == {"spoint"} and set(ds.model.values[ag.case_b]) == {"contact"}
    dL = ds.L_F2.values[ag.case_a] - ds.L_F2.values[ag.case_b]
    assert ag.mean_abs_dL == pytest.approx(np.abs(dL).mean())
    assert ag.max_abs_dL == pytest.approx(np.abs(dL).max())
    agree = ds.squeal.values[ag.case_a] == ds.squeal.values[ag.case_b]
    assert agree.sum() == ag.n_pairs - 1
    assert ag.n_verdict_agree == agree.sum() and ag.verdict_agreement == pytest.approx(agree.mean())
    assert fg.match_models(synthetic_results(models=("spoint",))) is None


def test_friction_curves_and_histories(tmp_path):
    ds = synthetic_results()
    curves = fg.friction_curves(ds, tmp_path / "f.png")
    assert [c.curve.coulomb_mu for c in curves] == [0.3, 0.5] and curves[1].curve.mu.max() <= 0.5
    assert ds.squeal.values[19] == 1.0 and ds.squeal.values[7] == 0.0
    hist = fg.time_histories(ds, tmp_path / "h.png", tmp_path / "d.png", [19, 39])
    assert [h.case for h in hist] == [19, 39]
    t0, t1 = hist[0].detail
    assert t1 == ds.tail_time.values[19, -1]
    assert t1 - t0 == pytest.approx(3.0 / ds.dominant_frequency.values[19])  # three periods
    np.testing.assert_array_equal(hist[1].F2, ds.F2_tail.values[39])
    # a 150 Hz case: three periods exceed the stored tail, the detail is the whole tail
    (h7,) = fg.time_histories(ds, tmp_path / "h.png", tmp_path / "d.png", [7])
    assert h7.detail == (h7.t[0], h7.t[-1])
    assert (tmp_path / "h.png").stat().st_size > 0 and (tmp_path / "d.png").stat().st_size > 0


def test_time_history_draws_the_envelope_with_the_decided_window(tmp_path):
    """The time-history figure's envelope panel (issue 25, item 7): the stored envelope over the whole run, the
    decided window (window_start .. simulated_time), the state and the stored growth rate, and the fit line
    over the span kernels.squeal.state.growth reads from the stored envelope with the stored rate's slope
    (the synthetic envelope grows at ENV_RATE: the stored rate within 1 %); its CSV holds every window. A
    store without an envelope (made before it was stored) says so in the panel."""
    import matplotlib.pyplot as plt
    import pandas as pd
    from kernels.squeal import state as st
    ds = synthetic_results(envelopes=True)
    c = 19
    e = fg.load_envelope(ds, c)
    n = int(np.isfinite(ds.F2_envelope.values[c]).sum())
    np.testing.assert_array_equal(e.level, ds.F2_envelope.values[c, :n])
    np.testing.assert_array_equal(e.t, ds.envelope_time.values[c, :n])
    assert e.window == (ds.window_start.values[c], ds.simulated_time.values[c]) and e.state == "limit_cycle"
    assert e.growth_rate == ds.growth_rate.values[c] == pytest.approx(ENV_RATE, rel=0.01)
    dt = float(ds.dx.values[c] / ds.speed.values[c])
    M = st.envelope_steps(dt)
    g = st.growth(ds.F2_envelope.values[c, :n] / st.DB, np.zeros(n), st.LIMIT_CYCLE,
                  int(round(e.window[0] / dt)) // M, M, dt)
    assert (e.fit[0], e.fit[1]) == (e.t[g.first], e.t[g.last]) and g.last - g.first >= 10
    assert (e.fit[3] - e.fit[2]) / (e.fit[1] - e.fit[0]) == pytest.approx(st.DB * e.growth_rate, rel=1e-12)
    assert e.fit[2] == pytest.approx(np.interp(e.fit[0], e.t, e.level), abs=0.5)  # on the curve it fits
    hist = fg.time_histories(ds, tmp_path / "h.png", tmp_path / "d.png", [c, 39])
    assert [h.case for h in hist] == [c, 39]
    rows = pd.read_csv(tmp_path / "h.csv")
    env = rows[rows["F2 envelope [dB re 1 N]"].notna()]
    assert len(env[env["case"] == c]) == n and len(rows) - len(env) == 2 * N_TAIL
    inside = env[(env["case"] == c) & env["in decided window"].astype(bool)]["envelope t [s]"]
    assert len(inside) and inside.min() >= e.window[0] and inside.max() <= e.window[1]
    assert "F2 envelope [dB re 1 N]" not in pd.read_csv(tmp_path / "d.csv")  # the detail has no envelope
    # a store from before the envelope: no envelope, the panel says so
    old = synthetic_results()
    assert fg.load_envelope(old, c) is None
    fig, ax = plt.subplots()
    fg._envelope_panel(ax, fg.load_histories(old, [c]), {c: None})
    assert [t.get_text() for t in ax.texts] == ["no envelope stored"]
    plt.close(fig)
    fig, ax = plt.subplots()
    fg._envelope_panel(ax, hist[:1], {c: e})
    assert [t.get_text() for t in ax.get_legend().get_texts()] == [
        f"SPOINT (case {c}): limit cycle, growth rate {e.growth_rate:.3g} 1/s",
        "decided window (its metrics are reported)", "growth-rate fit over its span"]
    plt.close(fig)


def test_report_states_the_envelope_of_the_shown_cases(tmp_path):
    """The report's time-history caption and manifest name each shown case's state, stored growth rate and
    decided window; a store without envelopes says it has none."""
    ds = synthetic_results(envelopes=True)
    index = report.write_report(write_store(ds, tmp_path / "e.zarr"), tmp_path / "out", cases=[19])
    man = check_rendered(index, ds)
    (e,) = man["envelopes"]
    assert e["case"] == 19 and e["state"] == "limit_cycle" and e["growth_rate"] == ds.growth_rate.values[19]
    assert e["decided_window"] == [ds.window_start.values[19], ds.simulated_time.values[19]] and e["fit"]
    text = " ".join(parse(index).text)
    assert f"SPOINT (case 19): limit cycle, growth rate {report._fmt(e['growth_rate'])} 1/s" in text
    old = report.write_report(write_store(synthetic_results(), tmp_path / "o.zarr"), tmp_path / "out-old",
                              cases=[19])
    assert json.loads((old.parent / "report.json").read_text())["envelopes"] == [None]
    assert "no envelope stored" in " ".join(parse(old).text)


def check_rendered(index: Path, ds: xr.Dataset) -> dict:
    """Common checks of a rendered report; returns the manifest."""
    page = parse(index)
    assert {"summary", "maps", "agreement", "histories", "friction", "parameters", "provenance"} <= page.ids
    assert page.imgs, "report shows no figure"
    for src in page.imgs:
        f = index.parent / src
        assert f.is_file() and f.stat().st_size > 1000, f"figure {src} missing or empty"
        assert f.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    man = json.loads((index.parent / "report.json").read_text())
    assert sorted(page.imgs) == sorted(set(page.imgs)) == man["figures"]
    # every figure has its data as CSV next to it, linked from the page
    assert man["csv"] == sorted(src[:-4] + ".csv" for src in page.imgs)
    for csv in man["csv"]:
        assert csv in page.links and (index.parent / csv).stat().st_size > 0
    text = " ".join(page.text)
    for bad in ("<built-in", "object at 0x", "dict_values", "dict_keys", "np.float64(", "array(", "nan "):
        assert bad not in text, bad
    status = ds.status.values
    assert man["n_cases"] == ds.sizes["case"]
    assert (man["done"], man["pending"], man["failed"]) == tuple(int((status == s).sum()) for s in (1, 0, 2))
    panels = fg.map_panels(ds)
    assert len(man["stability_L_F2"]) == len(panels)
    for mp, p in zip(man["stability_L_F2"], panels):
        # every panel is drawn on the figure's whole grid (issue 30: cells line up across panels)
        n_cells = len(np.unique(ds.mu.values)) * len(np.unique(ds.gy.values))
        assert mp["n_cells"] == n_cells == mp["done"] + mp["pending"] + mp["failed"] + mp["absent"]
        assert {tuple(b) for b in mp["boundary"]} == expected_boundary(ds, p)
        cells = [c for c in np.ravel(mp["cases"]) if c >= 0]
        assert mp["squeal_cells"] == int(np.nansum(ds.squeal.values[cells] * (ds.status.values[cells] == 1)))
    return man


@pytest.fixture(scope="module")
def two_speeds(tmp_path_factory):
    """A report of two models at two speeds (36 and 50 km/h), one failed case: (dataset, index.html)."""
    tmp = tmp_path_factory.mktemp("two-speeds")
    ds = synthetic_results(speeds=(10.0, 13.89), failed=[3])
    return ds, report.write_report(write_store(ds, tmp / "run.zarr"), tmp / "out")


def test_report_renders(two_speeds):
    ds, index = two_speeds
    man = check_rendered(index, ds)
    assert len(man["figures"]) == 8  # maps of L_F2, frequency, speed; pairs; tails, detail, spectra; friction
    html = index.read_text()
    assert "&lt;b&gt;not html&lt;/b&gt;" in html  # spec text escaped, not injected
    assert "Newton iteration did not converge" in html
    assert man["spoint_vs_contact"]["n_pairs"] == 39  # 40 pairs, one with a failed case
    # default histories: the seed's case 5 (gy -0.01, mu 0.4) is quiet here (26 dB), so the loudest
    # squealing case and its CONTACT counterpart (issue 30: the default showed a quiet case)
    c0, c1 = man["time_histories"]
    sq = np.flatnonzero((ds.squeal.values == 1) & (ds.status.values == 1))
    loudest = sq[np.argmax(ds.L_F2.values[sq])]
    assert c0 == loudest and ds.gy.values[c1] == ds.gy.values[c0] and ds.mu.values[c1] == ds.mu.values[c0]
    assert {ds.model.values[c0], ds.model.values[c1]} == {"spoint", "contact"}


def test_default_history_is_the_seed_case_when_it_squeals():
    ds = synthetic_results()
    seed = (ds.mu.values == 0.4) & (ds.gy.values == -0.01)
    ds["squeal"] = ("case", np.where(seed, 1.0, ds.squeal.values))
    c0, c1 = report.default_cases(ds)
    assert seed[c0] and seed[c1] and {ds.model.values[c0], ds.model.values[c1]} == {"spoint", "contact"}


def test_report_of_partial_store_without_contact_or_tails(tmp_path):
    ds = synthetic_results(models=("spoint",), pending=range(8, 20), tails=False)
    ds = ds.drop_vars(["friction_s", "friction_mu", "friction_coulomb_mu", "friction_source"])
    index = report.write_report(write_store(ds, tmp_path / "p.zarr"), tmp_path / "out")
    man = check_rendered(index, ds)
    assert man["pending"] == 12 and man["stability_L_F2"][0]["pending"] == 12
    assert man["time_histories"] == [] and man["friction_curves"] == 0
    html = index.read_text()
    assert "Partial store: 12 of 20 cases still pending" in html
    assert "does not hold both SPOINT and CONTACT" in html


def test_report_cli_errors(tmp_path, capsys):
    import argparse
    assert report.main(argparse.Namespace(store=str(tmp_path / "nope.zarr"), out=str(tmp_path / "o"))) == 2
    assert "no sweep store at" in capsys.readouterr().err
    url = write_store(synthetic_results(models=("spoint",)), tmp_path / "s.zarr")
    with pytest.raises(ValueError, match="out of range"):
        report.write_report(url, tmp_path / "o", cases=[99])
    assert report.main(argparse.Namespace(store=url, out=str(tmp_path / "o"), cases=[99, 98])) == 2
    assert "--cases 99 98 (cases = [99, 98]) out of range" in capsys.readouterr().err  # the CLI's flag
    assert report.main(argparse.Namespace(store=url, out=str(tmp_path / "o"), cases=[2])) == 0
    assert json.loads((tmp_path / "o" / "report.json").read_text())["time_histories"] == [2]
    # through the `squeal` CLI (services/cli.py delegates to report.main)
    cli = pytest.importorskip("services.cli", reason="services/cli.py (sweep engineer) not there yet")
    assert cli.main(["report", url, "--out", str(tmp_path / "cli")]) == 0
    assert (tmp_path / "cli" / "index.html").stat().st_size > 0


def test_parameters_table_shows_the_values_in_display_units(two_speeds):
    ds, index = two_speeds
    page = parse(index)
    rows = {r["parameter"]: r for r in page.table("parameter-table")}
    assert set(rows) == set(fg.case_coords(ds))
    assert rows["mu"]["values"] == ", ".join(f"{m:.4g}" for m in MUS)
    assert rows["gy"]["values"] == ", ".join(f"{g:.4g}" for g in sorted(GYS))
    assert rows["speed"]["values"] == "36, 50" and rows["speed"]["units"] == "km/h (stored in m/s)"
    assert rows["preload"]["values"] == "65" and rows["preload"]["units"].startswith("kN")
    assert rows["model"]["values"] == "contact, spoint" and rows["model"]["units"] == ""
    assert rows["rail_model"]["values"] == "beam"


def test_map_titles_name_what_varies_with_units(two_speeds):
    _, index = two_speeds
    page = parse(index)
    titles = [r["panel"] for r in page.table("panels")]
    assert titles == ["36 km/h, CONTACT", "36 km/h, SPOINT", "50 km/h, CONTACT", "50 km/h, SPOINT"]
    html = index.read_text()
    assert "All panels: N0 = 65 kN, wheel contact offset = 0 mm." in html
    assert "preload=" not in html and "contact_offset=" not in html and "speed=" not in html


def test_frequency_map_masks_quiet_cases_out_of_the_colour_scale(tmp_path):
    ds = synthetic_results(models=("spoint",))
    ds["dominant_frequency"].values[:] = np.where(ds.squeal.values == 1, 800.0 + ds.mu.values * 100,
                                                  3500.0)  # quiet: a noise peak far above the tones
    panels = fg.stability_maps(ds, tmp_path / "f.png", "dominant_frequency", mask_quiet=True)
    (p,) = panels
    done = p.status == 1
    np.testing.assert_array_equal(p.masked, done & ~p.squeal)
    assert 0 < p.masked.sum() < done.sum()
    sq_f = ds.dominant_frequency.values[ds.squeal.values == 1]
    assert p.scale == (sq_f.min(), sq_f.max())  # 3500 Hz of the quiet cases does not set the scale
    import pandas as pd
    csv = pd.read_csv(tmp_path / "f.csv")
    assert len(csv) == p.status.size
    assert (csv["coloured"] == csv["squeal"]).all()
    # the L_F2 map colours every done cell
    (q,) = fg.stability_maps(ds, tmp_path / "l.png", "L_F2")
    assert not q.masked.any() and q.scale == (np.nanmin(ds.L_F2.values), np.nanmax(ds.L_F2.values))


def test_spoint_vs_contact_pairs_only_the_same_duration(tmp_path):
    ds = synthetic_results(durations={"contact": 0.05})
    ag = fg.match_models(ds)
    assert ag.n_pairs == 20 and ag.n_compared == 0
    assert set(ag.mismatch) == {"duration 0.5 s vs 0.05 s"}
    assert np.isnan(ag.mean_abs_dL) and ag.n_verdict_agree == 0
    index = report.write_report(write_store(ds, tmp_path / "m.zarr"), tmp_path / "out")
    page = parse(index)
    assert "20 of 20 pairs ran with another duration or analysis window (duration 0.5 s vs 0.05 s)" in \
        " ".join(" ".join(page.text).split())
    pairs = page.table("pairs")
    assert len(pairs) == 20 and {r["mismatch"] for r in pairs} == {"duration 0.5 s vs 0.05 s"}
    assert {r["dL [dB]"] for r in pairs} == {"—"}
    # half the CONTACT cases rerun at 0.5 s: those pair, the 0.05 s ones are not taken
    same = synthetic_results()
    mixed = xr.concat([ds, same.isel(case=np.flatnonzero(same.model.values == "contact")[:10])], "case",
                      data_vars="all")
    mixed = mixed.assign_coords(case=np.arange(mixed.sizes["case"]))
    ag = fg.match_models(mixed)
    assert ag.n_pairs == 20 and ag.n_compared == 10
    assert np.all(mixed.duration.values[ag.case_b[ag.comparable]] == 0.5)
    dL = mixed.L_F2.values[ag.case_a] - mixed.L_F2.values[ag.case_b]
    assert ag.max_abs_dL == pytest.approx(np.abs(dL[ag.comparable]).max())


def test_window_mismatch_is_stated():
    ds = synthetic_results()
    dx = ds.dx.values.copy()
    dx[ds.model.values == "contact"] = 0.25e-3
    ds = ds.assign_coords(dx=("case", dx))
    ag = fg.match_models(ds)
    assert ag.n_compared == 0
    assert ag.mismatch[0].startswith("analysis window 10.8 ms vs 5.4 ms (300 steps of Δx = 0.5 / 0.25 mm)")


def test_histories_group_models_with_captions_and_metric_spectra(tmp_path):
    ds = synthetic_results(speeds=(10.0, 13.89))
    picks = [int(np.flatnonzero((ds.mu.values == 0.4) & (ds.gy.values == -0.01) & (ds.speed.values == v)
                                & (ds.model.values == m))[0]) for v in (13.89, 10.0) for m in ("spoint", "contact")]
    hist = fg.time_histories(ds, tmp_path / "h.png", tmp_path / "d.png", picks, tmp_path / "s.png")
    assert [h.caption for h in hist] == ["μ = 0.4, γ2 = -0.01, 50 km/h"] * 2 + ["μ = 0.4, γ2 = -0.01, 36 km/h"] * 2
    groups = fg.group_histories(hist)
    assert [[h.model for h in g] for g in groups] == [["contact", "spoint"]] * 2  # SPOINT drawn last, on top
    assert hist[0].label == f"SPOINT (case {picks[0]})"
    for h in hist:
        assert h.window == 300  # the analysis window of the store's settings (tail: 400)
        f_ref, _ = spectrum_peak(h.F2, ds.tail_time.values[h.case, 1] - ds.tail_time.values[h.case, 0], 300)
        assert h.f[np.argmax(h.P)] == pytest.approx(f_ref, rel=1e-9)  # the metric's own spectrum
        assert abs(f_ref - ds.dominant_frequency.values[h.case]) <= 1 / (300 * 0.5e-3 / ds.speed.values[h.case])
    import pandas as pd
    spec = pd.read_csv(tmp_path / "s.csv")
    assert sorted(set(spec["case"])) == sorted(picks) and len(spec) == sum(h.f.size for h in hist)
    tails = pd.read_csv(tmp_path / "h.csv")
    assert len(tails) == 4 * N_TAIL and set(tails["speed [km/h]"].round(6)) == {36.0, 50.004}
    np.testing.assert_array_equal(tails[tails["case"] == picks[1]]["F2 [N]"], ds.F2_tail.values[picks[1]])


def test_report_cases_option_selects_the_histories(tmp_path, capsys):
    ds = synthetic_results()
    url = write_store(ds, tmp_path / "c.zarr")
    from services import cli
    assert cli.main(["report", url, "--out", str(tmp_path / "o"), "--cases", "7", "27", "3"]) == 0
    man = json.loads((tmp_path / "o" / "report.json").read_text())
    assert man["time_histories"] == [7, 27, 3]
    items = [r for r in parse(tmp_path / "o" / "index.html").text if "case " in r and ": " in r]
    assert "μ = 0.4, γ2 = -0.01, 50 km/h: CONTACT (case 27), SPOINT (case 7)" in items
    assert "μ = 0.3, γ2 = -0.02, 50 km/h: SPOINT (case 3)" in items


def test_friction_curve_legends_name_the_speed(tmp_path):
    ds = synthetic_results(speeds=(10.0, 13.89))
    curves = fg.friction_curves(ds, tmp_path / "f.png")
    assert [c.label for c in curves] == ["μ = 0.3, 36 km/h (from contact)", "μ = 0.5, 36 km/h (from contact)",
                                         "μ = 0.3, 50 km/h (from contact)", "μ = 0.5, 50 km/h (from contact)"]
    import pandas as pd
    csv = pd.read_csv(tmp_path / "f.csv")
    assert set(zip(csv["curve"], csv["speed [km/h]"].round(2))) == {(0, 36.0), (1, 36.0), (2, 50.0), (3, 50.0)}


def test_speed_maps_panel_per_friction_and_model(tmp_path):
    speeds = (20 / 3.6, 50 / 3.6, 80 / 3.6)
    ds = synthetic_results(speeds=speeds, failed=[5])
    panels = fg.stability_maps(ds, tmp_path / "v.png", "L_F2", rows="speed", cols="gy")
    assert len(panels) == 2 * len(MUS)
    assert [p.title for p in panels[:2]] == ["CONTACT, μ = 0.3", "CONTACT, μ = 0.4"]
    for p in panels:
        np.testing.assert_allclose(p.y, speeds) and np.testing.assert_array_equal(p.x, sorted(GYS))
        for (i, j), c in np.ndenumerate(p.case):
            assert ds.speed.values[c] == p.y[i] and ds.gy.values[c] == p.x[j] and ds.mu.values[c] == p.key["mu"]
            assert p.status[i, j] == ds.status.values[c]
    index = report.write_report(write_store(ds, tmp_path / "v.zarr"), tmp_path / "out")
    man = check_rendered(index, ds)
    assert len(man["speed_map_L_F2"]) == 2 * len(MUS)
    rows = parse(index).table("speed-panels")
    assert rows[0] == {"panel": "CONTACT, μ = 0.3", "speeds (km/h)": "20, 50, 80", "cells": "15",
                       "done": "15", "squeal": str(int(np.nansum(ds.squeal.values[(ds.mu.values == 0.3)
                                                                            & (ds.model.values == "contact")])))}
    import pandas as pd
    csv = pd.read_csv(index.parent / "figures" / "speed_map_L_F2.csv")
    assert sorted(csv["speed [km/h]"].round(6).unique()) == [20, 50, 80]
    assert (csv["status"] == "failed").sum() == 1
    k = csv[csv["case"] == 7].iloc[0]
    assert k["L_F2 [dB re 1 N]"] == pytest.approx(ds.L_F2.values[7])


def test_csv_of_the_maps_holds_every_cell(tmp_path):
    ds = synthetic_results(pending=[4], failed=[5])
    index = report.write_report(write_store(ds, tmp_path / "c.zarr"), tmp_path / "out")
    import pandas as pd
    csv = pd.read_csv(index.parent / "figures" / "stability_L_F2.csv")
    assert sorted(csv["case"]) == list(range(ds.sizes["case"]))
    by = csv.set_index("case")
    assert by.loc[4, "status"] == "pending" and by.loc[5, "status"] == "failed"
    done = ds.status.values == 1
    np.testing.assert_allclose(by.loc[np.flatnonzero(done), "L_F2 [dB re 1 N]"], ds.L_F2.values[done])
    assert set(by["speed [km/h]"].round(3)) == {50.004}
    pairs = pd.read_csv(index.parent / "figures" / "spoint_vs_contact.csv")
    assert len(pairs) == 18 and pairs["mismatch"].isna().all()


# ---------------------------------------------------------------- remote (moto S3) ----------

def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def s3(monkeypatch):
    """A moto S3 server on a free loopback port; yields fsspec storage options for it."""
    pytest.importorskip("s3fs")
    from moto.server import ThreadedMotoServer

    for k, v in {"AWS_ACCESS_KEY_ID": "testing", "AWS_SECRET_ACCESS_KEY": "testing",
                 "AWS_DEFAULT_REGION": "us-east-1"}.items():
        monkeypatch.setenv(k, v)
    port = free_port()
    server = ThreadedMotoServer(ip_address="127.0.0.1", port=port, verbose=False)
    server.start()
    opts = {"endpoint_url": f"http://127.0.0.1:{port}", "key": "testing", "secret": "testing"}
    try:
        import urllib.request

        import s3fs
        # moto keeps its backends per process, across servers: start from an empty S3
        urllib.request.urlopen(urllib.request.Request(f"{opts['endpoint_url']}/moto-api/reset",
                                                      method="POST"), timeout=10).close()
        s3fs.S3FileSystem.clear_instance_cache()
        s3fs.S3FileSystem(**opts).mkdir("bucket")
        yield opts
    finally:
        server.stop()


def _listing(opts, root):
    import s3fs
    fs = s3fs.S3FileSystem(**opts, skip_instance_cache=True)
    return {p: i.get("ETag") for p, i in fs.find(root, detail=True).items()}


@pytest.mark.slow
def test_report_of_remote_store_is_read_only(tmp_path, s3):
    ds = synthetic_results(models=("spoint",), pending=[5])
    ds.to_zarr("s3://bucket/run.zarr", mode="w", consolidated=True, zarr_format=3, storage_options=s3)
    before = _listing(s3, "bucket/run.zarr")
    index = report.write_report("s3://bucket/run.zarr", tmp_path / "out", storage_options=s3)
    check_rendered(index, ds)
    assert _listing(s3, "bucket/run.zarr") == before  # nothing written to the store


# ---------------------------------------------------------------- demo store ----------------

@pytest.fixture(scope="module")
def demo_store(tmp_path_factory):
    """The shipped demo sweep, run once through the sweep service into a temporary store."""
    from services.runner import run_sweep
    store = str(tmp_path_factory.mktemp("demo") / "demo.zarr")
    summary = run_sweep("demo", store, workers=1, threads=1, progress=None)
    assert summary.pending == 0
    return store


@pytest.mark.slow
@pytest.mark.skipif(not (ROOT / "services" / "runner.py").exists(),
                    reason="services/runner.py (sweep engineer) not there yet: no demo store to render")
def test_demo_store_renders(tmp_path, demo_store):
    index = report.write_report(demo_store, tmp_path / "out")
    ds = xr.open_zarr(demo_store).load()
    man = check_rendered(index, ds)
    assert man["done"] + man["failed"] == ds.sizes["case"] and man["pending"] == 0
    # one map panel per model present (the demo varies mu and gy only)
    assert sorted(p["key"]["model"] for p in man["stability_L_F2"]) == sorted(
        {str(m) for m in ds.model.values})
    assert sum(p["n_cells"] - p["absent"] for p in man["stability_L_F2"]) == ds.sizes["case"]
    if "F2_tail" in ds and man["done"]:
        assert man["time_histories"], "the demo stores tails: the report must show some"


# ---------------------------------------------------------------- headless Chromium ---------

#: what a raw Python object looks like when a template prints it instead of its value
REPRS = ("<built-in", "object at 0x", "dict_values", "dict_keys", "dict_items", "<bound method",
         "<function", "np.float64(", "np.str_(", "array(", "Timestamp(", "None</td>", ">nan<")


def _chromium(tmp_path, index, *args):
    cmd = [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
           "--disable-background-networking", "--disable-component-update", "--disable-sync",
           "--disable-dev-shm-usage", f"--user-data-dir={tmp_path / 'profile'}", *args, index.as_uri()]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr[-2000:]
    return r.stdout


@pytest.mark.slow
@pytest.mark.skipif(not os.access(CHROMIUM, os.X_OK),
                    reason=f"Chromium not installed at {CHROMIUM} (Debian: apt-get install -y chromium)")
def test_report_screenshot_in_headless_chromium(tmp_path):
    ds = synthetic_results(speeds=(20 / 3.6, 50 / 3.6), failed=[2], durations={"contact": 0.05}, envelopes=True)
    index = report.write_report(write_store(ds, tmp_path / "r.zarr"), tmp_path / "out")
    # the page as the browser has it (after parsing): no raw Python reprs anywhere in it
    dom = _chromium(tmp_path, index, "--dump-dom")
    assert "<h1>curve-squeal report: synthetic</h1>" in dom
    for bad in REPRS:
        assert bad not in dom, bad
    # 8 figures, and the state and growth-rate maps of the state metrics the envelopes come with
    assert dom.count("<img") == 10 and "km/h" in dom
    assert 'src="figures/stability_state.png"' in dom and 'src="figures/stability_growth_rate.png"' in dom
    assert "the decided window shaded" in dom and "limit cycle, growth rate" in dom  # the envelope panel
    _screenshot_is_drawn(tmp_path, index)


@pytest.mark.slow
@pytest.mark.skipif(not os.access(CHROMIUM, os.X_OK),
                    reason=f"Chromium not installed at {CHROMIUM} (Debian: apt-get install -y chromium)")
def test_demo_like_report_in_headless_chromium(tmp_path, monkeypatch):
    """issue 30, as the browser shows it: the sound maps (L_WA, L_pA at 7.5 m), the frequency maps binned
    by wheel mode and the sound-mode map, the table of squealing cases, the link to one CSV of all cases,
    the floors stated, the absolute store URL; every linked file exists."""
    monkeypatch.chdir(tmp_path)
    ds = _demo_like()
    index = report.write_report(write_store(ds, "demo.zarr"), "out")
    dom = _chromium(tmp_path, index.resolve(), "--dump-dom")
    for bad in REPRS:
        assert bad not in dom, bad
    for png in ("stability_L_F2", "stability_L_WA", "stability_L_pA", "stability_dominant_frequency",
                "stability_sound_mode_frequency"):
        assert f'src="figures/{png}.png"' in dom, png
    assert 'id="squealing-table"' in dom and 'href="cases.csv"' in dom
    assert "binned by wheel mode" in dom and "below 0 dB" in dom and "below 40 dB(A)" in dom
    assert str(tmp_path / "demo.zarr") in dom  # provenance: absolute
    page = parse(index)
    n_sq = int(((ds.squeal.values > 0.5) & (ds.status.values == 1)).sum())
    assert len(page.table("squealing-table")) == n_sq > 0
    for href in page.links + page.imgs:
        if "://" not in href and not href.startswith("#"):
            assert (index.parent / href).is_file(), href
    _screenshot_is_drawn(tmp_path, index.resolve())


def _screenshot_is_drawn(tmp_path, index):
    shot = tmp_path / "shot.png"
    _chromium(tmp_path, index, "--window-size=1280,2400", f"--screenshot={shot}")
    data = shot.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    import matplotlib.image as mpimg
    img = mpimg.imread(str(shot))
    assert img.shape[:2] == (2400, 1280)
    # the page drew more than a blank sheet: a substantial share of non-white pixels (text, figures)
    assert (img[..., :3].mean(axis=2) < 0.9).mean() > 0.05
    shutil.rmtree(tmp_path / "profile", ignore_errors=True)


def test_sound_power_map_next_to_the_force_level(tmp_path):
    """With an L_WA per case the report maps it on the same panels, with the same squeal boundary, and its CSV
    holds every done case's value; without it (a store from before the sound model) no sound map."""
    import pandas as pd
    ds = synthetic_results(failed=[5])
    ds["L_WA"] = ("case", ds.L_F2.values + 55.0, {"units": "dB(A) re 1e-12 W",
                                                  "long_name": "A-weighted sound power level of the wheel"})
    index = report.write_report(write_store(ds, tmp_path / "s.zarr"), tmp_path / "out")
    man = json.loads((index.parent / "report.json").read_text())
    assert "figures/stability_L_WA.png" in man["figures"]
    assert [p["boundary"] for p in man["stability_L_WA"]] == [p["boundary"] for p in man["stability_L_F2"]]
    by = pd.read_csv(index.parent / "figures" / "stability_L_WA.csv").set_index("case")
    done = ds.status.values == 1
    np.testing.assert_allclose(by.loc[np.flatnonzero(done), "L_WA [dB(A) re 1e-12 W]"], ds.L_WA.values[done])
    assert "A-weighted sound power level" in " ".join(parse(index).text)
    plain = report.write_report(write_store(synthetic_results(), tmp_path / "p.zarr"), tmp_path / "out2")
    assert "stability_L_WA" not in json.loads((plain.parent / "report.json").read_text())


def test_sound_spectrum_by_mode_of_the_shown_cases(tmp_path):
    """With sound_power_mode stored, the shown cases get their A-weighted sound power by wheel mode (PNG + CSV);
    the CSV's levels are 10 log10(W / 1 pW) + A(f) of the stored powers (IEC 61672 A-weighting)."""
    import pandas as pd
    from kernels.sound.power import a_weighting
    ds = synthetic_results()
    f = np.array([445.0, 1207.0, 2162.0])
    rng = np.random.default_rng(3)
    W = 10 ** rng.uniform(-6, -2, (ds.sizes["case"], f.size))
    ds = ds.assign_coords(wheel_mode=("wheel_mode", np.arange(3)), wheel_mode_frequency=("wheel_mode", f),
                          wheel_mode_nodal_diameters=("wheel_mode", np.array([2, 3, 4])))
    ds["sound_power_mode"] = (("case", "wheel_mode"), W, {"units": "W", "long_name": "sound power per mode"})
    index = report.write_report(write_store(ds, tmp_path / "m.zarr"), tmp_path / "out")
    man = json.loads((index.parent / "report.json").read_text())
    assert man["sound_spectra"] and "figures/sound_spectrum.png" in man["figures"]
    csv = pd.read_csv(index.parent / "figures" / "sound_spectrum.csv")
    assert sorted(set(csv["case"])) == sorted(man["sound_spectra"])
    c = int(csv["case"].iloc[0])
    got = csv[csv["case"] == c].sort_values("wheel mode")["L_WA [dB(A) re 1 pW]"].to_numpy()
    np.testing.assert_allclose(got, 10 * np.log10(W[c] / 1e-12) + a_weighting(f), rtol=1e-12)


# ---------------------------------------------------------------- issue 30: figures an engineer reads --

def _demo_like(seed=0, modes=True):
    """SPOINT on the 4 x 5 grid, FASTSIM on a 2 x 2 subset of it, wheel modes, frequencies scattered over
    the FFT bins next to 890 Hz (861/889/917) and one case at the 445 Hz mode itself, quiet cases at -80 dB."""
    ds = synthetic_results(models=("spoint", "fastsim"), tails=False, seed=seed)
    keep = [k for k in range(ds.sizes["case"]) if ds.model.values[k] == "spoint"
            or (ds.mu.values[k] in (0.4, 0.5) and ds.gy.values[k] in (-0.01, -0.02))]
    ds = ds.isel(case=keep).assign_coords(case=np.arange(len(keep)))
    sq = ds.squeal.values > 0.5
    rng = np.random.default_rng(seed)
    f = np.where(sq, rng.choice([861.0, 889.0, 917.0], sq.size), 150.0)
    f[np.flatnonzero(sq)[0]] = 445.0
    ds["dominant_frequency"] = ("case", f, {"units": "Hz"})
    L = np.where(sq, ds.L_F2.values, np.where(np.arange(sq.size) % 3 == 0, -80.0, ds.L_F2.values))
    ds["L_F2"] = ("case", L, {"units": "dB re 1 N"})
    ds["L_WA"] = ("case", L + 57.0, {"units": "dB(A) re 1 pW"})
    ds["L_pA"] = ("case", L + 57.0 - 25.3, {"units": "dB(A) re 20 uPa"})
    ds["sound_mode_frequency"] = ("case", np.where(sq, 445.0, 1207.0), {"units": "Hz"})
    if modes:
        ds = ds.assign_coords(wheel_mode=("wheel_mode", np.arange(6)),
                              wheel_mode_frequency=("wheel_mode", np.array([337., 445., 445., 1207., 1207., 2162.])),
                              wheel_mode_nodal_diameters=("wheel_mode", np.array([0, 2, 2, 3, 3, 4])))
    return ds


def test_level_maps_leave_cells_below_their_floor_out_of_the_scale(tmp_path):
    """issue 30: the L_F2 scale ran from -80 dB (numerically quiet cells) and squeezed 15-62 dB; negative
    L_WA was printed. Every level map masks the done cells below its stated floor."""
    import pandas as pd
    ds = _demo_like()
    for var in ("L_F2", "L_WA", "L_pA"):
        panels = fg.stability_maps(ds, tmp_path / f"{var}.png", var)
        floor = fg.FLOORS[var]
        below = [(p.status == 1) & (p.value < floor) for p in panels]
        assert sum(b.sum() for b in below) > 0
        for p, b in zip(panels, below):
            assert (p.masked == b).all() and p.scale[0] >= floor
        csv = pd.read_csv(tmp_path / f"{var}.csv").set_index("case")
        v = ds[var].values
        assert (csv["coloured"] == (v[csv.index] >= floor)).all()


def test_frequency_maps_are_binned_by_wheel_mode(tmp_path):
    """issue 30: the colour scale spanned 875-900 Hz, FFT bins shown as colour. 861, 889 and 917 Hz (the
    bins next to 2 x 445 Hz at 27.8 Hz resolution) share one bin named as the 445 Hz mode's 2nd harmonic;
    445 Hz is the mode itself; the sound-mode map names the mode that radiates."""
    ds = _demo_like()
    panels = fg.stability_maps(ds, tmp_path / "f.png", "dominant_frequency", mask_quiet=True, floor=-np.inf,
                               bins=fg.mode_bins("dominant_frequency"))
    f = ds.dominant_frequency.values
    code = {int(c): int(b) for p in panels for c, b in zip(p.case.ravel(), p.bin.ravel()) if b >= 0}
    sq = np.flatnonzero((ds.squeal.values > 0.5) & (ds.status.values == 1))
    assert set(code) == set(sq.tolist())
    harmonic = {code[c] for c in sq if f[c] > 800}
    assert len(harmonic) == 1 and {code[c] for c in sq if f[c] == 445.0} != harmonic
    bins = fg.mode_bins("dominant_frequency")(ds, list(sq))
    assert bins.labels[harmonic.pop()] == "2 × 445 Hz = 890 Hz (2nd harmonic of wheel mode n = 2, 445 Hz)"
    assert "wheel mode n = 2, 445 Hz" in bins.labels
    # without wheel modes in the store: near frequencies share a bin, 445 Hz is apart
    plain = fg.mode_bins("dominant_frequency")(_demo_like(modes=False).drop_vars("sound_mode_frequency"), list(sq))
    assert len(set(plain.code[c] for c in sq if f[c] > 800)) == 1 and len(plain.labels) == 2
    smode = fg.mode_bins("sound_mode_frequency")(ds, list(sq))
    assert smode.labels == ("wheel mode n = 2, 445 Hz",)


def test_panels_share_one_grid_and_numbers_are_on_all_or_none(tmp_path):
    """issue 30: a 2 x 2 reference panel was drawn as large as the map, so cells did not line up, and it
    alone carried numbers. Every panel now has the union grid; cells sit at their own (mu, gy)."""
    ds = _demo_like()
    panels = fg.stability_maps(ds, tmp_path / "m.png", "L_F2")
    assert len({p.status.shape for p in panels}) == 1 and panels[0].status.shape == (len(MUS), len(GYS))
    fast = next(p for p in panels if p.key["model"] == "fastsim")
    for i, j in zip(*np.nonzero(fast.case >= 0)):
        c = fast.case[i, j]
        assert ds.mu.values[c] == fast.y[i] and ds.gy.values[c] == fast.x[j] and ds.model.values[c] == "fastsim"
    assert (fast.status == fg.ABSENT).sum() == fast.status.size - 4


def test_cell_numbers_take_their_contrast_from_the_colour():
    import matplotlib.pyplot as plt
    cm = plt.get_cmap("viridis")
    assert fg._text_colour(cm(0.0)) == "white" and fg._text_colour(cm(1.0)) == "black"
    assert fg._text_colour(plt.get_cmap("magma")(0.05)) == "white"


def test_squealing_cases_table_and_one_csv_of_all_cases(tmp_path, monkeypatch):
    """issue 30: no list of squealing cases, no CSV of all cases, a relative store path in provenance.
    The table is loudest first and shows the lead's state and growth rate when the store has them."""
    import pandas as pd
    ds = _demo_like()
    n = ds.sizes["case"]
    state = np.where(ds.squeal.values > 0.5, 3, 1).astype(np.int8)
    ds["state"] = ("case", state, {"units": "1", "flag_values": [0, 1, 2, 3, 4],
                                   "flag_meanings": "undecided decaying growing limit_cycle irregular"})
    ds["growth_rate"] = ("case", np.linspace(-5, 5, n), {"units": "1/s"})
    monkeypatch.chdir(tmp_path)
    index = report.write_report(write_store(ds, "rel.zarr"), "out")
    page = parse(index)
    rows = page.table("squealing-table")
    sq = np.flatnonzero((ds.squeal.values > 0.5) & (ds.status.values == 1))
    order = sq[np.argsort(-ds.L_pA.values[sq], kind="stable")]
    assert [int(r["case"]) for r in rows] == order.tolist()
    assert {r["state"] for r in rows} == {"limit cycle"}
    assert [float(r["growth rate (1/s)"]) for r in rows] == pytest.approx(ds.growth_rate.values[order], rel=5e-3)  # 3 digits shown
    assert str(tmp_path / "rel.zarr") in " ".join(page.text)  # absolute store URL in provenance
    assert "cases.csv" in page.links
    csv = pd.read_csv(index.parent / "cases.csv")
    assert len(csv) == n and (csv["case"] == np.arange(n)).all()
    np.testing.assert_allclose(csv["L_F2 [dB re 1 N]"], ds.L_F2.values)
    assert (csv["state meaning"].to_numpy() == np.where(state == 3, "limit cycle", "decaying")).all()
    assert "speed [km/h]" in csv.columns
    # without state/growth rate (stores before the lead's metrics) the columns are left out
    plain = parse(report.write_report(write_store(_demo_like(), "p.zarr"), "out2")).tables["squealing-table"][0]
    assert "state" not in plain and "growth rate (1/s)" not in plain and "L_pA at 7.5 m (dB(A))" in plain


def test_throughput_leaves_the_first_batch_compile_out():
    ds = synthetic_results(models=("spoint",), tails=False)
    rt = np.full(ds.sizes["case"], 0.01)
    rt[:5] = 4.0  # the first batch carries a 20 s compile
    ds["runtime"] = ("case", rt, {"units": "s"})
    row = report._status_summary(ds, ds.status.values)[0]
    n = ds.sizes["case"]
    assert float(row["rate"]) == pytest.approx(100.0) and float(row["rate_all"]) == pytest.approx(n / rt.sum(), rel=1e-3)


def test_frequency_axis_reads_in_plain_hertz():
    """issue 30: the mode-power axis read "2×10²"."""
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots()
    ax.plot([150, 5500], [0, 1])
    fg._hz_log_axis(ax, [202.0, 445.0, 5185.0])
    fig.canvas.draw()
    labels = [t.get_text() for t in ax.get_xticklabels()]
    plt.close(fig)
    assert labels == ["200", "500", "1000", "2000", "5000"]
