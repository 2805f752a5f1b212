"""Reading a committed store: the dataset (checked for damage and lost values as it loads), its values,
status and sweep attributes, the stored friction curves and calibrations, and the gridded view (the sweep
axes as dimensions).

Part of :mod:`services.store`.
"""

from __future__ import annotations

import json
from dataclasses import dataclass

import numpy as np

from .integrity import _damaged, _lost, _lost_curves
from .schema import DONE, ENVELOPES, FAILED, PENDING, TAILS, _linear_metrics, computes
from .urls import StoreDamaged, quiet, state

def open_dataset(url, storage_options: dict | None = None, *, load: bool = True, check: bool = True):
    """Open a committed sweep store with xarray (its consolidated metadata), read-only.

    Every variable but the force tails and envelopes is loaded (``load=True``), so a damaged chunk fails here, with
    the variable, the cases and the file named, not later in a figure. With ``check`` (and ``load``) a
    value that a lost chunk left empty -- a result of a case marked done, a case parameter, a failed
    case's reason, a friction curve in use (:func:`lost_values`) -- fails here too, named by variable,
    cases and file, instead of showing as a blank in a report (``squeal status`` lists them instead).

    Raises
    ------
    ValueError
        No store at ``url``, an uncommitted one (interrupted creation), or something there that is not
        a sweep store (the message says what to do).
    StoreDamaged
        A file of the store cannot be read (a ValueError too).
    """
    import xarray as xr  # noqa: PLC0415
    url = str(url)
    s = state(url, storage_options)
    if s == "absent":
        raise ValueError(f"no sweep store at {url!r}: give the path or URL of a store written by "
                         f"`squeal sweep SPEC --store {url}`")
    if s == "incomplete":
        raise ValueError(f"store {url!r} is incomplete: its creation was interrupted before its commit "
                         "(zarr.json has no consolidated metadata), so it holds no results; "
                         f"`squeal sweep SPEC --store {url}` creates it again")
    try:
        with quiet():
            ds = xr.open_zarr(url, consolidated=True, storage_options=storage_options, zarr_format=3)
    except (ValueError, KeyError, TypeError, OSError) as e:
        raise StoreDamaged(f"store {url!r} cannot be opened ({type(e).__name__}: {e}); `squeal verify "
                           f"{url}` lists the damage") from None
    if "case" not in ds.dims or "status" not in ds:
        raise ValueError(f"store {url!r} has no 'case' dimension and 'status' variable (dims: "
                         f"{dict(ds.sizes)}): it is not a sweep store of `squeal sweep`")
    if load:
        import dask  # noqa: PLC0415
        for name, var in ds.variables.items():
            if "tail_step" not in var.dims and "envelope_window" not in var.dims:  # those stay lazy
                try:  # here, whatever dask scheduler is active: these are small reads
                    with quiet(), dask.config.set(scheduler="synchronous"):
                        var.load()
                except Exception as e:  # noqa: BLE001  (named if a chunk is damaged, else re-raised)
                    damaged = _damaged(url, name, e, storage_options)
                    if damaged is None:
                        raise
                    raise damaged from e
        lost = lost_values(ds) if check else []
        if lost:
            fixable = all(d.repairable for d in lost)
            raise StoreDamaged(f"store {url!r} has lost values: " + "; ".join(str(d) for d in lost[:6])
                               + (f"; and {len(lost) - 6} more" if len(lost) > 6 else "") + "; `squeal verify "
                               f"{url}` lists all damage, "
                               + ("and `squeal sweep` on this store recomputes it" if fixable else
                                  "case parameters cannot be recomputed: restore the store from a copy"))
    return ds


def lost_values(ds) -> list:
    """The values of a loaded store that a lost chunk left empty, as chunk-aligned :class:`Damage`.

    Per variable: a metric NaN for a case marked done (not one computed before
    :func:`upgrade` added the variable); a case parameter NaN or ``""`` (not repairable: it defines the
    case); a failed case's ``reason`` empty; a friction curve with no nodes that cases use. Readers name
    these instead of drawing a blank (:func:`open_dataset` refuses them; ``squeal status`` lists them).
    """
    from kernels.params import parameter_attrs  # noqa: PLC0415
    from kernels.squeal.metrics import METRICS  # noqa: PLC0415
    if "status" not in ds:
        return []
    status = case_status(ds)
    out = []
    analysis = values(ds, "analysis") if "analysis" in ds.variables else None
    for name in list(METRICS) + list(_linear_metrics()):  # the results readers show (runtime: verify checks it)
        if name in ds and ds[name].dims == ("case",):
            out += _lost(ds, name, (status == DONE) & missing_result(ds, name) & computes(name, analysis, status.size),
                         "cases marked done have no value (NaN): a lost chunk", True)
    for name in list(parameter_attrs()) + ["case_key"]:
        if name not in ds.variables or ds[name].dims != ("case",):
            continue
        v = values(ds, name)
        empty = (v == "") if v.dtype.kind == "U" else np.isnan(v.astype(float))  # inf is a value (a flat tread)
        out += _lost(ds, name, empty, "case parameter has no value: a lost chunk", False)
    if "reason" in ds:
        out += _lost(ds, "reason", (status == FAILED) & (values(ds, "reason") == ""),
                     "failed cases have no reason: a lost chunk", True)
    out += _lost_curves(ds)
    return out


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


def calibrations(ds) -> list:
    """The stored per-contact calibrations (SPOINT-T's tables, :class:`kernels.contact.spoint_t.SpointTCalibration`),
    one per ``Case.friction_key`` of the cases that use one (attribute ``calibrations``, JSON)."""
    from kernels.contact.spoint_t import SpointTCalibration  # noqa: PLC0415
    doc = json.loads(ds.attrs.get("calibrations", "{}") or "{}")
    return [SpointTCalibration.from_dict(d) for d in doc.get("tables", [])]


def friction_curves(ds) -> list:
    """The stored SPOINT friction curves as :class:`kernels.contact.friction.FrictionCurve` (along ``curve``).

    A curve derived with a local law (``friction_source = "contact-law"``) gets its law back from the cases
    that use it (``friction_curve == k``): they share one friction key (:attr:`kernels.params.Case.friction_key`),
    so their law is the curve's; the store keeps a curve's nodes, Coulomb level and source only."""
    from kernels.contact.friction import FrictionCurve  # noqa: PLC0415
    if "friction_s" not in ds:
        return []
    S, M = np.asarray(ds["friction_s"].values, float), np.asarray(ds["friction_mu"].values, float)
    cmu = np.asarray(ds["friction_coulomb_mu"].values, float)
    src = values(ds, "friction_source")
    users = np.asarray(values(ds, "friction_curve"), int) if "friction_curve" in ds.variables else None
    out = []
    for k in range(S.shape[0]):
        ok = np.isfinite(S[k]) & np.isfinite(M[k])
        law = ()
        if str(src[k]) == "contact-law":
            first = np.flatnonzero(users == k) if users is not None else np.zeros(0, int)
            if not first.size:
                raise StoreDamaged(f"friction curve {k} of the store is derived with a local law (friction_source "
                                   "= 'contact-law') but no case uses it (friction_curve): its law is unknown")
            law = case_of(ds, int(first[0])).local_friction.key
        try:
            out.append(FrictionCurve.from_table(S[k][ok], M[k][ok], coulomb_mu=float(cmu[k]),
                                                source=str(src[k]), law=law))
        except ValueError as e:  # lost nodes: name the curve and its files, not "FrictionCurve.s"
            raise StoreDamaged(f"friction curve {k} of the store (friction_s/friction_mu, files "
                               f"friction_s/c/0/0, friction_mu/c/0/0) cannot be rebuilt: {e}; `squeal verify` "
                               "lists the damage, and `squeal sweep` on this store derives it again") from None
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


def case_of(ds, k: int, *, input_files: bool = True):
    """Rebuild the :class:`kernels.Case` of store entry ``k``; ``input_files=False``: with the built-in wheel
    and friction curve instead of the files it names (for what does not depend on them, e.g. its local
    friction law, on a machine without those files)."""
    from kernels.params import DEFAULT_WHEEL, DERIVED_CURVE, case_from_record  # noqa: PLC0415
    row = ds.isel(case=int(k))
    rec = {name: row[name].values.item() for name in row.coords if row[name].ndim == 0}
    if not input_files:
        rec |= {"wheel": DEFAULT_WHEEL, "traction_curve": DERIVED_CURVE}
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


def open_grid(url, storage_options: dict | None = None, *, tails: bool = False, modes: bool = False):
    """Open a sweep store as a grid: the swept fields as dimensions, in memory, ready for ``.sel``.

    The :func:`gridded` view of :func:`open_dataset`, with dimensions ordered ``model``, ``speed``, then
    the spec's other axes (``mu``, ``gy``, ...), so that e.g.
    ``open_grid(url).L_F2.sel(mu=0.4, gy=-0.01, method="nearest")`` gives L_F2 per model. Per-case
    variables are loaded; string variables (``reason``, ``case_key``, ``model`` ...) are plain numpy
    strings (``""`` in grid cells without a case), numbers NaN there (``status`` too); the friction
    curves (dimension ``curve``) stay in :func:`open_dataset`, so ``to_dataframe()`` is one row per
    cell. Tails (``F2_tail``, ``F3_tail``, ``tail_time``) and envelopes (``F2_envelope``, ``envelope_time``)
    are left out unless ``tails``, then they stay lazy (dask) as in the store; the per-mode arrays (``sound_power_mode``
    along ``wheel_mode``) unless ``modes``.

    Parameters
    ----------
    url : str or Path
        The store (local path or fsspec URL).
    storage_options : dict, optional
        fsspec options of ``url``.
    tails : bool
        Include the stored force tails and envelopes (lazily).
    modes : bool
        Include the per-wheel-mode arrays (the sound power spectrum by mode) and their coordinates.

    Returns
    -------
    xarray.Dataset
    """
    ds = open_dataset(url, storage_options)
    if not modes:
        ds = ds.drop_vars([n for n in ds.variables if "wheel_mode" in ds[n].dims])
    drop = [n for n in (*TAILS, "tail_time", *ENVELOPES, "envelope_time") if n in ds.variables]
    if not tails:
        ds = ds.drop_vars(drop + [d for d in ("tail_step", "envelope_window") if d in ds.coords])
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


def missing_result(ds, name: str) -> np.ndarray:
    """Per case: ``name`` is NaN though the case could have it (not one computed before :func:`upgrade`
    added the variable)."""
    miss = np.isnan(values(ds, name).astype(float))
    added = ds[name].attrs.get("added_at")
    if added is not None and "written_at" in ds:
        miss &= ~(values(ds, "written_at").astype(float) < float(added))
    return miss
