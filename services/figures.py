"""Report figures of a results dataset; every function returns the data it drew.

Each figure function takes the results :class:`xarray.Dataset` (schema of ``services/store.py``:
dimension ``case``, parameters as per-case coordinates, metrics and ``status`` as variables), writes one
PNG to ``path`` and returns plain numpy data describing what is in the picture, so tests assert on the
cells, boundaries and curves rather than on pixels.

Status codes are the store's (:data:`services.store.PENDING` ...); in map grids :data:`ABSENT` marks a
cell for which the dataset has no case at all (an irregular sweep).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import matplotlib

matplotlib.use("Agg")  # figures are files; never open a display
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import xarray as xr  # noqa: E402
from matplotlib.colors import ListedColormap  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
from matplotlib.patches import Patch  # noqa: E402

from .store import DONE, FAILED, PENDING, case_status, flags  # noqa: E402
from .store import values as _values  # noqa: E402

#: map cell with no case in the dataset
ABSENT = -1

#: parameters that always make a panel of their own (the issue's speed / preload / contact position /
#: model); any other per-case coordinate does when it takes more than one value, so no two cases
#: share a map cell
PANEL_PARAMETERS = ("speed", "preload", "contact_offset", "model")
#: per-case coordinates that identify a case but are no physical parameter
_IDENTITY = ("case", "case_key")
#: numerical settings of a case, not matched when pairing models (CONTACT may run with its own)
MODEL_SETTINGS = ("dx", "duration", "tangential_stiffness_factor", "seed_force")
#: cells are annotated with their values up to this many cells per panel
_ANNOTATE_MAX_CELLS = 64


def _label(name: str, value) -> str:
    if isinstance(value, (float, np.floating)):
        return f"{name}={value:.4g}"
    return f"{name}={value}"


def case_coords(ds: xr.Dataset) -> list[str]:
    """Names of the per-case parameter coordinates (dimension ``case`` only, identity excluded)."""
    return [n for n, v in ds.coords.items() if v.dims == ("case",) and n not in _IDENTITY]


def panel_keys(ds: xr.Dataset) -> list[str]:
    """The parameters that split the maps into panels.

    ``PANEL_PARAMETERS`` when present, plus every other per-case parameter except the map axes
    ``mu`` and ``gy`` that takes more than one value.
    """
    keys = [n for n in PANEL_PARAMETERS if n in ds.variables]
    for name in case_coords(ds):
        if name not in keys and name not in ("mu", "gy") and len(np.unique(_values(ds, name))) > 1:
            keys.append(name)
    return keys


@dataclass
class MapPanel:
    """One stability-map panel: a metric on the mu (rows) x gy (columns) grid.

    Attributes
    ----------
    key : dict
        The panel's parameters, e.g. ``{"speed": 13.9, "model": "spoint", ...}``.
    mu, gy : ndarray
        Sorted unique friction coefficients (rows) and lateral creepages (columns) of the panel.
    value : ndarray, shape (len(mu), len(gy))
        The metric of done cases; NaN in pending, failed and absent cells.
    status : ndarray of int, same shape
        0 pending, 1 done, 2 failed, -1 no case in the dataset.
    squeal : ndarray of bool, same shape
        Squeal verdict; meaningful where ``status == 1`` only (False elsewhere).
    case : ndarray of int, same shape
        Case index of each cell, -1 where absent.
    boundary : list of ((i, j), (k, l))
        The squeal boundary: pairs of edge-adjacent done cells whose squeal verdicts differ. It is
        drawn as the cell edge between the two.
    duplicates : int
        Cases that fell on an already occupied cell (should be 0; the first case is kept).
    """

    key: dict
    mu: np.ndarray
    gy: np.ndarray
    value: np.ndarray
    status: np.ndarray
    squeal: np.ndarray
    case: np.ndarray
    boundary: list = field(default_factory=list)
    duplicates: int = 0

    @property
    def title(self) -> str:
        parts = [_label(k, v) for k, v in self.key.items()]
        return "\n".join(", ".join(parts[i:i + 2]) for i in range(0, len(parts), 2))


def squeal_boundary(status: np.ndarray, squeal: np.ndarray) -> list:
    """Pairs of edge-adjacent done cells of a grid whose squeal verdicts differ.

    Pending, failed and absent cells carry no verdict, so no boundary is drawn next to them.
    """
    done = status == DONE
    pairs = []
    n_i, n_j = status.shape
    for i in range(n_i):
        for j in range(n_j):
            for di, dj in ((0, 1), (1, 0)):
                k, l = i + di, j + dj
                if k < n_i and l < n_j and done[i, j] and done[k, l] and squeal[i, j] != squeal[k, l]:
                    pairs.append(((i, j), (k, l)))
    return pairs


def map_panels(ds: xr.Dataset, var: str = "L_F2") -> list[MapPanel]:
    """Grid the cases of ``ds`` into mu x gy panels of ``var`` (no drawing)."""
    for name in ("mu", "gy", var):
        if name not in ds.variables:
            raise ValueError(f"dataset has no {name!r}: a stability map needs per-case 'mu', 'gy' and "
                           f"{var!r}; is this a results store of `squeal sweep`?")
    status = case_status(ds)
    mu_all, gy_all = _values(ds, "mu").astype(float), _values(ds, "gy").astype(float)
    val_all = _values(ds, var).astype(float)
    sq_all = flags(ds)
    keys = panel_keys(ds)
    key_cols = [_values(ds, k) for k in keys]
    combos = {}
    for c in range(len(status)):
        combos.setdefault(tuple(col[c].item() if hasattr(col[c], "item") else col[c]
                                for col in key_cols), []).append(c)
    panels = []
    for combo in sorted(combos, key=lambda t: tuple(str(x) if isinstance(x, str) else x for x in t)):
        idx = np.array(combos[combo])
        mu, gy = np.unique(mu_all[idx]), np.unique(gy_all[idx])
        shape = (len(mu), len(gy))
        p = MapPanel(key=dict(zip(keys, combo)), mu=mu, gy=gy,
                     value=np.full(shape, np.nan), status=np.full(shape, ABSENT, dtype=int),
                     squeal=np.zeros(shape, bool), case=np.full(shape, -1, dtype=int))
        for c in idx:
            i, j = np.searchsorted(mu, mu_all[c]), np.searchsorted(gy, gy_all[c])
            if p.case[i, j] >= 0:
                p.duplicates += 1
                continue
            p.case[i, j], p.status[i, j] = c, status[c]
            if status[c] == DONE:
                p.value[i, j], p.squeal[i, j] = val_all[c], sq_all[c]
        p.boundary = squeal_boundary(p.status, p.squeal)
        panels.append(p)
    return panels


def _edge_segment(a, b):
    """Cell edge between edge-adjacent cells a=(i, j), b in index coordinates (x = j, y = i)."""
    (i, j), (k, l) = a, b
    if i == k:  # neighbours along gy: vertical edge
        x = max(j, l) - 0.5
        return [x, x], [i - 0.5, i + 0.5]
    y = max(i, k) - 0.5
    return [j - 0.5, j + 0.5], [y, y]


def _grid_axes(n_panels: int, max_cols: int = 3, size=(4.4, 3.8)):
    cols = min(max_cols, max(n_panels, 1))
    rows = -(-max(n_panels, 1) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(size[0] * cols + 1.0, size[1] * rows + 0.6),
                             squeeze=False, layout="constrained")
    for ax in axes.flat[n_panels:]:
        ax.set_visible(False)
    return fig, list(axes.flat)


def stability_maps(ds: xr.Dataset, path, var: str = "L_F2", *, cmap: str = "viridis") -> list[MapPanel]:
    """Draw ``var`` over mu x gy, one panel per parameter combination, to the PNG ``path``.

    Done cells are coloured by ``var`` (a common colour scale over all panels); the squeal boundary is
    drawn as the cell edges between squealing and quiet done cells; failed cells carry a red cross,
    pending cells are hatched grey, absent cells are left white.

    Parameters
    ----------
    ds : xarray.Dataset
        Results dataset.
    path : str or Path
        PNG file to write.
    var : str
        Metric to map, e.g. ``"L_F2"`` or ``"dominant_frequency"``.

    Returns
    -------
    list of MapPanel
        The grids drawn, in panel order.
    """
    panels = map_panels(ds, var)
    finite = np.concatenate([p.value[np.isfinite(p.value)] for p in panels]) if panels else np.array([])
    vmin, vmax = (float(finite.min()), float(finite.max())) if finite.size else (0.0, 1.0)
    if vmin == vmax:
        vmin, vmax = vmin - 0.5, vmax + 0.5
    units = ds[var].attrs.get("units", "")
    fig, axes = _grid_axes(len(panels))
    mesh = None
    for ax, p in zip(axes, panels):
        # -inf (an exactly constant force) is drawn at the bottom of the scale, not as a hole
        shown = np.where(np.isneginf(p.value), vmin, p.value)
        mesh = ax.imshow(np.ma.masked_invalid(shown), origin="lower", cmap=cmap, vmin=vmin, vmax=vmax,
                         aspect="auto", interpolation="nearest")
        pend = np.ma.masked_where(p.status != PENDING, np.ones(p.status.shape))
        ax.pcolor(np.arange(len(p.gy) + 1) - 0.5, np.arange(len(p.mu) + 1) - 0.5, pend,
                  cmap=ListedColormap(["0.85"]), hatch="//", edgecolor="0.6", linewidth=0, shading="flat")
        fi, fj = np.nonzero(p.status == FAILED)
        ax.plot(fj, fi, "x", color="red", ms=9, mew=2, ls="none")
        for a, b in p.boundary:
            xs, ys = _edge_segment(a, b)
            ax.plot(xs, ys, color="white", lw=3.5, solid_capstyle="butt")
            ax.plot(xs, ys, color="crimson", lw=2, solid_capstyle="butt")
        if p.value.size <= _ANNOTATE_MAX_CELLS:
            for i, j in zip(*np.nonzero(np.isfinite(p.value))):
                ax.text(j, i, f"{p.value[i, j]:.0f}", ha="center", va="center", fontsize=7, color="w")
        ax.set_xticks(range(len(p.gy)), [f"{g:.3g}" for g in p.gy], rotation=45, fontsize=7)
        ax.set_yticks(range(len(p.mu)), [f"{m:.3g}" for m in p.mu], fontsize=7)
        ax.set_xlabel("lateral creepage γ2 (gy)")
        ax.set_ylabel("friction coefficient μ")
        ax.set_title(p.title, fontsize=8)
    if mesh is not None:
        fig.colorbar(mesh, ax=axes[: len(panels)], shrink=0.8,
                     label=f"{var} ({units})" if units else var)
    fig.legend(handles=[Line2D([], [], color="crimson", lw=2, label="squeal boundary"),
                        Line2D([], [], marker="x", color="red", ls="none", label="failed"),
                        Patch(facecolor="0.85", hatch="//", edgecolor="0.6", label="pending")],
               loc="outside lower center", fontsize=8, ncol=3)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return panels


@dataclass
class Agreement:
    """SPOINT vs CONTACT (or any two models) matched case by case.

    Attributes
    ----------
    models : (str, str)
        The compared model and the reference, e.g. ``("spoint", "contact")``.
    params : list of dict
        Parameters of each matched pair (everything but the model).
    case_a, case_b : ndarray of int
        Case indices of the pair in the compared and the reference model.
    L_a, L_b, dL : ndarray
        L_F2 of both and the difference ``L_a - L_b``, dB.
    squeal_a, squeal_b : ndarray of bool
        Verdicts of both.
    n_incomplete : int
        Matched pairs left out because one of the two is not done (pending or failed).
    """

    models: tuple
    params: list
    case_a: np.ndarray
    case_b: np.ndarray
    L_a: np.ndarray
    L_b: np.ndarray
    squeal_a: np.ndarray
    squeal_b: np.ndarray
    n_incomplete: int = 0

    @property
    def dL(self) -> np.ndarray:
        return self.L_a - self.L_b

    @property
    def n_pairs(self) -> int:
        return len(self.case_a)

    def _finite_dL(self):
        d = np.abs(self.dL)
        return d[np.isfinite(d)]

    @property
    def mean_abs_dL(self) -> float:
        d = self._finite_dL()
        return float(d.mean()) if d.size else float("nan")

    @property
    def max_abs_dL(self) -> float:
        d = self._finite_dL()
        return float(d.max()) if d.size else float("nan")

    @property
    def n_verdict_agree(self) -> int:
        return int(np.count_nonzero(self.squeal_a == self.squeal_b))

    @property
    def verdict_agreement(self) -> float:
        return self.n_verdict_agree / self.n_pairs if self.n_pairs else float("nan")


def _match_key(ds: xr.Dataset, c: int, names) -> tuple:
    out = []
    for n in names:
        v = _values(ds, n)[c]
        out.append(round(float(v), 12) if np.issubdtype(np.asarray(v).dtype, np.number) else str(v))
    return tuple(out)


def match_models(ds: xr.Dataset, a: str = "spoint", b: str = "contact") -> Agreement | None:
    """Pair the cases of model ``a`` with those of ``b`` that share every other parameter.

    Numerical settings (``MODEL_SETTINGS``: step length, duration ...) are not matched.

    Returns None when the dataset lacks either model.
    """
    if "model" not in ds.variables:
        return None
    models = _values(ds, "model").astype(str)
    if not (np.any(models == a) and np.any(models == b)):
        return None
    names = [n for n in case_coords(ds) if n != "model" and n not in MODEL_SETTINGS]
    status = case_status(ds)
    ref = {}
    for c in np.nonzero(models == b)[0]:
        ref.setdefault(_match_key(ds, c, names), c)
    L = _values(ds, "L_F2").astype(float)
    sq = flags(ds)
    params, ca, cb, incomplete = [], [], [], 0
    for c in np.nonzero(models == a)[0]:
        k = _match_key(ds, c, names)
        if k not in ref:
            continue
        if status[c] != DONE or status[ref[k]] != DONE:
            incomplete += 1
            continue
        params.append(dict(zip(names, k)))
        ca.append(c)
        cb.append(ref[k])
    ca, cb = np.array(ca, dtype=int), np.array(cb, dtype=int)
    return Agreement(models=(a, b), params=params, case_a=ca, case_b=cb, L_a=L[ca], L_b=L[cb],
                     squeal_a=sq[ca], squeal_b=sq[cb], n_incomplete=incomplete)


def model_comparison(ds: xr.Dataset, path, a: str = "spoint", b: str = "contact") -> Agreement | None:
    """Paper Fig. 2 analog: L_F2 of model ``a`` and ``b`` per matched case, and their difference.

    Writes the PNG ``path`` when there is at least one complete pair; returns the
    :class:`Agreement` (None when the dataset lacks either model).
    """
    ag = match_models(ds, a, b)
    if ag is None or ag.n_pairs == 0:
        return ag
    x = np.arange(1, ag.n_pairs + 1)
    fig, (top, bot) = plt.subplots(2, 1, figsize=(max(6.0, 0.35 * ag.n_pairs + 2), 5.5), sharex=True,
                                   gridspec_kw={"height_ratios": [2, 1]})
    top.plot(x, ag.L_b, "s", mfc="none", ms=8, label=b.upper())
    top.plot(x, ag.L_a, "o", ms=5, label=a.upper())
    for L, sq, col in ((ag.L_b, ag.squeal_b, "C0"), (ag.L_a, ag.squeal_a, "C1")):
        top.plot(x[sq], L[sq], "*", color=col, ms=4)  # squealing cases
    top.set_ylabel("L_F2 (dB re 1 N)")
    top.legend(fontsize=8, title="★ = squeal", title_fontsize=7)
    top.grid(alpha=0.3)
    bot.bar(x, ag.dL, color=np.where(ag.squeal_a == ag.squeal_b, "C2", "C3"))
    bot.axhline(0, color="k", lw=0.8)
    bot.set_ylabel(f"ΔL ({a} − {b}), dB")
    bot.set_xlabel("case pair (see table)")
    bot.set_xticks(x)
    bot.tick_params(axis="x", labelsize=7)
    bot.grid(alpha=0.3)
    top.set_title(f"{a.upper()} vs {b.upper()}: mean |ΔL| = {ag.mean_abs_dL:.2f} dB, "
                  f"max |ΔL| = {ag.max_abs_dL:.2f} dB, verdicts agree {ag.n_verdict_agree}/{ag.n_pairs}",
                  fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return ag


@dataclass
class History:
    """Stored force tail of one case, as drawn."""

    case: int
    label: str
    t: np.ndarray
    F2: np.ndarray
    F3: np.ndarray | None
    detail: tuple  # (t0, t1) of the stick-slip detail window


def _tail_time(ds: xr.Dataset, c: int) -> np.ndarray:
    t = ds["tail_time"]
    return np.asarray((t.isel(case=c) if "case" in t.dims else t).values, dtype=float)


def cases_with_tails(ds: xr.Dataset) -> np.ndarray:
    """Done cases whose stored ``F2_tail`` holds finite samples (streams the tails chunk by chunk)."""
    if "F2_tail" not in ds:
        return np.array([], dtype=int)
    ok = np.asarray(np.isfinite(ds["F2_tail"]).any([d for d in ds["F2_tail"].dims if d != "case"]).values)
    return np.nonzero(ok & (case_status(ds) == DONE))[0]


def _has_tail(ds: xr.Dataset, c: int) -> bool:
    return ("F2_tail" in ds and case_status(ds)[c] == DONE
            and bool(np.isfinite(np.asarray(ds["F2_tail"].isel(case=c).values, float)).any()))


def time_histories(ds: xr.Dataset, path, detail_path, cases) -> list[History]:
    """Paper Figs. 3-4 analog: F2 (and F3) tails of ``cases`` and a stick-slip detail.

    The detail window covers the last three periods of the dominant frequency of the first case (the
    last tenth of the tail where that is unknown). Cases without a stored tail (not done, or tails not
    stored) are skipped; only the tails of ``cases`` are read.

    Returns
    -------
    list of History
        The curves drawn (empty when none of ``cases`` has a tail; then no file is written).
    """
    cases = [int(c) for c in cases if _has_tail(ds, int(c))]
    if not cases:
        return []
    models = _values(ds, "model").astype(str) if "model" in ds.variables else None
    f_dom = _values(ds, "dominant_frequency").astype(float) if "dominant_frequency" in ds else None
    hist = []
    for c in cases:
        t = _tail_time(ds, c)
        F2 = np.asarray(ds["F2_tail"].isel(case=c).values, float)
        F3 = np.asarray(ds["F3_tail"].isel(case=c).values, float) if "F3_tail" in ds else None
        label = f"case {c}" + (f" ({models[c].upper()})" if models is not None else "")
        hist.append(History(c, label, t, F2, F3, (t[0], t[-1])))
    f0 = f_dom[cases[0]] if f_dom is not None else np.nan
    t = hist[0].t
    span = 3.0 / f0 if np.isfinite(f0) and f0 > 0 else 0.1 * (t[-1] - t[0])
    span = min(span, t[-1] - t[0])
    for h in hist:
        h.detail = (float(h.t[-1] - span), float(h.t[-1]))
    for fname, detail in ((path, False), (detail_path, True)):
        rows = 2 if hist[0].F3 is not None else 1
        fig, axes = plt.subplots(rows, 1, figsize=(8, 2.6 * rows), sharex=True, squeeze=False)
        for h in hist:
            sel = (h.t >= h.detail[0]) & (h.t <= h.detail[1]) if detail else slice(None)
            axes[0, 0].plot(h.t[sel] * 1e3, h.F2[sel], lw=1, label=h.label)
            if rows == 2 and h.F3 is not None:
                axes[1, 0].plot(h.t[sel] * 1e3, h.F3[sel] * 1e-3, lw=1, label=h.label)
        axes[0, 0].set_ylabel("F2 (N)")
        axes[0, 0].legend(fontsize=7)
        if rows == 2:
            axes[1, 0].set_ylabel("F3 (kN)")
        axes[-1, 0].set_xlabel("time (ms)")
        periods = f" = {span * f0:.1f} periods of {f0:.0f} Hz" if np.isfinite(f0) and f0 > 0 else ""
        axes[0, 0].set_title(f"stick-slip detail: last {span * 1e3:.2f} ms{periods}" if detail
                             else "lateral and normal contact force, stored tail", fontsize=9)
        for ax in axes.flat:
            ax.grid(alpha=0.3)
        fig.tight_layout()
        fig.savefig(fname, dpi=90)
        plt.close(fig)
    return hist


def friction_curves(ds: xr.Dataset, path) -> list:
    """Draw the stored friction curves mu(s) with their Coulomb levels; [] (no file) when absent.

    Returns the curves drawn (:class:`kernels.contact.friction.FrictionCurve`, :func:`services.store.friction_curves`).
    """
    from .store import friction_curves as stored  # noqa: PLC0415
    curves = stored(ds)
    if not curves:
        return []
    fig, ax = plt.subplots(figsize=(6.5, 4))
    for cv in curves:
        line, = ax.plot(cv.s, cv.mu, label=f"μ = {cv.coulomb_mu:.3g} ({cv.source})")
        if np.isfinite(cv.coulomb_mu):
            ax.axhline(cv.coulomb_mu, color=line.get_color(), ls="--", lw=0.8)
    ax.set_xlabel("slip velocity s (m/s)")
    ax.set_ylabel("traction coefficient μ(s)")
    ax.set_title("friction curves (solid) and Coulomb levels (dashed)", fontsize=9)
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return curves
