"""Share a results dataset: ``squeal export STORE URL`` copies it to any fsspec URL.

The copy is a plain zarr (v3) group written by xarray with consolidated metadata, so a colleague opens
it with xarray alone (``xr.open_zarr(url)``), no project install needed. An existing destination is
never overwritten unless asked (``overwrite=True``, ``--overwrite``), and then only when it is a sweep
store of this project that no sweep is writing: anything else there is never deleted. The source is
only read.
"""

from __future__ import annotations

import os
import sys

import fsspec
import numpy as np

from . import store as st


def _fs_path(url, storage_options):
    return fsspec.core.url_to_fs(str(url), **(storage_options or {}))


def _overlap(sfs, spath, dfs, dpath) -> str:
    """Why source and destination overlap ("" if they do not): the same store, or one inside the other.

    Local paths are compared as real paths (symbolic links resolved: ``via/src.zarr`` with ``via`` a link
    to the source's folder *is* the source), object-store paths as their full URLs.
    """
    from fsspec.implementations.local import LocalFileSystem  # noqa: PLC0415
    if isinstance(sfs, LocalFileSystem) and isinstance(dfs, LocalFileSystem):
        a, b = os.path.realpath(spath), os.path.realpath(dpath)
        sep = os.sep
    elif type(sfs) is type(dfs):
        a, b = sfs.unstrip_protocol(spath).rstrip("/"), dfs.unstrip_protocol(dpath).rstrip("/")
        sep = "/"
    else:
        return ""
    if a == b:
        return f"it is the source itself ({a})"
    if b.startswith(a + sep):
        return f"it lies inside the source {a}"
    if a.startswith(b + sep):
        return f"the source {a} lies inside it"
    return ""


def _occupied(url, storage_options: dict | None = None) -> bool:
    """Whether anything is stored at ``url`` (a non-empty directory or prefix, or a file)."""
    fs, path = _fs_path(url, storage_options)
    try:
        return bool(fs.exists(path)) and (not fs.isdir(path) or bool(fs.ls(path)))
    except FileNotFoundError:
        return False


def _check_replaceable(url, storage_options) -> None:
    """Refuse to delete ``url`` unless it holds a sweep store of this project that nobody writes."""
    from . import lock  # noqa: PLC0415
    fs, root = st.fs_root(url, storage_options)
    try:
        doc = st.read_json(fs, f"{root}/zarr.json", str(url))
    except st.StoreDamaged:
        doc = None
    attrs = (doc or {}).get("attributes", {})
    if not (doc and doc.get("node_type") == "group" and "spec_hash" in attrs and "spec_name" in attrs):
        raise ValueError(f"dst_url {str(url)!r} holds something that is not a sweep store of curve-squeal "
                         "(no zarr group with spec_name and spec_hash): refusing to delete it, even with "
                         "--overwrite; remove it yourself or choose another URL")
    held = lock.holder(url, storage_options)
    if held:
        raise ValueError(f"dst_url {str(url)!r} cannot be overwritten now: {held['message']}")


def export(src_url, dst_url, *, overwrite: bool = False, allow_partial: bool = False,
           src_storage_options: dict | None = None, dst_storage_options: dict | None = None) -> None:
    """Copy the results dataset at ``src_url`` to ``dst_url`` (zarr v3, consolidated metadata).

    Parameters
    ----------
    src_url, dst_url : str or Path
        Local paths or fsspec URLs (``s3://bucket/run.zarr``, ``gs://...``, ``memory://...``).
    overwrite : bool
        Replace an existing destination; refused otherwise.
    allow_partial : bool
        Copy a dataset that still has pending cases; refused otherwise (a shared dataset should be
        finished).
    src_storage_options, dst_storage_options : dict, optional
        fsspec options of either side, e.g. ``{"endpoint_url": ..., "key": ..., "secret": ...}``.

    Raises
    ------
    FileExistsError
        ``dst_url`` holds data and ``overwrite`` is False.
    ValueError
        Source and destination are the same; the source has pending cases and ``allow_partial`` is
        False; ``dst_url`` holds something else than a sweep store, or one a sweep is writing
        (refused even with ``overwrite``).
    """
    sfs, spath = _fs_path(src_url, src_storage_options)
    dfs, dpath = _fs_path(dst_url, dst_storage_options)
    overlap = _overlap(sfs, spath, dfs, dpath)
    if overlap:
        raise ValueError(f"dst_url {str(dst_url)!r} is not allowed: {overlap} (writing there would destroy "
                         "what is being copied); give a destination outside the source")
    ds = st.open_dataset(src_url, src_storage_options)
    n_pending = int(np.count_nonzero(st.case_status(ds) == st.PENDING))
    if n_pending and not allow_partial:
        raise ValueError(f"store {str(src_url)!r} has {n_pending} pending cases: finish the sweep "
                         "(`squeal sweep`) before sharing it, or pass allow_partial=True")
    if _occupied(dst_url, dst_storage_options):
        if not overwrite:
            raise FileExistsError(f"dst_url {str(dst_url)!r} already exists: choose a new URL or pass "
                                  "overwrite=True (`--overwrite`) to replace it")
        _check_replaceable(dst_url, dst_storage_options)
        dfs.rm(dpath, recursive=True)  # a clean group: no stale arrays of an older dataset survive
    with st.quiet():
        ds.to_zarr(str(dst_url), mode="w-", zarr_format=3, consolidated=True,
                   storage_options=dst_storage_options)


def main(args) -> int:
    """CLI entry of ``squeal export STORE URL``.

    ``args`` (argparse Namespace): ``store``, ``url``; optional ``overwrite``, ``allow_partial``.
    fsspec options come from the environment (e.g. ``AWS_ENDPOINT_URL`` for an S3-compatible server).
    """
    try:
        export(args.store, args.url, overwrite=bool(getattr(args, "overwrite", False)),
               allow_partial=bool(getattr(args, "allow_partial", False)))
    except (FileExistsError, FileNotFoundError, ValueError) as err:
        print(f"squeal export: error: {err}", file=sys.stderr)
        return 2
    print(f"exported {args.store} -> {args.url}\nopen it with:  import xarray as xr; "
          f"ds = xr.open_zarr({str(args.url)!r})")
    return 0
