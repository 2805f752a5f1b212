"""Kill points for the integrity tests: an action run in a forked child that ``SIGKILL``s itself just
before its N-th object write, for every N of the action's writes.

Every object write of a store goes through zarr's local ``_put`` (chunks and array metadata) or
:func:`services.store.urls._put_atomic` (the commit, restored metadata); both are counted. The child is a
``fork`` of a fresh driver process (``python killpoints.py ...`` with the repository and ``tests/`` on
``PYTHONPATH``, as ``test_integrity_killpoints.py`` runs it): no interpreter start per kill point, so a
whole matrix of kill points runs in seconds; zarr resets its I/O thread after a fork
(``zarr.core.sync.reset_resources_after_fork``) and the driver uses dask's synchronous scheduler.

Run as a script it prints one JSON line: ``{"writes": W, "points": [{"n": N, "problems": [...]}, ...]}``
for the protocol named on the command line (``create``, ``extend``, ``sweep``, ``sweep-extend``); a
kill point with no problems lost and duplicated nothing: after the kill every reader sees the committed
dataset (or an incomplete store, before the first commit), ``verify`` finds no damage, and rerunning the
interrupted command gives a store equal to an uninterrupted run's.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import sys
import tempfile
from pathlib import Path

import numpy as np

from test_store import SPEC as _STORE_TEST_SPEC  # the same small sweep as the store tests

STORE_SPEC = _STORE_TEST_SPEC.replace('name = "store-test"', 'name = "kill-test"')
STORE_BIGGER = STORE_SPEC.replace("mu = [0.3, 0.4, 0.5]", "mu = [0.3, 0.4, 0.5, 0.6]")

SWEEP_SPEC = """
[sweep]
name = "kill-sweep"

[axes]
mu = [0.3, 0.4]
gy = [-0.01, -0.02, -0.03]

[fixed]
model = "spoint"
rail_model = "beam"

[run]
duration = 0.1
chunk = 2
"""
SWEEP_BIGGER = SWEEP_SPEC.replace("mu = [0.3, 0.4]", "mu = [0.3, 0.4, 0.6]")

#: attributes that differ between two runs of the same command (times, host)
VOLATILE = ("created", "extended", "machine", "code_version")


class Curve:
    """A friction curve stand-in: ``n`` nodes (the extension's curves are longer: curve_point grows)."""

    def __init__(self, mu, n):
        self.s, self.mu, self.coulomb_mu, self.source = np.linspace(0, 1, n), mu * np.linspace(0, 1, n), mu, "test"


def fake_curve(case) -> dict:
    """What ``services.runner.task_friction_curve`` returns, deterministic, longer for larger mu."""
    n = 4 + int(round(10 * case.mu))
    s = np.linspace(0.0, 1.0, n)
    return {"s": s.tolist(), "mu": (case.mu * np.sqrt(s)).tolist(), "coulomb_mu": case.mu, "source": "table"}


# ------------------------------------------------------------------------------------------ forks

def in_child(fn, n_kill: int = 0) -> tuple:
    """Run ``fn()`` in a forked child that kills itself (SIGKILL) just before its ``n_kill``-th object write
    (never with 0). Returns (killed, writes or the error text)."""
    r, w = os.pipe()
    pid = os.fork()
    if pid == 0:  # the child
        os.close(r)
        out = b""
        try:
            import zarr.storage._local as local
            from services import store as st
            count = [0]

            def counted(f):
                def wrapper(*a, **k):
                    count[0] += 1
                    if count[0] == n_kill:
                        os.kill(os.getpid(), signal.SIGKILL)
                    return f(*a, **k)
                return wrapper
            local._put = counted(local._put)
            st.urls._put_atomic = counted(st.urls._put_atomic)
            rc = fn()
            out = json.dumps({"writes": count[0], "rc": rc}).encode()
        except BaseException as e:  # noqa: BLE001  (reported to the driver)
            import traceback
            out = json.dumps({"error": f"{type(e).__name__}: {e}", "tb": traceback.format_exc()[-3000:]}).encode()
        finally:
            os.write(w, out)
            os._exit(0)
    os.close(w)
    chunks = []
    while True:
        b = os.read(r, 65536)
        if not b:
            break
        chunks.append(b)
    os.close(r)
    _, status = os.waitpid(pid, 0)
    if os.WIFSIGNALED(status):
        assert os.WTERMSIG(status) == signal.SIGKILL, status
        return True, None
    doc = json.loads(b"".join(chunks) or b"{}")
    if "error" in doc:
        return False, doc["error"] + "\n" + doc.get("tb", "")
    return False, doc


# ----------------------------------------------------------------------------------- comparisons

def load(url):
    import xarray as xr
    return xr.open_zarr(url).load()


def differences(a, b, skip_vars=()) -> list:
    """What differs between two datasets (values bitwise, NaN equal; attributes but the volatile)."""
    out = []
    if dict(a.sizes) != dict(b.sizes):
        out.append(f"sizes {dict(a.sizes)} != {dict(b.sizes)}")
        return out
    for name in sorted(set(a.variables) | set(b.variables)):
        if name in skip_vars:
            continue
        if name not in a.variables or name not in b.variables:
            out.append(f"variable {name} only in one")
            continue
        x, y = np.asarray(a[name].values), np.asarray(b[name].values)
        if x.dtype.kind in "OTU" or y.dtype.kind in "OTU":
            same = [str(v) for v in x.ravel()] == [str(v) for v in y.ravel()]
        else:
            same = np.array_equal(x, y, equal_nan=True)
        if not same:
            out.append(f"{name} differs")
    for k in sorted(set(a.attrs) | set(b.attrs)):
        if k not in VOLATILE and a.attrs.get(k) != b.attrs.get(k):
            out.append(f"attribute {k} differs")
    return out


# ------------------------------------------------------------------------------------- protocols

def _store_protocol(kind, tmp):
    """Store level (no runner): create with friction curves, or extend one growing them."""
    from services import store as st
    from sweeps import parse_spec
    from test_store import _results
    spec, bigger = parse_spec(STORE_SPEC, "s.toml"), parse_spec(STORE_BIGGER, "b.toml")
    cases = spec.cases()
    n0 = len(cases)
    from kernels.params import case_key
    new = [c for c in bigger.cases() if case_key(c) not in {case_key(k) for k in cases}]
    fr0 = ([Curve(0.3, 5)], np.zeros(n0, int))
    fr1 = ([Curve(0.3, 5), Curve(0.6, 7)], np.r_[np.zeros(n0, int), np.ones(len(new), int)])
    template = str(tmp / "template.zarr")
    if kind == "create":
        os.makedirs(template)  # the runner's lock folder exists before the creation

        def action(url):
            return lambda: st.create(url, cases, spec, friction=fr0)
    else:
        st.create(template, cases, spec, friction=fr0)
        for s in st.chunk_slices(n0, spec.chunk):
            st.write_chunk(template, s, _results(np.arange(s.start, s.stop), 7))

        def action(url):
            return lambda: st.extend(url, bigger.cases(), bigger, friction=fr1)
    return template, action, action


def _sweep_protocol(kind, tmp):
    """Sweep level: ``squeal sweep`` (creation, friction curves, chunk writes, commit) with known
    kernels and friction curves, or its ``--extend`` to more friction values."""
    small, big = tmp / "s.toml", tmp / "b.toml"
    small.write_text(SWEEP_SPEC)
    big.write_text(SWEEP_BIGGER)
    template = str(tmp / "template.zarr")

    def cli_run(url, spec_path, *extra):
        def go():
            _fake_sweep_kernels()
            from services import cli
            rc = cli.main(["sweep", str(spec_path), "--store", url, "--quiet", *extra])
            assert rc == 0, rc
            return rc
        return go
    if kind == "sweep-extend":
        killed, res = in_child(cli_run(template, small))
        assert not killed and isinstance(res, dict), res
        return template, (lambda url: cli_run(url, big, "--extend")), (lambda url: cli_run(url, big, "--extend"))
    return template, (lambda url: cli_run(url, small)), (lambda url: cli_run(url, small))


def _fake_sweep_kernels():
    """In the child: known kernel results and friction curves; no Green's functions computed."""
    import kernels
    import kernels.batch.simulate as kb
    from services import runner
    from test_runner import _fake_kernel
    kernels.simulate_batch = kb.simulate_batch = _fake_kernel()
    runner.task_friction_curve = fake_curve
    runner._prepare_dynamics = lambda *a, **k: None


_STATE = {}


def run(kind: str, every: int = 1, workers: int | None = None) -> dict:
    """The kill-point matrix of protocol ``kind``: kill at write 1, 1 + every, ..., and at the last; the
    points run in parallel in forked worker processes (each point's kill, check and rerun in one)."""
    import multiprocessing as mp

    import dask
    dask.config.set(scheduler="synchronous")
    from services import store as st
    tmp = Path(tempfile.mkdtemp(prefix=f"kill-{kind}-"))
    try:
        if kind in ("create", "extend"):
            template, action, rerun = _store_protocol(kind, tmp)
        else:
            template, action, rerun = _sweep_protocol(kind, tmp)
        ref = str(tmp / "ref.zarr")
        _copy(template, ref)
        killed, res = in_child(action(ref))
        assert not killed and isinstance(res, dict), res
        writes = res["writes"]
        before = load(template) if os.path.exists(template) and st.state(template) == "committed" else None
        _STATE.update(kind=kind, tmp=tmp, template=template, action=action, rerun=rerun, want=load(ref),
                      before=before)
        ns = sorted(set(range(1, writes + 1, every)) | {writes})
        n_workers = workers or min(4, os.cpu_count() or 1)
        with mp.get_context("fork").Pool(n_workers) as pool:
            points = pool.map(_point, ns, chunksize=1)
        return {"writes": writes, "points": points}
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _point(n: int) -> dict:
    """One kill point: kill before write ``n``, check what readers see, rerun, compare with the reference."""
    from services import store as st
    kind, tmp, template = _STATE["kind"], _STATE["tmp"], _STATE["template"]
    want, before = _STATE["want"], _STATE["before"]
    url = str(tmp / f"k{n}.zarr")
    _copy(template, url)
    problems = []
    try:
        killed, res = in_child(_STATE["action"](url), n)
        if not killed:
            problems.append(f"not killed: {res}")
        problems += _after_kill(url, before, kind)
        killed, res = in_child(_STATE["rerun"](url))
        if killed or not isinstance(res, dict):
            problems.append(f"rerun failed: {res}")
        else:
            got = load(url)
            skip = ("written_at",) if kind.startswith("sweep") else ()
            problems += differences(got, want, skip)
            problems += [f"verify after the rerun: {d}" for d in st.verify(url).damage]
            if kind.startswith("sweep"):
                problems += _sweep_checks(got, url, before)
    except Exception as e:  # noqa: BLE001
        problems.append(f"{type(e).__name__}: {e}")
    finally:
        shutil.rmtree(url, ignore_errors=True)
    return {"n": n, "problems": problems}


def _copy(template, url) -> None:
    """A fresh copy of the store the protocol starts from (none for a fresh sweep)."""
    if os.path.exists(template):
        shutil.copytree(template, url)


def _after_kill(url, before, kind) -> list:
    """Right after the kill: the old dataset for every reader (or an incomplete store), no damage."""
    from services import store as st
    out = []
    try:
        s = st.state(url)
    except Exception as e:  # noqa: BLE001
        return [f"state: {type(e).__name__}: {e}"]
    if s == "committed":
        import xarray as xr
        try:  # what a colleague with xarray alone gets (the metadata: sizes, variables)
            got = xr.open_zarr(url)
        except Exception as e:  # noqa: BLE001
            return [f"after the kill, xr.open_zarr: {type(e).__name__}: {e}"]
        if before is not None and kind in ("extend", "sweep-extend"):
            n0 = before.sizes["case"]
            if dict(got.sizes) == dict(before.sizes) and set(got.variables) == set(before.variables):
                if not np.array_equal(got.status.values, before.status.values):
                    out.append("after the kill: status changed")
            elif kind == "sweep-extend" and dict(got.sizes) == dict(_STATE["want"].sizes):
                # killed after the extension's commit, while its new cases ran: the old ones untouched
                if not (np.array_equal(got.status.values[:n0], before.status.values)
                        and np.array_equal(got.written_at.values[:n0], before.written_at.values)):
                    out.append("after the kill: the cases finished before the extension changed")
            else:
                out.append(f"after the kill: sizes {dict(got.sizes)}, before {dict(before.sizes)}")
        out += [f"verify after the kill: {d}" for d in st.verify(url).damage]
    elif before is not None:
        out.append(f"after the kill the store is {s}")
    return out


def _sweep_checks(ds, url, before) -> list:
    """Every case once and done; the cases finished before an extension kept as they were."""
    from services import store as st
    out = []
    keys = [str(k) for k in ds.case_key.values]
    if len(set(keys)) != len(keys):
        out.append("a case stored twice")
    if not (ds.status.values == st.DONE).all():
        out.append(f"not all done: {ds.status.values.tolist()}")
    if before is not None:
        n0 = before.sizes["case"]
        if not np.array_equal(ds.written_at.values[:n0], before.written_at.values):
            out.append("cases finished before the extension were recomputed")
    return out


if __name__ == "__main__":
    print("KILLPOINTS " + json.dumps(run(sys.argv[1], int(sys.argv[2]) if len(sys.argv) > 2 else 1)))
