"""The data files shipped in ``kernels/data`` and their manifest of SHA-256 hashes (``MANIFEST.json``).

Every reader of a shipped file passes its path through :func:`checked`, which compares the file with
its manifest entry (size and SHA-256) once per process and file state, so a truncated or altered file
fails with :class:`ShippedDataError` naming it -- before any of its numbers are used -- instead of a
``BadZipFile`` traceback or silently wrong results. A sweep checks all of them (:func:`check_all`) before
it creates its store. A file the manifest does not list is not one of ours and is not checked; a shipped
file that is missing is computed instead by its reader (as before). Regenerating a shipped file
(``squeal wheel-modes``, ``write_shipped_greens`` ...) records its new hash (:func:`record`).
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
from pathlib import Path

DATA_DIR = Path(__file__).resolve().parent / "data"
MANIFEST = DATA_DIR / "MANIFEST.json"


class ShippedDataError(ValueError):
    """A shipped data file that does not match its manifest entry (the message names the file)."""


def sha256(path) -> str:
    """SHA-256 of a file's bytes, hex."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def manifest() -> dict:
    """``{file name: {"sha256": hex, "bytes": size}}`` of the shipped files."""
    try:
        doc = json.loads(MANIFEST.read_text())
    except FileNotFoundError:
        raise ShippedDataError(f"{MANIFEST} is missing: the shipped data files cannot be checked; reinstall "
                               "curve-squeal") from None
    except ValueError as e:
        raise ShippedDataError(f"{MANIFEST} is damaged (not valid JSON: {e}); reinstall curve-squeal") from None
    return dict(doc.get("files", {}))


def checked(path) -> Path:
    """``path`` after checking it against the manifest if it is a shipped file (else unchanged).

    Raises
    ------
    ShippedDataError
        The file's size or SHA-256 differs from its manifest entry (truncated, altered, replaced).
    """
    path = Path(path)
    try:
        shipped = path.resolve().parent == DATA_DIR
        st = path.stat()
    except OSError:
        return path  # missing: the reader computes the data instead
    if shipped:
        _check(path.name, st.st_size, st.st_mtime_ns, st.st_ino)
    return path


@functools.lru_cache(maxsize=64)
def _check(name: str, size: int, mtime_ns: int, ino: int) -> None:
    """Check one shipped file (cached per file state: a changed file is checked again)."""
    entry = manifest().get(name)
    if entry is None:
        return
    path = DATA_DIR / name
    fix = ("reinstall curve-squeal (`pip install --force-reinstall .`) or regenerate it "
           f"({entry.get('regenerate', 'see its reader')})")
    if size != int(entry["bytes"]):
        raise ShippedDataError(f"shipped data file {path} is damaged: {size} bytes, its manifest "
                               f"({MANIFEST.name}) says {entry['bytes']} (truncated or altered); {fix}")
    got = sha256(path)
    if got != entry["sha256"]:
        raise ShippedDataError(f"shipped data file {path} is damaged: its SHA-256 {got[:16]}... differs from "
                               f"its manifest's {entry['sha256'][:16]}... ({MANIFEST.name}; altered); {fix}")


def check_all() -> list[Path]:
    """Check every shipped file that is present; return their paths (:class:`ShippedDataError` on the first
    damaged one)."""
    out = []
    for name in sorted(manifest()):
        p = DATA_DIR / name
        if p.exists():
            out.append(checked(p))
    return out


def record(path, regenerate: str | None = None) -> None:
    """Enter a (re)generated shipped file's size and hash in the manifest (no-op for other paths)."""
    path = Path(path)
    if path.resolve().parent != DATA_DIR:
        return
    try:
        doc = json.loads(MANIFEST.read_text())
    except (FileNotFoundError, ValueError):
        doc = {}
    files = doc.setdefault("files", {})
    old = files.get(path.name, {})
    files[path.name] = {"sha256": sha256(path), "bytes": path.stat().st_size,
                        "regenerate": regenerate or old.get("regenerate", "see its reader")}
    doc["about"] = ("SHA-256 and size of every data file shipped in kernels/data, checked on load "
                    "(kernels/shipped.py)")
    tmp = MANIFEST.with_suffix(f".{os.getpid()}.tmp")
    tmp.write_text(json.dumps(doc, indent=2, sort_keys=True) + "\n")
    os.replace(tmp, MANIFEST)
    _check.cache_clear()
