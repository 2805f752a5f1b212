"""A store's integrity: the damage found in it (chunks that do not decode -- CRC-32C and codecs --, values a
lost chunk left empty, metadata that disagrees with the commit, case parameters that no longer hash to their
key) and its repair (damaged result chunks set pending again, so a resume recomputes them).

Part of :mod:`services.store`; :func:`verify` and :func:`repair` are the entry points.
"""

from __future__ import annotations

import json
import logging
import re
from dataclasses import dataclass

import numpy as np

# _put_atomic through its module: the tests that count (and kill at) object writes patch that one name
from . import urls
from .schema import DONE, ENVELOPES, FAILED, MODE_ARRAYS, PENDING, _result_vars, computes, holds_envelope
from .urls import StoreDamaged, _zarr_store, fs_root, quiet, read_json, state

log = logging.getLogger(__name__)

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


def verify(url, storage_options: dict | None = None) -> Verification:
    """Check a store's integrity without changing it.

    Checks: the root and every array ``zarr.json`` (valid JSON, agreeing with the committed metadata),
    every chunk decodes (CRC-32C and codecs), ``status`` holds valid codes, every case marked done has
    all its results (metrics, tails, runtime, written_at: a lost chunk reads as NaN), every failed case a
    reason, and every case's parameters rebuild a Case whose key is its ``case_key``. Damage is reported
    per variable and chunk-aligned case range, merged across neighbouring chunks.
    """
    from kernels.errors import InputFileMissing  # noqa: PLC0415
    from kernels.params import DEFAULT_WHEEL, case_from_record, case_key, parameter_attrs  # noqa: PLC0415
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
        analysis = arrays.get("analysis")  # a time-loop case has no linear result, a linear one no metrics
        if analysis is not None and analysis.shape != (n,):
            analysis = None  # a damaged parameter array: reported with the parameters below
        for name, vals in arrays.items():
            if name not in results or name in ("status", "reason"):
                continue
            missing = np.isnan(vals.astype(float))
            if missing.ndim > 1:  # an envelope is NaN after its case stopped: lost only when all of it is
                missing = (missing.all if name in ENVELOPES else missing.any)(axis=tuple(range(1, missing.ndim)))
            need = (finished if name == "written_at" else done) & ~undecodable.get(name, False) & \
                computes(name, analysis, n)
            if name in ENVELOPES and all(p in arrays and arrays[p].shape == (n,) for p in ("duration", "dx", "speed")):
                need &= holds_envelope(arrays["duration"], arrays["dx"], arrays["speed"])  # a cap under one window
            if name in MODE_ARRAYS and "wheel" in arrays and arrays["wheel"].shape == (n,):
                # the wheel_mode axis is the default wheel's modes: an own wheel's case has no per-mode values
                need &= np.array([str(w) == DEFAULT_WHEEL for w in arrays["wheel"].ravel()], bool)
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
        bad_case, bad_var, unchecked = np.zeros(n, bool), {}, 0
        keys = [str(k) for k in arrays["case_key"].ravel()]
        for i in range(n):
            rec = {p: (str(arrays[p][i]) if arrays[p].dtype.kind in "OTU" else arrays[p][i]) for p in params}
            try:
                ok = case_key(case_from_record(rec)) == keys[i]
                var = "case_key"
            except InputFileMissing:  # a shared store without the case's wheel or curve file: its key is
                ok, var = True, "case_key"  # what the file's bytes were, which only the file can tell
                unchecked += 1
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
        if unchecked:
            log.warning("%s: %d case keys not checked: their wheel or traction-curve file is not on this machine",
                        url, unchecked)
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
            urls._put_atomic(fs, f"{root}/{d.variable}/zarr.json", json.dumps(cons[d.variable], indent=2).encode())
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
