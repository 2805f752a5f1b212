"""Static HTML report of a results store: ``squeal report STORE --out DIR``.

The report is one ``index.html`` (rendered from ``templates/report.html.j2``) plus PNG figures under
``figures/``, each with the CSV of its data beside it (linked from the page), and ``report.json``, a
manifest of what every figure shows (cell counts, squeal boundaries, agreement statistics) for scripts
and tests. Parameters are shown in the units people use (speeds in km/h:
:data:`services.figures.DISPLAY`). The store is only read, never written, so the report works on a
sweep that is still running (pending cases are shown as such) and on remote URLs.
"""

from __future__ import annotations

import json
import sys
import math
from pathlib import Path

import jinja2
import numpy as np
import xarray as xr

from kernels.squeal.metrics import METRICS, SQUEAL_LEVEL_DB, SQUEAL_TONALITY_DB
from kernels.stability.linear import LINEAR_METRICS

from . import figures as fg
from . import outdir
from . import prescreen as ps
from .mitigations import mitigation_figure, mitigation_rows
from .friction_laws import local_law_figure
from . import store as st

#: the seed's "case 5" (paper Figs. 3-4): gy = -0.01, mu = 0.4; default choice for time histories
SEED_CASE = {"gy": -0.01, "mu": 0.4}
_TAIL_VARS = ("F2_tail", "F3_tail", "F2_envelope", "envelope_time")
_MAX_TABLE_ROWS = 200


def default_cases(ds: xr.Dataset) -> list[int]:
    """Cases whose time histories the report shows when none are asked for.

    The stored case nearest to the seed's case 5 (gy = -0.01, mu = 0.4) -- or, when that one does not
    squeal and another does, the squealing case of the largest L_F2 -- plus its counterparts of the
    other contact models (same parameters otherwise), among the done cases with stored tails.
    """
    have = fg.cases_with_tails(ds)
    if have.size == 0:
        return []
    gy, mu = ds["gy"].values[have].astype(float), ds["mu"].values[have].astype(float)
    first = int(have[np.argmin(np.abs(gy - SEED_CASE["gy"]) / 0.01 + np.abs(mu - SEED_CASE["mu"]) / 0.1)])
    sq = st.flags(ds)[have]
    if not st.flags(ds)[first] and sq.any():
        # issue 30: a quiet case's history shows nothing; then the loudest squealing case
        L = st.values(ds, "L_F2").astype(float)[have]
        first = int(have[sq][np.nanargmax(L[sq])])
    names = [n for n in fg.case_coords(ds) if n != "model" and n not in fg.MODEL_SETTINGS]
    key = fg._match_key(ds, first, names)
    return [first] + [int(c) for c in have if c != first and fg._match_key(ds, c, names) == key]


def _fmt(v) -> str:
    if isinstance(v, (bool, np.bool_)):
        return "yes" if v else "no"
    if isinstance(v, (float, np.floating)):
        return "—" if math.isnan(v) else f"{v:.4g}"
    return str(v)


def _parameters(ds: xr.Dataset) -> list[dict]:
    """One row per case parameter: name, display unit, description, distinct values (display units)."""
    rows = []
    for name, v in ds.coords.items():
        if v.dims != ("case",) or name in ("case", "case_key"):
            continue
        u = np.unique(st.values(ds, name))
        si = v.attrs.get("units", "")
        text = u.dtype.kind in "USO"
        shown = ", ".join(_fmt(x if text else fg.display(name, x)) for x in u[:12])
        shown += f", … ({len(u)} values)" if len(u) > 12 else ""
        units = "" if text else fg.unit(name, si)
        if units and si and units != si and si != "1":
            units += f" (stored in {si})"
        rows.append({"name": name, "units": units, "long_name": v.attrs.get("long_name", ""),
                     "n": len(u), "shown": shown})
    return rows


def _status_summary(ds: xr.Dataset, status: np.ndarray) -> list[dict]:
    models = st.values(ds, "model") if "model" in ds.variables else np.full(len(status), "all")
    # the pre-screen's linear cases apart from the time loops of their model
    models = np.where(fg.time_cases(ds), models.astype(str), np.char.add(models.astype(str), " linear"))
    sq = st.flags(ds)
    rt = ds["runtime"].values.astype(float) if "runtime" in ds else np.full(len(status), np.nan)
    rows = []
    for m in np.unique(models):
        sel = models == m
        done = sel & (status == st.DONE)
        kernel = float(np.nansum(rt[done]))
        # the median case's kernel time: the first batch of a run also carries the kernel compilation
        # (tens of seconds from a cold cache), which the sum includes and a throughput should not
        per = float(np.nanmedian(rt[done])) if np.isfinite(rt[done]).any() else float("nan")
        rows.append({"model": m, "cases": int(sel.sum()), "done": int(done.sum()),
                     "pending": int((sel & (status == st.PENDING)).sum()),
                     "failed": int((sel & (status == st.FAILED)).sum()),
                     # a linear case has no verdict: not 0 squealing, none
                     "squeal": "—" if m.endswith(" linear") else int((done & sq).sum()), "runtime": _fmt(kernel),
                     "rate": _fmt(1.0 / per) if per > 0 else "—",
                     "rate_all": _fmt(done.sum() / kernel) if kernel > 0 else "—"})
    return rows


def _failed(ds: xr.Dataset, status: np.ndarray) -> list[dict]:
    idx = np.nonzero(status == st.FAILED)[0][:_MAX_TABLE_ROWS]
    names = [n for n in ("case_key", "model", "mu", "gy", "speed", "reason") if n in ds.variables]
    col = {n: st.values(ds, n) for n in names}
    head = {n: fg.csv_column(n) if n in fg.DISPLAY else n for n in names}
    return [{"case": int(c), **{head[n]: _fmt(fg.display(n, v[c])) for n, v in col.items()}} for c in idx]


def _reasons(ds: xr.Dataset, status: np.ndarray) -> list[tuple[str, int]]:
    """Distinct failure reasons with their case counts, most frequent first."""
    if "reason" not in ds.variables:
        return []
    r = st.values(ds, "reason")[status == st.FAILED]
    u, n = np.unique(r, return_counts=True)
    return [(str(a), int(b)) for a, b in sorted(zip(u, n), key=lambda t: -t[1])]


#: state codes of the lead's ``state`` metric, when a store has it without flag attributes
_STATES = ("undecided", "decaying", "growing", "limit_cycle", "irregular", "stationary")


def _meanings(ds: xr.Dataset, name: str) -> dict:
    """Code -> meaning of a coded variable (its ``flag_values``/``flag_meanings``)."""
    a = ds[name].attrs
    words = str(a.get("flag_meanings", "")).split() or list(_STATES if name == "state" else [])
    codes = list(a.get("flag_values", range(len(words))))
    return {int(c): w.replace("_", " ") for c, w in zip(codes, words)}


#: columns of the table of squealing cases: variable -> (heading, format); those the store has
_SQUEAL_COLUMNS = {"L_F2": ("L_F2 (dB re 1 N)", "{:.1f}"), "dominant_frequency": ("f_F2 (Hz)", "{:.0f}"),
                   "sound_mode_frequency": ("sound mode (Hz)", "{:.0f}"), "L_WA": ("L_WA (dB(A))", "{:.1f}"),
                   "L_pA": ("L_pA at 7.5 m (dB(A))", "{:.1f}"), "state": ("state", None),
                   "growth_rate": ("growth rate (1/s)", "{:.3g}"), "growth_frequency": ("growth f (Hz)", "{:.0f}")}


def _squealing(ds: xr.Dataset, status: np.ndarray, limit: int = _MAX_TABLE_ROWS) -> dict:
    """The squealing cases, loudest first (L_pA, else L_WA, else L_F2): parameters in display units and
    the columns of :data:`_SQUEAL_COLUMNS` the store has (state and growth rate once it stores them)."""
    sq = np.flatnonzero(st.flags(ds) & (status == st.DONE))
    by = next((v for v in ("L_pA", "L_WA", "L_F2") if v in ds), None)
    if by is not None and sq.size:
        sq = sq[np.argsort(-np.nan_to_num(st.values(ds, by).astype(float)[sq], nan=-np.inf), kind="stable")]
    params = [n for n in ("model", "mu", "gy", "speed") if n in ds.variables]
    params += [n for n in fg.panel_keys(ds) if n not in params and n in ds.variables  # what varies only
               and len(np.unique(st.values(ds, n)[sq])) > 1]
    head = ["case"] + [fg.csv_column(n) for n in params]
    cols = [(v, h, f) for v, (h, f) in _SQUEAL_COLUMNS.items() if v in ds]
    head += [h for _, h, _ in cols]
    vals = {n: st.values(ds, n) for n in params + [v for v, _, _ in cols]}
    rows = []
    for c in sq[:limit]:
        row = [str(int(c))] + [_fmt(fg.display(n, vals[n][c])) for n in params]
        for v, _, f in cols:
            x = vals[v][c]
            if v == "state":
                row.append(_meanings(ds, v).get(int(x), "—") if np.isfinite(float(x)) else "—")
            else:
                row.append(f.format(float(x)) if np.isfinite(float(x)) else "—")
        rows.append(row)
    return {"head": head, "rows": rows, "n": int(sq.size), "by": by}


def all_cases_csv(ds: xr.Dataset, status: np.ndarray, path) -> Path:
    """One CSV of every case: index, key, parameters (display units in the column names), status,
    reason, every per-case result with its units, and a coded state by its meaning."""
    import pandas as pd  # noqa: PLC0415
    cols = {"case": np.arange(ds.sizes["case"])}
    if "case_key" in ds.variables:
        cols["case_key"] = st.values(ds, "case_key")
    for n in fg.case_coords(ds):
        v = st.values(ds, n)
        cols[fg.csv_column(n, ds[n].attrs.get("units", ""))] = v if v.dtype.kind in "USO" else \
            np.array([fg.display(n, x) for x in v], float)
    cols["status"] = np.array([st.STATUS_NAMES.get(int(x), str(x)) for x in status])
    if "reason" in ds.variables:
        cols["reason"] = st.values(ds, "reason")
    for n, v in ds.data_vars.items():
        if v.dims != ("case",) or n in ("status", "reason"):
            continue
        u = v.attrs.get("units", "")
        vals = st.values(ds, n)
        cols[f"{n} [{u}]" if u and u != "1" else n] = vals
        if "flag_meanings" in v.attrs or n == "state":
            m = _meanings(ds, n)
            cols[f"{n} meaning"] = [m.get(int(x), "") if np.isfinite(float(x)) else "" for x in vals]
    out = Path(path)
    pd.DataFrame(cols).to_csv(out, index=False)
    return out


def _provenance(ds: xr.Dataset, store_url) -> list[tuple[str, str]]:
    rows = [("store", st.resolve_url(store_url))]  # absolute: the page is read from elsewhere
    for k in ("spec_name", "spec_hash", "code_version", "created", "machine"):
        if k in ds.attrs:
            rows.append((k, str(ds.attrs[k])))
    for k, v in ds.attrs.items():
        if k not in dict(rows) and k != "spec_text":
            s = v if isinstance(v, str) else json.dumps(v, default=str)
            rows.append((k, s if len(s) <= 400 else s[:400] + " …"))
    return rows


def _panel_manifest(panels: list[fg.MapPanel]) -> list[dict]:
    out = []
    for p in panels:
        out.append({"key": {k: _fmt(v) if isinstance(v, (float, np.floating)) else str(v)
                            for k, v in p.key.items()},
                    "title": p.title, "rows": p.rows, "cols": p.cols,
                    "y": [float(v) for v in p.y], "x": [float(v) for v in p.x],
                    "y_shown": [_fmt(fg.display(p.rows, v)) for v in p.y],
                    "masked": int(p.masked.sum()), "scale": [float(v) for v in p.scale],
                    "bins": ({int(c): int(b) for c, b in zip(p.case.ravel(), p.bin.ravel()) if b >= 0}
                             if p.bin is not None else None),
                    "shape": list(p.status.shape), "n_cells": int(p.status.size),
                    **{name: int((p.status == code).sum()) for code, name in st.STATUS_NAMES.items()},
                    "absent": int((p.status == fg.ABSENT).sum()),
                    "squeal_cells": int((p.squeal & (p.status == st.DONE)).sum()),
                    "cases": p.case.tolist(),
                    "boundary": [[int(p.case[a]), int(p.case[b])] for a, b in p.boundary]})
    return out


def _environment() -> jinja2.Environment:
    return jinja2.Environment(loader=jinja2.PackageLoader("services", "templates"),
                              autoescape=jinja2.select_autoescape(["html", "j2"]),
                              undefined=jinja2.StrictUndefined, trim_blocks=True, lstrip_blocks=True)


def write_report(store_url, out_dir, *, cases=None, storage_options: dict | None = None,
                 comparison=None, title: str | None = None, own=()) -> Path:
    """Render the HTML report of a results store.

    Parameters
    ----------
    store_url : str or Path
        Results store (local path or fsspec URL); opened read-only.
    out_dir : str or Path
        Directory for ``index.html``, ``report.json`` and ``figures/`` (PNG + CSV per figure): new, empty,
        or one an earlier report wrote (:mod:`services.outdir`: its marker lists what it wrote; only
        those files are replaced), never a store or a folder of other files.
    cases : sequence of int, optional
        Cases whose force time histories and spectra to show; default :func:`default_cases`.
    storage_options : dict, optional
        fsspec options for ``store_url``.
    comparison : services.nightly.Comparison, optional
        A nightly regression check; rendered first when given.
    title : str, optional
        Page title; default from the spec name.
    own : sequence of str
        Top-level entries of ``out_dir`` the caller wrote in this run (nightly: its store and
        ``nightly.json``), allowed there and recorded in the marker.

    Returns
    -------
    Path
        The written ``index.html``.
    """
    ds = st.open_dataset(store_url, storage_options)
    n = int(ds.sizes["case"])
    chosen = None if cases is None else [int(c) for c in cases]
    bad = [c for c in chosen or [] if not 0 <= c < n]
    if bad:
        raise ValueError(f"--cases {' '.join(map(str, bad))} (cases = {bad}) out of range: the store holds "
                         f"cases 0..{n - 1}")
    out = Path(out_dir)
    extra = set()  # files beside the figures
    earlier = outdir.claim(out, own)  # refused before anything is written: a store, a folder of other files
    figdir = out / "figures"
    figdir.mkdir(parents=True, exist_ok=True)
    # metrics in memory; the (large) tails stay lazy and are read for the shown cases only
    # status first: a writer commits a chunk's status after its data, so every case read as done
    # here has its data in place by the time the rest is read (a sweep may be running)
    status = st.case_status(ds)
    small = ds.drop_vars([v for v in _TAIL_VARS + ("status",) if v in ds]).load()
    if "status" in ds:
        small["status"] = ("case", status, ds["status"].attrs)
    manifest = {"store": st.resolve_url(store_url), "n_cases": n,
                **{name: int((status == code).sum()) for code, name in st.STATUS_NAMES.items()}}
    figs = {}

    def figure(name: str, stem: str) -> Path:
        figs[name] = {"png": f"figures/{stem}.png", "csv": f"figures/{stem}.csv"}
        return figdir / f"{stem}.png"

    panels = fg.stability_maps(small, figure("stability", "stability_L_F2"), "L_F2")
    manifest["stability_L_F2"] = _panel_manifest(panels)
    common = _common(panels)
    for var, name in (("L_WA", "sound"), ("L_pA", "pressure")):
        if var in small and np.isfinite(small[var].values.astype(float)).any():
            # the decision metrics next to the force level: same panels, same squeal boundary
            spanels = fg.stability_maps(small, figure(name, f"stability_{var}"), var, cmap="magma")
            manifest[f"stability_{var}"] = _panel_manifest(spanels)
    for var, name in (("dominant_frequency", "frequency"), ("sound_mode_frequency", "sound_mode")):
        if var in small and np.isfinite(small[var].values.astype(float)).any():
            fpanels = fg.stability_maps(small, figure(name, f"stability_{var}"), var, mask_quiet=True,
                                        floor=-np.inf, bins=fg.mode_bins(var))
            manifest[f"stability_{var}"] = _panel_manifest(fpanels)
    # the verdict's ground (issue 25): the state each case reached and the growth rate of its envelope
    if "state" in small and np.isfinite(small["state"].values.astype(float)).any():
        tpanels = fg.stability_maps(small, figure("state", "stability_state"), "state", floor=-np.inf,
                                    bins=fg.state_bins())
        manifest["stability_state"] = _panel_manifest(tpanels)
    if "growth_rate" in small and np.isfinite(small["growth_rate"].values.astype(float)).any():
        gpanels = fg.stability_maps(small, figure("growth", "stability_growth_rate"), "growth_rate",
                                    cmap="coolwarm", floor=-np.inf)
        manifest["stability_growth_rate"] = _panel_manifest(gpanels)
    # the linear pre-screen (issue 25): its growth rate over the fine grid, the time-domain cases on top
    manifest["prescreen"] = []
    if ps.linear_cases(small).any():
        manifest["prescreen"] = ps.manifest(ps.prescreen_maps(small, figure("prescreen", "prescreen_growth_rate")))
    speed_panels = []
    if fg.speed_axis(small):
        speed_panels = fg.stability_maps(small, figure("speed", "speed_map_L_F2"), "L_F2",
                                         rows="speed", cols="gy")
    manifest["speed_map_L_F2"] = _panel_manifest(speed_panels)

    ag = fg.model_comparison(small, figdir / "spoint_vs_contact.png")
    agreement = None
    if ag is not None:
        rows = fg.comparison_rows(small, ag)[:_MAX_TABLE_ROWS]
        agreement = {"n_pairs": ag.n_pairs, "n_compared": ag.n_compared, "n_incomplete": ag.n_incomplete,
                     "n_mismatched": ag.n_pairs - ag.n_compared,
                     "mean_abs_dL": ag.mean_abs_dL, "max_abs_dL": ag.max_abs_dL,
                     "n_verdict_agree": ag.n_verdict_agree, "verdict_agreement": ag.verdict_agreement,
                     "mismatches": sorted({m for m in ag.mismatch if m}),
                     "rows": [{k: _fmt(v) if v is not None else "—" for k, v in r.items()} for r in rows]}
        manifest["spoint_vs_contact"] = {k: v for k, v in agreement.items() if k != "rows"}
        if ag.n_pairs:
            figure("agreement", "spoint_vs_contact")

    chosen = default_cases(ds) if chosen is None else chosen
    hist = []
    if chosen and "F2_tail" in ds:
        hist = fg.time_histories(ds, figdir / "time_history.png", figdir / "stick_slip.png", chosen,
                                 figdir / "spectrum.png")
        if hist:
            for name, stem in (("history", "time_history"), ("detail", "stick_slip"), ("spectrum", "spectrum")):
                figure(name, stem)
    manifest["time_histories"] = [h.case for h in hist]
    # the envelope panel's cases (issue 25): state, growth rate, decided window; None: no envelope stored
    envelopes = [(h, fg.load_envelope(ds, h.case)) for h in hist]
    manifest["envelopes"] = [None if e is None else
                             {"case": h.case, "state": e.state, "growth_rate": e.growth_rate, "windows": int(e.t.size),
                              "decided_window": list(e.window) if e.window else None,
                              "fit": list(e.fit[:2]) if e.fit else None} for h, e in envelopes]
    manifest["sound_spectra"] = fg.sound_spectra(ds, figdir / "sound_spectrum.png", hist)
    if manifest["sound_spectra"]:
        figure("sound_spectrum", "sound_spectrum")

    curves = fg.friction_curves(small, figdir / "friction_curves.png")
    manifest["friction_curves"] = len(curves)
    if curves:
        figure("friction", "friction_curves")
    laws = local_law_figure(small, figdir / "friction_laws.png")
    manifest["friction_laws"] = [{"law": list(g.law.key), "cases": list(g.cases), "global_curve": g.curve is not None}
                                 for g in laws]
    if laws:
        figure("friction_laws", "friction_laws")
    all_cases_csv(small, status, out / "cases.csv")
    extra.add("cases.csv")
    squealing = _squealing(small, status)
    manifest["squealing"] = {"n": squealing["n"], "head": squealing["head"],
                             "cases": [int(r[0]) for r in squealing["rows"]]}
    mitigations = mitigation_rows(small)
    manifest["mitigations"] = mitigations
    if mitigation_figure(mitigations, figdir / "mitigations.png"):
        figure("mitigations", "mitigations")
    manifest["figures"] = sorted(f["png"] for f in figs.values())
    manifest["csv"] = sorted(f["csv"] for f in figs.values())

    settings = json.loads(small.attrs.get("settings", "{}") or "{}")
    groups = {g[0].caption: [h.label for h in g] for g in fg.group_histories(hist)}
    html = _environment().get_template("report.html.j2").render(
        title=title or f"curve-squeal report: {ds.attrs.get('spec_name', Path(str(store_url)).name)}",
        manifest=manifest, figs=figs, panels=manifest["stability_L_F2"], common=common,
        vary=fg.varying(p.key for p in panels), speed_vary=fg.varying(p.key for p in speed_panels),
        speed_panels=manifest["speed_map_L_F2"], agreement=agreement,
        models=ag.models if ag is not None else ("spoint", "contact"),
        history=[{"caption": c, "labels": ls} for c, ls in groups.items()],
        history_window=sorted({h.window for h in hist}), window=fg.analysis_window(small),
        envelopes=[{"label": h.label, "state": e.state.replace("_", " "), "rate": _fmt(e.growth_rate),
                    "window": f"{e.window[0]:.3g}–{e.window[1]:.3g} s" if e.window else "—"}
                   for h, e in envelopes if e is not None],
        detail_ms=[(g[0].caption, _fmt((g[0].detail[1] - g[0].detail[0]) * 1e3)) for g in fg.group_histories(hist)],
        asked_cases=chosen, status_rows=_status_summary(small, status),
        failed=_failed(small, status), reasons=_reasons(small, status),
        n_failed_total=int((status == st.FAILED).sum()), parameters=_parameters(small),
        metrics=[{"name": k, "units": "" if u == "1" else u, "long_name": ln}
                 for k, (u, ln) in (METRICS | LINEAR_METRICS).items()],
        sound_span=_fmt(fg.SOUND_SPAN_DB), level_db=settings.get("squeal_level_db", SQUEAL_LEVEL_DB),
        tonality_db=settings.get("squeal_tonality_db", SQUEAL_TONALITY_DB),
        friction=[{"label": d.label, "mu": _fmt(d.curve.coulomb_mu), "source": d.curve.source,
                   "speed": _fmt(fg.display("speed", d.params["speed"])) if "speed" in d.params else "—",
                   "n": len(d.curve.s)} for d in curves],
        friction_laws=[{"label": g.label, "global": g.curve is not None} for g in laws],
        provenance=_provenance(small, store_url), spec_text=str(small.attrs.get("spec_text", "")),
        squealing=squealing, mitigations=[{k: (_fmt(v) if isinstance(v, float) else v) for k, v in r.items()}
                                          for r in mitigations], floors={k: _fmt(v) for k, v in fg.FLOORS.items()},
        comparison=comparison, prescreen=manifest["prescreen"])
    index = out / "index.html"
    index.write_text(html, encoding="utf-8")
    (out / "report.json").write_text(json.dumps(manifest, indent=1, default=_json_default),
                                     encoding="utf-8")
    written = {"index.html", "report.json"} | {f[k] for f in figs.values() for k in ("png", "csv")} | extra
    outdir.remove_stale(out, earlier, written)  # a figure this store no longer has must not survive
    outdir.record(out, written, own)
    return index


def _common(panels: list[fg.MapPanel]) -> str:
    """What every map panel shares (their keys that do not vary), for the caption."""
    if not panels:
        return ""
    vary = set(fg.varying(p.key for p in panels))
    return ", ".join(fg.label(k, v) for k, v in panels[0].key.items() if k not in vary)


def _json_default(v):
    if isinstance(v, (np.integer, np.floating, np.bool_)):
        return v.item()
    return str(v)


def main(args) -> int:
    """CLI entry of ``squeal report STORE --out DIR``.

    ``args`` (argparse Namespace) has ``store`` and ``out`` (default ``report``); optional ``cases``
    (list of case indices).
    """
    out = getattr(args, "out", None) or "report"
    try:
        index = write_report(args.store, out, cases=getattr(args, "cases", None))
    except ValueError as err:
        print(f"squeal report: error: {err}", file=sys.stderr)
        return 2
    print(f"report written: {index}")
    return 0
