"""The first run a new user makes: ``squeal demo`` from a cold cache, then again with the cache warm.

Each run is a fresh process with its own ``CURVE_SQUEAL_CACHE`` (a temporary folder, so Taichi's
offline cache, the friction curves and the Green's functions start empty), timed by its phase lines
(``services.progress.phase``: friction curves, Green's functions, each batch model's first batch with
its Taichi compile, the report) and by the wall clock::

    python benchmarks/bench_first_run.py            # cold, then warm (the README's "First run" table)
    python benchmarks/bench_first_run.py --keep DIR # keep the stores, reports and cache in DIR

Prints one row per phase and run, and the machine's load before each run (timings on a shared machine
are upper bounds).
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
_DONE = re.compile(r"^(?P<name>.+?): done in (?P<h>\d+):(?P<m>\d\d):(?P<s>\d\d) \(expected")


def run(folder: Path, label: str) -> dict:
    """One ``squeal demo`` into ``folder`` with the cache ``folder/cache``; phase -> seconds, and wall."""
    env = {**os.environ, "CURVE_SQUEAL_CACHE": str(folder / "cache"), "PYTHONPATH": str(ROOT),
           "TI_SKIP_VERSION_CHECK": "ON"}
    load = os.getloadavg()[0]
    t = time.perf_counter()
    r = subprocess.run([sys.executable, "-m", "services.cli", "demo", "--store", str(folder / f"{label}.zarr"),
                        "--out", str(folder / f"{label}-report"), "--workers", "1"], env=env, cwd=ROOT,
                       capture_output=True, text=True)
    wall = time.perf_counter() - t
    if r.returncode:
        raise SystemExit(f"squeal demo failed ({r.returncode}):\n{r.stderr[-3000:]}")
    phases = {}
    for line in r.stderr.splitlines():
        m = _DONE.match(line.strip("\r\x1b[K"))
        if m:
            phases[m["name"]] = 3600 * int(m["h"]) + 60 * int(m["m"]) + int(m["s"])
    return {"load": load, "wall": wall, "phases": phases}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--keep", metavar="DIR", help="folder for the stores, reports and cache (kept)")
    args = ap.parse_args()
    ctx = tempfile.TemporaryDirectory() if not args.keep else None
    folder = Path(args.keep or ctx.name)
    folder.mkdir(parents=True, exist_ok=True)
    print(f"{os.cpu_count()} CPUs, {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}")
    for label in ("cold", "warm"):
        res = run(folder, label)
        print(f"\n{label} cache: {res['wall']:.1f} s wall (load average {res['load']:.1f} before)")
        for name, s in res["phases"].items():
            print(f"  {s:6d} s  {name}")
    if ctx is not None:
        ctx.cleanup()


if __name__ == "__main__":
    main()
