"""Every write of a store, by its one writer (who holds :mod:`services.lock`): the commit (one atomic
write of the consolidated metadata), creation, extension, schema upgrade, friction curves written again,
and the per-chunk result writes of a sweep.

Part of :mod:`services.store`; the concurrency and integrity contract is described there.
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

import numpy as np

# _put_atomic through its module: the tests that count (and kill at) object writes patch that one name
from . import urls
from .integrity import _read_spans, dimension_conflicts
from .schema import (CASE_ARRAYS, ENVELOPES, FRICTION_VARS, MODE_ARRAYS, PENDING, _calibrations_attr, _case_block,
                     _codecs, _code_version, _encoding, _for_store, _friction_dataset, _now, _provenance,
                     _wheel_modes, envelope_width)
from .urls import LOCK_NAME, StoreDamaged, _writing, _zarr_store, fs_root, is_local, quiet, read_json, state
from .views import open_dataset, sweep_info, values

def check_target(url, storage_options: dict | None = None) -> str:
    """Check that a sweep may write its store at ``url`` before any work starts; return its :func:`state`.

    Refused (ValueError naming the path): a local path that is a file or lies below one, a folder or
    prefix holding other things than a zarr store, a committed zarr group that is not a sweep store.
    """
    url = str(url)
    fs, root = fs_root(url, storage_options)
    if is_local(fs):
        p = Path(root)
        for q in [p, *p.parents]:
            if q.exists() and not q.is_dir():
                raise ValueError(f"--store {url!r} is not allowed: {str(q)!r} is a file; a store is a "
                                 "folder: give a new path or an existing store")
            if q.exists():
                break
        if p.is_dir():
            others = [n for n in os.listdir(p) if n not in (LOCK_NAME, "zarr.json")
                      and not n.endswith(".partial")]
            if others and not (p / "zarr.json").exists():
                raise ValueError(f"--store {url!r} is not allowed: it is a folder holding other files "
                                 f"({', '.join(sorted(others)[:5])}) and no zarr store; give a new path or "
                                 "an existing store")
        else:
            q = next(q for q in p.parents if q.exists())
            if not os.access(q, os.W_OK):
                raise ValueError(f"--store {url!r} is not allowed: cannot create it, {str(q)!r} is not "
                                 "writable")
    else:
        try:
            listing = fs.ls(root, detail=False) if fs.exists(root) else []
        except FileNotFoundError:
            listing = []
        names = [str(x).rstrip("/").rsplit("/", 1)[-1] for x in listing]
        if names and "zarr.json" not in names and set(names) - {LOCK_NAME}:
            raise ValueError(f"--store {url!r} is not allowed: it holds other objects "
                             f"({', '.join(sorted(names)[:5])}) and no zarr store; give a new URL")
    s = state(url, storage_options)
    if s == "committed":
        open_dataset(url, storage_options, load=False)  # a sweep store, not any zarr group
    return s


def _commit(url, storage_options=None, attrs: dict | None = None) -> None:
    """Publish the store's current arrays (and ``attrs``, default the group's own) as the dataset:
    one atomic write of the root ``zarr.json`` with consolidated metadata (zarr-python's inline
    format, as ``zarr.consolidate_metadata`` writes it). The writer alone calls this, under the lock."""
    fs, root = fs_root(url, storage_options)
    fs.invalidate_cache(root)
    doc = read_json(fs, f"{root}/zarr.json", url)
    if doc is None:
        raise ValueError(f"store {url!r} has no zarr.json: nothing to commit")
    meta = {}
    for entry in sorted(fs.ls(root, detail=False)):
        name = str(entry).rstrip("/").rsplit("/", 1)[-1]
        if name == "zarr.json" or name == LOCK_NAME or name.endswith(".partial"):
            continue
        m = read_json(fs, f"{root}/{name}/zarr.json", url)
        if m is not None and m.get("node_type") == "array":
            meta[name] = m
    conflicts = dimension_conflicts(meta)
    if conflicts:  # xarray could not open what this would publish: keep the last commit instead
        raise StoreDamaged(f"store {url!r}: not committed, its arrays disagree on dimension sizes: "
                           + "; ".join(conflicts))
    out = {"attributes": doc.get("attributes", {}) if attrs is None else attrs, "zarr_format": 3,
           "consolidated_metadata": {"kind": "inline", "must_understand": False, "metadata": meta},
           "node_type": "group"}
    urls._put_atomic(fs, f"{root}/zarr.json", json.dumps(out, indent=2).encode())


def _discard_incomplete(url, storage_options=None) -> None:
    """Remove an uncommitted sweep store (an interrupted creation) but its lock: it holds no results.

    Refused when it is not a sweep store's group (no ``spec_hash`` attribute) or holds results (a
    store that lost its commit, not an interrupted creation: left for a person to look at).
    """
    import zarr  # noqa: PLC0415
    fs, root = fs_root(url, storage_options)
    doc = read_json(fs, f"{root}/zarr.json", url) or {}
    if "spec_hash" not in doc.get("attributes", {}):
        raise ValueError(f"store {url!r} holds a zarr group that is neither committed nor a sweep store: "
                         "refusing to touch it; give another --store")
    try:
        with quiet():
            st = np.asarray(zarr.open_group(_zarr_store(url, storage_options), mode="r",
                                            use_consolidated=False)["status"][:])
        results = int(np.count_nonzero(st != PENDING))
    except Exception:  # noqa: BLE001  (no status array yet, or unreadable: no results to lose)
        results = 0
    if results:
        raise StoreDamaged(f"store {url!r} has no committed metadata (its zarr.json lost it) but holds "
                           f"{results} results: refusing to recreate it; `squeal verify {url}` says more")
    for entry in fs.ls(root, detail=False):
        if str(entry).rstrip("/").rsplit("/", 1)[-1] != LOCK_NAME:
            fs.rm(entry, recursive=True)
    fs.invalidate_cache(root)


def create(url: str, cases, spec, *, friction=None, calibrations=(),
           storage_options: dict | None = None) -> None:
    """Create the store for ``cases`` (all pending) from ``spec``, committed last; refuse if one exists.

    An uncommitted store at ``url`` (a creation killed before its commit) is removed first. The caller
    holds the store's writer lock (:mod:`services.lock`).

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
    calibrations : sequence, optional
        The per-contact calibrations of the models that need one (SPOINT-T's tables), one per
        ``Case.friction_key``: the attribute ``calibrations`` (:func:`calibrations`).
    """
    s = state(url, storage_options)
    if s == "committed":
        raise ValueError(f"store {url!r} already exists: resume it with the same spec, add cases with "
                         "--extend, or choose another --store")
    if s == "incomplete":
        _discard_incomplete(url, storage_options)
    ds = _case_block(cases, spec, start=0)
    if friction is not None:
        curves, case_curve = friction
        ds = ds.merge(_friction_dataset(curves))
        ds["friction_curve"].values[:] = case_curve
    ds.attrs.update(_provenance(spec))
    ds.attrs["chunk_size"] = int(spec.chunk)
    ds.attrs["calibrations"] = _calibrations_attr(calibrations)
    enc = _encoding(ds, spec.chunk)
    import zarr  # noqa: PLC0415
    with quiet(), _writing(url, "creating it", "nothing was committed, so readers see no half-made store; "
                           "free space and rerun the sweep, which creates it again"):
        # the group with its attributes first: an interrupted creation is recognisably a sweep's
        zarr.open_group(_zarr_store(url, storage_options), mode="a", zarr_format=3,
                        attributes=dict(ds.attrs))
        # mode "a": the folder exists already, holding the writer's lock
        ds.to_zarr(url, mode="a", zarr_format=3, consolidated=False, encoding=enc, compute=False,
                   storage_options=storage_options)
        _commit(url, storage_options)


def extend(url: str, cases, spec, *, friction=None, calibrations=None,
           storage_options: dict | None = None) -> int:
    """Append the ``cases`` not yet in the store (by ``case_key``) and adopt ``spec``'s provenance.

    Append-only until the commit: arrays are resized and the new entries written past the committed
    length, so a kill before the commit leaves the committed dataset as it was (readers see it) and a
    rerun redoes the extension from there. Tail length and metric settings must equal the store's:
    results computed with different settings do not belong in one dataset. The caller holds the lock.

    Parameters
    ----------
    friction : (list of FrictionCurve, array of int), optional
        The friction curves of the extended store -- the stored ones first, unchanged, then the new
        ones -- and the curve index of every case of the extended store (old cases first).
    calibrations : sequence, optional
        The calibrations of the extended store (the stored ones and those of the new cases).

    Returns
    -------
    int
        The number of cases appended.
    """
    from kernels.params import case_key  # noqa: PLC0415
    ds = open_dataset(url, storage_options)
    check_extend(ds, spec, url)
    have = set(values(ds, "case_key").tolist())
    new = [c for c in cases if case_key(c) not in have]
    n_old = ds.sizes["case"]
    with _writing(url, "extending it", "the committed dataset is unchanged (readers see it); free space "
                  "and rerun the --extend, which finishes it"):
        _extend_arrays(url, storage_options, ds, spec, new, n_old, friction, calibrations)
    return len(new)


def _extend_arrays(url, storage_options, ds, spec, new, n_old, friction, calibrations) -> None:
    """:func:`extend`'s writes: every case array resized and the new entries written, then the commit."""
    import zarr  # noqa: PLC0415
    n = n_old + len(new)
    with quiet():  # listing meets the lock object: zarr notes that it is no zarr node
        group = zarr.open_group(_zarr_store(url, storage_options), mode="r+", use_consolidated=False)
        names = list(group.array_keys())
    block = _case_block(new, spec, start=n_old) if new else None
    for name in names:
        arr = group[name]
        dims = arr.metadata.dimension_names or ()
        if not dims or dims[0] != "case":
            continue
        arr.resize((n,) + arr.shape[1:])
        if block is None or name in CASE_ARRAYS:  # the fill value (NaN) is what a pending case has
            continue
        if name == "envelope_time":  # new cases with shorter caps hold fewer windows, linear ones none
            if name not in block.variables:
                continue
            v = np.asarray(block[name].values, float)
            arr[n_old:n] = np.pad(v, ((0, 0), (0, arr.shape[1] - v.shape[1])), constant_values=np.nan)
            continue
        v = np.asarray(block[name].values)
        arr[n_old:n] = np.array([str(x) for x in v.ravel()], dtype=object).reshape(v.shape) \
            if v.dtype.kind in "OTU" else v
    if friction is not None:
        _append_friction(group, *friction, n_old, int(ds.sizes.get("curve", 0)),
                         int(ds.sizes.get("curve_point", 0)))
    prov = _provenance(spec)
    history = json.loads(ds.attrs.get("spec_history", "[]")) + [ds.attrs["spec_hash"]]
    prov.pop("created")
    prov["axes"] = json.dumps(list(dict.fromkeys(json.loads(ds.attrs["axes"]) + list(spec.axes))))
    attrs = {**_root_attrs(url, storage_options), **prov, "spec_history": json.dumps(history),
             "extended": _now()}
    if calibrations is not None:
        attrs["calibrations"] = _calibrations_attr(calibrations)
    _commit(url, storage_options, attrs)


def check_extend(ds, spec, url) -> None:
    """Refuse to extend the store ``ds`` with ``spec`` unless their shared settings are equal and the store's
    envelopes hold as many windows as the spec's longest cap (the stored cases fit: a case's key fixes its cap)."""
    settings = sweep_info(ds).settings
    if settings != spec.settings():
        diff = {k: (settings.get(k), v) for k, v in spec.settings().items() if settings.get(k) != v}
        raise ValueError(f"{spec.source}: cannot extend store {url!r}: settings differ (store, spec): "
                         f"{diff}; these must match to extend -- use another --store")
    width = int(ds.sizes.get("envelope_window", 0))
    if any(n in ds.variables for n in ENVELOPES) and envelope_width(spec.cases()) > width:
        raise ValueError(f"{spec.source}: cannot extend store {url!r}: its cases run up to "
                         f"{envelope_width(spec.cases())} envelope windows (their cap), the store holds {width} per "
                         "case (the longest cap of its cases); lower [run] duration or use another --store")


def _root_attrs(url, storage_options) -> dict:
    fs, root = fs_root(url, storage_options)
    return dict((read_json(fs, f"{root}/zarr.json", url) or {}).get("attributes", {}))


def _append_friction(group, curves, case_curve, n_old, c_old: int, m_old: int) -> None:
    """Append friction curves past the stored ones (which keep their rows) and write every case's index.

    ``curves`` holds the stored curves first; ``case_curve`` covers the extended store. ``c_old`` and
    ``m_old`` are the committed sizes of ``curve`` and ``curve_point`` -- not the arrays' own shapes, which
    an interrupted extension may have grown already (reading those made a rerun skip the ``curve``
    coordinate and commit conflicting sizes). Every friction array is resized to its target shape, so a
    rerun after a kill at any write gives the uninterrupted result.
    """
    case_curve = np.asarray(case_curve, np.int32)
    if np.any(case_curve[:n_old] != np.asarray(group["friction_curve"][:n_old])):
        raise ValueError("extend: the curve indices of stored cases must not change")
    if "friction_s" not in group:
        if len(curves):
            raise ValueError("extend: this store has no friction curve variables to append to")
        group["friction_curve"][n_old:] = case_curve[n_old:]
        return
    new = _friction_dataset(curves, width=m_old)
    n_c, m = new.sizes["curve"], new.sizes["curve_point"]
    if n_c < c_old:
        raise ValueError(f"extend: {n_c} friction curves given, the store holds {c_old}: the stored ones "
                         "must be kept")
    for name in ("curve", "curve_point") + FRICTION_VARS:
        v = np.asarray(new[name].values)
        if v.dtype.kind in "OTU":
            v = np.array([str(x) for x in v.ravel()], dtype=object).reshape(v.shape)
        if c_old == 0 or m_old == 0:  # nothing committed: zero-size chunks cannot grow, so start afresh
            _recreate(group, name, v)
            continue
        arr = group[name]
        if arr.shape != v.shape:
            arr.resize(v.shape)
        if name == "curve_point":
            if m > m_old:
                arr[m_old:] = v[m_old:]
        elif arr.ndim == 1:
            if n_c > c_old:
                arr[c_old:] = v[c_old:]
        else:  # new rows, and the new columns of the stored rows (NaN padding): never a committed chunk
            if n_c > c_old:
                arr[c_old:, :] = v[c_old:, :]
            if m > m_old:
                arr[:c_old, m_old:] = v[:c_old, m_old:]
    group["friction_curve"][n_old:] = case_curve[n_old:]


def rewrite_friction(url, rows, curves, storage_options: dict | None = None) -> None:
    """Write the friction curves ``curves`` (derived again) into their rows ``rows`` of the store (the
    writer, under the lock, on resume): a lost chunk of ``friction_s``/``friction_mu`` restored. The
    curves are deterministic in their key, so the cases computed with them stay valid."""
    import zarr  # noqa: PLC0415
    with quiet(), _writing(url, "rewriting friction curves", "rerun the sweep"):
        group = zarr.open_group(_zarr_store(url, storage_options), mode="r+", use_consolidated=False)
        m = group["friction_s"].shape[1]
        S, M = (np.asarray(_read_spans(group[n])[0], float) for n in ("friction_s", "friction_mu"))
        for k, c in zip(rows, curves):
            if len(c.s) > m:
                raise ValueError(f"friction curve {k}: {len(c.s)} nodes, the store holds {m} per curve")
            S[k], M[k] = np.nan, np.nan
            S[k, :len(c.s)], M[k, :len(c.mu)] = c.s, c.mu
        group["friction_s"][...] = S
        group["friction_mu"][...] = M


def _recreate(group, name, v) -> None:
    """Replace array ``name`` (an empty one) by ``v``, keeping its attributes, fill value and codecs."""
    old = group[name]
    kind = "str" if v.dtype.kind in "OTU" else None
    arr = group.create_array(name, shape=v.shape, dtype=str if kind else old.dtype,
                             chunks=tuple(max(1, k) for k in v.shape), fill_value=old.fill_value,
                             compressors=_codecs(), attributes=dict(old.attrs),
                             dimension_names=old.metadata.dimension_names, overwrite=True)
    if v.size:
        arr[...] = np.array([str(x) for x in v.ravel()], dtype=object).reshape(v.shape) if kind else v


def upgrade(url: str, storage_options: dict | None = None) -> list[str]:
    """Add the per-case variables of today's schema that an older store lacks (a metric added after the store
    was made; a Case parameter, :func:`_add_parameters`) and name the codes added to a flag variable since
    (``state``'s stationary), committed; return their names.

    Each added variable is NaN for every case and carries ``added_at`` (POSIX s) and ``added_by`` (code
    version): the cases written before it was added keep NaN there (their code did not compute it; they are
    not recomputed, and :func:`verify` does not count them as damage), the cases computed from now on get
    their values. The caller holds the writer lock.
    """
    import zarr  # noqa: PLC0415
    from kernels.params import parameter_attrs  # noqa: PLC0415
    from kernels.squeal.metrics import METRIC_ATTRS, METRICS  # noqa: PLC0415
    ds = open_dataset(url, storage_options, load=False)
    from .schema import _linear_metrics  # noqa: PLC0415
    new_metrics = METRICS | _linear_metrics()
    missing = [m for m in new_metrics if m not in ds.variables]
    missing_2d = [m for m in MODE_ARRAYS if m not in ds.variables]
    missing_par = [p for p in parameter_attrs() if p not in ds.variables]
    # a code added to a flag variable (a new state): the values stay valid (codes are only appended), the
    # attributes must name the new code
    stale = [m for m, extra in METRIC_ATTRS.items() if m in ds.variables
             and any(_plain(ds[m].attrs.get(k)) != _plain(v) for k, v in extra.items())]
    if not missing and not missing_2d and not missing_par and not stale:
        return []
    n, chunk = int(ds.sizes["case"]), int(ds.attrs.get("chunk_size") or max(int(ds.sizes["case"]), 1))
    stamp = {"added_at": time.time(), "added_by": _code_version()}
    with quiet():
        group = zarr.open_group(_zarr_store(url, storage_options), mode="r+", use_consolidated=False)
        if missing_par:
            _add_parameters(group, ds, missing_par, n, chunk, stamp)
        for name in stale:
            group[name].attrs.update({"long_name": METRICS[name][1], **METRIC_ATTRS[name]})
        for name in missing:
            units, long_name = new_metrics[name]
            arr = group.create_array(name, shape=(n,), chunks=(max(min(chunk, n), 1),), dtype="float64",
                                     fill_value=np.nan, compressors=_codecs(), dimension_names=("case",),
                                     attributes={"units": units, "long_name": long_name,
                                                 **METRIC_ATTRS.get(name, {}), **stamp})
            del arr  # the fill value (NaN) is every case's value until a case is computed
        if missing_2d:
            modes = _wheel_modes()
            for cname, (dim, vals, attrs) in modes.items():
                if cname not in group:
                    group.create_array(cname, data=np.asarray(vals), compressors=_codecs(),
                                       dimension_names=(dim,), attributes=attrs)
            m = modes["wheel_mode"][1].size
            for name in missing_2d:
                units, long_name = MODE_ARRAYS[name]
                group.create_array(name, shape=(n, m), chunks=(max(min(chunk, n), 1), m), dtype="float64",
                                   fill_value=np.nan, compressors=_codecs(), dimension_names=("case", "wheel_mode"),
                                   attributes={"units": units, "long_name": long_name, **stamp})
    _commit(url, storage_options)
    return missing_par + missing + missing_2d + [f"{m} (flag meanings updated)" for m in stale]


def _plain(v):
    """An attribute as JSON reads it back (tuples and arrays as lists), for comparing."""
    return np.asarray(v).tolist() if isinstance(v, (list, tuple, np.ndarray)) else v


def _add_parameters(group, ds, names, n, chunk, stamp) -> None:
    """The Case parameters ``names`` an older store lacks (fields added to Case since), as coordinates: each
    case's value is its field's default (:func:`kernels.params.case_from_record`), what that case ran with."""
    from kernels.params import case_from_record, case_record, parameter_attrs  # noqa: PLC0415
    attrs = parameter_attrs()
    have = [p for p in attrs if p in ds.variables]
    cols = {p: values(ds, p) for p in have}
    recs = [case_record(case_from_record({p: cols[p][i] for p in have})) for i in range(n)]
    for name in names:
        vals = [r[name] for r in recs]
        text = isinstance(vals[0], str)
        arr = group.create_array(name, shape=(n,), chunks=(max(min(chunk, n), 1),), dtype=str if text else "float64",
                                 fill_value="" if text else np.nan, compressors=_codecs(), dimension_names=("case",),
                                 attributes={"units": attrs[name][0], "long_name": attrs[name][1], **stamp})
        if n:
            arr[:] = np.array(vals, dtype=object) if text else np.array(vals, float)
    for key in group.array_keys():  # xarray reads a per-case variable's coordinates from its attribute
        a = group[key]
        coords = a.attrs.get("coordinates")
        if coords is not None:
            a.attrs["coordinates"] = " ".join(list(dict.fromkeys(str(coords).split() + list(names))))


def _envelope_width(name, v, width: int, url) -> np.ndarray:
    """The envelopes ``v`` (cases, windows) as wide as the store's ``width``: NaN after a narrower batch's
    longest run (the store is as wide as its longest cap); a value beyond the store's width is refused."""
    v = np.asarray(v, float).reshape(len(v), -1)
    if v.shape[1] > width and np.isfinite(v[:, width:]).any():
        raise ValueError(f"write_chunk: {name} holds {v.shape[1]} envelope windows, store {url!r} {width}: a case "
                         "ran past the longest cap the store was made for")
    out = np.full((len(v), width), np.nan)
    out[:, :min(width, v.shape[1])] = v[:, :width]
    return out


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
        F2_tail, F3_tail, F2_envelope: padded with NaN to the store's windows, and left out of a store made
        before it); ``written_at`` is set here.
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
    try:
        with quiet():
            group = zarr.open_group(_zarr_store(url, storage_options), mode="r+", use_consolidated=False)
    except (ValueError, KeyError, OSError) as e:  # also a broken root zarr.json
        raise StoreDamaged(f"write_chunk: store {url!r} cannot be opened for writing "
                           f"({type(e).__name__}: {e})") from e
    # a store made before the envelope was stored has none (upgrade does not add it): nothing to write there
    names = [n for n in results if n != "written_at" and not (n in ENVELOPES and n not in group)]
    for n in names + ["written_at"]:
        try:
            present = n in group
        except (ValueError, KeyError) as e:  # a broken <variable>/zarr.json
            raise StoreDamaged(f"write_chunk: store {url!r}: {n}/zarr.json cannot be read "
                               f"({type(e).__name__}: {e}); `squeal verify {url}`") from e
        if not present:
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
        if n in ENVELOPES:
            v = _envelope_width(n, v, arr.shape[1], url)
        if cur is None:
            data[n] = v
        else:
            cur = cur.astype(object) if n == "reason" else cur
            cur[pos] = v
            data[n] = cur
    with _writing(url, f"writing the results of cases {region.start}..{region.stop - 1}",
                  "their status is written last, so they stay pending and the chunks written before are "
                  "kept; free space and rerun the sweep to resume"):
        for n, v in data.items():
            if n != "status":
                group[n][region.start:region.stop] = v
        if "status" in data:  # last: the commit mark of this chunk
            group["status"][region.start:region.stop] = data["status"]
    return time.perf_counter() - t0
