"""Output folders of ``squeal report``, ``demo`` and ``nightly`` (``--out DIR``): written only where
nothing else lives.

A command writes into a folder that is new, empty, or one a squeal command wrote before; it never
writes into (or below) a sweep store, and it never deletes a file it did not write. What it wrote is
listed in the folder's marker file :data:`MARKER` (JSON): the top-level entries (``entries``: the
report's ``index.html``, ``report.json``, ``figures``, and what the caller wrote there, e.g. nightly's
store and ``nightly.json``) and the report's own files (``files``), which the next report there replaces.
A folder that holds anything the marker does not list is refused, naming what is there.
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

#: marker file of a folder written by a squeal command
MARKER = ".squeal-out.json"
#: files whose presence makes a folder a sweep store (zarr group / the sweep's lock)
_STORE_FILES = ("zarr.json", ".zgroup", ".squeal-lock.json")
#: names shown when a folder is refused
_SHOW = 5


def _is_store(p: Path) -> bool:
    return any((p / f).exists() for f in _STORE_FILES)


def read_marker(path) -> dict | None:
    """The marker of folder ``path`` (None when it has none or an unreadable one)."""
    try:
        doc = json.loads((Path(path) / MARKER).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return doc if isinstance(doc, dict) else None


def check(path, own=()) -> None:
    """Refuse ``--out`` folder ``path`` before any work unless a command may write there.

    Allowed: a folder that does not exist yet (below no file and no store), an empty one, or one whose
    every entry its :data:`MARKER` lists (an earlier report's), plus the names in ``own`` (what the
    caller itself wrote there in this run).

    Raises
    ------
    ValueError
        ``path`` is a file or below one, is a sweep store or inside one, or holds entries no squeal
        command wrote; the message names the flag, the folder and what is there.
    """
    p = Path(path)
    for q in [p, *p.parents]:
        if q.exists() and not q.is_dir():
            raise ValueError(f"--out {str(path)!r} is not allowed: {str(q)!r} is a file; the output is a folder")
        if q.is_dir() and _is_store(q):
            where = "is a sweep store" if q == p else f"is inside the sweep store {str(q)!r}"
            raise ValueError(f"--out {str(path)!r} is not allowed: it {where}; a report is never written into "
                             "a store: give a new or empty folder")
    if not p.is_dir():
        return
    listed = set((read_marker(p) or {}).get("entries", [])) | set(own) | {MARKER}
    foreign = sorted(e.name for e in p.iterdir() if e.name not in listed)
    if foreign:
        more = f", … ({len(foreign)} entries)" if len(foreign) > _SHOW else ""
        raise ValueError(f"--out {str(path)!r} is not allowed: it holds files no squeal command wrote "
                         f"({', '.join(foreign[:_SHOW])}{more}), which it would mix with or overwrite; give a "
                         f"new or empty folder, or one an earlier `squeal report` wrote (it has {MARKER})")


def claim(path, own=()) -> set[str]:
    """Check ``path`` (:func:`check`), create it, and return the report files an earlier report there
    wrote (relative paths, for :func:`remove_stale`); the marker is written by :func:`record`."""
    check(path, own)
    p = Path(path)
    p.mkdir(parents=True, exist_ok=True)
    return set((read_marker(p) or {}).get("files", []))


def remove_stale(path, old: set[str], new: set[str]) -> list[str]:
    """Delete the files of an earlier report (``old``, listed in its marker) that this one did not write
    again (``new``): a figure the store no longer has must not survive. Only files inside ``path``
    that the marker lists are touched; returns what was deleted."""
    root = Path(path).resolve()
    gone = []
    for rel in sorted(old - new):
        f = (root / rel).resolve()
        if root in f.parents and f.is_file():
            f.unlink()
            gone.append(rel)
    return gone


def record(path, files, own=(), command: str = "report") -> None:
    """Write the marker of ``path``: its top-level entries written by squeal commands (the earlier
    marker's, ``own`` and those of ``files``) and this report's ``files`` (relative paths)."""
    p = Path(path)
    prev = read_marker(p) or {}
    top = {Path(f).parts[0] for f in files}
    entries = sorted((set(prev.get("entries", [])) | set(own) | top) & {e.name for e in p.iterdir()})
    doc = {"written_by": f"curve-squeal {command}", "updated": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
           "entries": entries, "files": sorted(set(files))}
    tmp = p / f"{MARKER}.{os.getpid()}.tmp"
    tmp.write_text(json.dumps(doc, indent=1), encoding="utf-8")
    tmp.replace(p / MARKER)
