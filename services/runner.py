"""Run a sweep: expand and validate the spec, plan the store, run the kernels, write the results.

Plan. Cases are ordered so that the Taichi-batch models come first and, within a model, cases sharing
dynamics (rail model, dx, speed, contact position: one set of Green's functions) are contiguous; the
store's ``case`` chunks of that order are the units of work. A chunk holding only batch-model cases
(SPOINT, transient FASTSIM) is one ``kernels.simulate_batch`` call per model; a case of a case-by-case
model (CONTACT, steady FASTSIM) is one dask task; the linear pre-screen's cases (``[prescreen]``,
``Case.analysis = "linear"``, placed first) are one dask task per chunk (:func:`run_linear`: the cases of a
Dynamics share it), written by this process like the case-by-case results.

Execution. The SPOINT friction curves are derived first (once per distinct ``Case.friction_key``;
as tasks when there is a cluster) and stored with the metadata, so a partial store is complete but
for results; the kernels are handed these curves (read back from the store on resume) and never
derive them again. Locally, the Taichi chunks run in this process (Taichi's own threads) while the CONTACT
tasks run on a LocalCluster of spawned worker processes, started only when there are such cases; this
process' store writes (creation included) go through one background thread, so I/O overlaps the
kernels. With ``scheduler``, everything runs as tasks on that cluster and a Taichi chunk task writes
its own chunk. Either way each chunk has exactly one writer: the task that owns it, or this process
for chunks holding case-by-case models (their tasks return results, written here as they arrive).

Resume. Only pending cases run (and failed ones with ``retry_failed``); ``status`` is the last thing
written for a chunk, so a kill loses at most the chunks in flight.
"""

from __future__ import annotations

import contextlib
import logging
import os
import sys
import time
import warnings
from collections import defaultdict
from dataclasses import dataclass, field

import numpy as np

from . import store as st
from .progress import PHASE_SECONDS, Progress, first_batch, green_sets_text, phase, set_phase_stream

log = logging.getLogger(__name__)


@dataclass
class RunSummary:
    """What a :func:`run_sweep` call did.

    Attributes
    ----------
    store : str
        URL of the store.
    spec_name : str
    total, done, failed, pending : int
        Cases in the store by status after the run.
    ran : int
        Cases computed by this call.
    timings : dict
        Seconds: ``plan``, ``batch_kernel`` (Taichi chunk kernels, sum),
        ``batch_wall`` (wall time of the Taichi chunks, local runs), ``case_kernel`` (case-by-case
        tasks, summed over workers), ``case_wall`` (first submit to last result of those tasks),
        ``linear_kernel`` (the pre-screen's analyses, summed over workers), ``linear_wall`` (first submit to
        the last pre-screen result),
        ``friction_curves`` (deriving them), ``store_create`` / ``store_open`` (metadata),
        ``write`` (chunk writes, sum; in a background thread), ``io_wait`` (time the run waited for
        that thread), ``wall``.
    """

    store: str
    spec_name: str
    total: int
    done: int
    failed: int
    pending: int
    ran: int
    timings: dict = field(default_factory=dict)


def batch_models() -> tuple:
    """Models that ``kernels.simulate_batch`` runs as one Taichi batch (the rest: case by case)."""
    try:
        from kernels.batch.simulate import TAICHI_MODELS  # noqa: PLC0415
    except ImportError:
        return ("spoint", "fastsim")
    return tuple(TAICHI_MODELS)


#: the work of the linear pre-screen's cases (``Case.analysis = "linear"``): :func:`run_linear`, one dask task
#: per store chunk of them
LINEAR = "linear"


def work_of(case) -> str:
    """How a case runs: :data:`LINEAR` for a linear case, else its contact model (a Taichi batch or one
    case per task)."""
    return LINEAR if case.analysis == "linear" else case.model


def plan(cases) -> list:
    """The store order of ``cases``: the linear pre-screen first (seconds for thousands of cases, so its map
    is there early), then batch models, then by model and shared dynamics.

    The sort is stable, so within a group the spec's grid order is kept.
    """
    batch = batch_models()

    def key(c):
        return (c.analysis != "linear", c.model not in batch, c.model) + c.dynamics_key
    return sorted(cases, key=key)


def _linear_vars():
    from kernels.stability.linear import LINEAR_METRICS  # noqa: PLC0415
    return LINEAR_METRICS


def run_linear(cases, *, tail: int = 0, friction: dict | None = None, calibration: dict | None = None) -> dict:
    """The linear pre-screen of ``cases`` (``Case.analysis = "linear"``, :func:`kernels.stability.linear_batch`:
    one Dynamics per dynamics key), as store-ready arrays like :func:`run_cases`: the linear results
    (:data:`kernels.stability.LINEAR_METRICS`), ``status``, ``reason``, ``runtime`` (each case's own analysis
    seconds). The time-domain metrics, tails and per-mode arrays are left out: they stay NaN in the store (its
    pending value, which :func:`services.store.repair` also writes; no time loop ran: no level, no state, no
    squeal verdict), and leaving them unwritten saves three quarters of a chunk's writes (measured: 0.16 s
    against 0.39 s for 64 cases). A case whose analysis failed is failed with its reason; a case reported done
    with a NaN result is failed too (never a silent NaN). ``friction`` and ``calibration`` map
    ``Case.friction_key`` to what the sweep derived. ``tail`` is accepted for the callers' symmetry."""
    from kernels import friction_curve_for  # noqa: PLC0415
    from kernels.stability import linear_batch  # noqa: PLC0415
    fr = cal = None
    if friction:
        fr = lambda c: friction[c.friction_key] if c.friction_key in friction else friction_curve_for(c)  # noqa: E731
    if calibration:
        from kernels.registry import CONTACT_MODELS, load  # noqa: PLC0415
        cal = lambda c: calibration.get(c.friction_key) or load(CONTACT_MODELS[c.model].calibration)(c)  # noqa: E731
    out = linear_batch(list(cases), friction=fr, calibration=cal)
    status = np.asarray(out["status"], np.int8).copy()
    reason = np.array([str(r) for r in out["reason"]], dtype=object)
    lin = _linear_vars()
    res = {name: np.asarray(out[name], float).copy() for name in lin}
    bad = (status == st.DONE) & np.isnan(np.column_stack([res[m] for m in lin])).any(axis=1)
    for i in np.flatnonzero(bad):
        status[i] = st.FAILED
        reason[i] = f"linear analysis reported done but returned NaN for {', '.join(m for m in lin if np.isnan(res[m][i]))}"
    for name in lin:
        res[name][status != st.DONE] = np.nan
    res["status"], res["reason"] = status, reason
    res["runtime"] = np.asarray(out["seconds"], float)
    return res


def run_cases(cases, model: str, *, threads: int | None = None, tail: int = 0,
              settings: dict | None = None, friction: dict | None = None,
              calibration: dict | None = None) -> dict:
    """``kernels.simulate_batch`` for one model, as store-ready arrays.

    A case whose equations cannot be solved comes back failed with the reason (the kernels' own
    per-case failures, and a :class:`kernels.errors.SolveError` of the whole call marks every case of
    the call failed with its text); a case reported done with a NaN metric is marked failed (never a
    silent NaN). Any other exception is a programming error and propagates. ``settings`` (the spec's
    ``window`` and squeal thresholds) go to the kernel; ``friction`` maps ``Case.friction_key`` to the
    friction curves the sweep derived, so the kernels do not derive them again; ``calibration`` likewise
    its per-contact calibrations (SPOINT-T's tables).
    """
    from kernels.errors import SolveError  # noqa: PLC0415
    from kernels.squeal.metrics import METRICS  # noqa: PLC0415
    settings = settings or {}
    n = len(cases)
    t0 = time.perf_counter()
    kw = {"threads": _threads_here(threads), "tail": tail}
    for name, arg in (("window", "n_window"), ("squeal_level_db", "squeal_level_db"),
                      ("squeal_tonality_db", "squeal_tonality_db")):
        if name in settings:
            kw[arg] = settings[name]
    if friction:
        from kernels import friction_curve_for  # noqa: PLC0415
        # a case whose curve the sweep could not derive tries again, and fails with the SolveError
        kw["friction"] = lambda c: friction[c.friction_key] if c.friction_key in friction \
            else friction_curve_for(c)
    if calibration:
        from kernels.registry import CONTACT_MODELS, load  # noqa: PLC0415
        derive = CONTACT_MODELS[model].calibration
        if derive:
            kw["calibration"] = lambda c: calibration.get(c.friction_key) or load(derive)(c)
    try:
        out = _simulate_batch_fn()(list(cases), model, **kw)
        reason = np.array([str(r) for r in out["reason"]], dtype=object)
        status = np.asarray(out["status"], np.int8).copy()
    except SolveError as e:
        out = {}
        status = np.full(n, st.FAILED, np.int8)
        reason = np.array([f"{type(e).__name__}: {e}"] * n, dtype=object)
    wall = time.perf_counter() - t0
    res = {name: np.asarray(out.get(name, np.full(n, np.nan)), float).copy() for name in METRICS}
    for name in st.TAILS:
        if tail:
            res[name] = np.asarray(out.get(name, np.full((n, tail), np.nan)), float)
    for name in st.ENVELOPES:  # the state monitor's envelope over the whole run (write_chunk pads it to the store)
        res[name] = np.asarray(out.get(name, np.full((n, 0), np.nan)), float).reshape(n, -1).copy()
        res[name][status != st.DONE] = np.nan
    for name in st.MODE_ARRAYS:
        if name in out:  # as wide as the store's wheel_mode (a batch whose cases all failed has none)
            v = np.asarray(out[name], float).reshape(n, -1)
            res[name] = np.full((n, st.n_wheel_modes()), np.nan)
            res[name][:, :v.shape[1]] = v[:, :res[name].shape[1]]
            res[name][status != st.DONE] = np.nan
    res["status"], res["reason"] = status, reason
    res["runtime"] = np.full(n, float(out.get("kernel_seconds", wall)) / n)
    for name in METRICS:  # a failed case has no metrics, whatever the kernel left there
        res[name][status != st.DONE] = np.nan
    bad = (status == st.DONE) & np.isnan(np.column_stack([res[m] for m in METRICS])).any(axis=1)
    for i in np.flatnonzero(bad):
        names = [m for m in METRICS if np.isnan(res[m][i])]
        status[i], reason[i] = st.FAILED, f"kernel reported done but returned NaN for {', '.join(names)}"
    return res


def run_sweep(spec, store: str | None = None, *, scheduler: str | None = None,
              workers: int | None = None, threads: int | None = None, extend: bool = False,
              retry_failed: bool = False, progress=sys.stderr,
              storage_options: dict | None = None, security=None) -> RunSummary:
    """Run (or resume, or extend) a sweep into a store.

    Before any work: the spec is validated, the store path checked (:func:`services.store.check_target`;
    a local path made absolute, so workers elsewhere write the same store) and the store's writer lock
    taken (:mod:`services.lock`: a second writer is refused). On a store that exists, damaged result
    chunks (:func:`services.store.verify`) are set pending and recomputed; an uncommitted store (a
    creation killed before its commit) is created again.

    Parameters
    ----------
    spec : sweeps.Spec or str
        A parsed spec, a shipped spec name or a TOML path.
    store : str, optional
        fsspec URL or path of the store; default ``<spec name>.zarr`` in the working directory.
    scheduler : str, optional
        Address of a running dask scheduler: run every chunk and case there.
    workers : int, optional
        LocalCluster worker processes for the case-by-case models (default: CPU count).
    threads : int, optional
        Taichi threads per process.
    extend : bool
        Allow a store made from a different spec: append the cases it lacks.
    retry_failed : bool
        Run failed cases again.
    progress : file or None
        Where the progress lines go.
    storage_options : dict, optional
        fsspec options of the store URL (e.g. ``{"endpoint_url": ...}`` for S3).
    security : distributed.Security, optional
        TLS credentials for ``scheduler`` (:func:`services.cluster.security`).

    Raises
    ------
    ValueError
        Bad spec, bad store path, or a store that belongs to another spec (without ``extend``) --
        before anything is written; :class:`services.lock.StoreLocked` (a ValueError) when another
        sweep writes the store; :class:`services.store.StoreDamaged` for damage a resume cannot repair.
    """
    from kernels.params import case_key  # noqa: PLC0415
    from sweeps.spec import Spec, load_spec  # noqa: PLC0415

    from . import lock as lk  # noqa: PLC0415
    t_all = time.perf_counter()
    tm = defaultdict(float)
    set_phase_stream(progress)  # the phases' lines (friction curves, Green's functions, compile) go there too
    spec = spec if isinstance(spec, Spec) else load_spec(spec)
    url = st.resolve_url(store or f"{spec.name}.zarr")
    so = storage_options
    st.check_target(url, so)
    from kernels.shipped import check_all  # noqa: PLC0415
    check_all()  # a damaged shipped data file: refused here, before the store is created
    t = time.perf_counter()
    cases = plan(spec.cases())
    tm["plan"] = time.perf_counter() - t

    status = None
    ctx = contextlib.nullcontext(None)
    if scheduler:
        from .cluster import dask_client  # noqa: PLC0415
        ctx = dask_client(scheduler, security=security)
    with lk.writer_lock(url, so) as lock, ctx as client:
        if lock.taken_over:
            _note(f"took over the lock of {url} left by {lk.describe(lock.taken_over)}, which is gone")
        if client is not None:
            _check_workers_see(client, url, so, lock.token)
        writer = _Writer(tm, lock)
        try:
            if st.state(url, so) != "committed":
                n, chunk, store_cases = len(cases), spec.chunk, cases
                status = np.zeros(n, np.int8)
                friction = _friction_curves(cases, client, tm)
                calibrations = _calibrations(cases, {}, client, tm)
                # locally the writer thread creates the store while the first chunk computes
                writer.submit("store_create", st.create, url, cases, spec, friction=friction,
                              calibrations=list(calibrations.values()), storage_options=so)
                if client is not None:
                    writer.drain()  # the tasks write into the store: it must exist first
            else:
                t = time.perf_counter()
                info = st.sweep_info(st.open_dataset(url, so, load=False))
                if info.spec_hash != spec.hash and not extend:
                    raise ValueError(
                        f"{spec.source}: store {url!r} holds sweep {info.spec_name!r} made from a "
                        f"different spec (spec_hash {str(info.spec_hash)[:12]}..., this spec "
                        f"{spec.hash[:12]}...); rerun with --extend to add this spec's new cases to it, or "
                        "choose another --store")
                _repair(url, so, client, tm)
                added = st.upgrade(url, so)
                if added:
                    _note(f"{url}: made by an older curve-squeal; variables {', '.join(added)} added (results: "
                          "NaN for the cases computed before, which are kept as they are; parameters: the "
                          "defaults those cases ran with)")
                ds = st.open_dataset(url, so)
                if info.spec_hash != spec.hash:
                    st.check_extend(ds, spec, url)
                by_key = {case_key(c): c for c in cases}
                keys = st.values(ds, "case_key").tolist()
                store_cases = [by_key.get(k) or st.case_of(ds, i) for i, k in enumerate(keys)]
                friction = (st.friction_curves(ds), np.asarray(ds.friction_curve.values))
                calibrations = {c.key: c for c in st.calibrations(ds)}
                tm["store_open"] = time.perf_counter() - t
                if info.spec_hash != spec.hash:
                    have = set(keys)
                    new = [c for c in cases if case_key(c) not in have]
                    friction = _extend_friction(store_cases, *friction, new, client, tm)
                    calibrations = _calibrations(new, calibrations, client, tm)
                    t = time.perf_counter()
                    st.extend(url, cases, spec, friction=friction, calibrations=list(calibrations.values()),
                              storage_options=so)
                    store_cases = store_cases + new
                    ds = st.open_dataset(url, so)
                    tm["store_open"] += time.perf_counter() - t
                n, chunk = ds.sizes["case"], st.sweep_info(ds).chunk_size
                status = st.case_status(ds).copy()
            todo = st.pending(status, retry_failed=retry_failed)
            prog = Progress(spec.name, n, int(np.count_nonzero(status != st.PENDING)) - (
                int(np.count_nonzero(status == st.FAILED)) if retry_failed else 0), stream=progress,
                t0=t_all, work=[store_cases[i] for i in todo], batch=batch_models(), workers=workers)
            if todo.size:
                # the job keeps ``status`` up to date: no store reads needed at the end
                job = _Job(url, store_cases, threads, spec.settings(), so, prog, tm, writer, status,
                           _curve_map(store_cases, *friction), calibrations)
                units = _units(todo, n, chunk, store_cases)
                _prepare_dynamics([store_cases[i] for i in todo], client, workers, tm)
                if client is not None:
                    job.distributed(client, units, batch_models())
                else:
                    job.local(units, batch_models(), workers)
        finally:
            writer.close()
    prog.close()
    tm["wall"] = time.perf_counter() - t_all
    return RunSummary(store=url, spec_name=spec.name, total=n,
                      done=int(np.count_nonzero(status == st.DONE)),
                      failed=int(np.count_nonzero(status == st.FAILED)),
                      pending=int(np.count_nonzero(status == st.PENDING)), ran=int(todo.size),
                      timings=dict(tm))


# --------------------------------------------------------------------------------------------------
# internals

def task_prepare_rail(case):
    """Dask task: the speed-independent part of the case's rail (the waveguide's waves), into the cache."""
    from kernels.dynamics.case import prepare_rail  # noqa: PLC0415
    t = time.perf_counter()
    prepare_rail(case)
    return time.perf_counter() - t


def task_prepare_dynamics(case):
    """Dask task: the Green's functions of the case's dynamics key, into the cache (seconds taken)."""
    from kernels.dynamics.case import prepare_dynamics  # noqa: PLC0415
    t = time.perf_counter()
    prepare_dynamics(case)
    return time.perf_counter() - t


def _prepare_dynamics(cases, client, workers, tm) -> None:
    """The Green's functions the ``cases`` need that are neither shipped nor cached, computed before the
    cases run: the speed-independent rail parts first (once per rail), then one task per (rail, speed,
    dx, contact position) in parallel -- on the cluster, or on a local one when more than one set is
    missing -- each written to the disk cache the kernels then read. (A remote cluster needs a shared
    ``$CURVE_SQUEAL_CACHE`` folder for the coordinator to read them; otherwise they are computed again
    where first needed.)"""
    from kernels.dynamics.case import dynamics_ready  # noqa: PLC0415
    t0 = time.perf_counter()
    reps = {}
    for c in cases:
        reps.setdefault(c.dynamics_key, c)
    log.info(green_sets_text(reps))
    missing = [c for c in reps.values() if not dynamics_ready(c)]
    if not missing:
        return
    rails = list({(c.rail_model,) + c.dynamics_key[4:6]: c for c in missing}.values())  # position, pad
    log.info("Green's functions: %d of %d set(s) to compute, %d rail(s) first", len(missing), len(reps),
             len(rails))
    ctx = contextlib.nullcontext(client)
    if client is None and len(missing) > 1:
        from .cluster import dask_client  # noqa: PLC0415
        ctx = dask_client(None, min(len(missing), workers or os.cpu_count() or 1))
    par = max(1, min(len(missing), workers or os.cpu_count() or 1))
    waves = [c for c in rails if c.rail_model == "wfe"]  # unless cached: then only the low end
    w_hi = PHASE_SECONDS["wave solutions"][1]
    g_lo, g_hi = PHASE_SECONDS["Green's functions"]
    expect = (len(missing) * g_lo / par, len(waves) * w_hi + len(missing) * g_hi / par)
    with phase(f"Green's functions ({len(missing)} set(s); first the speed-independent wave solutions of "
               f"{len(waves)} waveguide rail(s) unless cached)", expect,
               what="once per rail and (speed, dx, contact position), cached afterwards"), ctx as cl:
        if cl is None:
            for c in rails:
                task_prepare_rail(c)
            for c in missing:
                task_prepare_dynamics(c)
        else:
            for c, s in zip(rails, cl.gather(cl.map(task_prepare_rail, rails, pure=False))):
                log.info("Green's functions: rail %s ready in %.0f s", c.rail_model, s)
            futures = cl.map(task_prepare_dynamics, missing, pure=False)
            from distributed import as_completed  # noqa: PLC0415
            for k, f in enumerate(as_completed(futures), start=1):
                log.info("Green's functions: %d/%d sets ready (%.0f s)", k, len(missing), f.result())
    tm["green_functions"] += time.perf_counter() - t0
    log.info("Green's functions: %d set(s) computed in %.0f s", len(missing), time.perf_counter() - t0)


def _note(text: str) -> None:
    """A line for the operator (not progress: shown with --quiet too)."""
    print(f"note: {text}", file=sys.stderr)


def _repair(url, so, client=None, tm=None) -> None:
    """Verify the store; set the cases of damaged result chunks pending (they are recomputed) and derive
    lost friction curves again. Repeated while it finds more: an array folder removed whole shows its
    lost chunks only once its ``zarr.json`` is restored."""
    seen = None
    for attempt in range(3):
        ver = st.verify(url, so)
        if attempt == 0:
            for line in ver.notes:
                _note(line)
        text = [str(d) for d in ver.damage]
        if not ver.damage or text == seen:
            return
        seen = text
        n = st.repair(url, ver.damage, so)  # refuses damage a resume cannot repair, changing nothing
        rows = sorted({k for d in ver.damage for k in d.curves})
        if rows:
            _rederive_friction(url, so, rows, client, tm if tm is not None else defaultdict(float))
        _note(f"{url}: {n} cases of damaged chunks are recomputed"
              + (f", friction curves {rows} derived again" if rows else "") + ": " + "; ".join(text))


def _rederive_friction(url, so, rows, client, tm) -> None:
    """Derive the friction curves of rows ``rows`` again (from a case using each) and write them back."""
    ds = st.open_dataset(url, so, check=False)
    index = np.asarray(ds["friction_curve"].values)
    reps = [(k, st.case_of(ds, int(np.flatnonzero(index == k)[0]))) for k in rows if np.any(index == k)]
    if not reps:
        return
    curves, got = _friction_curves([c for _, c in reps], client, tm)
    done = [(k, curves[j]) for (k, _), j in zip(reps, got) if j >= 0]
    st.rewrite_friction(url, [k for k, _ in done], [c for _, c in done], so)


def _sees_lock(url, so, token) -> bool:
    """On a worker: whether the store there is the coordinator's (its lock holds the same token)."""
    import json  # noqa: PLC0415
    try:
        fs, root = st.fs_root(url, so)
        return json.loads(fs.cat_file(f"{root}/{st.LOCK_NAME}")).get("token") == token
    except (OSError, ValueError):
        return False


def _check_workers_see(client, url, so, token) -> None:
    """Refuse a store the scheduler's workers cannot reach (another machine's local path ...)."""
    seen = client.run(_sees_lock, url, so, token)
    blind = sorted(w for w, ok in seen.items() if not ok)
    if blind:
        raise ValueError(f"--store {url!r} is not allowed with --scheduler: the dask workers {blind} do not "
                         "see this store there; give a path every worker mounts at the same place, or an "
                         "object-store URL (s3://...)")


def _units(todo, n, chunk, cases):
    """Work per store chunk: [(region, {model: indices})] for the chunks with pending cases."""
    units = []
    for region in st.chunk_slices(n, chunk):
        idx = todo[(todo >= region.start) & (todo < region.stop)]
        if idx.size:
            by_model = defaultdict(list)
            for i in idx:
                by_model[work_of(cases[i])].append(int(i))
            units.append((region, {m: np.array(v) for m, v in by_model.items()}))
    return units


def _threads_here(threads):
    """``threads``, unless Taichi already runs in this process with another count (library use, e.g.
    several sweeps in one Python session): Taichi cannot be re-initialised, so keep its count."""
    if threads is None:
        return None
    from kernels.batch.runtime import taichi_config  # noqa: PLC0415
    cfg = taichi_config()
    if cfg is not None and cfg["threads"] != threads:
        warnings.warn(f"threads={threads} ignored: Taichi already runs with {cfg['threads']} threads in "
                      "this process", RuntimeWarning, stacklevel=3)
        return None
    return threads


def _simulate_batch_fn():
    from kernels import simulate_batch  # noqa: PLC0415  (lazy: keeps `squeal --help` fast)
    return simulate_batch


def task_friction_curve(case):
    """Dask task: the global friction curve of ``case`` as a dict, or the reason it cannot be derived."""
    from kernels import friction_curve_for  # noqa: PLC0415
    from kernels.errors import SolveError  # noqa: PLC0415
    from kernels.params import KMH  # noqa: PLC0415
    t = time.perf_counter()
    try:
        out = friction_curve_for(case).to_dict()
    except SolveError as e:
        return f"{type(e).__name__}: {e}"
    log.info("friction curve mu = %g at %.4g km/h ready in %.1f s", case.mu, case.speed / KMH,
             time.perf_counter() - t)
    return out


def _friction_curves(cases, client, tm):
    """The friction curves of the ``cases`` whose model uses one, and each case's index into them (-1: none).

    Derived once per distinct :attr:`kernels.params.Case.friction_key` -- as tasks on the cluster when
    there is one, else here. A curve whose derivation fails (a :class:`kernels.errors.SolveError`) is left
    out with a warning; its cases then fail in the kernel, with the reason.
    """
    from kernels.contact.friction import FrictionCurve  # noqa: PLC0415
    from kernels.registry import CONTACT_MODELS  # noqa: PLC0415
    t = time.perf_counter()
    keys, first, case_curve = {}, [], np.full(len(cases), -1, np.int32)
    for i, c in enumerate(cases):
        if CONTACT_MODELS[c.model].friction_curve:
            if c.friction_key not in keys:
                keys[c.friction_key] = len(first)
                first.append(i)
            case_curve[i] = keys[c.friction_key]
    reps = [cases[i] for i in first]
    lo, hi = PHASE_SECONDS["friction curve"]
    with phase(f"friction curves ({len(reps)})", (lo * len(reps), hi * len(reps)),
               what=f"CONTACT steady states, {lo:g}-{hi:g} s each unless cached (then well under a second); "
                    "cached afterwards") if reps else contextlib.nullcontext():
        if client is not None:
            results = client.gather(client.map(task_friction_curve, reps, pure=False))
        else:
            results = [task_friction_curve(c) for c in reps]
    curves = []
    for c, r in zip(reps, results):
        if isinstance(r, str):
            print(f"warning: no friction curve for mu={c.mu:g}: {r}", file=sys.stderr)
            curves.append(None)
        else:
            curves.append(FrictionCurve.from_dict(r))
    keep = [j for j, cv in enumerate(curves) if cv is not None]
    remap = np.full(len(curves) + 1, -1, np.int32)  # the extra last entry maps -1 to -1
    remap[keep] = np.arange(len(keep))
    tm["friction_curves"] += time.perf_counter() - t
    if reps:
        log.info("friction curves: %d of %d ready in %.1f s", len(keep), len(reps), time.perf_counter() - t)
    return [curves[j] for j in keep], remap[case_curve]


def _extend_friction(store_cases, curves, case_curve, new, client, tm):
    """The friction curves of the store extended by the cases ``new``: the stored curves keep their
    rows (and the stored cases their indices); only the friction keys no stored case has are derived."""
    from kernels.registry import CONTACT_MODELS  # noqa: PLC0415
    known = {}
    for c, k in zip(store_cases, np.asarray(case_curve)):
        if k >= 0:
            known.setdefault(c.friction_key, int(k))
    need = [c for c in new if CONTACT_MODELS[c.model].friction_curve and c.friction_key not in known]
    derived, index = _friction_curves(need, client, tm)
    for c, k in zip(need, index):
        if k >= 0:
            known.setdefault(c.friction_key, len(curves) + int(k))
    new_index = [known.get(c.friction_key, -1) if CONTACT_MODELS[c.model].friction_curve else -1
                 for c in new]
    return list(curves) + list(derived), np.r_[np.asarray(case_curve, np.int32),
                                               np.asarray(new_index, np.int32)]


def task_calibration(case):
    """Dask task: the per-contact calibration of the case's model as a dict (derived from CONTACT, cached)."""
    from kernels.registry import CONTACT_MODELS, load  # noqa: PLC0415
    return load(CONTACT_MODELS[case.model].calibration)(case).to_dict()


def _calibrations(cases, known: dict, client, tm) -> dict:
    """``known`` (friction_key -> calibration) plus the calibrations the ``cases``' models need and it lacks,
    derived once per :attr:`kernels.params.Case.friction_key` (as tasks on the cluster when there is one)."""
    from kernels.contact.spoint_t import SpointTCalibration  # noqa: PLC0415
    from kernels.registry import CONTACT_MODELS  # noqa: PLC0415
    need = {}
    for c in cases:
        if CONTACT_MODELS[c.model].calibration and c.friction_key not in known:
            need.setdefault(c.friction_key, c)
    if not need:
        return dict(known)
    t = time.perf_counter()
    log.info("calibrations: %d to derive or read from the cache (CONTACT step responses, ~25 s on one "
             "core each when not cached)", len(need))
    reps = list(need.values())
    got = client.gather(client.map(task_calibration, reps, pure=False)) if client is not None \
        else [task_calibration(c) for c in reps]
    out = dict(known)
    for d in got:
        cal = SpointTCalibration.from_dict(d)
        out[cal.key] = cal
    tm["calibrations"] += time.perf_counter() - t
    return out


def _curve_map(cases, curves, case_curve) -> dict:
    """friction_key -> FrictionCurve of the store's cases (what the kernels are handed)."""
    return {cases[i].friction_key: curves[k] for i, k in enumerate(np.asarray(case_curve)) if k >= 0}


def _failed(n, tail, why):
    from kernels.squeal.metrics import METRICS  # noqa: PLC0415
    res = {name: np.full(n, np.nan) for name in list(METRICS) + list(_linear_vars())}
    if tail:
        for name in st.TAILS:
            res[name] = np.full((n, tail), np.nan)
    res["status"] = np.full(n, st.FAILED, np.int8)
    res["reason"] = np.array([why] * n, dtype=object)
    res["runtime"] = np.full(n, np.nan)
    return res


def _concat(parts):
    """Merge {model: (indices, results)} into (indices, results) sorted by index; a variable some parts lack
    (a batch whose cases all failed has no per-mode array; the linear pre-screen has no time-domain metric,
    the time loop no linear result) is NaN for their cases."""
    idx = np.concatenate([p[0] for p in parts])
    order = np.argsort(idx)
    names = list(dict.fromkeys(k for p in parts for k in p[1]))
    like = {k: next(p[1][k] for p in parts if k in p[1]) for k in names}
    # per-case arrays of different widths (envelopes of models with different caps) are NaN-padded to the widest
    width = {k: max(np.shape(p[1][k])[1] for p in parts if k in p[1]) for k in names if np.ndim(like[k]) == 2}

    def part(p, k):
        if k not in p[1]:
            return np.full((len(p[0]),) + ((width[k],) if k in width else np.shape(like[k])[1:]), np.nan)
        v = p[1][k]
        if k in width and v.shape[1] < width[k]:
            v = np.concatenate([v, np.full((len(v), width[k] - v.shape[1]), np.nan)], axis=1)
        return v
    res = {k: np.concatenate([part(p, k) for p in parts])[order] for k in names}
    return idx[order], res


def _worker_threads(threads):
    """``threads``, or in a dask worker without one given, the worker's own thread count: Taichi would take
    every core of the machine in every worker process otherwise (issue 32)."""
    if threads is not None:
        return threads
    try:
        from distributed import get_worker  # noqa: PLC0415
        return int(get_worker().state.nthreads)
    except (ImportError, ValueError, AttributeError):  # not in a worker
        return None


def task_run_cases(cases, model, threads, tail, settings, friction, calibration=None):
    """Dask task: run ``cases`` with ``model`` and return their results (the caller writes them).

    The kernels' warning about a long CONTACT run is silenced: a sweep shows its progress."""
    from kernels._validate import ExpensiveRunWarning  # noqa: PLC0415
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ExpensiveRunWarning)
        return run_cases(cases, model, threads=_worker_threads(threads), tail=tail, settings=settings, friction=friction,
                         calibration=calibration)


def task_run_linear(cases, tail, friction, calibration=None):
    """Dask task: the linear pre-screen of ``cases`` (one store chunk's, :func:`run_linear`); the caller
    writes the results. One BLAS thread per case (kernels.stability.loop), so a worker per core."""
    return run_linear(cases, tail=tail, friction=friction, calibration=calibration)


def task_run_chunk(url, region, jobs, threads, tail, settings, storage_options, friction, calibration=None):
    """Dask task owning one chunk: run its pending cases (``jobs``: [(model, indices, cases)]),
    write them, and return a small summary (statuses, seconds)."""
    parts, kernel_s = [], 0.0
    threads = _worker_threads(threads)
    for model, idx, cases in jobs:
        res = run_cases(cases, model, threads=threads, tail=tail, settings=settings, friction=friction,
                        calibration=calibration)
        kernel_s += float(np.nansum(res["runtime"]))
        parts.append((np.asarray(idx), res))
    idx, res = _concat(parts)
    write_s = st.write_chunk(url, region, res, index=idx, storage_options=storage_options)
    return {"n": int(idx.size), "status": res["status"],
            "failed": int(np.count_nonzero(res["status"] == st.FAILED)),
            "kernel_s": kernel_s, "write_s": write_s}


class _Writer:
    """One background thread for this process' store writes, so I/O overlaps the kernels.

    Writes run in submission order (the store is created before any chunk is written); at most
    ``depth`` are queued, so a kill loses at most that many computed chunks besides those in flight.
    ``timings[name]`` sums the seconds each write took, ``timings["io_wait"]`` the seconds the caller
    waited for the writer.
    """

    def __init__(self, timings, lock=None, depth: int = 2):
        from concurrent.futures import ThreadPoolExecutor  # noqa: PLC0415
        self.tm, self.depth, self.lock = timings, depth, lock
        self.pool = ThreadPoolExecutor(1, thread_name_prefix="store-writer")
        self.queue = []
        self.failed = None  # the first write that raised: later ones are skipped

    def submit(self, name, fn, *args, then=None, **kw):
        if self.lock is not None:
            self.lock.check()  # a lost lease: stop writing
        def timed():
            if self.failed is not None:  # e.g. the store's creation failed: a chunk write would only
                return None              # add a second, misleading error ("not a variable of store")
            t = time.perf_counter()
            try:
                out = fn(*args, **kw)
            except BaseException as e:
                self.failed = e
                raise
            self.tm[name] += time.perf_counter() - t
            if then is not None:
                then()
            return out
        while len(self.queue) >= self.depth:
            self._wait(self.queue.pop(0))
        self.queue.append(self.pool.submit(timed))

    def drain(self):
        """Wait for every queued write; re-raise the first error."""
        while self.queue:
            self._wait(self.queue.pop(0))

    def close(self):
        """Drain, then stop the thread."""
        try:
            self.drain()
        finally:
            self.pool.shutdown(wait=True)

    def _wait(self, f):
        t = time.perf_counter()
        try:
            f.result()
        finally:
            self.tm["io_wait"] += time.perf_counter() - t


class _Job:
    """The execution of one run: shared state of the local and the distributed paths."""

    def __init__(self, url, cases, threads, settings, so, prog, tm, writer, status, curves, calibrations):
        self.url, self.cases, self.threads, self.tail = url, cases, threads, settings["tail"]
        self.settings, self.so, self.prog, self.tm = settings, so, prog, tm
        self.writer, self.status, self.curves, self.calibrations = writer, status, curves, calibrations
        self.t_submit = time.perf_counter()  # set again when the tasks are submitted

    def calibration(self, cases) -> dict:
        """The sweep's calibrations that ``cases`` use (friction_key -> calibration): handed to the kernels."""
        return {c.friction_key: self.calibrations[c.friction_key] for c in cases
                if c.friction_key in self.calibrations}

    def friction(self, cases) -> dict:
        """The sweep's friction curves that ``cases`` use (friction_key -> curve): handed to the kernels."""
        return {c.friction_key: self.curves[c.friction_key] for c in cases if c.friction_key in self.curves}

    def _write(self, region, idx, res):
        self.status[idx] = res["status"]
        failed = int(np.count_nonzero(res["status"] == st.FAILED))
        self.writer.submit("write", st.write_chunk, self.url, region, res, index=idx,
                           storage_options=self.so,
                           then=lambda: self.prog.advance(int(idx.size), failed,
                                                          cases=[self.cases[i] for i in idx],
                                                          runtime=res["runtime"]))

    def _run_batch_here(self, region, models, batch):
        parts = []
        t = time.perf_counter()
        for model, idx in models.items():
            if model in batch:
                cases = [self.cases[i] for i in idx]
                log.debug("chunk %d-%d: %d %s cases", region.start, region.stop - 1, len(cases), model)
                # announced with a heartbeat: a compile holds the GIL
                with first_batch(model, len(cases), {c.dynamics_key for c in cases}):
                    res = run_cases(cases, model, threads=self.threads, tail=self.tail, settings=self.settings,
                                    friction=self.friction(cases), calibration=self.calibration(cases))
                self.tm["batch_kernel"] += float(np.nansum(res["runtime"]))
                parts.append((idx, res))
        self.tm["batch_wall"] += time.perf_counter() - t
        if parts:
            self._write(region, *_concat(parts))

    def _submit_cases(self, client, units, batch, priority=0):
        futures = {}
        for region, models in units:
            for model, idx in models.items():
                if model in batch:
                    continue
                if model == LINEAR:  # the chunk's linear cases: one task, sharing their Dynamics
                    cs = [self.cases[i] for i in idx]
                    f = client.submit(task_run_linear, cs, self.tail, self.friction(cs), self.calibration(cs),
                                      pure=False, priority=priority)
                    futures[f] = (region, np.asarray(idx))
                    continue
                for i in idx:
                    one = [self.cases[i]]
                    f = client.submit(task_run_cases, one, model, 1, self.tail, self.settings,
                                      self.friction(one), self.calibration(one), pure=False, priority=priority)
                    futures[f] = (region, np.array([i]))
        if futures:
            log.info("%d case-by-case and pre-screen tasks submitted (%s): each logs when it finishes", len(futures),
                     ", ".join(sorted({work_of(self.cases[int(i[0])]) for _, i in futures.values()})))
        return futures

    def _collect_case(self, f, region, idx):
        from .cluster import lost_worker_errors  # noqa: PLC0415
        try:
            res = f.result()
        except lost_worker_errors() as e:  # the worker died: the case failed, with the reason
            res = _failed(idx.size, self.tail, f"{type(e).__name__}: {e}")
        from kernels.params import KMH  # noqa: PLC0415
        c = self.cases[int(idx[0])]
        if c.analysis == "linear":
            self.tm["linear_kernel"] += float(np.nansum(res["runtime"]))
            self.tm["linear_wall"] = time.perf_counter() - self.t_submit
            log.info("pre-screen cases %d-%d (%d, linear %s): %d done, %d failed in %.2f s", int(idx[0]),
                     int(idx[-1]), idx.size, c.model, int(np.count_nonzero(res["status"] == st.DONE)),
                     int(np.count_nonzero(res["status"] == st.FAILED)), float(np.nansum(res["runtime"])))
        else:
            self.tm["case_kernel"] += float(np.nansum(res["runtime"]))
            log.info("case %d (%s, mu = %g, gy = %g, %.4g km/h, %d steps) %s in %.1f s", int(idx[0]), c.model,
                     c.mu, c.gy, c.speed / KMH, c.n_steps, st.STATUS_NAMES[int(res["status"][0])],
                     float(res["runtime"][0]))
        self._write(region, idx, res)

    def local(self, units, batch, workers):
        """Taichi chunks here, case-by-case models on a LocalCluster started only if needed."""
        n_cases = sum(i.size for _, m in units for mod, i in m.items() if mod not in batch)
        ctx = contextlib.nullcontext(None)
        if n_cases:
            import os  # noqa: PLC0415
            from .cluster import dask_client  # noqa: PLC0415
            ctx = dask_client(None, workers or min(n_cases, os.cpu_count() or 1))
        with ctx as client:
            t_cases = self.t_submit = time.perf_counter()
            futures = self._submit_cases(client, units, batch) if client else {}
            linear = [f for f, (_, idx) in futures.items() if work_of(self.cases[int(idx[0])]) == LINEAR]
            if linear:  # the pre-screen first, whole: a Taichi compile here would hold its results back
                from distributed import as_completed  # noqa: PLC0415
                for f in as_completed(linear):
                    self._collect_case(f, *futures.pop(f))
            for region, models in units:
                self._run_batch_here(region, models, batch)
                for f in [f for f in futures if f.done()]:
                    self._collect_case(f, *futures.pop(f))
            if futures:
                from distributed import as_completed  # noqa: PLC0415
                for f in as_completed(list(futures)):
                    self._collect_case(f, *futures.pop(f))
                self.tm["case_wall"] += time.perf_counter() - t_cases

    def distributed(self, client, units, batch):
        """Everything as tasks; a chunk with only batch models is written by its own task."""
        from distributed import as_completed  # noqa: PLC0415

        from .cluster import lost_worker_errors  # noqa: PLC0415
        t0 = self.t_submit = time.perf_counter()
        futures = self._submit_cases(client, units, batch, priority=1)
        kinds = dict.fromkeys(futures, "case")
        for region, models in units:
            jobs = [(m, idx, [self.cases[i] for i in idx]) for m, idx in models.items() if m in batch]
            if not jobs:
                continue
            if all(m in batch for m in models):
                cs = [c for j in jobs for c in j[2]]
                f = client.submit(task_run_chunk, self.url, region, jobs, self.threads, self.tail,
                                  self.settings, self.so, self.friction(cs), self.calibration(cs), pure=False)
                futures[f], kinds[f] = (region, np.concatenate([j[1] for j in jobs])), "chunk"
            else:  # shares its chunk with case-by-case models: this process writes it
                for m, idx, cs in jobs:
                    f = client.submit(task_run_cases, cs, m, self.threads, self.tail, self.settings,
                                      self.friction(cs), self.calibration(cs), pure=False)
                    futures[f], kinds[f] = (region, idx), "case"
        for f in as_completed(list(futures)):
            region, idx = futures.pop(f)
            if kinds[f] == "case":
                self._collect_case(f, region, idx)
                continue
            try:
                out = f.result()
            except lost_worker_errors() as e:  # the task's worker died: its chunk is ours to write now
                self._write(region, idx, _failed(idx.size, self.tail, f"{type(e).__name__}: {e}"))
                continue
            self.status[idx] = out["status"]
            self.tm["batch_kernel"] += out["kernel_s"]
            self.tm["write"] += out["write_s"]
            self.prog.advance(out["n"], out["failed"], cases=[self.cases[i] for i in idx],
                              runtime=out["kernel_s"])
        self.tm["case_wall"] += time.perf_counter() - t0

