"""Where a store is and how its objects are read and replaced: URLs and storage options (fsspec), the
store's state (absent, incomplete, committed), atomic object writes, the errors every store module raises.

Part of :mod:`services.store` (the package face names what callers use); this module imports no other
module of the package.
"""

from __future__ import annotations

import contextlib
import json
import os
import uuid
import warnings
from pathlib import Path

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
