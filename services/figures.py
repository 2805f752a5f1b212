"""Report figures of a results dataset; every function returns the data it drew and writes it as CSV.

Each figure function takes the results :class:`xarray.Dataset` (schema of ``services/store/schema.py``:
dimension ``case``, parameters as per-case coordinates, metrics and ``status`` as variables), writes one
PNG to ``path`` and the data drawn to the CSV next to it (same name, ``.csv``), and returns plain numpy
data describing what is in the picture, so tests assert on the cells, boundaries and curves rather than
on pixels.

Numbers are SI inside; labels show them in the units people use (:data:`DISPLAY`: speeds in km/h,
loads in kN, offsets and steps in mm), and the CSV columns name their units.

Status codes are the store's (:data:`services.store.PENDING` ...); in map grids :data:`ABSENT` marks a
cell for which the dataset has no case at all (an irregular sweep).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # figures are files; never open a display
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
import xarray as xr  # noqa: E402
from matplotlib.colors import ListedColormap  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
from matplotlib.patches import Patch  # noqa: E402

from kernels.params import KMH  # noqa: E402
from kernels.squeal.metrics import N_WINDOW  # noqa: E402

from .store import DONE, FAILED, PENDING, STATUS_NAMES, case_status, flags  # noqa: E402
from .store import values as _values  # noqa: E402

#: map cell with no case in the dataset
ABSENT = -1

#: parameters that always make a panel of their own (the issue's speed / preload / contact position /
#: model); any other per-case coordinate does when it takes more than one value, so no two cases
#: share a map cell
PANEL_PARAMETERS = ("speed", "preload", "contact_offset", "model")
#: per-case coordinates that identify a case but are no physical parameter
_IDENTITY = ("case", "case_key")
#: numerical settings of a case, not matched when pairing models (CONTACT may run with its own); pairs
#: that differ in duration or step (hence analysis window) are shown but not compared
MODEL_SETTINGS = ("dx", "duration", "run_until", "tangential_stiffness_factor", "seed_impulse")
#: drawing order of models on one axes: the first is drawn first (below), SPOINT last (on top)
_MODEL_ORDER = ("contact", "fastsim-steady", "fastsim", "spoint")

#: how a parameter is shown to people: name -> (symbol, unit, factor from SI)
DISPLAY = {
    "speed": ("V", "km/h", 1.0 / KMH),
    "mu": ("μ", "", 1.0),
    "gy": ("γ2", "", 1.0),
    "gx": ("γ1", "", 1.0),
    "gw": ("φ", "1/m", 1.0),
    "preload": ("N0", "kN", 1e-3),
    "contact_offset": ("wheel contact offset", "mm", 1e3),
    "rail_contact_offset": ("rail contact offset", "mm", 1e3),
    "dx": ("Δx", "mm", 1e3),
    "duration": ("duration", "s", 1.0),
    "tangential_stiffness_factor": ("K_t/K_n", "", 1.0),
    "seed_impulse": ("seed impulse", "mN s", 1e3),
}
#: axis titles of the map axes
_AXIS = {"mu": "friction coefficient μ", "gy": "lateral creepage γ2", "speed": "speed V (km/h)"}


def display(name: str, value):
    """``value`` of parameter ``name`` in its display unit (:data:`DISPLAY`); strings unchanged."""
    if isinstance(value, (str, np.str_)) or name not in DISPLAY:
        return value
    return float(value) * DISPLAY[name][2]


def unit(name: str, si_units: str = "") -> str:
    """Display unit of parameter ``name`` (``si_units`` for one not in :data:`DISPLAY`; '' for '1')."""
    u = DISPLAY[name][1] if name in DISPLAY else si_units
    return "" if u == "1" else u


def label(name: str, value) -> str:
    """A parameter value for people: ``50 km/h``, ``μ = 0.4``, ``γ2 = -0.01``, ``SPOINT``, ``N0 = 50 kN``."""
    if name == "model":
        return str(value).upper()
    if isinstance(value, (str, np.str_)):
        return f"{name} {value}"
    sym = DISPLAY[name][0] if name in DISPLAY else name
    v, u = display(name, value), unit(name)
    if name == "speed":
        return f"{v:.4g} km/h"
    return f"{sym} = {v:.4g}" + (f" {u}" if u else "")


def csv_column(name: str, si_units: str = "") -> str:
    """CSV column name of a parameter with its display unit, e.g. ``speed [km/h]``, ``mu``."""
    u = unit(name, si_units)
    return f"{name} [{u}]" if u else name


def time_cases(ds: xr.Dataset) -> np.ndarray:
    """Per case: whether it ran the time loop, not the linear pre-screen (``analysis = "linear"``, drawn by
    :mod:`services.prescreen` only: it has no level, state or verdict). All cases of a store without it."""
    if "analysis" not in ds.variables:
        return np.ones(ds.sizes["case"], bool)
    return _values(ds, "analysis").astype(str) != "linear"


def case_coords(ds: xr.Dataset) -> list[str]:
    """Names of the per-case parameter coordinates (dimension ``case`` only, identity excluded)."""
    return [n for n, v in ds.coords.items() if v.dims == ("case",) and n not in _IDENTITY]


def panel_keys(ds: xr.Dataset, axes=("mu", "gy"), cases=None) -> list[str]:
    """The parameters that split maps over ``axes`` into panels.

    ``PANEL_PARAMETERS`` when present, plus every other per-case parameter that takes more than one
    value among cases of equal axes and keys so far, except the map axes: a parameter that follows them
    (a Coulomb case's ``mu_kinetic``, which is its ``mu``) splits nothing. Among ``cases`` (a boolean mask;
    default the time-domain cases, :func:`time_cases`); ``analysis`` itself never splits (the pre-screen has
    its own figure).
    """
    sel = time_cases(ds) if cases is None else np.asarray(cases, bool)
    keys = [n for n in PANEL_PARAMETERS if n in ds.variables and n not in axes]
    by = [_values(ds, n).astype(str)[sel] for n in list(axes) + keys if n in ds.variables]
    groups = len(set(zip(*by))) if by else 1
    for name in case_coords(ds):
        if name in keys or name in axes or name == "analysis":
            continue
        v = _values(ds, name).astype(str)[sel]
        split = len(set(zip(*by, v)))  # more distinct rows with it than without: it varies within a group
        if split > groups:
            keys.append(name)
            by.append(v)
            groups = split
    return keys


def varying(dicts) -> list[str]:
    """Keys whose value differs between the given dicts (in first-seen order)."""
    dicts = list(dicts)
    keys = list(dict.fromkeys(k for d in dicts for k in d))
    return [k for k in keys if len({str(d.get(k)) for d in dicts}) > 1]


def _write_csv(path, rows: list[dict]) -> Path:
    out = Path(path).with_suffix(".csv")
    pd.DataFrame(rows).to_csv(out, index=False)
    return out


# --------------------------------------------------------------------------------------------------
# stability maps

@dataclass
class MapPanel:
    """One map panel: a metric on a ``rows`` x ``cols`` grid (default mu x gy).

    Attributes
    ----------
    key : dict
        The panel's parameters, e.g. ``{"speed": 13.9, "model": "spoint", ...}`` (SI).
    y, x : ndarray
        Sorted unique values of the row and column parameter (SI).
    value : ndarray, shape (len(y), len(x))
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
    rows, cols : str
        The parameters along the rows (y) and columns (x).
    masked : ndarray of bool, same shape
        Done cells not coloured (a map of a quantity that means nothing without squeal).
    title : str
        What the panel shows that the others do not (set by :func:`stability_maps`).
    scale : (float, float)
        The colour scale drawn, common to the panels of a figure (set by :func:`stability_maps`).
    bin : ndarray of int, same shape, optional
        Category of each coloured cell in a binned map (index into the figure's :class:`Bins`), -1 else.
    """

    key: dict
    y: np.ndarray
    x: np.ndarray
    value: np.ndarray
    status: np.ndarray
    squeal: np.ndarray
    case: np.ndarray
    boundary: list = field(default_factory=list)
    duplicates: int = 0
    rows: str = "mu"
    cols: str = "gy"
    masked: np.ndarray | None = None
    title: str = ""
    scale: tuple = (np.nan, np.nan)
    bin: np.ndarray | None = None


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


def panel_groups(ds: xr.Dataset, keys, cases) -> list[tuple[tuple, np.ndarray]]:
    """The cases where ``cases`` (bool per case) holds, grouped by their values of the parameters ``keys``:
    ``(values, case indices)`` per map panel, panels in sorted order of their values."""
    key_cols = [_values(ds, k) for k in keys]
    groups = {}
    for c in np.flatnonzero(cases):
        groups.setdefault(tuple(col[c].item() if hasattr(col[c], "item") else col[c] for col in key_cols),
                          []).append(int(c))
    order = sorted(groups, key=lambda t: tuple(str(x) if isinstance(x, str) else x for x in t))
    return [(combo, np.array(groups[combo])) for combo in order]


def map_panels(ds: xr.Dataset, var: str = "L_F2", rows: str = "mu", cols: str = "gy") -> list[MapPanel]:
    """Grid the cases of ``ds`` into ``rows`` x ``cols`` panels of ``var`` (no drawing)."""
    for name in (rows, cols, var):
        if name not in ds.variables:
            raise ValueError(f"dataset has no {name!r}: a map needs per-case {rows!r}, {cols!r} and "
                             f"{var!r}; is this a results store of `squeal sweep`?")
    status = case_status(ds)
    y_all, x_all = _values(ds, rows).astype(float), _values(ds, cols).astype(float)
    val_all = _values(ds, var).astype(float)
    sq_all = flags(ds)
    keys = panel_keys(ds, (rows, cols))
    panels = []
    # the pre-screen's linear cases have a figure of their own
    for combo, idx in panel_groups(ds, keys, time_cases(ds)):
        y, x = np.unique(y_all[idx]), np.unique(x_all[idx])
        shape = (len(y), len(x))
        p = MapPanel(key=dict(zip(keys, combo)), y=y, x=x, rows=rows, cols=cols,
                     value=np.full(shape, np.nan), status=np.full(shape, ABSENT, dtype=int),
                     squeal=np.zeros(shape, bool), case=np.full(shape, -1, dtype=int),
                     masked=np.zeros(shape, bool))
        for c in idx:
            i, j = np.searchsorted(y, y_all[c]), np.searchsorted(x, x_all[c])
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
    if i == k:  # neighbours along the columns: vertical edge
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


def _ticks(name: str, vals) -> list[str]:
    return [f"{display(name, v):.3g}" for v in vals]


#: floors of the level maps (:func:`stability_maps` ``floor``): a done case below is quiet, drawn light
#: grey and out of the colour scale (a numerically quiet case reads -80 dB and would squeeze the scale);
#: 0 dB re 1 N is a 1 N rms lateral force, L_pA 40 dB(A) at 7.5 m is below rolling noise and background,
#: L_WA 65 dB(A) is about that L_pA (L_pA = L_WA - 25.3 dB for a point source on a rigid ground at 7.5 m)
FLOORS = {"L_F2": 0.0, "L_WA": 65.0, "L_pA": 40.0}
#: cells are annotated with their values on every panel of a figure when no panel has more cells
_ANNOTATE_MAX_CELLS = 120


def common_grid(panels: list[MapPanel]) -> list[MapPanel]:
    """The panels on the union of their row and column values, so that cells have one size and line up
    across panels (a 2 x 2 reference subset drawn in its place of the 8 x 10 map); the cells a panel has
    no case for are absent (white)."""
    if not panels:
        return panels
    ys = np.unique(np.concatenate([p.y for p in panels]))
    xs = np.unique(np.concatenate([p.x for p in panels]))
    out = []
    for p in panels:
        shape = (len(ys), len(xs))
        q = MapPanel(key=p.key, y=ys, x=xs, rows=p.rows, cols=p.cols, value=np.full(shape, np.nan),
                     status=np.full(shape, ABSENT, dtype=int), squeal=np.zeros(shape, bool),
                     case=np.full(shape, -1, dtype=int), masked=np.zeros(shape, bool), duplicates=p.duplicates)
        ii, jj = np.searchsorted(ys, p.y), np.searchsorted(xs, p.x)
        for name in ("value", "status", "squeal", "case"):
            getattr(q, name)[np.ix_(ii, jj)] = getattr(p, name)
        q.boundary = squeal_boundary(q.status, q.squeal)
        out.append(q)
    return out


def _text_colour(rgba) -> str:
    """Black on a light cell, white on a dark one (relative luminance of the cell's colour, ITU-R BT.709)."""
    r, g, b = rgba[:3]
    return "black" if 0.2126 * r + 0.7152 * g + 0.0722 * b > 0.5 else "white"


@dataclass(frozen=True)
class Bins:
    """Categories of a map whose values are frequencies: each done cell's bin index (-1 none), the bins'
    labels (long, for the legend) and short labels (for the cells)."""

    code: dict
    labels: tuple
    short: tuple
    colour: tuple = ()


def stability_maps(ds: xr.Dataset, path, var: str = "L_F2", *, rows: str = "mu", cols: str = "gy",
                   cmap: str = "viridis", mask_quiet: bool = False, span: float | None = None,
                   floor: float | None = None, bins=None) -> list[MapPanel]:
    """Draw ``var`` over ``rows`` x ``cols``, one panel per parameter combination, to the PNG ``path``.

    Done cells are coloured by ``var`` (a common colour scale over all panels); the squeal boundary is
    drawn as the cell edges between squealing and quiet done cells; failed cells carry a red cross,
    pending cells are hatched grey, absent cells are left white. Every panel has the figure's whole
    grid (:func:`common_grid`: cells of one size that line up), titled with only what differs between
    panels, in display units. Cell values are printed on every panel or on none (more than
    :data:`_ANNOTATE_MAX_CELLS` cells), black on light and white on dark colours. The cells go to the
    CSV next to ``path``.

    Parameters
    ----------
    ds : xarray.Dataset
        Results dataset.
    path : str or Path
        PNG file to write.
    var : str
        Metric to map, e.g. ``"L_F2"`` or ``"dominant_frequency"``.
    rows, cols : str
        Parameters along the rows and the columns (``"mu"``, ``"gy"``, ``"speed"`` ...).
    mask_quiet : bool
        Leave quiet done cells uncoloured (light grey) and out of the colour scale: for metrics that
        mean nothing without squeal, such as the dominant frequency of a noise floor.
    span : float, optional
        Largest range of the colour scale below its top (what lies further below is drawn at the bottom
        colour).
    floor : float, optional
        Done cells below it are quiet: light grey, unlabelled, out of the colour scale (default
        :data:`FLOORS` of ``var``; ``float("-inf")`` for none).
    bins : callable, optional
        ``bins(ds, cases) -> Bins``: draw categories instead of a colour scale (frequency maps binned
        by wheel mode, :func:`mode_bins`).

    Returns
    -------
    list of MapPanel
        The grids drawn, in panel order.
    """
    panels = common_grid(map_panels(ds, var, rows, cols))
    floor = FLOORS.get(var) if floor is None else floor
    floor = None if floor is not None and np.isneginf(floor) else floor
    for p in panels:
        done = p.status == DONE
        p.masked = done & ~p.squeal if mask_quiet else np.zeros(p.status.shape, bool)
        if floor is not None:
            with np.errstate(invalid="ignore"):
                p.masked |= done & ~(p.value >= floor)  # -inf and NaN of a done case too
    vary = varying(p.key for p in panels)
    for p in panels:
        p.title = ", ".join(label(k, p.key[k]) for k in vary) or "all cases"
    binned = None
    if bins is not None:
        cells = sorted({int(c) for p in panels for c in p.case[(p.status == DONE) & ~p.masked]})
        binned = bins(ds, cells)
        for p in panels:
            code = np.vectorize(lambda c: binned.code.get(int(c), -1))(p.case) if p.case.size else p.case
            p.bin = np.where((p.status == DONE) & ~p.masked, code, -1)
    shown = [np.where(p.masked, np.nan, p.value) for p in panels]
    if binned is not None:
        shown = [np.where(p.bin >= 0, p.bin.astype(float), np.nan) for p in panels]
        vmin, vmax = -0.5, max(len(binned.labels), 1) - 0.5
        keys = binned.colour or tuple(range(len(binned.labels)))
        colours = ListedColormap([plt.get_cmap("tab20")(k % 20) for k in keys] or ["0.5"])
    else:
        finite = np.concatenate([v[np.isfinite(v)] for v in shown]) if panels else np.array([])
        vmin, vmax = (float(finite.min()), float(finite.max())) if finite.size else (0.0, 1.0)
        if span is not None:
            vmin = max(vmin, vmax - span)
        if vmin == vmax:
            vmin, vmax = vmin - 0.5, vmax + 0.5
        colours = plt.get_cmap(cmap)
    for p in panels:
        p.scale = (vmin, vmax)
    units = ds[var].attrs.get("units", "")
    fig, axes = _grid_axes(len(panels), size=_panel_size(panels))
    annotate = bool(panels) and max(p.value.size for p in panels) <= _ANNOTATE_MAX_CELLS
    mesh = None
    for ax, p, val in zip(axes, panels, shown):
        # -inf (an exactly constant force) is drawn at the bottom of the scale, not as a hole
        val = np.where(np.isneginf(val) | (val < vmin), vmin, val)
        mesh = ax.imshow(np.ma.masked_invalid(val), origin="lower", cmap=colours, vmin=vmin, vmax=vmax,
                         aspect="auto", interpolation="nearest")
        xe, ye = np.arange(len(p.x) + 1) - 0.5, np.arange(len(p.y) + 1) - 0.5
        if p.masked.any():
            ax.pcolor(xe, ye, np.ma.masked_where(~p.masked, np.ones(p.status.shape)),
                      cmap=ListedColormap(["0.92"]), shading="flat")
        pend = np.ma.masked_where(p.status != PENDING, np.ones(p.status.shape))
        ax.pcolor(xe, ye, pend, cmap=ListedColormap(["0.85"]), hatch="//", edgecolor="0.6", linewidth=0,
                  shading="flat")
        fi, fj = np.nonzero(p.status == FAILED)
        ax.plot(fj, fi, "x", color="red", ms=9, mew=2, ls="none")
        for a, b in p.boundary:
            xs, ys = _edge_segment(a, b)
            ax.plot(xs, ys, color="white", lw=3.5, solid_capstyle="butt")
            ax.plot(xs, ys, color="crimson", lw=2, solid_capstyle="butt")
        if annotate:
            for i, j in zip(*np.nonzero(np.isfinite(val) & ~p.masked)):
                text = binned.short[int(p.bin[i, j])] if binned is not None else f"{p.value[i, j]:.0f}"
                ax.text(j, i, text, ha="center", va="center", fontsize=6.5,
                        color=_text_colour(colours(mesh.norm(val[i, j]))))
        ax.set_xticks(range(len(p.x)), _ticks(cols, p.x), rotation=45, fontsize=7)
        ax.set_yticks(range(len(p.y)), _ticks(rows, p.y), fontsize=7)
        ax.set_xlabel(_AXIS.get(cols, cols))
        ax.set_ylabel(_AXIS.get(rows, rows))
        ax.set_title(p.title, fontsize=9)
    handles = [Line2D([], [], color="crimson", lw=2, label="squeal boundary"),
               Line2D([], [], marker="x", color="red", ls="none", label="failed"),
               Patch(facecolor="0.85", hatch="//", edgecolor="0.6", label="pending")]
    if mask_quiet:
        handles.append(Patch(facecolor="0.92", edgecolor="0.6", label="no squeal (not coloured)"))
    elif floor is not None:
        handles.append(Patch(facecolor="0.92", edgecolor="0.6",
                             label=f"below {floor:g} {units} (quiet, not coloured)"))
    if binned is not None:
        handles += [Patch(facecolor=colours(k), label=t) for k, t in enumerate(binned.labels)]
    elif mesh is not None:
        fig.colorbar(mesh, ax=axes[: len(panels)], shrink=0.8,
                     label=f"{var} ({units})" if units else var)
    fig.legend(handles=handles, loc="outside lower center", fontsize=7, ncol=min(len(handles), 4))
    fig.savefig(path, dpi=90)
    plt.close(fig)
    _write_csv(path, _map_rows(ds, panels, var, units, binned))
    return panels


def _panel_size(panels) -> tuple:
    """Panel size (inches) for cells of about 0.42 x 0.3 in (numbers fit), at least the former 4.4 x 3.8."""
    if not panels:
        return (4.4, 3.8)
    return (max(4.4, 0.42 * len(panels[0].x) + 1.2), max(3.8, 0.3 * len(panels[0].y) + 1.3))


def fft_bin_width(ds: xr.Dataset, cases) -> float:
    """Largest frequency resolution (Hz) of the analysis window among ``cases``: 1 / (window dt)."""
    if not len(cases) or "dx" not in ds.variables or "speed" not in ds.variables:
        return float("nan")
    c = np.asarray(cases, int)
    dt = _values(ds, "dx").astype(float)[c] / _values(ds, "speed").astype(float)[c]
    return float(np.max(1.0 / (analysis_window(ds) * dt)))


def wheel_modes(ds: xr.Dataset):
    """(natural frequencies in Hz, nodal diameters) of the store's wheel modes, distinct frequencies
    only (a mode pair of n >= 1 once); None when the store has none."""
    if "wheel_mode_frequency" not in ds.variables:
        return None
    f = np.asarray(ds["wheel_mode_frequency"].values, float)
    n = (np.asarray(ds["wheel_mode_nodal_diameters"].values, int) if "wheel_mode_nodal_diameters" in ds.variables
         else np.full(f.size, -1))
    _, first = np.unique(np.round(f, 6), return_index=True)
    return f[first], n[first]


#: largest relative distance of a frequency from the mode (or harmonic) it is binned to
MODE_TOLERANCE = 0.03
#: harmonics of a wheel mode a force oscillation is binned to (889 Hz is the (2, 0) mode's second)
HARMONICS = (1, 2, 3, 4)


def mode_bins(var: str = "dominant_frequency"):
    """The ``bins`` of :func:`stability_maps` for a frequency metric: each squealing case's frequency
    binned to a wheel mode or a harmonic of one, so FFT-bin quantisation (a 27.8 Hz bin at 50 km/h,
    0.5 mm) is not shown as colour and the mode is named.

    A frequency f goes to harmonic h of mode frequency f_m where |f - h f_m| <= tol h f_m, with
    tol = max(:data:`MODE_TOLERANCE`, 1.5 bin / f): first to the case's own sound mode
    (``sound_mode_frequency``, the mode that radiates) and its harmonics, else to the nearest mode
    (h = 1), else to the nearest harmonic; what matches none is binned alone ("other"). Without wheel
    modes in the store, frequencies within the tolerance of each other share a bin.
    """
    def bins(ds: xr.Dataset, cases) -> Bins:
        f = _values(ds, var).astype(float)
        own = _values(ds, "sound_mode_frequency").astype(float) if "sound_mode_frequency" in ds.variables else None
        modes = wheel_modes(ds)
        width = fft_bin_width(ds, cases)
        keys = {}
        for c in cases:
            x = f[c]
            if not np.isfinite(x) or x <= 0:
                continue
            tol = max(MODE_TOLERANCE, 1.5 * width / x) if np.isfinite(width) else MODE_TOLERANCE
            keys[c] = _bin_of(x, tol, modes, own[c] if own is not None else np.nan)
        if modes is None:  # no modes: group frequencies near each other
            keys = _cluster({c: k[1] for c, k in keys.items()})
        uniq = sorted(set(keys.values()), key=lambda k: (k[1] * k[0] if k[0] else k[1]))
        code = {c: uniq.index(k) for c, k in keys.items()}
        labels, short = [], []
        for h, fm, n in uniq:
            if h == 0:
                labels.append(f"{fm:.0f} Hz (no wheel mode within {MODE_TOLERANCE:.0%})" if modes is not None
                              else f"about {fm:.0f} Hz (within {MODE_TOLERANCE:.0%}; the store has no wheel modes)")
                short.append(f"{fm:.0f}")
                continue
            mode = f"wheel mode n = {n}, {fm:.0f} Hz" if n >= 0 else f"{fm:.0f} Hz"
            labels.append(mode if h == 1 else f"{h} × {fm:.0f} Hz = {h * fm:.0f} Hz ({_ordinal(h)} harmonic of "
                          f"{mode})")
            short.append(f"{fm:.0f}" if h == 1 else f"{h}×{fm:.0f}")
        # one colour per (mode, harmonic) in every figure of the store: from the mode's rank among the
        # store's wheel-mode frequencies (tab20: even entries the mode, odd ones its harmonics)
        ranks = {round(float(x), 6): k for k, x in enumerate(modes[0])} if modes is not None else {}
        colour = tuple((2 * ranks[round(fm, 6)] + (h > 1)) if h and round(fm, 6) in ranks else 2 * len(ranks) + 2 * j
                       for j, (h, fm, n) in enumerate(uniq))
        return Bins(code=code, labels=tuple(labels), short=tuple(short), colour=colour)
    return bins


#: tab20 colour of each state (kernels.squeal.state codes 0..5): grey undecided, blue decaying, orange
#: growing, red limit cycle, purple irregular, green stationary
_STATE_COLOURS = (15, 0, 2, 6, 8, 4)


def state_bins():
    """The ``bins`` of :func:`stability_maps` for ``state``: one category per state a case reached
    (:mod:`kernels.squeal.state`), named, in a fixed colour; 'growing' (the cap too short to decide) is
    labelled as not quiet."""
    from kernels.squeal.state import STATE_NAMES  # noqa: PLC0415

    long = {"growing": "growing at the cap (not decided: not quiet)", "limit_cycle": "limit cycle",
            "undecided": "undecided at the cap", "stationary": "stationary (steady, never grew)"}

    def bins(ds: xr.Dataset, cases) -> Bins:
        v = _values(ds, "state").astype(float)
        present = sorted({int(v[c]) for c in cases if np.isfinite(v[c])})
        code = {c: present.index(int(v[c])) for c in cases if np.isfinite(v[c])}
        names = [STATE_NAMES[k] for k in present]
        return Bins(code=code, labels=tuple(long.get(n, n) for n in names),
                    short=tuple({"limit_cycle": "LC", "decaying": "D", "growing": "G", "irregular": "I",
                                 "undecided": "?", "stationary": "S"}[n] for n in names),
                    colour=tuple(_STATE_COLOURS[k] for k in present))
    return bins


def _ordinal(h: int) -> str:
    return {2: "2nd", 3: "3rd"}.get(h, f"{h}th")


def _bin_of(x, tol, modes, own) -> tuple:
    """(harmonic, mode frequency, nodal diameters) of frequency ``x``; harmonic 0: no mode matched."""
    if np.isfinite(own) and own > 0:
        for h in HARMONICS:
            if abs(x - h * own) <= tol * h * own:
                n = -1
                if modes is not None:
                    k = int(np.argmin(np.abs(modes[0] - own)))
                    own, n = float(modes[0][k]), int(modes[1][k])
                return (h, float(own), n)
    if modes is not None:
        fm, nd = modes
        for hs in ((1,), HARMONICS[1:]):
            best = min(((abs(x - h * m) / (h * m), h, float(m), int(d)) for h in hs for m, d in zip(fm, nd)),
                       default=None)
            if best is not None and best[0] <= tol:
                return best[1:]
    return (0, float(x), -1)


def _cluster(freqs: dict) -> dict:
    """Frequencies within :data:`MODE_TOLERANCE` of their neighbour share a bin (labelled by its median)."""
    order = sorted(freqs, key=freqs.get)
    groups, out = [], {}
    for c in order:
        if groups and freqs[c] <= freqs[groups[-1][-1]] * (1 + MODE_TOLERANCE):
            groups[-1].append(c)
        else:
            groups.append([c])
    for g in groups:
        centre = float(np.median([freqs[c] for c in g]))
        for c in g:
            out[c] = (0, centre, -1)
    return out


def _map_rows(ds, panels, var, units, binned=None) -> list[dict]:
    rows = []
    for p in panels:
        for i, j in np.ndindex(p.status.shape):
            if p.status[i, j] == ABSENT:
                continue
            done = p.status[i, j] == DONE
            row = {**{csv_column(k): display(k, v) for k, v in p.key.items()},
                   csv_column(p.rows): display(p.rows, p.y[i]),
                   csv_column(p.cols): display(p.cols, p.x[j]),
                   "case": int(p.case[i, j]), "status": STATUS_NAMES[int(p.status[i, j])],
                   f"{var} [{units}]" if units else var: p.value[i, j],
                   "squeal": bool(p.squeal[i, j]) if done else None,
                   "coloured": bool(done and not p.masked[i, j])}
            if binned is not None:
                row["bin"] = binned.labels[int(p.bin[i, j])] if p.bin[i, j] >= 0 else ""
            rows.append(row)
    return rows



def speed_axis(ds: xr.Dataset) -> bool:
    """Whether the dataset holds more than one speed (then the report maps over speed too)."""
    return "speed" in ds.variables and len(np.unique(_values(ds, "speed")[time_cases(ds)])) > 1


# --------------------------------------------------------------------------------------------------
# model comparison

@dataclass
class Agreement:
    """SPOINT vs CONTACT (or any two models) matched case by case.

    Attributes
    ----------
    models : (str, str)
        The compared model and the reference, e.g. ``("spoint", "contact")``.
    params : list of dict
        Physical parameters of each matched pair (everything but the model and ``MODEL_SETTINGS``).
    case_a, case_b : ndarray of int
        Case indices of the pair in the compared and the reference model.
    L_a, L_b : ndarray
        L_F2 of both, dB.
    squeal_a, squeal_b : ndarray of bool
        Verdicts of both.
    mismatch : list of str
        Per pair, '' when both cases ran for the same duration with the same analysis window (in
        seconds), else what differs (e.g. ``"duration 0.5 s vs 0.05 s"``): such pairs are shown but left
        out of the statistics.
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
    mismatch: list = field(default_factory=list)
    n_incomplete: int = 0

    @property
    def dL(self) -> np.ndarray:
        return self.L_a - self.L_b

    @property
    def comparable(self) -> np.ndarray:
        """Pairs of the same duration and analysis window (bool per pair)."""
        return np.array([not m for m in self.mismatch], bool) if self.mismatch else np.ones(self.n_pairs, bool)

    @property
    def n_pairs(self) -> int:
        return len(self.case_a)

    @property
    def n_compared(self) -> int:
        """Pairs that enter the statistics."""
        return int(self.comparable.sum())

    def _finite_dL(self):
        d = np.abs(self.dL[self.comparable])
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
        ok = self.comparable
        return int(np.count_nonzero(self.squeal_a[ok] == self.squeal_b[ok]))

    @property
    def verdict_agreement(self) -> float:
        return self.n_verdict_agree / self.n_compared if self.n_compared else float("nan")


def _match_key(ds: xr.Dataset, c: int, names) -> tuple:
    out = []
    for n in names:
        v = _values(ds, n)[c]
        out.append(round(float(v), 12) if np.issubdtype(np.asarray(v).dtype, np.number) else str(v))
    return tuple(out)


def analysis_window(ds: xr.Dataset) -> int:
    """Samples of the metrics' analysis window (the store's ``settings``; the kernels' default)."""
    try:
        return int(json.loads(ds.attrs.get("settings", "{}")).get("window", N_WINDOW))
    except (TypeError, ValueError):
        return N_WINDOW


def _mismatch(ds: xr.Dataset, a: int, b: int, window: int) -> str:
    """What makes cases ``a`` and ``b`` incomparable: duration or analysis window in seconds; ''."""
    out = []
    col = {n: _values(ds, n).astype(float) for n in ("duration", "dx", "speed") if n in ds.variables}
    if "duration" in col and not np.isclose(col["duration"][a], col["duration"][b], rtol=1e-9):
        out.append(f"duration {col['duration'][a]:.4g} s vs {col['duration'][b]:.4g} s")
    if "dx" in col and "speed" in col:
        wa, wb = (window * col["dx"][k] / col["speed"][k] for k in (a, b))
        if not np.isclose(wa, wb, rtol=1e-9):
            out.append(f"analysis window {wa * 1e3:.4g} ms vs {wb * 1e3:.4g} ms ({window} steps of "
                       f"Δx = {col['dx'][a] * 1e3:.3g} / {col['dx'][b] * 1e3:.3g} mm)")
    return "; ".join(out)


def match_models(ds: xr.Dataset, a: str = "spoint", b: str = "contact") -> Agreement | None:
    """Pair the cases of model ``a`` with those of ``b`` that share every physical parameter.

    Numerical settings (``MODEL_SETTINGS``: step length, duration ...) are not matched; where ``b`` has
    several cases for one parameter set, the one of ``a``'s duration and window is taken. A pair of
    different durations or analysis windows is kept with its :attr:`Agreement.mismatch` stated.

    Returns None when the dataset lacks either model.
    """
    if "model" not in ds.variables:
        return None
    models = np.where(time_cases(ds), _values(ds, "model").astype(str), "")  # time loops only
    if not (np.any(models == a) and np.any(models == b)):
        return None
    names = [n for n in case_coords(ds) if n != "model" and n not in MODEL_SETTINGS]
    status = case_status(ds)
    window = analysis_window(ds)
    ref = {}
    for c in np.nonzero(models == b)[0]:
        ref.setdefault(_match_key(ds, c, names), []).append(int(c))
    L = _values(ds, "L_F2").astype(float)
    sq = flags(ds)
    params, ca, cb, mism, incomplete = [], [], [], [], 0
    for c in np.nonzero(models == a)[0]:
        k = _match_key(ds, c, names)
        if k not in ref:
            continue
        options = sorted(ref[k], key=lambda r: (bool(_mismatch(ds, c, r, window)), status[r] != DONE))
        r = options[0]
        if status[c] != DONE or status[r] != DONE:
            incomplete += 1
            continue
        params.append(dict(zip(names, k)))
        ca.append(int(c))
        cb.append(r)
        mism.append(_mismatch(ds, c, r, window))
    ca, cb = np.array(ca, dtype=int), np.array(cb, dtype=int)
    return Agreement(models=(a, b), params=params, case_a=ca, case_b=cb, L_a=L[ca], L_b=L[cb],
                     squeal_a=sq[ca], squeal_b=sq[cb], mismatch=mism, n_incomplete=incomplete)


def model_comparison(ds: xr.Dataset, path, a: str = "spoint", b: str = "contact") -> Agreement | None:
    """Paper Fig. 2 analog: L_F2 of model ``a`` and ``b`` per matched case, and their difference.

    Pairs of different duration or analysis window are drawn hollow and grey, without a difference
    bar, and left out of the statistics in the title. Writes the PNG ``path`` and its CSV when there
    is at least one complete pair; returns the :class:`Agreement` (None when the dataset lacks either
    model).
    """
    ag = match_models(ds, a, b)
    if ag is None or ag.n_pairs == 0:
        return ag
    x = np.arange(1, ag.n_pairs + 1)
    ok = ag.comparable
    fig, (top, bot) = plt.subplots(2, 1, figsize=(max(6.0, 0.35 * ag.n_pairs + 2), 5.5), sharex=True,
                                   gridspec_kw={"height_ratios": [2, 1]})
    top.plot(x[ok], ag.L_b[ok], "s", mfc="none", ms=8, color="C0", label=b.upper())
    top.plot(x[ok], ag.L_a[ok], "o", ms=5, color="C1", label=a.upper())
    if (~ok).any():
        top.plot(x[~ok], ag.L_b[~ok], "s", mfc="none", ms=8, color="0.6",
                 label=f"{b.upper()}, other duration/window")
        top.plot(x[~ok], ag.L_a[~ok], "o", mfc="none", ms=5, color="0.6",
                 label=f"{a.upper()}, other duration/window")
    for L, sqv, col in ((ag.L_b, ag.squeal_b, "C0"), (ag.L_a, ag.squeal_a, "C1")):
        top.plot(x[sqv & ok], L[sqv & ok], "*", color=col, ms=4)  # squealing cases
    top.set_ylabel("L_F2 (dB re 1 N)")
    top.legend(fontsize=8, title="★ = squeal", title_fontsize=7)
    top.grid(alpha=0.3)
    bot.bar(x[ok], ag.dL[ok], color=np.where(ag.squeal_a == ag.squeal_b, "C2", "C3")[ok])
    bot.axhline(0, color="k", lw=0.8)
    bot.set_ylabel(f"ΔL ({a} − {b}), dB")
    bot.set_xlabel("case pair (see table)")
    bot.set_xticks(x)
    bot.tick_params(axis="x", labelsize=7)
    bot.grid(alpha=0.3)
    title = (f"{a.upper()} vs {b.upper()}: mean |ΔL| = {ag.mean_abs_dL:.2f} dB, "
             f"max |ΔL| = {ag.max_abs_dL:.2f} dB, verdicts agree {ag.n_verdict_agree}/{ag.n_compared}")
    if (~ok).any():
        title += f"\n{int((~ok).sum())} pair(s) of other duration/analysis window not compared (grey)"
    top.set_title(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    _write_csv(path, comparison_rows(ds, ag))
    return ag


def comparison_rows(ds: xr.Dataset, ag: Agreement) -> list[dict]:
    """One row per pair: its parameters (display units), both cases, levels, verdicts, mismatch."""
    a, b = ag.models
    rows = []
    for k in range(ag.n_pairs):
        rows.append({"pair": k + 1, **{csv_column(n): display(n, v) for n, v in ag.params[k].items()},
                     f"case {a}": int(ag.case_a[k]), f"case {b}": int(ag.case_b[k]),
                     f"L_F2 {a} [dB]": ag.L_a[k], f"L_F2 {b} [dB]": ag.L_b[k],
                     "dL [dB]": ag.dL[k] if ag.comparable[k] else None,
                     f"squeal {a}": bool(ag.squeal_a[k]), f"squeal {b}": bool(ag.squeal_b[k]),
                     "mismatch": ag.mismatch[k] if ag.mismatch else ""})
    return rows


# --------------------------------------------------------------------------------------------------
# time histories and spectra

@dataclass
class History:
    """Stored force tail of one case, as drawn.

    Attributes
    ----------
    case : int
    model : str
    params : dict
        The case's physical parameters shared with the other models of its group (SI).
    caption : str
        ``μ = 0.4, γ2 = -0.01, 50 km/h``: what the group's panels show.
    label : str
        ``SPOINT (case 9)``: the curve's legend entry.
    t, F2, F3 : ndarray
        Time relative to the end of the case (s) and the forces (N); ``F3`` None if not stored.
    detail : (float, float)
        Window of the stick-slip detail, s.
    f, P : ndarray
        The Hann-windowed periodogram of F2 over the last ``window`` samples (Hz, N^2/Hz): the
        spectrum the metrics take the dominant frequency and the tonality from.
    window : int
        Samples of that spectrum (the analysis window, or the whole tail when shorter).
    dominant_frequency : float
        The stored metric, Hz (NaN if absent).
    """

    case: int
    model: str
    params: dict
    caption: str
    label: str
    t: np.ndarray
    F2: np.ndarray
    F3: np.ndarray | None
    detail: tuple
    f: np.ndarray
    P: np.ndarray
    window: int
    dominant_frequency: float = float("nan")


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


def force_spectrum(F2, dt: float, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Hann-windowed periodogram of the last ``n`` samples of ``F2`` (Hz, N^2/Hz), DC bin dropped.

    The metrics' own estimate (:func:`kernels.squeal.metrics.spectrum`), whose peak is the dominant
    frequency and the tonality.
    """
    from kernels.squeal.metrics import spectrum  # noqa: PLC0415
    return spectrum(F2, dt, n)


def _physical(ds: xr.Dataset) -> list[str]:
    return [n for n in case_coords(ds) if n != "model" and n not in MODEL_SETTINGS]


def load_histories(ds: xr.Dataset, cases) -> list[History]:
    """The stored tails of ``cases`` (those done with a tail; others skipped), with their spectra.

    Cases of different models with the same physical parameters form a group that shares a caption;
    within a group SPOINT comes last (drawn on top of CONTACT).
    """
    cases = [int(c) for c in cases if _has_tail(ds, int(c))]
    if not cases:
        return []
    models = _values(ds, "model").astype(str) if "model" in ds.variables else np.full(ds.sizes["case"], "")
    f_dom = _values(ds, "dominant_frequency").astype(float) if "dominant_frequency" in ds else None
    names = _physical(ds)
    cols = {n: _values(ds, n) for n in names}
    # the caption names mu, gy, speed and whatever else differs between the shown cases
    shown = ["mu", "gy", "speed"] + varying({n: cols[n][c] for n in names} for c in cases)
    shown = [n for n in dict.fromkeys(shown) if n in cols]
    window = analysis_window(ds)
    hist = []
    for c in cases:
        t = _tail_time(ds, c)
        F2 = np.asarray(ds["F2_tail"].isel(case=c).values, float)
        F3 = np.asarray(ds["F3_tail"].isel(case=c).values, float) if "F3_tail" in ds else None
        ok = np.isfinite(F2)
        t, F2, F3 = t[ok], F2[ok], (F3[ok] if F3 is not None else None)
        dt = float(np.median(np.diff(t))) if t.size > 1 else float("nan")
        n = min(window, F2.size)
        f, P = force_spectrum(F2, dt, n) if n >= 2 else (np.array([]), np.array([]))
        params = {k: cols[k][c].item() if hasattr(cols[k][c], "item") else cols[k][c] for k in names}
        hist.append(History(c, models[c], params, ", ".join(label(k, params[k]) for k in shown),
                            f"{label('model', models[c])} (case {c})" if models[c] else f"case {c}",
                            t, F2, F3, (t[0], t[-1]), f, P, n,
                            float(f_dom[c]) if f_dom is not None else float("nan")))
    return hist


def group_histories(hist: list[History]) -> list[list[History]]:
    """The histories by parameter set (caption), in first-shown order; in a set SPOINT comes last."""
    groups = {}
    for h in hist:
        groups.setdefault(h.caption, []).append(h)
    rank = {m: i for i, m in enumerate(_MODEL_ORDER)}
    return [sorted(g, key=lambda h: rank.get(h.model, -1)) for g in groups.values()]


@dataclass
class Envelope:
    """The stored F2 envelope of one case, as the time-history figure draws it (:func:`load_envelope`).

    Attributes
    ----------
    case : int
    t : ndarray
        Centre of each envelope window from the start of the case, s (the run's complete windows).
    level : ndarray
        The window's level, dB re 1 N (``F2_envelope``).
    window : (float, float) or None
        The decided window, whose metrics the store reports: from ``window_start`` to ``simulated_time``, s.
    state : str
        The state reached (:func:`kernels.squeal.state.state_name`).
    growth_rate : float
        The stored growth rate, 1/s.
    fit : (float, float, float, float) or None
        The growth-rate fit line over its fit span, ``(t0, t1, L0, L1)`` (s, dB): the span
        :func:`kernels.squeal.state.growth` reads from the stored envelope, the stored rate's slope
        (``20 log10(e)`` dB per neper) through the span's mean level; None where the span recomputed from the
        stored (float32) envelope does not give the stored rate back (to 1e-4, or 1e-3 1/s).
    """

    case: int
    t: np.ndarray
    level: np.ndarray
    window: tuple | None
    state: str
    growth_rate: float
    fit: tuple | None


def load_envelope(ds: xr.Dataset, c: int) -> Envelope | None:
    """Case ``c``'s stored envelope (:class:`Envelope`), None when the store has none (a store made before it
    was stored) or the case holds no window (pending, failed, linear)."""
    from kernels.squeal.state import DB, envelope_steps, growth, state_name  # noqa: PLC0415
    if "F2_envelope" not in ds or "envelope_time" not in ds.variables:
        return None
    level = np.asarray(ds["F2_envelope"].isel(case=c).values, float)
    n = int(np.cumprod(np.isfinite(level)).sum())  # the run's windows: those before the first NaN
    if n == 0:
        return None
    t = np.asarray(ds["envelope_time"].isel(case=c).values, float)[:n]
    level = level[:n]

    def metric(name):
        return float(_values(ds, name)[c]) if name in ds else float("nan")
    start, end, rate, code = (metric(k) for k in ("window_start", "simulated_time", "growth_rate", "state"))
    window = (start, end) if np.isfinite(start) and np.isfinite(end) else None
    fit = None
    dt = metric("dx") / metric("speed")
    if window is not None and np.isfinite(code) and np.isfinite(rate) and dt > 0:
        M = envelope_steps(dt)
        # the windows the state was decided from: those before the analysis window (kernels.squeal.metrics)
        g = growth(level / DB, np.zeros(n), int(code), int(round(start / dt)) // M, M, dt)
        if g.first >= 0 and abs(g.rate - rate) <= max(1e-4 * abs(rate), 1e-3):
            span = slice(g.first, g.last + 1)
            tm, Lm = float(np.mean(t[span])), float(np.mean(level[span]))
            t0, t1 = float(t[g.first]), float(t[g.last])
            fit = (t0, t1, Lm + DB * rate * (t0 - tm), Lm + DB * rate * (t1 - tm))
    return Envelope(c, t, level, window, state_name(code), rate, fit)


def _envelope_panel(ax, group: list[History], envelopes: dict) -> None:
    """The F2 envelopes of a group's cases over their whole runs, the decided window shaded, the growth-rate fit
    dashed; 'no envelope stored' where none of them has one."""
    shown = [(h, envelopes[h.case]) for h in group if envelopes.get(h.case) is not None]
    if not shown:
        ax.text(0.5, 0.5, "no envelope stored", transform=ax.transAxes, ha="center", va="center", fontsize=9)
        ax.set_title(f"{group[0].caption}: F2 envelope", fontsize=8)
        ax.set_xticks([])
        ax.set_yticks([])
        return
    for h, e in shown:
        color = _color(h.model)
        rate = f"{e.growth_rate:.3g} 1/s" if np.isfinite(e.growth_rate) else "—"
        ax.plot(e.t, e.level, lw=1.2, color=color, label=f"{h.label}: {e.state.replace('_', ' ')}, growth rate {rate}")
        if e.window is not None:
            ax.axvspan(*e.window, color=color, alpha=0.15, lw=0)
        if e.fit is not None:
            ax.plot(e.fit[:2], e.fit[2:], ls="--", lw=1.0, color="k")
    handles, labels = ax.get_legend_handles_labels()
    handles.append(Patch(color="0.5", alpha=0.3, lw=0))
    labels.append("decided window (its metrics are reported)")
    if any(e.fit is not None for _, e in shown):
        handles.append(Line2D([], [], ls="--", lw=1.0, color="k"))
        labels.append("growth-rate fit over its span")
    _finish_panel(ax, f"{group[0].caption}: F2 envelope, 12 ms windows, whole run",
                  "time from the start of the case (s)", "F2 level (dB re 1 N)")
    ax.legend(handles, labels, fontsize=7)


def _detail_frequency(group: list[History]) -> float:
    """The lowest dominant frequency of a group (its longest period sets the detail window), Hz."""
    f = [h.dominant_frequency for h in group if np.isfinite(h.dominant_frequency) and h.dominant_frequency > 0]
    return min(f) if f else float("nan")


def _color(model: str) -> str:
    return {"spoint": "C1", "contact": "C0", "fastsim": "C2", "fastsim-steady": "C4"}.get(model, "C7")


def time_histories(ds: xr.Dataset, path, detail_path, cases, spectrum_path=None) -> list[History]:
    """Paper Figs. 3-4 analog: F2 and F3 tails of ``cases``, a stick-slip detail and the spectra.

    One row of panels per parameter set (its caption: μ, γ2, speed in km/h and what else differs),
    the models of a set overlaid, SPOINT drawn over CONTACT. Beside the full tails (``path``, not the detail)
    the F2 envelope of each case over its whole run (:func:`load_envelope`): the decided window shaded,
    the state and growth rate in the legend, the growth-rate fit line dashed over its span; "no envelope
    stored" for a store made before the envelope was stored. The detail window covers the last three
    periods of the lowest dominant frequency among the set's cases (the last tenth of the tail where that
    is unknown, the whole tail when three periods are longer). The spectrum (``spectrum_path``) is the
    metrics' own: Hann-windowed periodogram of F2 over the analysis window (or the tail, when shorter),
    with the stored dominant frequency marked. Each PNG gets its CSV.

    Returns
    -------
    list of History
        The curves drawn (empty when none of ``cases`` has a tail; then no file is written).
    """
    hist = load_histories(ds, cases)
    if not hist:
        return []
    groups = group_histories(hist)
    for g in groups:
        f0 = _detail_frequency(g)
        t = g[0].t
        span = 3.0 / f0 if np.isfinite(f0) and f0 > 0 else 0.1 * (t[-1] - t[0])
        span = min(span, t[-1] - t[0])
        for h in g:
            h.detail = (float(h.t[-1] - span), float(h.t[-1]))
    has_f3 = any(h.F3 is not None for h in hist)
    envelopes = {h.case: load_envelope(ds, h.case) for h in hist}
    for fname, detail in ((path, False), (detail_path, True)):
        ncol = (2 if has_f3 else 1) + (0 if detail else 1)  # the whole run's envelope beside the full tails
        fig, axes = plt.subplots(len(groups), ncol, figsize=(6.2 * ncol, 2.6 * len(groups) + 0.4),
                                 squeeze=False, layout="constrained")
        for row, g in zip(axes, groups):
            for h in g:
                sel = (h.t >= h.detail[0]) & (h.t <= h.detail[1]) if detail else slice(None)
                row[0].plot(h.t[sel] * 1e3, h.F2[sel] * 1e-3, lw=1, color=_color(h.model), label=h.label)
                if has_f3 and h.F3 is not None:
                    row[1].plot(h.t[sel] * 1e3, h.F3[sel] * 1e-3, lw=1, color=_color(h.model),
                                label=h.label)
            span = g[0].detail[1] - g[0].detail[0]
            f0 = _detail_frequency(g)
            what = (f"stick-slip detail, last {span * 1e3:.3g} ms"
                    + (f" = {span * f0:.1f} periods of {f0:.0f} Hz" if np.isfinite(f0) and f0 > 0 else "")
                    if detail else "stored tail")
            row[0].set_title(f"{g[0].caption}: lateral force F2, {what}", fontsize=8)
            row[0].set_ylabel("F2 (kN)")
            row[0].legend(fontsize=7)
            if has_f3:
                row[1].set_title(f"{g[0].caption}: normal force F3", fontsize=8)
                row[1].set_ylabel("F3 (kN)")
            for ax in row[:2 if has_f3 else 1]:
                ax.set_xlabel("time before the end of the case (ms)")
                ax.grid(alpha=0.3)
            if not detail:
                _envelope_panel(row[-1], g, envelopes)
        fig.savefig(fname, dpi=90)
        plt.close(fig)
        rows = [{"case": h.case, "model": h.model, **{csv_column(k): display(k, v) for k, v in h.params.items()},
                 "t [s]": tt, "F2 [N]": f2, "F3 [N]": (h.F3[i] if h.F3 is not None else None)}
                for h in hist
                for i, (tt, f2) in enumerate(zip(h.t, h.F2))
                if not detail or h.detail[0] <= tt <= h.detail[1]]
        if not detail:  # the envelopes drawn, one row per window, after the tails
            rows += [{"case": h.case, "model": h.model, "envelope t [s]": tt, "F2 envelope [dB re 1 N]": L,
                      "in decided window": bool(e.window is not None and e.window[0] <= tt <= e.window[1])}
                     for h in hist if (e := envelopes[h.case]) is not None for tt, L in zip(e.t, e.level)]
        _write_csv(fname, rows)
    if spectrum_path is not None:
        _spectra(groups, hist, spectrum_path)
    return hist


def _spectra(groups, hist, path):
    fig, axes = plt.subplots(len(groups), 1, figsize=(8, 2.6 * len(groups) + 0.4), squeeze=False,
                             layout="constrained")
    for (ax,), g in zip(axes, groups):
        for h in g:
            if h.P.size == 0:
                continue
            with np.errstate(divide="ignore"):
                ax.plot(h.f, 10 * np.log10(h.P), lw=0.9, color=_color(h.model),
                        label=f"{h.label}, {h.window} samples")
            if np.isfinite(h.dominant_frequency) and h.dominant_frequency > 0:
                ax.axvline(h.dominant_frequency, color=_color(h.model), ls="--", lw=0.8)
        _finish_panel(ax, f"{g[0].caption}: spectrum of F2 (Hann window, as the metrics; dashed: stored "
                      "dominant frequency)", "frequency (Hz)", "PSD of F2 (dB re 1 N²/Hz)")
    fig.savefig(path, dpi=90)
    plt.close(fig)
    _write_csv(path, [{"case": h.case, "model": h.model, "window [samples]": h.window, "f [Hz]": f,
                       "PSD F2 [N^2/Hz]": p} for h in hist for f, p in zip(h.f, h.P)])


#: frequency ticks of a logarithmic axis, Hz (plain numbers: "200", not "2×10²")
HZ_TICKS = (100, 200, 500, 1000, 2000, 5000, 10000)


def _hz_log_axis(ax, f) -> None:
    """A logarithmic frequency axis labelled with plain numbers in Hz over the range of ``f``."""
    from matplotlib.ticker import FixedLocator, NullFormatter, NullLocator  # noqa: PLC0415
    ax.set_xscale("log")
    f = np.asarray(f, float)
    f = f[np.isfinite(f) & (f > 0)]
    lo, hi = (f.min() / 1.3, f.max() * 1.3) if f.size else (100.0, 10000.0)
    ax.set_xlim(lo, hi)
    ticks = [t for t in HZ_TICKS if lo <= t <= hi] or [round(float(np.sqrt(lo * hi)))]
    ax.xaxis.set_major_locator(FixedLocator(ticks))
    ax.set_xticks(ticks, [f"{t:g}" for t in ticks])
    ax.xaxis.set_minor_locator(NullLocator())
    ax.xaxis.set_minor_formatter(NullFormatter())


def _finish_panel(ax, title: str, xlabel: str, ylabel: str) -> None:
    ax.set_title(title, fontsize=8)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)


#: depth of a sound figure's scale below its loudest entry, dB (further below is inaudible next to it)
SOUND_SPAN_DB = 60.0


def sound_spectra(ds: xr.Dataset, path, hist: list[History]) -> list[int]:
    """The wheel's A-weighted sound power by mode of the shown cases (``hist``, grouped as the force
    spectra): one stem per wheel mode at its natural frequency, dB(A) re 1 pW, from ``sound_power_mode``.

    Returns the cases drawn (those done with a stored spectrum); nothing is written when there are none.
    """
    from kernels.sound.power import W_REF, a_weighting  # noqa: PLC0415
    if "sound_power_mode" not in ds or not hist:
        return []
    f = np.asarray(ds["wheel_mode_frequency"].values, float)
    n_d = np.asarray(ds["wheel_mode_nodal_diameters"].values, int)
    A = np.asarray(a_weighting(f), float)
    W = {h.case: np.asarray(ds["sound_power_mode"].isel(case=h.case).values, float) for h in hist}
    L_WA = _values(ds, "L_WA") if "L_WA" in ds else None
    shown = [h for h in hist if np.isfinite(W[h.case]).all()]
    groups = [[h for h in g if h in shown] for g in group_histories(shown)]
    groups = [g for g in groups if g]
    if not groups:
        return []
    fig, axes = plt.subplots(len(groups), 1, figsize=(8, 2.6 * len(groups) + 0.4), squeeze=False,
                             layout="constrained")
    rows = []
    for (ax,), g in zip(axes, groups):
        with np.errstate(divide="ignore"):
            LAs = [10 * np.log10(W[h.case] / W_REF) + A for h in g]
        for k, (h, LA) in enumerate(zip(g, LAs)):
            ok = np.isfinite(LA)
            x = f[ok] * (1 + 0.01 * k)  # side by side where models share a mode
            total = f"{float(L_WA[h.case]):.1f} dB(A)" if L_WA is not None else "—"
            ax.vlines(x, -1e9, LA[ok], color=_color(h.model), lw=1.4, label=f"{h.label}: L_WA {total}")
            ax.plot(x, LA[ok], "o", ms=3, color=_color(h.model))
            rows += [{"case": h.case, "model": h.model, "wheel mode": int(m), "f [Hz]": f[m],
                      "nodal diameters": int(n_d[m]), "W [W]": W[h.case][m], "L_WA [dB(A) re 1 pW]": LA[m]}
                     for m in range(len(f))]
        finite = np.concatenate([LA[np.isfinite(LA)] for LA in LAs])
        if finite.size:
            ax.set_ylim(finite.max() - SOUND_SPAN_DB, finite.max() + 5)
        _hz_log_axis(ax, f)
        _finish_panel(ax, f"{g[0].caption}: wheel sound power by mode (A-weighted at the mode's frequency)",
                      "wheel mode natural frequency (Hz)", "L_WA per mode (dB(A) re 1 pW)")
    fig.savefig(path, dpi=90)
    plt.close(fig)
    _write_csv(path, rows)
    return [h.case for g in groups for h in g]


# --------------------------------------------------------------------------------------------------
# friction curves

@dataclass
class CurveDrawn:
    """One stored friction curve as drawn: the curve and the parameters of the cases that use it."""

    curve: object
    params: dict
    label: str


def friction_curves(ds: xr.Dataset, path) -> list[CurveDrawn]:
    """Draw the stored friction curves mu(s) with their Coulomb levels; [] (no file) when absent.

    A curve's legend names its Coulomb μ and what else tells it from the others among the parameters
    of the cases that use it (speed in km/h, step, load ...). Colour by μ, line style by speed.

    Returns the curves drawn (:class:`kernels.contact.friction.FrictionCurve` of
    :func:`services.store.friction_curves`, with those parameters).
    """
    from .store import friction_curves as stored  # noqa: PLC0415
    curves = stored(ds)
    if not curves:
        return []
    # the parameters of each curve's cases: its friction key's inputs as stored
    names = [n for n in ("speed", "dx", "preload") if n in ds.variables]
    params = [{} for _ in curves]
    if "friction_curve" in ds:
        idx = _values(ds, "friction_curve").astype(int)
        for k in range(len(curves)):
            users = np.flatnonzero(idx == k)
            if users.size:
                params[k] = {n: float(_values(ds, n)[users[0]]) for n in names}
    vary = varying(params)
    if len(curves) > 1 and "speed" in names and all("speed" in p for p in params) and "speed" not in vary:
        vary = ["speed"] + vary  # the speed is always named when known: the curves are per speed
    elif len(curves) == 1 and params[0].get("speed") is not None:
        vary = ["speed"]
    drawn = [CurveDrawn(cv, params[k], ", ".join([f"μ = {cv.coulomb_mu:.3g}"]
                                                  + [label(n, params[k][n]) for n in vary if n in params[k]])
                        + f" (from {cv.source})")
             for k, cv in enumerate(curves)]
    speeds = sorted({p.get("speed") for p in params if p.get("speed") is not None})
    styles = ["-", "--", ":", "-."]
    mus = sorted({cv.coulomb_mu for cv in curves})
    fig, ax = plt.subplots(figsize=(7, 4.2))
    for d in drawn:
        color = f"C{mus.index(d.curve.coulomb_mu) % 10}"
        ls = styles[speeds.index(d.params["speed"]) % len(styles)] if d.params.get("speed") in speeds else "-"
        ax.plot(d.curve.s, d.curve.mu, color=color, ls=ls, label=d.label)
    for m in mus:
        if np.isfinite(m):
            ax.axhline(m, color=f"C{mus.index(m) % 10}", ls=(0, (1, 3)), lw=0.8)
    ax.set_xlabel("slip velocity s (m/s)")
    ax.set_ylabel("traction coefficient μ(s)")
    ax.set_title("friction curves; dotted: Coulomb levels", fontsize=9)
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    _write_csv(path, [{"curve": k, "coulomb mu": d.curve.coulomb_mu,
                       **{csv_column(n): display(n, v) for n, v in d.params.items()},
                       "source": d.curve.source, "s [m/s]": s, "mu(s)": m}
                      for k, d in enumerate(drawn) for s, m in zip(d.curve.s, d.curve.mu)])
    return drawn


# --------------------------------------------------------------------------------------------------
# a wheel's section and modes (``squeal wheel-modes``)

def wheel_section_modes(fe, path, title: str = "") -> dict:
    """The wheel's FE section (its mesh, the contact point) and its natural frequencies against nodal
    diameters, one marker per mode family; returns ``{"n", "frequency_hz", "kind"}`` of the modes drawn.

    ``fe`` is a :class:`kernels.dynamics.wheel_fe.WheelFE`.
    """
    from kernels.dynamics.wheel_fe import KINDS  # noqa: PLC0415  (the CLI draws this without a store)
    fig, (ax0, ax1) = plt.subplots(1, 2, figsize=(10, 4.4), gridspec_kw={"width_ratios": (1, 1.6)})
    nodes, el = fe.mesh.nodes, fe.mesh.elements
    for q in el:  # element outlines through the corner nodes; the section as people draw it: z across, r up
        c = nodes[q[[0, 4, 1, 5, 2, 6, 3, 7, 0]]]
        ax0.plot(1e3 * c[:, 1], 1e3 * c[:, 0], color="0.55", lw=0.4)
    r, z = fe.profile.contact_point(0.0)
    ax0.plot(1e3 * z, 1e3 * r, "v", color="C3", ms=8, label="contact point")
    ax0.set_aspect("equal")
    ax0.set_xlabel("z (mm), towards the flange")
    ax0.set_ylabel("r (mm)")
    ax0.set_title(f"section: {len(el)} elements", fontsize=9)
    ax0.legend(fontsize=7, loc="center left")  # beside the web, clear of rim and hub
    markers = {"radial": "s", "circumferential": "^", "axial": "o"}
    for k, kind in enumerate(KINDS):
        sel = fe.kind == k
        ax1.plot(fe.n[sel], fe.frequency_hz[sel], markers[kind], ls="none", label=kind, alpha=0.85)
    ax1.set_xlabel("nodal diameters n")
    ax1.set_ylabel("natural frequency (Hz)")
    ax1.set_title("modes (hub bore clamped)", fontsize=9)
    ax1.grid(alpha=0.3)
    ax1.legend(fontsize=7)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    kinds = [KINDS[k] for k in fe.kind]
    _write_csv(path, [{"n": int(n), "nodal circles": int(m), "kind": kd, "frequency [Hz]": f}
                      for n, m, kd, f in zip(fe.n, fe.circles, kinds, fe.frequency_hz)])
    return {"n": np.asarray(fe.n), "frequency_hz": np.asarray(fe.frequency_hz), "kind": kinds}
