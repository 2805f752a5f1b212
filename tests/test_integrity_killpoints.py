"""Issue 31, the kill-point matrix: a real ``SIGKILL`` before every (or every k-th) object write of a
store's creation, a sweep (creation, friction curves, chunk writes, commit), an extension that grows the
friction curves (store level and through ``squeal sweep --extend``); each time the documented rerun must
give the uninterrupted result, losing and duplicating nothing, and in between every reader must see the
committed dataset (or an incomplete store) with ``verify`` finding no damage. The kills run in forked
children of a driver process (``tests/killpoints.py``), so a point costs a fork, not an interpreter start.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent


def _matrix(kind, every):
    env = {**os.environ, "PYTHONPATH": f"{HERE.parent}{os.pathsep}{HERE}{os.pathsep}"
           f"{os.environ.get('PYTHONPATH', '')}", "TI_SKIP_VERSION_CHECK": "ON"}
    r = subprocess.run([sys.executable, str(HERE / "killpoints.py"), kind, str(every)], env=env, cwd=HERE,
                       capture_output=True, text=True, timeout=900)
    line = [x for x in r.stdout.splitlines() if x.startswith("KILLPOINTS ")]
    assert r.returncode == 0 and line, r.stderr[-4000:]
    out = json.loads(line[-1].split(" ", 1)[1])
    bad = {p["n"]: p["problems"] for p in out["points"] if p["problems"]}
    assert not bad, f"{len(bad)} of {len(out['points'])} kill points (of {out['writes']} writes) lost or " \
                    f"broke something: {dict(list(bad.items())[:4])}"
    return out


@pytest.mark.slow
def test_kill_at_every_write_of_an_extension_growing_the_friction_curves():
    """Item 1: after a kill once --extend had grown friction_s/friction_mu, the rerun committed a store
    xarray could not open ("conflicting sizes for dimension 'curve'") and verify said "no damage". Now a
    kill before any of its writes leaves the old dataset, and the rerun gives the uninterrupted store."""
    out = _matrix("extend", 1)
    assert len(out["points"]) == out["writes"] > 100


@pytest.mark.slow
def test_kill_points_of_a_creation():
    """Before every 12th write of a creation with friction curves: an incomplete store, recreated."""
    _matrix("create", 12)


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["sweep", "sweep-extend"])
def test_kill_points_of_a_sweep_and_its_extension(kind):
    """`squeal sweep` (creation, friction curves, chunk writes through the writer thread, commit) and its
    `--extend` to a larger friction axis, killed before every 25th write (and the commit): rerun, every
    case once, done, the cases finished before an extension not recomputed."""
    out = _matrix(kind, 25)
    assert out["writes"] > 100
