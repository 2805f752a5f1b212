"""Nightly regression check: ``squeal nightly --baseline URL [--spec nightly] [--store URL] [--out DIR]``.

Runs the regression sweep into a fresh store, compares it case by case (matched by ``case_key``) with
a baseline store, writes the HTML report with the regressions first and exits non-zero on any
regression. ``--update-baseline`` accepts the current results: the store is copied to the baseline URL
(and the exit code is 0).

What counts as a regression (:func:`compare`):

* ``L_F2``, ``L_WA``: a case done in both whose lateral force level (dB re 1 N) or A-weighted wheel sound
  power level (dB(A) re 1 pW) moved by more than ``tol_db`` (``L_WA`` where both stores have it: a baseline
  from before the sound model gets a ``new_metric`` note instead);
* ``verdict``: the squeal flag flipped;
* ``frequency``: the dominant frequency moved by more than ``freq_tol_hz`` in a case that squeals in
  both (the peak of a non-tonal spectrum is noise, not a result);
* ``new_failure``: done in the baseline, failed now; ``missing``: done in the baseline, but not in
  the current store (absent or still pending);
* ``throughput``: per contact model, cases per second of kernel time (from ``runtime``, over the
  cases done in both) dropped by more than ``throughput_tol``.

Fixed failures, new cases and a changed spec are reported as notes.
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import json
import math
import sys
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import xarray as xr

from . import figures as fg
from . import store as st

#: defaults of the regression tolerances
TOL_DB = 1.0            # L_F2, dB; L_WA, dB(A)
#: the levels compared case by case with ``tol_db``: name -> units
LEVELS = {"L_F2": "dB", "L_WA": "dB(A)"}
FREQ_TOL_HZ = 50.0      # about two FFT bins of the paper's window (1000 steps of 36 us)
THROUGHPUT_TOL = 0.3    # relative drop of cases per kernel second


@dataclass(frozen=True)
class Finding:
    """One difference between baseline and current results."""

    kind: str
    case_key: str | None
    message: str
    baseline: float | str | None = None
    current: float | str | None = None
    regression: bool = True
    where: str = ""  # the case's parameters, readable (case keys are hashes)

    @staticmethod
    def _text(v) -> str:
        if v is None:
            return ""
        if isinstance(v, float):
            return "—" if math.isnan(v) else f"{v:.4g}"
        return str(v)

    @property
    def baseline_text(self) -> str:
        return self._text(self.baseline)

    @property
    def current_text(self) -> str:
        return self._text(self.current)


#: order of the finding kinds in the report: the worst first
KIND_ORDER = ("new_failure", "missing", "verdict", *LEVELS, "frequency", "throughput",
              "spec", "new_metric", "fixed_failure", "new_case", "still_failed")


@dataclass
class Comparison:
    """Result of :func:`compare`: the findings, regressions first."""

    findings: list = field(default_factory=list)
    n_baseline: int = 0
    n_current: int = 0
    n_matched: int = 0
    tol_db: float = TOL_DB
    freq_tol_hz: float = FREQ_TOL_HZ
    throughput_tol: float = THROUGHPUT_TOL
    baseline_url: str = ""

    @property
    def regressions(self) -> list:
        return [f for f in self.findings if f.regression]

    @property
    def notes(self) -> list:
        return [f for f in self.findings if not f.regression]

    @property
    def ok(self) -> bool:
        return not self.regressions

    def kinds(self) -> dict:
        """Number of regressions per kind."""
        out = {}
        for f in self.regressions:
            out[f.kind] = out.get(f.kind, 0) + 1
        return out

    def summary(self) -> str:
        head = (f"{self.n_matched} cases matched (baseline {self.n_baseline}, current {self.n_current}); ")
        if self.ok:
            return head + f"no regression ({len(self.notes)} notes)"
        kinds = ", ".join(f"{n} {k}" for k, n in self.kinds().items())
        return head + f"{len(self.regressions)} regressions: {kinds}"

    def to_dict(self) -> dict:
        return {"ok": self.ok, "summary": self.summary(), "baseline": self.baseline_url,
                "n_baseline": self.n_baseline, "n_current": self.n_current, "n_matched": self.n_matched,
                "tol_db": self.tol_db, "freq_tol_hz": self.freq_tol_hz,
                "throughput_tol": self.throughput_tol,
                "findings": [asdict(f) for f in self.findings]}


def _col(ds: xr.Dataset, name: str, fill=np.nan) -> np.ndarray:
    if name in ds.variables:
        return st.values(ds, name)
    return np.full(ds.sizes["case"], fill)


def _f(v) -> float:
    return float(v)


class _Labels:
    """Readable parameters of a case: mu, gy and the panel parameters that vary."""

    def __init__(self, ds: xr.Dataset):
        keys = [k for k in fg.panel_keys(ds) if len(np.unique(st.values(ds, k))) > 1 or k == "model"]
        self.cols = {k: st.values(ds, k) for k in ["model", "mu", "gy"] + keys if k in ds.variables}

    def __call__(self, i: int) -> str:
        return ", ".join(fg.label(k, v[i]) for k, v in self.cols.items())


def compare(baseline_ds: xr.Dataset, current_ds: xr.Dataset, *, tol_db: float = TOL_DB,
            freq_tol_hz: float = FREQ_TOL_HZ, throughput_tol: float = THROUGHPUT_TOL) -> Comparison:
    """Compare two results datasets case by case (matched by ``case_key``).

    Parameters
    ----------
    baseline_ds, current_ds : xarray.Dataset
        Results datasets (store schema).
    tol_db : float
        Largest accepted change of a level of ``LEVELS`` (L_F2, dB; L_WA, dB(A)).
    freq_tol_hz : float
        Largest accepted change of the dominant frequency of a case squealing in both, Hz.
    throughput_tol : float
        Largest accepted relative drop of a model's kernel throughput (cases per kernel second).

    Returns
    -------
    Comparison
        Findings sorted by ``KIND_ORDER`` (regressions first), then by case key.
    """
    for name, v in (("tol_db", tol_db), ("freq_tol_hz", freq_tol_hz)):
        if not v >= 0:
            raise ValueError(f"{name} = {v!r}: a tolerance must be >= 0")
    if not 0 <= throughput_tol < 1:
        raise ValueError(f"throughput_tol = {throughput_tol!r}: give a relative drop in [0, 1)")
    for label, ds in (("baseline", baseline_ds), ("current", current_ds)):
        if "case_key" not in ds.variables:
            raise ValueError(f"{label} dataset has no 'case_key': cases can only be matched by it; is it "
                           "a results store of `squeal sweep`?")
    base = baseline_ds.load() if hasattr(baseline_ds, "load") else baseline_ds
    cur = current_ds.load() if hasattr(current_ds, "load") else current_ds
    bkeys, ckeys = _col(base, "case_key"), _col(cur, "case_key")
    bidx = {k: i for i, k in enumerate(bkeys)}
    cidx = {k: i for i, k in enumerate(ckeys)}
    bst, cst = st.case_status(base), st.case_status(cur)
    levels = [n for n in LEVELS if n in base.variables and n in cur.variables]
    bL = {n: _col(base, n).astype(float) for n in levels}
    cL = {n: _col(cur, n).astype(float) for n in levels}
    bsq, csq = st.flags(base), st.flags(cur)
    bf, cf = _col(base, "dominant_frequency").astype(float), _col(cur, "dominant_frequency").astype(float)
    creason = _col(cur, "reason", "")
    findings = []
    both_done = []
    blabel, clabel = _Labels(base), _Labels(cur)
    for key in bkeys:
        i = bidx[key]
        j = cidx.get(key)
        n0 = len(findings)
        if j is None:
            if bst[i] == st.DONE:
                findings.append(Finding("missing", key, "case of the baseline is not in the current "
                                        "store (spec changed?)", "done", "absent"))
            continue
        if bst[i] == st.DONE and cst[j] == st.FAILED:
            findings.append(Finding("new_failure", key, f"failed: {creason[j]}", "done", "failed"))
        elif bst[i] == st.DONE and cst[j] != st.DONE:
            findings.append(Finding("missing", key, "done in the baseline, still pending now "
                                    "(sweep incomplete?)", "done", "pending"))
        elif bst[i] == st.FAILED and cst[j] == st.DONE:
            findings.append(Finding("fixed_failure", key, "failed in the baseline, done now",
                                    "failed", "done", regression=False))
        elif bst[i] == st.FAILED and cst[j] == st.FAILED:
            findings.append(Finding("still_failed", key, f"failed in both: {creason[j]}",
                                    "failed", "failed", regression=False))
        if not (bst[i] == st.DONE and cst[j] == st.DONE):
            findings[n0:] = [_at(f, blabel(i)) for f in findings[n0:]]
            continue
        both_done.append((i, j))
        if bsq[i] != csq[j]:
            findings.append(Finding("verdict", key, "squeal verdict flipped" + (
                " to squeal" if csq[j] else " to quiet"), "squeal" if bsq[i] else "quiet",
                "squeal" if csq[j] else "quiet"))
        for name in levels:
            b, c = bL[name][i], cL[name][j]
            same_inf = np.isinf(b) and b == c  # two exactly constant forces (no vibration)
            if not same_inf and not abs(c - b) <= tol_db:  # NaN counts as a change
                u = LEVELS[name]
                findings.append(Finding(name, key, f"{name} changed by {c - b:+.2f} {u} (tolerance {tol_db} {u})",
                                        _f(b), _f(c)))
        if bsq[i] and csq[j] and not abs(cf[j] - bf[i]) <= freq_tol_hz:
            findings.append(Finding("frequency", key, f"dominant frequency moved by {cf[j] - bf[i]:+.1f} Hz "
                                    f"(tolerance {freq_tol_hz} Hz)", _f(bf[i]), _f(cf[j])))
        findings[n0:] = [_at(f, blabel(i)) for f in findings[n0:]]
    for key in ckeys:
        if key not in bidx:
            findings.append(Finding("new_case", key, "case not in the baseline", None,
                                    ["pending", "done", "failed"][cst[cidx[key]]], regression=False,
                                    where=clabel(cidx[key])))
    findings += _throughput(base, cur, both_done, throughput_tol)
    for name in LEVELS:
        if name in cur.variables and name not in base.variables:
            findings.append(Finding("new_metric", None, f"{name} is not in the baseline (a store from before "
                                    "it was computed): not compared; --update-baseline to start comparing it",
                                    "absent", "present", regression=False))
    bh, ch = base.attrs.get("spec_hash"), cur.attrs.get("spec_hash")
    if bh != ch:
        findings.append(Finding("spec", None, "the spec differs from the baseline's; cases are matched "
                                "by case_key", bh, ch, regression=False))
    order = {k: n for n, k in enumerate(KIND_ORDER)}
    findings.sort(key=lambda f: (not f.regression, order.get(f.kind, len(order)), str(f.case_key)))
    return Comparison(findings=findings, n_baseline=len(bkeys), n_current=len(ckeys),
                      n_matched=len(set(bkeys) & set(ckeys)), tol_db=tol_db, freq_tol_hz=freq_tol_hz,
                      throughput_tol=throughput_tol)


def _at(f: Finding, where: str) -> Finding:
    return dataclasses.replace(f, where=where)


def _throughput(base, cur, both_done, tol) -> list:
    """Per model, cases per kernel second over the cases done in both; a drop beyond ``tol`` regresses."""
    if "runtime" not in base or "runtime" not in cur or not both_done:
        return []
    bi, cj = np.array(both_done).T
    brt, crt = _col(base, "runtime").astype(float)[bi], _col(cur, "runtime").astype(float)[cj]
    models = _col(cur, "model", "all")[cj]
    out = []
    for m in np.unique(models):
        sel = (models == m) & np.isfinite(brt) & np.isfinite(crt)
        tb, tc = brt[sel].sum(), crt[sel].sum()
        if not (tb > 0 and tc > 0):
            continue
        rate_b, rate_c = sel.sum() / tb, sel.sum() / tc
        if rate_c < (1.0 - tol) * rate_b:
            out.append(Finding("throughput", None, f"{m}: kernel throughput dropped by "
                               f"{100 * (1 - rate_c / rate_b):.0f} % (tolerance {100 * tol:.0f} %), "
                               "cases per kernel second", float(rate_b), float(rate_c)))
    return out


def _run_sweep(spec: str, store_url: str) -> None:
    """Run (or resume) the regression sweep into ``store_url`` with the sweep service's runner."""
    from . import runner  # noqa: PLC0415  (heavy: Taichi, dask)
    runner.run_sweep(spec, store_url)


def _refuse(message: str) -> int:
    print(f"squeal nightly: error: {message}", file=sys.stderr)
    return 2


def _check_inputs(spec_name, baseline, store, out, update):
    """Everything checked before the sweep runs or ``out`` is made; returns the spec's name.

    The baseline must be a committed sweep store of the same sweep (its ``spec_name``), or -- with
    ``update`` -- absent and creatable; ``store`` a creatable store path; ``out`` no file.
    """
    from sweeps.spec import load_spec  # noqa: PLC0415

    from . import outdir  # noqa: PLC0415
    st.check_out_dir(out)
    outdir.check(out)  # new, empty, or an earlier nightly's (issue 30: never over other files)
    name = load_spec(spec_name).name
    if st.exists(baseline):
        try:
            have = str(st.open_dataset(baseline).attrs.get("spec_name", ""))
        except ValueError as e:
            raise ValueError(f"--baseline {baseline!r} is not allowed: {e}") from None
        if have != name:
            raise ValueError(f"--baseline {baseline!r} is not allowed: it is a store of sweep {have!r}, not "
                             f"of {name!r} (--spec {spec_name}); give the baseline of {name!r}")
    elif not update:
        fs, root = st.fs_root(baseline, None)
        if fs.exists(root):
            raise ValueError(f"--baseline {baseline!r} is not allowed: it holds no sweep store (no zarr.json)")
        raise ValueError(f"baseline {baseline!r} does not exist; create it with "
                         f"`squeal nightly --baseline {baseline} --update-baseline`")
    else:
        try:
            st.check_target(baseline)  # a folder holding other things is no baseline to create
        except ValueError as e:
            raise ValueError(str(e).replace("--store", "--baseline", 1)) from None
    st.check_target(store)
    return name


def main(args) -> int:
    """CLI entry of ``squeal nightly``.

    ``args`` (argparse Namespace): ``baseline`` (URL), ``spec`` (default ``nightly``), ``store``
    (default a fresh ``current-<UTC time>.zarr`` under ``out``), ``out`` (default ``nightly-report``),
    ``update_baseline`` (bool). The spec, the baseline (a store of the same sweep), the store and
    ``out`` are checked before the sweep runs and before ``out`` is created.

    Returns
    -------
    int
        0 no regression (or accepted with ``--update-baseline``), 1 regressions, 2 refused (errors on
        stderr).
    """
    from . import export as ex  # noqa: PLC0415
    from . import report as rp  # noqa: PLC0415

    out = Path(getattr(args, "out", None) or "nightly-report")
    spec = getattr(args, "spec", None) or "nightly"
    store = getattr(args, "store", None)
    if not store:
        stamp = _dt.datetime.now(_dt.timezone.utc).strftime("%Y%m%dT%H%M%SZ")
        store = str(out / f"current-{stamp}.zarr")
    update = bool(getattr(args, "update_baseline", False))
    baseline = args.baseline
    if not baseline:
        return _refuse("--baseline URL is required (the store to compare with)")
    try:
        _check_inputs(spec, baseline, store, out, update)
    except ValueError as err:
        return _refuse(str(err))
    have_baseline = st.exists(baseline)
    out.mkdir(parents=True, exist_ok=True)
    print(f"nightly: running sweep {spec!r} into {store}")
    try:
        _run_sweep(spec, store)
    except ValueError as err:  # e.g. the store is another sweep's, or locked: nothing ran
        return _refuse(str(err))
    comparison = None
    if have_baseline:
        comparison = compare(st.open_dataset(baseline), st.open_dataset(store))
        comparison.baseline_url = str(baseline)
        (out / "nightly.json").write_text(json.dumps(comparison.to_dict(), indent=1, default=str),
                                          encoding="utf-8")
    mine = [Path(store).name] if Path(store).parent.resolve() == out.resolve() else []
    index = rp.write_report(store, out, comparison=comparison, title=f"curve-squeal nightly: {spec}",
                            own=mine + (["nightly.json"] if comparison is not None else []))
    print(f"report written: {index}")
    if comparison is not None:
        print(("PASS: " if comparison.ok else "FAIL: ") + comparison.summary())
        for f in comparison.regressions[:20]:
            print(f"  {f.kind:12s} {f.case_key or '':18s} {f.where:30s} {f.message}")
        if len(comparison.regressions) > 20:
            print(f"  ... {len(comparison.regressions) - 20} more in {index}")
    if update:
        try:
            ex.export(store, baseline, overwrite=True)
        except (FileExistsError, ValueError) as err:
            return _refuse(f"baseline not updated: {err}")
        print(f"baseline updated: {store} -> {baseline}")
        return 0
    return 0 if comparison.ok else 1
