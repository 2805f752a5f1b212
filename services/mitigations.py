"""The mitigation table: every ``[[measure]]`` of a store's spec against its baseline grid, point by point.

A measure (:mod:`sweeps.spec`) is the spec's whole grid run again with some Case fields changed (a wheel
damper, another contact position ...). Its row says what an engineer choosing a measure asks: how many of
the grid's cases still squeal, how much quieter the wheel (L_WA) and the pass-by level (L_pA at 7.5 m)
get, and how far the most unstable case is from stability (its growth rate: below 0 all decay). Levels
are compared as energy means over the grid points both have done, :math:`10\\log_{10}\\overline{10^{L/10}}`
(the loud cases dominate, as they do in what people hear), so one decaying case at -60 dB does not swamp
the mean. Rows are ranked by the fraction still squealing, then by the change of L_pA.
"""

from __future__ import annotations

import logging

import numpy as np

from . import store as st

log = logging.getLogger(__name__)

#: the levels compared, with their table headings
LEVELS = {"L_WA": "ΔL_WA (dB(A))", "L_pA": "ΔL_pA at 7.5 m (dB(A))"}


def _energy_mean(L: np.ndarray) -> float:
    L = L[np.isfinite(L)]
    return float(10 * np.log10(np.mean(10 ** (L / 10)))) if L.size else float("nan")


def mitigation_rows(ds) -> list[dict]:
    """One row per measure of the store's spec (none when it has no ``[[measure]]``), best first:
    ``measure``, ``cases`` (pairs both done), ``squeal`` (fraction with the
    measure), ``squeal_baseline``, the level changes of :data:`LEVELS` (dB) and ``growth_max`` /
    ``growth_max_baseline`` (1/s)."""
    from sweeps import parse_spec  # noqa: PLC0415

    text = str(ds.attrs.get("spec_text", ""))
    if "[[measure]]" not in text:
        return []
    source = str(ds.attrs.get("spec_source", "the store's spec_text"))
    try:
        pairs = parse_spec(text, source).measure_pairs()
    except ValueError as e:  # e.g. a measure's wheel section file is not on this machine: no table, said why
        log.warning("no mitigation table: the store's spec (%s) cannot be read again here: %s", source, e)
        return []
    keys = {k: i for i, k in enumerate(st.values(ds, "case_key").tolist())}
    done = st.case_status(ds) == st.DONE
    flags = st.flags(ds)
    vals = {n: st.values(ds, n).astype(float) for n in (*LEVELS, "growth_rate") if n in ds}
    by_measure: dict[str, list[tuple[int, int]]] = {}
    for name, base, meas in pairs:
        b, m = keys.get(base), keys.get(meas)
        if b is not None and m is not None and done[b] and done[m]:
            by_measure.setdefault(name, []).append((b, m))
    rows = []
    for name, ij in by_measure.items():
        b, m = (np.array(x) for x in zip(*ij))
        row = {"measure": name, "cases": len(ij), "squeal": float(flags[m].mean()),
               "squeal_baseline": float(flags[b].mean())}
        for n in LEVELS:
            row[n] = _energy_mean(vals[n][m]) - _energy_mean(vals[n][b]) if n in vals else float("nan")
        g = vals.get("growth_rate")
        row["growth_max"] = float(np.nanmax(g[m])) if g is not None else float("nan")
        row["growth_max_baseline"] = float(np.nanmax(g[b])) if g is not None else float("nan")
        rows.append(row)
    rows.sort(key=lambda r: (r["squeal"], np.nan_to_num(r["L_pA"], nan=np.inf)))
    return rows


def mitigation_figure(rows: list[dict], path) -> bool:
    """Draw the table's rows (best at the top): the fraction still squealing against the baseline's, and
    the changes of L_WA and L_pA; a CSV of the same numbers beside it. False (nothing written) without rows."""
    if not rows:
        return False
    from .figures import _write_csv, plt  # noqa: PLC0415  (figures sets the Agg backend first)

    names = [r["measure"] for r in rows][::-1]
    y = np.arange(len(rows))
    fig, (a, b) = plt.subplots(1, 2, figsize=(9, 0.45 * len(rows) + 1.4), sharey=True)
    a.barh(y + 0.2, [r["squeal_baseline"] for r in rows][::-1], 0.4, color="0.75", label="baseline")
    a.barh(y - 0.2, [r["squeal"] for r in rows][::-1], 0.4, color="C3", label="with the measure")
    a.set_xlim(0, 1)
    a.set_xlabel("fraction of the grid that squeals")
    a.set_yticks(y, names, fontsize=8)
    a.legend(fontsize=7, loc="lower right")
    for k, (n, c) in enumerate((("L_WA", "C0"), ("L_pA", "C1"))):
        b.barh(y + (0.2 if k == 0 else -0.2), [r[n] for r in rows][::-1], 0.4, color=c, label=LEVELS[n])
    b.axvline(0, color="k", lw=0.8)
    b.set_xlabel("change against the baseline, dB(A)")
    b.legend(fontsize=7)
    for ax in (a, b):
        ax.grid(alpha=0.3, axis="x")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    _write_csv(path, rows)
    return True
