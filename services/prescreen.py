r"""The linear pre-screen in the report: the growth rate of the linearised loop over the fine grid, with the
time-domain cases on top (issue 25, item 7).

A sweep's ``[prescreen]`` cases (``Case.analysis = "linear"``) hold the least stable root of the squeal loop
linearised about steady rolling (:func:`kernels.linear_stability`): its growth rate :math:`\sigma` (1/s),
frequency and wheel mode. :func:`prescreen_maps` draws :math:`\sigma` over ``rows`` x ``cols`` (default
:math:`\mu` x :math:`\gamma_2`) on a diverging colour scale centred at 0 (red grows, blue decays), the zero
contour :math:`\sigma = 0` (the linear stability boundary), and every time-domain case of the panel's
parameters as a marker of what its time loop reached: squeal, quiet, decaying, growing at the cap, undecided,
failed. One panel per combination of the other parameters, as the other maps
(:func:`services.figures.panel_keys` among the linear cases). A linear case is no squeal verdict: it says
whether a small perturbation grows, not whether the limit cycle is loud and tonal.

The boundary is located on each row between adjacent done cells of opposite sign by linear interpolation,
:math:`x_0 = x_a - \sigma_a (x_b - x_a)/(\sigma_b - \sigma_a)`: to within a grid step, no better, because the
least stable root changes there (on the default case's stable side it is the (2, 1) mode at 3.7 kHz at about
-6 1/s, on the unstable side the (2, 0) mode at 445 Hz), so :math:`\sigma` is not smooth across the boundary; the same interpolation (bilinear on the grid,
:class:`scipy.interpolate.RegularGridInterpolator`) gives the linear verdict at a time-domain case between
grid points, which :func:`prescreen_maps` compares with the case's state (agreement: a linearly unstable
point whose time loop did not decay, a stable one whose time loop decayed).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import xarray as xr

from . import figures as fg
from .store import DONE, FAILED, PENDING, case_status, flags
from .store import values as _values

#: the time-domain markers: category -> (matplotlib marker, face colour, size, legend label)
MARKERS = {
    "squeal": ("*", "black", 110, "time loop: squeal"),
    "quiet": ("s", "white", 36, "time loop: quiet"),  # not decaying, below the squeal level or not tonal
    "decaying": ("o", "none", 36, "time loop: decaying"),
    "growing": ("^", "white", 44, "time loop: growing at the cap"),  # not decided: never quiet
    "undecided": ("D", "none", 32, "time loop: undecided at the cap"),
    "failed": ("x", "black", 40, "time loop: failed"),
    "pending": (".", "0.4", 30, "time loop: pending"),
}
#: the time loop's states that are growth the linear analysis predicts (not decaying, not undecided)
_GROWN = ("growing", "limit_cycle", "irregular")


@dataclass
class PrescreenPanel:
    """One panel of the pre-screen map.

    Attributes
    ----------
    key : dict
        The panel's parameters (SI), as :class:`services.figures.MapPanel`'s.
    y, x : ndarray
        Sorted unique values of ``rows`` and ``cols`` among the panel's linear cases (SI).
    growth : ndarray, shape (len(y), len(x))
        Linear growth rate of done cells, 1/s; NaN elsewhere.
    status : ndarray of int
        Store status of each cell's linear case, :data:`services.figures.ABSENT` where there is none.
    case : ndarray of int
        Case index of each cell (-1: absent).
    boundary : list of (float, float)
        Zero crossings of the growth rate, ``(row value, column value)`` (SI), interpolated along each row
        between adjacent done cells of opposite sign (and along each column).
    overlay : list of dict
        The time-domain cases drawn: ``case``, ``y``, ``x``, ``category`` (a key of :data:`MARKERS`),
        ``state`` (name or ''), ``growth_rate`` (its envelope's, 1/s), ``linear`` (the interpolated linear
        growth rate there, NaN outside the grid) and ``agree`` (None where either is undecided).
    title : str
    scale : (float, float)
        The colour scale drawn (symmetric about 0), 1/s.
    """

    key: dict
    y: np.ndarray
    x: np.ndarray
    growth: np.ndarray
    status: np.ndarray
    case: np.ndarray
    rows: str = "mu"
    cols: str = "gy"
    boundary: list = field(default_factory=list)
    overlay: list = field(default_factory=list)
    title: str = ""
    scale: tuple = (np.nan, np.nan)


def _shown(name: str, v) -> np.ndarray:
    """Values of parameter ``name`` in its display unit (:data:`services.figures.DISPLAY`), as an array."""
    return np.asarray([fg.display(name, x) for x in np.atleast_1d(v)], float)


def _edges(v: np.ndarray) -> np.ndarray:
    """Cell edges around sorted centres ``v``: the midpoints, and half a spacing beyond the ends (a single
    centre gets a cell 10 % of its size wide, 1e-3 at 0)."""
    if len(v) == 1:
        h = 0.05 * abs(v[0]) or 5e-4
        return np.array([v[0] - h, v[0] + h])
    mid = 0.5 * (v[1:] + v[:-1])
    return np.concatenate([[2 * v[0] - mid[0]], mid, [2 * v[-1] - mid[-1]]])


def linear_cases(ds: xr.Dataset) -> np.ndarray:
    """Per case: whether it is a pre-screen case (``analysis = "linear"``)."""
    return ~fg.time_cases(ds)


def zero_crossings(x: np.ndarray, g: np.ndarray) -> list[float]:
    """The zero crossings of ``g`` over the sorted ``x`` between adjacent finite entries of opposite sign,
    linearly interpolated: :math:`x_0 = x_a - g_a (x_b - x_a)/(g_b - g_a)`; an entry exactly 0 is a crossing."""
    out = []
    for a in range(len(x) - 1):
        ga, gb = g[a], g[a + 1]
        if not (np.isfinite(ga) and np.isfinite(gb)):
            continue
        if ga == 0.0:
            out.append(float(x[a]))
        elif ga * gb < 0:
            out.append(float(x[a] - ga * (x[a + 1] - x[a]) / (gb - ga)))
    if len(g) and np.isfinite(g[-1]) and g[-1] == 0.0:
        out.append(float(x[-1]))
    return out


def _category(status: int, squeal: bool, state: str) -> str:
    if status == FAILED:
        return "failed"
    if status == PENDING:
        return "pending"
    if squeal:
        return "squeal"
    if state in ("decaying", "growing", "undecided"):
        return state
    return "quiet"


def prescreen_panels(ds: xr.Dataset, rows: str = "mu", cols: str = "gy") -> list[PrescreenPanel]:
    """Grid the linear cases of ``ds`` into ``rows`` x ``cols`` panels and find the time-domain cases of each
    panel's parameters (no drawing); [] without linear cases."""
    from scipy.interpolate import RegularGridInterpolator  # noqa: PLC0415
    from kernels.squeal.state import STATE_NAMES  # noqa: PLC0415

    lin = linear_cases(ds)
    if not lin.any() or "linear_growth_rate" not in ds:
        return []
    status = case_status(ds)
    y_all, x_all = _values(ds, rows).astype(float), _values(ds, cols).astype(float)
    g_all = _values(ds, "linear_growth_rate").astype(float)
    keys = fg.panel_keys(ds, (rows, cols), cases=lin)
    timed = {combo: idx.tolist() for combo, idx in fg.panel_groups(ds, keys, ~lin)}
    sq = flags(ds)
    state = _values(ds, "state").astype(float) if "state" in ds else np.full(len(status), np.nan)
    env = _values(ds, "growth_rate").astype(float) if "growth_rate" in ds else np.full(len(status), np.nan)
    panels = []
    for combo, idx in fg.panel_groups(ds, keys, lin):
        y, x = np.unique(y_all[idx]), np.unique(x_all[idx])
        shape = (len(y), len(x))
        p = PrescreenPanel(key=dict(zip(keys, combo)), y=y, x=x, rows=rows, cols=cols,
                           growth=np.full(shape, np.nan), status=np.full(shape, fg.ABSENT, dtype=int),
                           case=np.full(shape, -1, dtype=int))
        for c in idx:
            i, j = np.searchsorted(y, y_all[c]), np.searchsorted(x, x_all[c])
            if p.case[i, j] >= 0:
                continue  # a second linear case of the same point (another, non-splitting setting)
            p.case[i, j], p.status[i, j] = c, status[c]
            if status[c] == DONE:
                p.growth[i, j] = g_all[c]
        p.boundary = [(float(y[i]), x0) for i in range(len(y)) for x0 in zero_crossings(x, p.growth[i])]
        p.boundary += [(y0, float(x[j])) for j in range(len(x)) for y0 in zero_crossings(y, p.growth[:, j])
                       if len(y) > 1 and (y0, float(x[j])) not in p.boundary]
        interp = None
        if len(y) > 1 and len(x) > 1:
            interp = RegularGridInterpolator((y, x), p.growth, bounds_error=False, fill_value=np.nan)
        for c in timed.get(combo, []):
            name = STATE_NAMES[int(state[c])] if np.isfinite(state[c]) else ""
            if interp is not None:
                at = float(interp([[y_all[c], x_all[c]]])[0])
            else:  # a single row or column: on the grid's line, interpolated along it
                line_v, line_g, pos, off = (x, p.growth[0], x_all[c], y_all[c] != y[0]) if len(y) == 1 else \
                    (y, p.growth[:, 0], y_all[c], x_all[c] != x[0])
                at = np.nan if off or not line_v[0] <= pos <= line_v[-1] else \
                    float(np.interp(pos, line_v, line_g)) if np.isfinite(line_g).all() else np.nan
            agree = None
            if status[c] == DONE and np.isfinite(at) and name in _GROWN + ("decaying",):
                agree = bool((at > 0) == (name in _GROWN))
            p.overlay.append({"case": c, "y": float(y_all[c]), "x": float(x_all[c]),
                              "category": _category(int(status[c]), bool(sq[c]), name), "state": name,
                              "growth_rate": float(env[c]), "linear": at, "agree": agree})
        panels.append(p)
    vary = fg.varying(p.key for p in panels)
    for p in panels:
        p.title = ", ".join(fg.label(k, p.key[k]) for k in vary) or "all cases"
    return panels


def prescreen_maps(ds: xr.Dataset, path, rows: str = "mu", cols: str = "gy") -> list[PrescreenPanel]:
    """Draw the pre-screen map (module docstring) to the PNG ``path`` and its data to the CSV beside it.

    Cells are the fine grid's linear growth rates (``pcolormesh``, nearest shading: each cell centred on its
    grid point) on a common symmetric colour scale, ``RdBu_r`` centred at 0 (red: unstable); the zero contour
    of the growth rate is the stability boundary (a line through the interpolated zero crossings where the
    grid is a single row or column); failed linear cells carry a red cross, pending ones are grey. The
    time-domain cases of the panel's parameters are drawn at their own (rows, cols) as :data:`MARKERS`.

    Returns
    -------
    list of PrescreenPanel
        The panels drawn ([]: no linear cases, nothing written).
    """
    import matplotlib.pyplot as plt  # noqa: PLC0415
    from matplotlib.colors import CenteredNorm, ListedColormap  # noqa: PLC0415
    from matplotlib.lines import Line2D  # noqa: PLC0415

    panels = prescreen_panels(ds, rows, cols)
    if not panels:
        return panels
    finite = np.concatenate([p.growth[np.isfinite(p.growth)] for p in panels])
    half = float(np.max(np.abs(finite))) if finite.size else 1.0
    half = half if half > 0 else 1.0
    norm = CenteredNorm(vcenter=0.0, halfrange=half)
    for p in panels:
        p.scale = (-half, half)
    fig, axes = fg._grid_axes(len(panels), size=(5.2, 4.2))
    mesh = None
    used = set()
    for ax, p in zip(axes, panels):
        X, Y = _shown(cols, p.x), _shown(rows, p.y)
        Xe, Ye = _edges(X), _edges(Y)
        mesh = ax.pcolormesh(Xe, Ye, np.ma.masked_invalid(p.growth), cmap="RdBu_r", norm=norm, shading="flat")
        pend = np.ma.masked_where(p.status != PENDING, np.ones(p.status.shape))
        if (p.status == PENDING).any():
            ax.pcolormesh(Xe, Ye, pend, cmap=ListedColormap(["0.85"]), shading="flat")
        fi, fj = np.nonzero(p.status == FAILED)
        ax.plot(X[fj], Y[fi], "x", color="red", ms=7, mew=1.5, ls="none")
        if len(p.y) > 1 and len(p.x) > 1 and np.isfinite(p.growth).sum() >= 4:
            ax.contour(X, Y, np.ma.masked_invalid(p.growth), levels=[0.0], colors="black", linewidths=1.6)
        elif p.boundary:
            for yb, xb in p.boundary:  # a single row (column): the crossing across its cell
                if len(p.y) == 1:
                    ax.plot([fg.display(cols, xb)] * 2, Ye, color="black", lw=1.6)
                else:
                    ax.plot(Xe, [fg.display(rows, yb)] * 2, color="black", lw=1.6)
        for cat, (marker, face, size, _) in MARKERS.items():
            pts = [o for o in p.overlay if o["category"] == cat]
            if pts:
                used.add(cat)
                xs = [fg.display(cols, o["x"]) for o in pts]
                ys = [fg.display(rows, o["y"]) for o in pts]
                kw = {"c": face} if marker in ("x", ".") else {"facecolors": face, "edgecolors": "black"}
                ax.scatter(xs, ys, marker=marker, s=size, linewidths=1.2, zorder=3, **kw)
        ax.locator_params(nbins=6)  # a fine grid: ticks at round values, not at every cell
        ax.tick_params(labelsize=7)
        ax.set_xlabel(fg._AXIS.get(cols, cols))
        ax.set_ylabel(fg._AXIS.get(rows, rows))
        ax.set_title(p.title, fontsize=9)
    if mesh is not None:
        fig.colorbar(mesh, ax=axes[: len(panels)], shrink=0.8,
                     label="linear growth rate (1/s): > 0 unstable")
    handles = [Line2D([], [], color="black", lw=1.6, label="linear stability boundary")]
    handles += [Line2D([], [], marker=MARKERS[c][0], ls="none", color="black",
                       markerfacecolor=MARKERS[c][1] if MARKERS[c][1] != "none" else "none", label=MARKERS[c][3])
                for c in MARKERS if c in used]
    fig.legend(handles=handles, loc="outside lower center", fontsize=7, ncol=min(len(handles), 3))
    fig.savefig(path, dpi=90)
    plt.close(fig)
    fg._write_csv(path, _rows(ds, panels))
    return panels


def _rows(ds: xr.Dataset, panels: list[PrescreenPanel]) -> list[dict]:
    """The CSV: every linear cell (layer ``linear``), every boundary point (``boundary``), every time-domain
    marker (``time``), with the panel's parameters in display units."""
    freq = _values(ds, "linear_frequency").astype(float)
    mode_f = _values(ds, "linear_wheel_mode_frequency").astype(float)
    mode = _values(ds, "linear_wheel_mode").astype(float)
    nd = np.asarray(ds["wheel_mode_nodal_diameters"].values) if "wheel_mode_nodal_diameters" in ds.variables else None

    def label(c):
        """The wheel mode of case ``c``'s root: its nodal diameters (the store's wheel modes) and frequency."""
        k = mode[c]
        if not np.isfinite(k) or k < 0:
            return ""
        n = f"n = {int(nd[int(k)])}, " if nd is not None and int(k) < len(nd) else ""
        return f"{n}{mode_f[c]:.0f} Hz"
    out = []
    for p in panels:
        head = {fg.csv_column(k): fg.display(k, v) for k, v in p.key.items()}
        rc, cc = fg.csv_column(p.rows), fg.csv_column(p.cols)
        for i, j in np.ndindex(p.status.shape):
            if p.status[i, j] == fg.ABSENT:
                continue
            c = int(p.case[i, j])
            done = p.status[i, j] == DONE
            out.append({**head, "layer": "linear", rc: fg.display(p.rows, p.y[i]), cc: fg.display(p.cols, p.x[j]),
                        "case": c, "status": {DONE: "done", FAILED: "failed", PENDING: "pending"}[int(p.status[i, j])],
                        "linear_growth_rate [1/s]": p.growth[i, j],
                        "linear_frequency [Hz]": freq[c] if done else np.nan,
                        "linear_wheel_mode_frequency [Hz]": mode_f[c] if done else np.nan,
                        "wheel mode": label(c) if done else ""})
        for yb, xb in p.boundary:
            out.append({**head, "layer": "boundary", rc: fg.display(p.rows, yb), cc: fg.display(p.cols, xb),
                        "linear_growth_rate [1/s]": 0.0})
        for o in p.overlay:
            out.append({**head, "layer": "time", rc: fg.display(p.rows, o["y"]), cc: fg.display(p.cols, o["x"]),
                        "case": o["case"], "marker": o["category"], "state": o["state"],
                        "growth_rate [1/s]": o["growth_rate"], "linear_growth_rate [1/s]": o["linear"],
                        "agree": o["agree"]})
    return out


def manifest(panels: list[PrescreenPanel]) -> list[dict]:
    """The report.json entry of the pre-screen map: per panel its grid, the cells' counts, the boundary and
    the markers with their agreement."""
    out = []
    for p in panels:
        agree = [o["agree"] for o in p.overlay if o["agree"] is not None]
        out.append({"key": {k: f"{v:.4g}" if isinstance(v, (float, np.floating)) else str(v) for k, v in p.key.items()},
                    "title": p.title, "rows": p.rows, "cols": p.cols, "shape": list(p.growth.shape),
                    "y": [float(v) for v in p.y], "x": [float(v) for v in p.x],
                    "done": int((p.status == DONE).sum()), "failed": int((p.status == FAILED).sum()),
                    "pending": int((p.status == PENDING).sum()),
                    "unstable": int((p.growth > 0).sum()), "stable": int((p.growth <= 0).sum()),
                    "scale": [float(v) for v in p.scale], "cases": p.case.tolist(),
                    "boundary": [[float(a), float(b)] for a, b in p.boundary],
                    "markers": [{k: o[k] for k in ("case", "category", "state", "agree")} for o in p.overlay],
                    "compared": len(agree), "agree": int(sum(agree))})
    return out
