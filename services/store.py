"""The sweep store: one xarray Dataset in a zarr (v3) group at any fsspec URL.

Layout (dimension ``case``, one entry per simulated case, in run order)::

    coordinates  case (int 0..n-1), case_key (str), one per Case parameter: speed, dx, preload, gx,
                 gy, gw, mu, duration, model (str), contact_offset, rail_contact_offset,
                 rail_model (str),
                 tangential_stiffness_factor, ..., material_E, material_nu, material_rho,
                 geometry_wheel_radius, geometry_rail_crown_radius, geometry_wheel_profile_radius
    data         every metric of kernels.squeal.metrics.METRICS (float64, NaN until done), status (int8:
                 0 pending, 1 done, 2 failed), reason (str), runtime (s), written_at (POSIX s),
                 friction_curve (int32 index into ``curve``, -1 if none)
    optional     F2_tail, F3_tail (case, tail_step) N with coordinates tail_step (int, steps before the
                 last) and tail_time (case, tail_step) s relative to the end of the case
    friction     friction_s, friction_mu (curve, curve_point), friction_coulomb_mu, friction_source (curve)
    attrs        spec_name, spec_text, spec_hash, spec_history, axes, settings, chunk_size, code_version,
                 created, machine, Conventions, title

Concurrency contract (zarr has no locking and loses data silently when two writers share a chunk):
the coordinator alone creates, extends and consolidates metadata; afterwards every write is a region
write of one ``case`` chunk by that chunk's single owner (:func:`write_chunk`). ``status`` is written
after the other variables of a chunk, so a writer killed half-way leaves its cases pending.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import json
import os
import platform
import subprocess
import time
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

#: case status codes (variable ``status``); every reader and writer of a store uses these names
PENDING, DONE, FAILED = 0, 1, 2
STATUS_NAMES = {PENDING: "pending", DONE: "done", FAILED: "failed"}
STATUS_ATTRS = {"units": "1", "long_name": "case status", "flag_values": [PENDING, DONE, FAILED],
                "flag_meanings": "pending done failed"}

#: the other per-case data variables besides the metrics
RESULT_ATTRS = {
    "reason": ("1", "why the case failed ('' when done)"),
    "runtime": ("s", "kernel wall time per case (batch time / cases in the batch)"),
    "written_at": ("s", "POSIX time the result of the case was written"),
    "friction_curve": ("1", "index of the SPOINT friction curve along 'curve' (-1: none)"),
}
TAILS = ("F2_tail", "F3_tail")
FRICTION_VARS = ("friction_s", "friction_mu", "friction_coulomb_mu", "friction_source")


# --------------------------------------------------------------------------------------------------
# creation and metadata (coordinator only)

def exists(url: str, storage_options: dict | None = None) -> bool:
    """Whether a zarr group exists at ``url``."""
    import fsspec  # noqa: PLC0415
    fs, path = fsspec.core.url_to_fs(url, **(storage_options or {}))
    return fs.exists(f"{path.rstrip('/')}/zarr.json")


def create(url: str, cases, spec, *, friction=None, storage_options: dict | None = None) -> None:
    """Create the store for ``cases`` (all pending) from ``spec``; refuse if one exists at ``url``.

    Parameters
    ----------
    url : str
        Any fsspec URL or local path (a directory is created).
    cases : sequence of kernels.Case
        In store order (the runner's plan).
    spec : sweeps.Spec
        Provides the provenance attributes, chunk size, tail length and metric settings.
    friction : (list of FrictionCurve, array of int), optional
        The SPOINT friction curves and each case's index into them (-1: none).
    """
    if exists(url, storage_options):
        raise ValueError(f"store {url!r} already exists: resume it with the same spec, add cases with "
                         "--extend, or choose another --store")
    ds = _case_block(cases, spec, start=0)
    if friction is not None:
        curves, case_curve = friction
        ds = ds.merge(_friction_dataset(curves))
        ds["friction_curve"].values[:] = case_curve
    ds.attrs.update(_provenance(spec))
    ds.attrs["chunk_size"] = int(spec.chunk)
    enc = _encoding(ds, spec.chunk)
    with quiet():
        ds.to_zarr(url, mode="w-", zarr_format=3, consolidated=True, encoding=enc, compute=False,
                   storage_options=storage_options)


def extend(url: str, cases, spec, *, storage_options: dict | None = None) -> int:
    """Append the ``cases`` not yet in the store (by ``case_key``) and adopt ``spec``'s provenance.

    Returns the number of cases appended. Tail length and metric settings must equal the store's:
    results computed with different settings do not belong in one dataset.
    """
    import zarr  # noqa: PLC0415
    from kernels.params import case_key  # noqa: PLC0415
    ds = open_dataset(url, storage_options)
    settings = sweep_info(ds).settings
    if settings != spec.settings():
        diff = {k: (settings.get(k), v) for k, v in spec.settings().items() if settings.get(k) != v}
        raise ValueError(f"{spec.source}: cannot extend store {url!r}: settings differ (store, spec): "
                         f"{diff}; these must match to extend -- use another --store")
    have = set(ds.case_key.values.tolist())
    new = [c for c in cases if case_key(c) not in have]
    n_old = ds.sizes["case"]
    if new:
        block = _case_block(new, spec, start=n_old).compute()  # one writer: no dask chunks
        block.attrs = dict(ds.attrs)  # append rewrites the group's attributes from the dataset's
        with quiet():
            block.to_zarr(url, append_dim="case", consolidated=False, storage_options=storage_options)
    group = zarr.open_group(_zarr_store(url, storage_options), mode="r+")
    prov = _provenance(spec)
    history = json.loads(group.attrs.get("spec_history", "[]")) + [ds.attrs["spec_hash"]]
    prov.pop("created")
    prov["axes"] = json.dumps(list(dict.fromkeys(json.loads(ds.attrs["axes"]) + list(spec.axes))))
    group.attrs.update({**prov, "spec_history": json.dumps(history),
                        "extended": _now()})
    consolidate(url, storage_options)
    return len(new)


def consolidate(url: str, storage_options: dict | None = None) -> None:
    """Consolidate the store's metadata (coordinator only; chunk writes do not change metadata)."""
    import zarr  # noqa: PLC0415
    with quiet():
        zarr.consolidate_metadata(_zarr_store(url, storage_options))


def write_friction_curves(url: str, curves: list, case_curve: np.ndarray, *,
                          storage_options: dict | None = None) -> None:
    """Replace the store's SPOINT friction curves and each case's index into them (coordinator only:
    after :func:`extend`, whose new cases may use more curves; then :func:`consolidate`).

    ``curves`` are :class:`kernels.contact.friction.FrictionCurve`; ``case_curve[k]`` the curve of case k or -1.
    """
    import zarr  # noqa: PLC0415
    group = zarr.open_group(_zarr_store(url, storage_options), mode="r+")
    for name in FRICTION_VARS + ("curve", "curve_point"):
        if name in group:
            del group[name]
    ds = _friction_dataset(curves)
    ds.attrs = dict(group.attrs)  # mode "a" rewrites the group's attributes from the dataset's
    with quiet():
        ds.to_zarr(url, mode="a", consolidated=False, storage_options=storage_options)
    group["friction_curve"][:] = np.asarray(case_curve, np.int32)


# --------------------------------------------------------------------------------------------------
# reading

def open_dataset(url, storage_options: dict | None = None):
    """Open a sweep store lazily with xarray (consolidated metadata when present), read-only.

    Raises
    ------
    ValueError
        No store at ``url``, or something there that is not a sweep store (the message says what to do).
    """
    import xarray as xr  # noqa: PLC0415
    url = str(url)
    if not exists(url, storage_options):
        raise ValueError(f"no sweep store at {url!r}: give the path or URL of a store written by "
                         f"`squeal sweep SPEC --store {url}`")
    with quiet():
        ds = xr.open_zarr(url, consolidated=None, storage_options=storage_options, zarr_format=3)
    if "case" not in ds.dims or "status" not in ds:
        raise ValueError(f"store {url!r} has no 'case' dimension and 'status' variable (dims: "
                         f"{dict(ds.sizes)}): it is not a sweep store of `squeal sweep`")
    return ds


@dataclass(frozen=True)
class SweepInfo:
    """The sweep-level attributes of a store (what the runner and the CLI read).

    Attributes
    ----------
    spec_name, spec_hash : str
        The spec the store was made from (after ``--extend``, the last one).
    chunk_size : int
        Cases per ``case`` chunk.
    settings : dict
        Tail length, analysis window and squeal thresholds shared by every case.
    axes : list of str
        The swept parameters, in grid order.
    created, code_version : str
        Provenance.
    """

    spec_name: str
    spec_hash: str
    chunk_size: int
    settings: dict
    axes: list
    created: str
    code_version: str


def sweep_info(ds) -> SweepInfo:
    """The :class:`SweepInfo` of an opened store."""
    a = ds.attrs
    return SweepInfo(spec_name=str(a.get("spec_name", "")), spec_hash=str(a.get("spec_hash", "")),
                     chunk_size=int(a["chunk_size"]), settings=json.loads(a.get("settings", "{}")),
                     axes=json.loads(a.get("axes", "[]")), created=str(a.get("created", "")),
                     code_version=str(a.get("code_version", "")))


def case_status(ds) -> np.ndarray:
    """Status code per case (int8 array); a dataset without ``status`` counts as fully done."""
    if "status" not in ds:
        return np.full(ds.sizes["case"], DONE, dtype=np.int8)
    return np.asarray(ds["status"].values, dtype=np.int8)


def values(ds, name: str) -> np.ndarray:
    """Values of variable ``name``; variable-width strings (zarr v3 StringDType, object) as ``<U``."""
    v = np.asarray(ds[name].values)
    if v.dtype.kind in "OT":
        v = np.array([str(x) for x in v.ravel()], dtype=str).reshape(v.shape)
    return v


def flags(ds, name: str = "squeal") -> np.ndarray:
    """A boolean metric per case; stored as float with NaN until done, read as False there."""
    if name not in ds:
        return np.zeros(ds.sizes["case"], bool)
    v = np.asarray(ds[name].values)
    if v.dtype.kind == "b":
        return v
    v = v.astype(float)
    return np.isfinite(v) & (v > 0.5)


def friction_curves(ds) -> list:
    """The stored SPOINT friction curves as :class:`kernels.contact.friction.FrictionCurve` (along ``curve``)."""
    from kernels.contact.friction import FrictionCurve  # noqa: PLC0415
    if "friction_s" not in ds:
        return []
    S, M = np.asarray(ds["friction_s"].values, float), np.asarray(ds["friction_mu"].values, float)
    cmu = np.asarray(ds["friction_coulomb_mu"].values, float)
    src = values(ds, "friction_source")
    out = []
    for k in range(S.shape[0]):
        ok = np.isfinite(S[k]) & np.isfinite(M[k])
        out.append(FrictionCurve.from_table(S[k][ok], M[k][ok], coulomb_mu=float(cmu[k]), source=str(src[k])))
    return out


def pending(ds, *, retry_failed: bool = False) -> np.ndarray:
    """Indices of the cases still to run (status pending; also failed ones if ``retry_failed``).

    ``ds`` is the store's Dataset or its ``status`` values.
    """
    st = np.asarray(ds["status"].values if hasattr(ds, "data_vars") else ds)
    todo = st == PENDING
    if retry_failed:
        todo |= st == FAILED
    return np.flatnonzero(todo)


def chunk_slices(n: int, chunk: int) -> list[slice]:
    """The ``case`` chunks of a store of ``n`` cases."""
    return [slice(a, min(a + chunk, n)) for a in range(0, n, chunk)]


def case_of(ds, k: int):
    """Rebuild the :class:`kernels.Case` of store entry ``k``."""
    from kernels.params import case_from_record  # noqa: PLC0415
    row = ds.isel(case=int(k))
    rec = {name: row[name].values.item() for name in row.coords if row[name].ndim == 0}
    return case_from_record(rec)


def gridded(ds):
    """The gridded view: the sweep axes (and ``model``) as dimensions instead of ``case``.

    Dimensions are the spec's axes (attribute ``axes``), plus ``model`` when the store holds several
    models (reference subsets), plus any other parameter needed to tell cases apart (after ``--extend``
    with changed fixed values). Grid cells without a case are NaN (``status`` NaN too).
    """
    import xarray as xr  # noqa: PLC0415
    axes = [a for a in json.loads(ds.attrs.get("axes", "[]")) if a in ds.coords]
    from kernels.params import parameter_attrs  # noqa: PLC0415
    params = [n for n in parameter_attrs() if n in ds.coords and ds[n].dims == ("case",)]
    params += [n for n in ds.coords if n not in params and ds[n].dims == ("case",)
               and n not in ("case", "case_key")]
    varying = [n for n in params if len(set(_labels(ds[n].values))) > 1]
    dims = list(axes)
    if "model" in varying and "model" not in dims:
        dims.append("model")
    for n in varying:
        if _unique_rows(ds, dims):
            break
        if n not in dims:
            dims.append(n)
    if not dims:
        dims = ["mu"]
    sub = ds[[n for n in ds.data_vars if "case" in ds[n].dims]]
    # parameters that do not vary become scalar coordinates
    sub = sub.assign_coords({n: xr.DataArray(np.asarray(ds[n].values)[0], attrs=ds[n].attrs)
                             for n in params if n not in varying})
    # strings unstack poorly with StringDType fill values: go through object dtype
    for n in list(sub.variables):
        if sub[n].dtype.kind in "TUO":
            sub[n] = sub[n].astype(object)
    return sub.set_index(case=dims).unstack("case").transpose(*dims, ...)


def open_grid(url, storage_options: dict | None = None, *, tails: bool = False):
    """Open a sweep store as a grid: the swept fields as dimensions, in memory, ready for ``.sel``.

    The :func:`gridded` view of :func:`open_dataset`, with dimensions ordered ``model``, ``speed``, then
    the spec's other axes (``mu``, ``gy``, ...), so that e.g.
    ``open_grid(url).L_F2.sel(mu=0.4, gy=-0.01, method="nearest")`` gives L_F2 per model. Per-case
    variables are loaded; string variables (``reason``, ``case_key``, ``model`` ...) are plain numpy
    strings (``""`` in grid cells without a case), numbers NaN there (``status`` too); the friction
    curves (dimension ``curve``) stay in :func:`open_dataset`, so ``to_dataframe()`` is one row per
    cell. Tails (``F2_tail``, ``F3_tail``, ``tail_time``) are left out
    unless ``tails``, then they stay lazy (dask) as in the store.

    Parameters
    ----------
    url : str or Path
        The store (local path or fsspec URL).
    storage_options : dict, optional
        fsspec options of ``url``.
    tails : bool
        Include the stored force tails (lazily).

    Returns
    -------
    xarray.Dataset
    """
    ds = open_dataset(url, storage_options)
    drop = [n for n in (*TAILS, "tail_time") if n in ds.variables]
    if not tails:
        ds = ds.drop_vars(drop + (["tail_step"] if "tail_step" in ds.coords else []))
    grid = gridded(ds)
    first = [d for d in ("model", "speed") if d in grid.dims]
    grid = grid.transpose(*first, *[d for d in grid.dims if d not in first])
    lazy = [n for n in drop if n in grid.variables]
    with quiet():
        grid = grid.drop_vars(lazy).load().merge(grid[lazy]) if lazy else grid.load()
    for name in list(grid.variables):  # object arrays of str and NaN (empty cells) -> numpy str
        v = grid[name]
        if v.dtype.kind in "OTU":
            text = np.array([x if isinstance(x, str) else "" for x in np.asarray(v.values, object).ravel()],
                            dtype=str).reshape(v.shape)
            if name in grid.coords:
                grid = grid.assign_coords({name: (v.dims, text, v.attrs)})
            else:
                grid[name] = (v.dims, text, v.attrs)
    grid.attrs = dict(ds.attrs)
    return grid


def _labels(values) -> list[str]:
    return [str(x) for x in np.asarray(values, dtype=object).tolist()]


def _unique_rows(ds, dims) -> bool:
    if not dims:
        return ds.sizes["case"] <= 1
    rows = set(zip(*(_labels(ds[d].values) for d in dims)))
    return len(rows) == ds.sizes["case"]


# --------------------------------------------------------------------------------------------------
# chunk writes (one owner per chunk)

def write_chunk(url: str, region: slice, results: dict, *, index=None,
                storage_options: dict | None = None) -> float:
    """Write results of the cases ``index`` (default: all of ``region``) into one chunk ``region``.

    Parameters
    ----------
    url : str
        The store.
    region : slice
        One ``case`` chunk of the store (:func:`chunk_slices`); the caller must be its only writer.
    results : dict
        Arrays over ``index``: any of the per-case data variables (metrics, status, reason, runtime,
        F2_tail, F3_tail); ``written_at`` is set here.
    index : array of int, optional
        Absolute case indices inside ``region``; other entries of the chunk keep their stored values.

    Returns
    -------
    float
        Wall time of the write, s.
    """
    import zarr  # noqa: PLC0415
    t0 = time.perf_counter()
    idx = np.arange(region.start, region.stop) if index is None else np.asarray(index, int)
    if idx.size == 0:
        return 0.0
    if idx.min() < region.start or idx.max() >= region.stop:
        raise ValueError(f"write_chunk: case indices {idx.min()}..{idx.max()} fall outside region "
                         f"{region.start}..{region.stop - 1}")
    # plain zarr: region writes need no xarray machinery, and this is the hot path of a sweep
    with quiet():
        group = zarr.open_group(_zarr_store(url, storage_options), mode="r+", use_consolidated=False)
    names = [n for n in results if n != "written_at"]
    for n in names:
        if n not in group:
            raise ValueError(f"write_chunk: {n!r} is not a variable of store {url!r}")
    full = np.array_equal(idx, np.arange(region.start, region.stop))
    pos = idx - region.start
    data = {}
    for n in names + ["written_at"]:
        arr = group[n]
        # read-modify-write when only some cases of the chunk change: the chunk's owner keeps the rest
        cur = np.full((region.stop - region.start,) + arr.shape[1:], np.nan) if full and n == "written_at" \
            else (None if full else np.asarray(arr[region.start:region.stop]))
        v = np.full(idx.size, time.time()) if n == "written_at" else _for_store(n, results[n])
        if cur is None:
            data[n] = v
        else:
            cur = cur.astype(object) if n == "reason" else cur
            cur[pos] = v
            data[n] = cur
    for n, v in data.items():
        if n != "status":
            group[n][region.start:region.stop] = v
    if "status" in data:  # last: the commit mark of this chunk
        group["status"][region.start:region.stop] = data["status"]
    return time.perf_counter() - t0


# --------------------------------------------------------------------------------------------------
# internals

@contextlib.contextmanager
def quiet():
    """Silence zarr's notes on consolidated metadata (not yet in the v3 spec) and on fixed-width
    strings: both are intended (every module reading or writing a store uses this one filter)."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*[Cc]onsolidated metadata.*")
        warnings.filterwarnings("ignore", category=UserWarning, module="zarr.*")
        yield


def _zarr_store(url, storage_options):
    import zarr  # noqa: PLC0415
    if "://" in str(url):
        return zarr.storage.FsspecStore.from_url(url, storage_options=storage_options)
    return zarr.storage.LocalStore(url)


def _for_store(name, v):
    if name == "reason":
        return np.array([str(x) for x in np.asarray(v, dtype=object).ravel()], dtype=object)
    if name == "status":
        return np.asarray(v, np.int8)
    return np.asarray(v, float)


def _case_block(cases, spec, start: int):
    """A Dataset of pending entries for ``cases``, numbered from ``start``."""
    import dask.array as da  # noqa: PLC0415
    import xarray as xr  # noqa: PLC0415
    from kernels.squeal.metrics import METRICS  # noqa: PLC0415
    from kernels.params import case_key, case_record, parameter_attrs  # noqa: PLC0415
    n = len(cases)
    attrs = parameter_attrs()
    recs = [case_record(c) for c in cases]
    coords = {"case": ("case", np.arange(start, start + n), {"units": "1", "long_name": "case index"}),
              "case_key": ("case", np.array([case_key(c) for c in cases], dtype=object),
                           {"units": "1", "long_name": "hash of all parameters of the case"})}
    for name in recs[0]:
        vals = [r[name] for r in recs]
        arr = np.array(vals, dtype=object) if isinstance(vals[0], str) else np.array(vals, float)
        units, long_name = attrs[name]
        coords[name] = ("case", arr, {"units": units, "long_name": long_name})
    data = {name: ("case", np.full(n, np.nan), {"units": u, "long_name": ln})
            for name, (u, ln) in METRICS.items()}
    data["status"] = ("case", np.zeros(n, np.int8), dict(STATUS_ATTRS))
    data["reason"] = ("case", np.array([""] * n, dtype=object), _attrs("reason"))
    data["runtime"] = ("case", np.full(n, np.nan), _attrs("runtime"))
    data["written_at"] = ("case", np.full(n, np.nan), _attrs("written_at"))
    data["friction_curve"] = ("case", np.full(n, -1, np.int32), _attrs("friction_curve"))
    if spec.tail:
        steps = np.arange(-spec.tail + 1, 1)
        dt = np.array([c.dt for c in cases])
        coords["tail_step"] = ("tail_step", steps, {"units": "1",
                                                    "long_name": "time step relative to the last"})
        coords["tail_time"] = (("case", "tail_step"), dt[:, None] * steps[None, :],
                               {"units": "s", "long_name": "time relative to the end of the case"})
        for name, ln in (("F2_tail", "lateral contact force on the wheel, end of the run"),
                         ("F3_tail", "normal contact force, end of the run")):
            # lazy: never computed, so the pending tails cost no writes (zarr's fill value is NaN)
            data[name] = (("case", "tail_step"), da.full((n, spec.tail), np.nan,
                                                         chunks=(spec.chunk, spec.tail)),
                          {"units": "N", "long_name": ln})
    return xr.Dataset(data, coords=coords)


def _friction_dataset(curves):
    """The friction curves as variables along (curve, curve_point), NaN-padded to the longest."""
    import xarray as xr  # noqa: PLC0415
    m = max((len(c.s) for c in curves), default=0)
    s = np.full((len(curves), m), np.nan)
    mu = np.full((len(curves), m), np.nan)
    for i, c in enumerate(curves):
        s[i, :len(c.s)], mu[i, :len(c.mu)] = c.s, c.mu
    two = ("curve", "curve_point")
    return xr.Dataset(
        {"friction_s": (two, s, {"units": "m/s", "long_name": "slip velocity of the friction curve nodes"}),
         "friction_mu": (two, mu, {"units": "1", "long_name": "traction coefficient F2/F3 at friction_s"}),
         "friction_coulomb_mu": ("curve", np.array([c.coulomb_mu for c in curves], float),
                                 {"units": "1", "long_name": "Coulomb friction coefficient of the curve"}),
         "friction_source": ("curve", np.array([str(c.source) for c in curves], dtype=object),
                             {"units": "1", "long_name": "how the friction curve was derived"})},
        coords={"curve": ("curve", np.arange(len(curves)), {"units": "1", "long_name": "friction curve"}),
                "curve_point": ("curve_point", np.arange(m), {"units": "1",
                                                              "long_name": "friction curve node"})})


def _attrs(name):
    u, ln = RESULT_ATTRS[name]
    return {"units": u, "long_name": ln}


def _encoding(ds, chunk):
    enc = {}
    for name, var in ds.variables.items():
        if "case" in var.dims and name in ds.data_vars:
            enc[name] = {"chunks": tuple(chunk if d == "case" else var.sizes[d] for d in var.dims)}
    for name in TAILS:
        if name in enc:
            enc[name]["fill_value"] = np.nan
    return enc


def _now() -> str:
    return _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")


def _code_version() -> str:
    from importlib.metadata import PackageNotFoundError, version  # noqa: PLC0415
    try:
        v = version("curve-squeal")
    except PackageNotFoundError:
        v = "unknown"
    root = Path(__file__).resolve().parents[1]
    try:
        rev = subprocess.run(["git", "-C", str(root), "describe", "--always", "--dirty"], text=True,
                             capture_output=True, timeout=5).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        rev = ""
    return f"{v}+{rev}" if rev else v


def _provenance(spec) -> dict:
    return {
        "title": f"curve-squeal sweep {spec.name}",
        "Conventions": "CF-1.10",
        "spec_name": spec.name,
        "spec_description": spec.description,
        "spec_text": spec.text,
        "spec_hash": spec.hash,
        "spec_history": "[]",
        "axes": json.dumps(list(spec.axes)),
        "settings": json.dumps(spec.settings()),
        "code_version": _code_version(),
        "created": _now(),
        "machine": f"{platform.node()} ({platform.platform()}, {os.cpu_count()} CPUs, "
                   f"Python {platform.python_version()})",
    }
