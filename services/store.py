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
    wheel modes  sound_power_mode (case, wheel_mode) W with coordinates wheel_mode (int),
                 wheel_mode_frequency (Hz), wheel_mode_nodal_diameters (the default wheel's modes)
    friction     friction_s, friction_mu (curve, curve_point), friction_coulomb_mu, friction_source (curve)
    attrs        spec_name, spec_text, spec_hash, spec_history, axes, settings, chunk_size, code_version,
                 created, machine, Conventions, title; calibrations (JSON: the per-contact calibrations
                 of the models that need one, SPOINT-T's tables, one per Case.friction_key, with units)

Concurrency and integrity contract (zarr has no locking and loses data silently when two writers share
a chunk):

* one writer per store: :mod:`services.lock` (a lock object ``.squeal-lock.json`` inside the store);
  the holder alone creates, extends, repairs and commits;
* the **commit**: the consolidated metadata in the root ``zarr.json`` is the dataset every reader sees
  (:func:`open_dataset` refuses a store without it), and only :func:`_commit` writes it, in one atomic
  object write. :func:`create` writes everything first and commits last, so a kill leaves an
  uncommitted store that the next run recreates; :func:`extend` only appends (resizes arrays, writes
  entries past the committed length) before its commit, so a kill leaves the old dataset readable and
  the extension to be redone;
* results: every write is a region write of one ``case`` chunk by that chunk's single owner
  (:func:`write_chunk`); ``status`` is written after the other variables of a chunk, so a writer
  killed half-way leaves its cases pending; zarr's local store writes each chunk atomically
  (temporary file + rename), an object store's PUT is atomic;
* integrity: every chunk carries a CRC-32C checksum (zarr's ``crc32c`` codec, checked on every read);
  :func:`verify` also checks what is marked done (its results present) and that every case's parameters
  still hash to its ``case_key``, and the friction curves in use; :func:`repair` sets the cases of
  damaged result chunks pending again, so a resume recomputes them (and the runner derives lost
  friction curves again);
* readers never show a lost value as a blank: :func:`open_dataset` refuses a store with
  :func:`lost_values` (naming variable, cases and file), ``squeal status`` lists them;
* an extension is sized from the commit (never from arrays an interrupted extension grew), and
  :func:`_commit` refuses arrays that disagree on a dimension's size;
* a failed write (disk full ...) is a :class:`StoreWriteError` naming the store, what was being
  written and what is kept.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import json
import os
import platform
import re
import subprocess
import time
import uuid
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
#: per-case arrays along the wheel's modes (dimension ``wheel_mode``, in the order of the shipped wheel modes)
MODE_ARRAYS = {"sound_power_mode": ("W", "sound power radiated by each wheel mode, window mean")}
#: the per-case arrays with a second dimension: NaN-filled until a case is computed, written whole per case
CASE_ARRAYS = TAILS + tuple(MODE_ARRAYS)
FRICTION_VARS = ("friction_s", "friction_mu", "friction_coulomb_mu", "friction_source")
#: units of the fields of a stored calibration table (attribute ``calibrations``)
CALIBRATION_UNITS = {"xi": "1", "K": "m/N", "beta": "1", "key": "mu, A (1/m), B (1/m), N (N), G (Pa), nu, V (m/s), "
                     "dx (m)", "fit_error_db": "dB", "fit_error_deg": "deg"}


# --------------------------------------------------------------------------------------------------
# URLs, objects, commit

#: the writer lock object inside a store (:mod:`services.lock`); zarr ignores it (no zarr.json)
LOCK_NAME = ".squeal-lock.json"


class StoreDamaged(ValueError):
    """A store file that cannot be read (the message names the file or the variable and cases)."""


class StoreWriteError(OSError):
    """A write to the store failed (disk full, no permission, an I/O error): the message names the store,
    what was being written and what is kept. ``squeal`` exits 4."""


@contextlib.contextmanager
def _writing(url, what: str, kept: str):
    """Turn an OSError of the writes inside into a :class:`StoreWriteError` naming the store and ``what``."""
    try:
        yield
    except StoreWriteError:
        raise
    except OSError as e:
        why = f"{e.strerror} (errno {e.errno})" if e.strerror else f"{type(e).__name__}: {e}"
        raise StoreWriteError(e.errno, f"store {url!r}: {what} failed: {why}; {kept}") from e


def resolve_url(url) -> str:
    """``url`` with a local path made absolute (``~`` expanded): what workers in another folder need."""
    url = str(url)
    if "://" in url:
        return url
    return os.path.abspath(os.path.expanduser(url))


def fs_root(url, storage_options):
    """(fsspec filesystem, path without trailing slash) of a store URL or local path."""
    import fsspec  # noqa: PLC0415
    fs, path = fsspec.core.url_to_fs(str(url), **(storage_options or {}))
    return fs, path.rstrip("/")


def is_local(fs) -> bool:
    """Whether ``fs`` is the local filesystem (file locks, atomic renames)."""
    from fsspec.implementations.local import LocalFileSystem  # noqa: PLC0415
    return isinstance(fs, LocalFileSystem)


def read_json(fs, path, url):
    """The JSON object at ``path``, or None when there is none; StoreDamaged names a broken file."""
    try:
        data = fs.cat_file(path)
    except (FileNotFoundError, NotADirectoryError, IsADirectoryError):
        return None
    try:
        doc = json.loads(data)
    except (ValueError, UnicodeDecodeError) as e:
        raise StoreDamaged(f"store {url!r}: {path} is damaged (not valid JSON: {e}); `squeal verify "
                           f"{url}` lists what else is") from None
    if not isinstance(doc, dict):
        raise StoreDamaged(f"store {url!r}: {path} is damaged (a JSON {type(doc).__name__}, not an object)")
    return doc


def _put_atomic(fs, path, data: bytes) -> None:
    """Replace one object at once: a local file through a temporary file and a rename, an object-store
    object by one PUT (atomic there)."""
    if is_local(fs):
        os.makedirs(os.path.dirname(path), exist_ok=True)  # an array folder removed whole (`rm -r`)
        tmp = f"{path}.{uuid.uuid4().hex}.partial"
        with open(tmp, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    else:
        fs.pipe_file(path, data)


def exists(url: str, storage_options: dict | None = None) -> bool:
    """Whether a zarr group (committed or not) exists at ``url``."""
    fs, root = fs_root(url, storage_options)
    return fs.exists(f"{root}/zarr.json")


def state(url, storage_options: dict | None = None) -> str:
    """``"absent"`` (no zarr group), ``"incomplete"`` (a group never committed: its creation was
    interrupted) or ``"committed"`` (consolidated metadata present: the dataset readers see).

    Raises
    ------
    StoreDamaged
        The root ``zarr.json`` is not valid JSON (the message names the file).
    """
    fs, root = fs_root(url, storage_options)
    doc = read_json(fs, f"{root}/zarr.json", url)
    if doc is None:
        return "absent"
    return "committed" if doc.get("consolidated_metadata") else "incomplete"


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


def check_out_dir(path) -> None:
    """Refuse an output folder (``--out`` of a report) that cannot be one -- a file, or below a file --
    before any work."""
    p = Path(path)
    for q in [p, *p.parents]:
        if q.exists():
            if not q.is_dir():
                raise ValueError(f"--out {str(path)!r} is not allowed: {str(q)!r} is a file; the output "
                                 "is a folder")
            return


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
    _put_atomic(fs, f"{root}/zarr.json", json.dumps(out, indent=2).encode())


def dimension_conflicts(meta: dict) -> list[str]:
    """Dimensions that the arrays of ``meta`` (name -> array ``zarr.json``) give different sizes, as text
    ("curve: 2 in friction_s, friction_mu; 1 in curve"); empty when they agree."""
    sizes: dict = {}
    for name, m in sorted(meta.items()):
        for dim, n in zip(m.get("dimension_names") or (), m.get("shape") or ()):
            sizes.setdefault(dim, {}).setdefault(int(n), []).append(name)
    return [f"{dim}: " + "; ".join(f"{n} in {', '.join(names[:4])}{' ...' if len(names) > 4 else ''}"
                                   for n, names in sorted(by.items()))
            for dim, by in sorted(sizes.items()) if len(by) > 1]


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
    """Refuse to extend the store ``ds`` with ``spec`` unless their shared settings are equal."""
    settings = sweep_info(ds).settings
    if settings != spec.settings():
        diff = {k: (settings.get(k), v) for k, v in spec.settings().items() if settings.get(k) != v}
        raise ValueError(f"{spec.source}: cannot extend store {url!r}: settings differ (store, spec): "
                         f"{diff}; these must match to extend -- use another --store")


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


# --------------------------------------------------------------------------------------------------
# reading

def open_dataset(url, storage_options: dict | None = None, *, load: bool = True, check: bool = True):
    """Open a committed sweep store with xarray (its consolidated metadata), read-only.

    Every variable but the force tails is loaded (``load=True``), so a damaged chunk fails here, with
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
            if "tail_step" not in var.dims:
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


def _case_chunk(ds, name) -> int:
    """The ``case`` chunk length of variable ``name`` of an opened store (its encoding, else the sweep's)."""
    enc = ds[name].encoding
    chunks = enc.get("chunks") or enc.get("preferred_chunks", {}).get("case")
    if isinstance(chunks, (tuple, list)) and chunks:
        return max(1, int(chunks[0]))
    if isinstance(chunks, int):
        return max(1, chunks)
    return max(1, int(ds.attrs.get("chunk_size") or ds.sizes["case"] or 1))


def _lost(ds, name, mask, problem, repairable) -> list:
    """One Damage per chunk of ``name`` (along ``case``) where ``mask`` holds."""
    if not np.any(mask):
        return []
    c, n, ndim = _case_chunk(ds, name), mask.size, ds[name].ndim
    return [Damage(name, a, min(a + c, n), problem, repairable, (_chunk_key(name, a // c, ndim),))
            for a in range(0, n, c) if mask[a:a + c].any()]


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
    for name in METRICS:  # the results readers show (runtime is bookkeeping: verify checks it)
        if name in ds and ds[name].dims == ("case",):
            out += _lost(ds, name, (status == DONE) & missing_result(ds, name),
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


def _lost_curves(ds) -> list:
    """Damage of the friction curves that cases use: no nodes (a lost chunk of friction_s or
    friction_mu), or nodes in one array and not the other; ``curves`` names the rows."""
    if "friction_s" not in ds or "friction_curve" not in ds:
        return []
    S, M = (np.asarray(ds[n].values, float) for n in ("friction_s", "friction_mu"))
    return _curve_damage(S, M, np.asarray(ds["friction_curve"].values), _case_chunk(ds, "friction_curve"))


def _curve_damage(S, M, idx, chunk) -> list:
    """:func:`_lost_curves` on the arrays (friction_s, friction_mu, friction_curve; ``chunk`` of the last)."""
    if S.shape != M.shape:
        return []  # verify reports the conflicting shapes
    used = sorted({int(k) for k in idx if 0 <= k < S.shape[0]})
    out = []
    for name, a, b in (("friction_s", S, M), ("friction_mu", M, S)):
        # this array lost the nodes: fewer than two left, or fewer than the other array has
        bad = [k for k in used if np.count_nonzero(np.isfinite(a[k])) < 2
               or np.count_nonzero(np.isfinite(a[k]) & ~np.isfinite(b[k]))
               < np.count_nonzero(np.isfinite(b[k]) & ~np.isfinite(a[k]))]
        if bad:
            cases = np.flatnonzero(np.isin(idx, bad))
            out.append(Damage(name, None, None, f"friction curves {bad} (used by cases {_ranges(cases)}) have "
                              "lost their nodes (NaN): a lost chunk; `squeal sweep` derives them again",
                              True, (f"{name}/c/0/0",), tuple(bad)))
    bad = (idx >= S.shape[0]) | (idx < -1)
    out += [Damage("friction_curve", a, min(a + chunk, idx.size), f"index into {S.shape[0]} friction curves "
                   "out of range: a damaged chunk", False, (f"friction_curve/c/{a // chunk}",))
            for a in range(0, idx.size, chunk) if bad[a:a + chunk].any()]
    return out


def _ranges(idx) -> str:
    """Case indices as ranges: ``0..3, 8, 10..11``."""
    idx = sorted(int(i) for i in idx)
    parts, start = [], None
    for j, i in enumerate(idx):
        if start is None:
            start = i
        if j + 1 == len(idx) or idx[j + 1] != i + 1:
            parts.append(f"{start}" if start == i else f"{start}..{i}")
            start = None
    return ", ".join(parts)


def _chunk_key(name, k, ndim) -> str:
    return f"{name}/c/{k}" + "/0" * (ndim - 1)


def _damaged(url, name, err, storage_options) -> StoreDamaged | None:
    """The error for an unreadable variable, naming the first bad chunk's cases and file; None when
    every chunk reads (the error was not the store's)."""
    bad = _bad_chunks(url, name, storage_options)
    if not bad:
        return None
    where = f"cases {bad[0][0]}..{bad[0][1] - 1} (file {bad[0][2]})"
    more = f" and {len(bad) - 1} more chunks" if len(bad) > 1 else ""
    return StoreDamaged(f"store {url!r}: variable {name!r}, {where}{more} cannot be read "
                        f"({type(err).__name__}: {err}); `squeal verify {url}` lists all damage, and "
                        "`squeal sweep` on this store recomputes damaged results")


def _committed_group(url, storage_options):
    import zarr  # noqa: PLC0415
    with quiet():
        return zarr.open_group(_zarr_store(url, storage_options), mode="r", use_consolidated=True)


def _bad_chunks(url, name, storage_options) -> list:
    """[(start, stop, file)] of the case chunks of ``name`` that cannot be decoded."""
    arr = _committed_group(url, storage_options)[name]
    out = []
    for k, (a, b) in enumerate(_spans(arr)):
        try:
            with quiet():
                arr[a:b]
        except Exception:  # noqa: BLE001
            out.append((a, b, _chunk_key(name, k, arr.ndim)))
    return out


def _spans(arr) -> list:
    """(start, stop) of the chunks of ``arr`` along its first dimension."""
    n, c = arr.shape[0], max(1, arr.chunks[0])
    return [(a, min(a + c, n)) for a in range(0, n, c)]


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


def _calibrations_attr(calibrations) -> str:
    return json.dumps({"units": CALIBRATION_UNITS, "tables": [c.to_dict() for c in calibrations]})


def calibrations(ds) -> list:
    """The stored per-contact calibrations (SPOINT-T's tables, :class:`kernels.contact.spoint_t.SpointTCalibration`),
    one per ``Case.friction_key`` of the cases that use one (attribute ``calibrations``, JSON)."""
    from kernels.contact.spoint_t import SpointTCalibration  # noqa: PLC0415
    doc = json.loads(ds.attrs.get("calibrations", "{}") or "{}")
    return [SpointTCalibration.from_dict(d) for d in doc.get("tables", [])]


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
        try:
            out.append(FrictionCurve.from_table(S[k][ok], M[k][ok], coulomb_mu=float(cmu[k]),
                                                source=str(src[k])))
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


def open_grid(url, storage_options: dict | None = None, *, tails: bool = False, modes: bool = False):
    """Open a sweep store as a grid: the swept fields as dimensions, in memory, ready for ``.sel``.

    The :func:`gridded` view of :func:`open_dataset`, with dimensions ordered ``model``, ``speed``, then
    the spec's other axes (``mu``, ``gy``, ...), so that e.g.
    ``open_grid(url).L_F2.sel(mu=0.4, gy=-0.01, method="nearest")`` gives L_F2 per model. Per-case
    variables are loaded; string variables (``reason``, ``case_key``, ``model`` ...) are plain numpy
    strings (``""`` in grid cells without a case), numbers NaN there (``status`` too); the friction
    curves (dimension ``curve``) stay in :func:`open_dataset`, so ``to_dataframe()`` is one row per
    cell. Tails (``F2_tail``, ``F3_tail``, ``tail_time``) are left out
    unless ``tails``, then they stay lazy (dask) as in the store; the per-mode arrays (``sound_power_mode``
    along ``wheel_mode``) unless ``modes``.

    Parameters
    ----------
    url : str or Path
        The store (local path or fsspec URL).
    storage_options : dict, optional
        fsspec options of ``url``.
    tails : bool
        Include the stored force tails (lazily).
    modes : bool
        Include the per-wheel-mode arrays (the sound power spectrum by mode) and their coordinates.

    Returns
    -------
    xarray.Dataset
    """
    ds = open_dataset(url, storage_options)
    if not modes:
        ds = ds.drop_vars([n for n in ds.variables if "wheel_mode" in ds[n].dims])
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
# integrity

@dataclass(frozen=True)
class Damage:
    """Damage found by :func:`verify`: a variable over a case range (chunk aligned), or a file.

    Attributes
    ----------
    variable : str
        The variable (``"zarr.json"`` for the root metadata).
    start, stop : int or None
        The cases ``start .. stop - 1``; None when the damage is not per case (a metadata file).
    problem : str
        What is wrong.
    repairable : bool
        A result that a resume recomputes (:func:`repair`); otherwise only a person can fix it.
    files : tuple of str
        The chunk files concerned, where known.
    curves : tuple of int
        For a friction curve variable: the rows (along ``curve``) that a resume derives again.
    """

    variable: str
    start: int | None
    stop: int | None
    problem: str
    repairable: bool
    files: tuple = ()
    curves: tuple = ()

    def __str__(self) -> str:
        where = "" if self.start is None else f" cases {self.start}..{self.stop - 1}"
        files = f" [{', '.join(self.files[:3])}{' ...' if len(self.files) > 3 else ''}]" if self.files else ""
        return f"{self.variable}{where}: {self.problem}{files}"


@dataclass
class Verification:
    """What :func:`verify` found: ``damage`` (a list of :class:`Damage`) and ``notes`` (harmless)."""

    url: str
    n_cases: int
    damage: list
    notes: list

    @property
    def ok(self) -> bool:
        return not self.damage


def _result_vars() -> tuple:
    from kernels.squeal.metrics import METRICS  # noqa: PLC0415
    return tuple(METRICS) + ("status", "reason", "runtime", "written_at") + CASE_ARRAYS


def _read_spans(arr):
    """All values of ``arr`` and the chunk spans [(start, stop, k, error)] that cannot be decoded
    (read as NaN / '' there); one read when nothing is damaged."""
    with quiet():
        try:
            return np.asarray(arr[...]), []
        except Exception:  # noqa: BLE001  (find the chunks)
            pass
        parts, bad = [], []
        for k, (a, b) in enumerate(_spans(arr)):
            try:
                parts.append(np.asarray(arr[a:b]))
            except Exception as e:  # noqa: BLE001
                bad.append((a, b, k, f"{type(e).__name__}: {e}"))
                shape = (b - a,) + arr.shape[1:]
                parts.append(np.full(shape, "" if arr.dtype.kind in "OTU" else np.nan, dtype=object
                                     if arr.dtype.kind in "OTU" else float))
        return np.concatenate(parts) if parts else np.asarray(arr[...]), bad


def upgrade(url: str, storage_options: dict | None = None) -> list[str]:
    """Add the per-case result variables of today's schema that an older store lacks (e.g. a metric added
    after the store was made), committed; return their names.

    Each added variable is NaN for every case and carries ``added_at`` (POSIX s) and ``added_by`` (code
    version): the cases written before it was added keep NaN there (their code did not compute it; they are
    not recomputed, and :func:`verify` does not count them as damage), the cases computed from now on get
    their values. The caller holds the writer lock.
    """
    import zarr  # noqa: PLC0415
    from kernels.squeal.metrics import METRIC_ATTRS, METRICS  # noqa: PLC0415
    ds = open_dataset(url, storage_options, load=False)
    missing = [m for m in METRICS if m not in ds.variables]
    missing_2d = [m for m in MODE_ARRAYS if m not in ds.variables]
    if not missing and not missing_2d:
        return []
    n, chunk = int(ds.sizes["case"]), int(ds.attrs.get("chunk_size") or max(int(ds.sizes["case"]), 1))
    stamp = {"added_at": time.time(), "added_by": _code_version()}
    with quiet():
        group = zarr.open_group(_zarr_store(url, storage_options), mode="r+", use_consolidated=False)
        for name in missing:
            units, long_name = METRICS[name]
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
    return missing + missing_2d


def verify(url, storage_options: dict | None = None) -> Verification:
    """Check a store's integrity without changing it.

    Checks: the root and every array ``zarr.json`` (valid JSON, agreeing with the committed metadata),
    every chunk decodes (CRC-32C and codecs), ``status`` holds valid codes, every case marked done has
    all its results (metrics, tails, runtime, written_at: a lost chunk reads as NaN), every failed case a
    reason, and every case's parameters rebuild a Case whose key is its ``case_key``. Damage is reported
    per variable and chunk-aligned case range, merged across neighbouring chunks.
    """
    from kernels.params import case_from_record, case_key, parameter_attrs  # noqa: PLC0415
    url = str(url)
    fs, root = fs_root(url, storage_options)
    try:
        s = state(url, storage_options)
    except StoreDamaged as e:
        return Verification(url, 0, [Damage("zarr.json", None, None, str(e), False)], [])
    if s == "absent":
        raise ValueError(f"no sweep store at {url!r}")
    if s == "incomplete":
        return Verification(url, 0, [Damage("zarr.json", None, None, "the store was never committed (its "
                                            "creation was interrupted): `squeal sweep` creates it again",
                                            True)], [])
    cons = read_json(fs, f"{root}/zarr.json", url)["consolidated_metadata"]["metadata"]
    damage, notes = [], []
    if "status" not in cons:
        raise ValueError(f"store {url!r} has no 'status' variable: it is not a sweep store")
    grown = []
    for name, meta in sorted(cons.items()):
        try:
            own = read_json(fs, f"{root}/{name}/zarr.json", url)
        except StoreDamaged:
            own = "invalid"
        if own is None or own == "invalid":
            damage.append(Damage(name, None, None, f"{name}/zarr.json is "
                                 f"{'missing' if own is None else 'not valid JSON'}", True, meta_file(name)))
            continue
        if own.get("shape") != meta.get("shape"):
            if len(own["shape"]) == len(meta["shape"]) and all(
                    a >= b for a, b in zip(own["shape"], meta["shape"])):
                grown.append((name, own["shape"], meta["shape"]))  # an extension, not yet committed
            else:
                damage.append(Damage(name, None, None, f"{name}/zarr.json has shape {own['shape']}, the "
                                     f"committed metadata {meta['shape']}", True, meta_file(name)))
        elif not all(own.get(k) == meta.get(k) for k in ("data_type", "codecs", "chunk_grid", "fill_value")):
            damage.append(Damage(name, None, None, f"{name}/zarr.json disagrees with the committed "
                                 "metadata (data type, codecs, chunks or fill value)", True, meta_file(name)))
    if grown:
        name, own, meta = next((g for g in grown if g[0] == "status"), grown[0])
        notes.append(f"an interrupted --extend: {len(grown)} arrays hold more entries than committed "
                     f"({name}: {own[0]} stored, {meta[0]} committed); the committed cases are intact, and "
                     "rerunning the --extend finishes it")
    for text in dimension_conflicts(cons):  # xarray refuses such a store ("conflicting sizes")
        dim = text.split(":")[0]
        names = sorted(n for n, m in cons.items() if dim in (m.get("dimension_names") or ()))
        damage.append(Damage(dim, None, None, f"the committed arrays disagree on the size of dimension "
                             f"{text} (xarray cannot open the store)", False,
                             tuple(f"{n}/zarr.json" for n in names)))
    group = _committed_group(url, storage_options)
    n = int(cons["status"]["shape"][0])
    results = set(_result_vars())
    arrays, undecodable = {}, {}  # undecodable: reported once, not again as missing values
    for name in sorted(cons):  # the committed metadata (what readers use) describes the chunks
        arr = group[name]
        vals, bad = _read_spans(arr)
        arrays[name] = vals
        case_dim = (cons[name].get("dimension_names") or [None])[0] == "case"
        if case_dim:
            undecodable[name] = np.zeros(n, bool)
        for a, b, k, why in bad:
            if case_dim:
                undecodable[name][a:b] = True
            rows = tuple(range(a, b)) if name in ("friction_s", "friction_mu") else ()  # derived again
            damage.append(Damage(name, a if case_dim else None, b if case_dim else None,
                                 f"chunk cannot be decoded ({why})", name in results or bool(rows),
                                 (_chunk_key(name, k, arr.ndim),), rows))
    status = arrays.get("status")
    if status is not None:
        status = np.where(np.isfinite(status.astype(float)), status.astype(float), -1).astype(int)
        damage += _per_chunk(~np.isin(status, (-1, PENDING, DONE, FAILED)), "status", group,
                             "holds values that are not status codes", True)
        known = ~undecodable.get("status", np.zeros(n, bool))
        done, finished = (status == DONE) & known, np.isin(status, (DONE, FAILED)) & known
        for name, vals in arrays.items():
            if name not in results or name in ("status", "reason"):
                continue
            missing = np.isnan(vals.astype(float))
            if missing.ndim > 1:
                missing = missing.any(axis=tuple(range(1, missing.ndim)))
            need = (finished if name == "written_at" else done) & ~undecodable.get(name, False)
            added = (cons[name].get("attributes") or {}).get("added_at")
            if added is not None and "written_at" in arrays:  # upgrade(): older cases never had it
                need &= ~(arrays["written_at"].astype(float) < float(added))
            damage += _per_chunk(need & missing, name, group, "cases marked done or failed have no value "
                                 "(NaN): a lost or overwritten chunk" if name == "written_at" else
                                 "cases marked done have no value (NaN): a lost or overwritten chunk", True)
        if "reason" in arrays:
            empty = np.array([str(x) in ("", "nan", "None") for x in arrays["reason"].ravel()])
            damage += _per_chunk((status == FAILED) & empty & ~undecodable.get("reason", False), "reason", group,
                                 "failed cases have no reason: a lost or overwritten chunk", True)
    if "friction_s" in arrays and "friction_mu" in arrays and "friction_curve" in arrays:
        damage += _curve_damage(arrays["friction_s"].astype(float), arrays["friction_mu"].astype(float),
                                arrays["friction_curve"], max(1, group["friction_curve"].chunks[0]))
    params = [p for p in parameter_attrs() if p in arrays]
    if params and "case_key" in arrays:
        bad_case, bad_var = np.zeros(n, bool), {}
        keys = [str(k) for k in arrays["case_key"].ravel()]
        for i in range(n):
            rec = {p: (str(arrays[p][i]) if arrays[p].dtype.kind in "OTU" else arrays[p][i]) for p in params}
            try:
                ok = case_key(case_from_record(rec)) == keys[i]
                var = "case_key"
            except ValueError as e:
                ok = False
                m = re.search(r"(Case|Material|ContactGeometry)\.(\w+)", str(e))
                var = {"Material": "material_", "ContactGeometry": "geometry_"}.get(m.group(1), "") + \
                    m.group(2) if m else "case parameters"
            if not ok:
                bad_case[i] = True
                bad_var.setdefault(var, np.zeros(n, bool))[i] = True
        for var, mask in bad_var.items():
            why = ("the case parameters do not hash to it: a parameter or key chunk damaged"
                   if var == "case_key" else "not a valid value of the case parameter: a damaged chunk")
            damage += _per_chunk(mask, var if var in group else "case_key", group, why, False)
    if "case_key" in arrays:
        keys = np.array([str(k) for k in arrays["case_key"].ravel()])
        _, first = np.unique(keys, return_index=True)
        dup = np.ones(n, bool)
        dup[first] = False
        damage += _per_chunk(dup, "case_key", group, "a case stored twice (its case_key occurs earlier): "
                             "two writers extended the store at once", False)
    if "case" in arrays and not np.array_equal(arrays["case"].astype(float), np.arange(n)):
        damage += _per_chunk(arrays["case"].astype(float) != np.arange(n), "case", group,
                             "case index is not 0..n-1: a damaged chunk", False)
    return Verification(url, n, _merge(damage), notes)


def meta_file(name) -> tuple:
    """``files`` of a Damage to an array's own metadata (:func:`repair` restores it from the commit)."""
    return (f"{name}/zarr.json",)


def _per_chunk(mask, name, group, problem, repairable) -> list:
    """One Damage per chunk of ``name`` where ``mask`` holds."""
    if not np.any(mask):
        return []
    arr = group[name]
    out = []
    for k, (a, b) in enumerate(_spans(arr)):
        m = int(np.count_nonzero(mask[a:b]))
        if m:
            out.append(Damage(name, a, b, problem, repairable, (_chunk_key(name, k, arr.ndim),)))
    return out


def _merge(damage) -> list:
    """Neighbouring chunks with the same variable and problem as one Damage."""
    out = []
    for d in sorted(damage, key=lambda d: (d.variable, d.problem, -1 if d.start is None else d.start)):
        last = out[-1] if out else None
        if (last is not None and d.start is not None and last.start is not None
                and (last.variable, last.problem) == (d.variable, d.problem) and last.stop == d.start):
            out[-1] = Damage(d.variable, last.start, d.stop, d.problem, d.repairable, last.files + d.files)
        else:
            out.append(d)
    return out


def repair(url, damage, storage_options: dict | None = None) -> int:
    """Make the cases of damaged result chunks pending again (the writer, under the lock), so a resume
    recomputes them: ``status`` first, then each damaged chunk rewritten whole with its pending value.
    A damaged array ``zarr.json`` is restored from the committed (consolidated) metadata.

    Returns
    -------
    int
        The number of cases set pending.

    Raises
    ------
    StoreDamaged
        Damage that recomputing results cannot repair (metadata, case parameters); nothing is changed.
    """
    import zarr  # noqa: PLC0415
    damage = [d for d in damage if not d.curves]  # friction curves: derived again by the runner
    hard = [d for d in damage if not d.repairable]
    if hard:
        raise StoreDamaged(f"store {url!r} is damaged where results cannot be recomputed: "
                           + "; ".join(str(d) for d in hard) + " -- restore it from a copy, or start a new "
                           "store")
    if not damage:
        return 0
    fs, root = fs_root(url, storage_options)
    cons = read_json(fs, f"{root}/zarr.json", url)["consolidated_metadata"]["metadata"]
    for d in damage:
        if d.start is None and d.files == meta_file(d.variable):  # the committed copy is the truth
            _put_atomic(fs, f"{root}/{d.variable}/zarr.json", json.dumps(cons[d.variable], indent=2).encode())
    damage = [d for d in damage if d.start is not None]
    if not damage:
        return 0
    with quiet():
        group = zarr.open_group(_zarr_store(url, storage_options), mode="r+", use_consolidated=False)
    status = group["status"]
    c = status.chunks[0]
    reset = np.zeros(status.shape[0], bool)
    for d in damage:
        a, b = d.start // c * c, min(-(-d.stop // c) * c, status.shape[0])
        reset[a:b] = True
    for a, b in _spans(status):
        if reset[a:b].any():
            status[a:b] = np.full(b - a, PENDING, np.int8)
    for d in damage:
        if d.variable == "status":
            continue
        arr = group[d.variable]
        ca = arr.chunks[0]
        a, b = d.start // ca * ca, min(-(-d.stop // ca) * ca, arr.shape[0])
        shape = (b - a,) + arr.shape[1:]
        arr[a:b] = np.full(shape, "", dtype=object) if arr.dtype.kind in "OTU" else np.full(shape, np.nan)
    return int(reset.sum())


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
    try:
        with quiet():
            group = zarr.open_group(_zarr_store(url, storage_options), mode="r+", use_consolidated=False)
    except (ValueError, KeyError, OSError) as e:  # also a broken root zarr.json
        raise StoreDamaged(f"write_chunk: store {url!r} cannot be opened for writing "
                           f"({type(e).__name__}: {e})") from e
    names = [n for n in results if n != "written_at"]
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
    from kernels.squeal.metrics import METRIC_ATTRS, METRICS  # noqa: PLC0415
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
    data = {name: ("case", np.full(n, np.nan), {"units": u, "long_name": ln, **METRIC_ATTRS.get(name, {})})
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
    modes = _wheel_modes()
    coords.update(modes)
    for name, (units, ln) in MODE_ARRAYS.items():
        data[name] = (("case", "wheel_mode"), da.full((n, modes["wheel_mode"][1].size), np.nan,
                                                      chunks=(spec.chunk, modes["wheel_mode"][1].size)),
                      {"units": units, "long_name": ln})
    return xr.Dataset(data, coords=coords)


def missing_result(ds, name: str) -> np.ndarray:
    """Per case: ``name`` is NaN though the case could have it (not one computed before :func:`upgrade`
    added the variable)."""
    miss = np.isnan(values(ds, name).astype(float))
    added = ds[name].attrs.get("added_at")
    if added is not None and "written_at" in ds:
        miss &= ~(values(ds, "written_at").astype(float) < float(added))
    return miss


def n_wheel_modes() -> int:
    """Length of the ``wheel_mode`` dimension of a store made now."""
    return int(_wheel_modes()["wheel_mode"][1].size)


def _wheel_modes() -> dict:
    """Coordinates of the ``wheel_mode`` dimension: index, natural frequency, nodal diameters (the default
    wheel's modes, :func:`kernels.sound.radiation.default_radiation`)."""
    from kernels.sound.radiation import default_radiation  # noqa: PLC0415
    rad = default_radiation()
    return {"wheel_mode": ("wheel_mode", np.arange(len(rad.frequency_hz)),
                           {"units": "1", "long_name": "wheel mode (order of the shipped wheel modes)"}),
            "wheel_mode_frequency": ("wheel_mode", np.asarray(rad.frequency_hz, float),
                                     {"units": "Hz", "long_name": "natural frequency of the wheel mode"}),
            "wheel_mode_nodal_diameters": ("wheel_mode", np.asarray(rad.n, int),
                                           {"units": "1", "long_name": "nodal diameters of the wheel mode"})}


def _friction_dataset(curves, width: int = 0):
    """The friction curves as variables along (curve, curve_point), NaN-padded to the longest (or to
    ``width`` points)."""
    import xarray as xr  # noqa: PLC0415
    m = max([len(c.s) for c in curves] + [width])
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


def _codecs() -> tuple:
    """The compressors of every array: zstd, then a CRC-32C checksum of the compressed chunk (zarr's
    ``crc32c`` codec, verified on every read: a damaged chunk fails loudly instead of decoding wrong)."""
    from zarr.codecs import Crc32cCodec, ZstdCodec  # noqa: PLC0415
    return (ZstdCodec(), Crc32cCodec())


def _encoding(ds, chunk):
    enc = {}
    for name, var in ds.variables.items():
        enc[name] = {"compressors": _codecs()}
        if "case" in var.dims and name in ds.data_vars:
            enc[name]["chunks"] = tuple(chunk if d == "case" else var.sizes[d] for d in var.dims)
    for name in CASE_ARRAYS:
        if name in ds:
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
