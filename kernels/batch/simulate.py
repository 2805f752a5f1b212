"""Batch simulation: many cases at once, the production path of every sweep.

``simulate_batch`` groups the cases by dynamics (speed, dx, contact position, rail model: one set of
Green's functions per group) and by friction curve, packs per-case parameters into arrays and runs one
Taichi kernel over all cases (SPOINT, transient FASTSIM); CONTACT and steady FASTSIM run case by case
through the numpy reference :func:`kernels.squeal.simulate.simulate`. Every path returns the same metrics.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence

import numpy as np

from ..dynamics.case import Dynamics, case_dynamics
from ..squeal.metrics import METRIC_NAMES, N_WINDOW, window_metrics
from ..params import MODELS, Case
from ..errors import ContactSolveError

#: models run by a Taichi kernel; the others go case by case through the numpy reference
TAICHI_MODELS = ("spoint", "fastsim")


def _as_cases(cases) -> list[Case]:
    cases = list(cases)
    if not cases:
        raise ValueError("cases is empty: simulate_batch needs at least one Case")
    for i, c in enumerate(cases):
        if not isinstance(c, Case):
            raise ValueError(f"cases[{i}] = {c!r} is not allowed: must be a kernels.Case")
    return cases


def _empty_result(n: int, tail: int) -> dict:
    out = {name: np.full(n, np.nan) for name in METRIC_NAMES}
    out["squeal"] = np.zeros(n, bool)
    out["loss_of_contact"] = np.zeros(n, np.int32)
    out["status"] = np.full(n, 2, np.int8)
    out["reason"] = np.array([""] * n, dtype=object)
    if tail:
        out["F2_tail"] = np.full((n, tail), np.nan)
        out["F3_tail"] = np.full((n, tail), np.nan)
    return out


def _store(out: dict, i: int, metrics: dict):
    for name in METRIC_NAMES:
        out[name][i] = metrics[name]
    out["status"][i] = 1
    out["reason"][i] = ""


def simulate_batch(cases: Sequence[Case], model: str = "spoint", *, threads: int | None = None,
                   tail: int = 0, n_window: int = N_WINDOW, histories: Sequence[int] = (),
                   dynamics: Dynamics | Callable[[Case], Dynamics] | None = None,
                   friction=None) -> dict:
    """Simulate many independent cases with one contact model and return their metrics.

    Parameters
    ----------
    cases : sequence of Case
        Cases may differ in mu, gx, gy, speed, preload, contact_offset ... ; their ``model`` field is
        ignored in favour of ``model``.
    model : str
        One of ``kernels.MODELS``.
    threads : int, optional
        CPU threads of the Taichi kernel (first call in a process fixes it).
    tail : int
        If > 0, also return the last ``tail`` samples of F2 and F3 per case (``F2_tail``, ``F3_tail``).
    n_window : int
        Analysis window of the metrics, samples (paper: 1000).
    histories : sequence of int
        Indices of cases whose full force histories to return (``histories`` key: dict index -> (n, 5)
        array of F1, F2, F3, s1, s2).
    dynamics : Dynamics or callable, optional
        Green's functions for all cases, or a function case -> Dynamics; default
        :func:`kernels.dynamics.case.case_dynamics`.
    friction : FrictionCurve or callable, optional
        SPOINT friction curve for all cases, or a function case -> curve; default the CONTACT-derived
        curve of each case.

    Returns
    -------
    dict
        Arrays over cases: every metric of ``kernels.squeal.metrics.METRICS``, ``status`` (int8: 1 done,
        2 failed), ``reason`` (str, '' when done), ``kernel_seconds`` (float, whole call), optional tails.
    """
    cases = _as_cases(cases)
    if model not in MODELS:
        raise ValueError(f"model = {model!r} is not allowed: must be one of {list(MODELS)}")
    tail = int(tail)
    if tail < 0:
        raise ValueError(f"tail = {tail!r} is not allowed: must be >= 0")
    cases = [c if c.model == model else c.replace(model=model) for c in cases]
    for i, c in enumerate(cases):
        if c.n_steps < max(n_window, tail):
            raise ValueError(f"cases[{i}].duration = {c.duration:g} s gives {c.n_steps} steps, fewer than "
                             f"the analysis window {max(n_window, tail)}: raise duration")
    hist_ids = sorted({int(h) for h in histories})
    for h in hist_ids:
        if not 0 <= h < len(cases):
            raise ValueError(f"histories contains {h}: must index cases (0..{len(cases) - 1})")
    dyn_of = (lambda c: dynamics) if isinstance(dynamics, Dynamics) else (dynamics or case_dynamics)
    t0 = time.perf_counter()
    if model in TAICHI_MODELS:
        out = _run_taichi(cases, model, threads, tail, n_window, hist_ids, dyn_of, friction)
    else:
        out = _run_reference(cases, tail, n_window, hist_ids, dyn_of, friction)
    out["kernel_seconds"] = time.perf_counter() - t0
    return out


def _run_reference(cases, tail, n_window, hist_ids, dyn_of, friction) -> dict:
    from ..squeal.simulate import simulate

    out = _empty_result(len(cases), tail)
    out["histories"] = {}
    for i, c in enumerate(cases):
        fr = friction(c) if callable(friction) and not hasattr(friction, "value") else friction
        try:
            th = simulate(c, dynamics=dyn_of(c), friction=fr)
        except ContactSolveError as exc:
            out["reason"][i] = str(exc)
            continue
        _store(out, i, th.metrics(n_window))
        if tail:
            out["F2_tail"][i] = th.F2[-tail:]
            out["F3_tail"][i] = th.F3[-tail:]
        if i in hist_ids:
            out["histories"][i] = np.column_stack([th.F1, th.F2, th.F3, th.s1, th.s2])
    return out


def _pack_dynamics(cases, dyn_of):
    """Dynamics groups (one ExponentialGreen of wheel + rail each) and the padded term arrays."""
    dyn_list, dyn_index, group = [], {}, np.empty(len(cases), np.int32)
    for i, c in enumerate(cases):
        d = dyn_of(c)
        d.check_case(c)
        if id(d) not in dyn_index:
            dyn_index[id(d)] = len(dyn_list)
            dyn_list.append(d)
        group[i] = dyn_index[id(d)]
    from .common import TERM_COLUMNS

    totals = [d.total for d in dyn_list]
    P = max(1, max(g.n_terms for g in totals))
    n_terms = np.array([g.n_terms for g in totals], np.int32)
    # flat rows (one per group) keep the kernel's inner loop to unit-stride loads
    terms = np.zeros((len(totals), TERM_COLUMNS * P))
    for gi, g in enumerate(totals):
        zR = (g.z[:, None, None] * g.R).reshape(g.n_terms, 4)  # the history at step k uses z R q_{k-1}
        block = np.zeros((g.n_terms, TERM_COLUMNS))
        block[:, 0], block[:, 1] = g.z.real, g.z.imag
        block[:, 2::2], block[:, 3::2] = zR.real, zR.imag
        terms[gi, :block.size] = block.ravel()
    return dyn_list, group, (n_terms, terms), P


def _spoint_inputs(cases, dyn_list, group, friction):
    from .spoint import NPRM
    from ..contact.global_friction import check_friction, friction_curve_for
    from ..squeal.simulate import spoint_constants

    n = len(cases)
    cur_list, cur_index, curve = [], {}, np.empty(n, np.int32)
    for i, c in enumerate(cases):
        if friction is None:
            fr = friction_curve_for(c)
        elif hasattr(friction, "value"):
            fr = friction
        else:
            fr = friction(c)
        check_friction(c, fr)
        if id(fr) not in cur_index:
            cur_index[id(fr)] = len(cur_list)
            cur_list.append(fr)
        curve[i] = cur_index[id(fr)]
    tables = [fr.pchip_table() for fr in cur_list]
    M = max(len(t[0]) for t in tables)
    cs, cm, cd = (np.zeros((len(tables), M)) for _ in range(3))
    cn = np.array([len(t[0]) for t in tables], np.int32)
    for k, (s, mu, d) in enumerate(tables):
        cs[k, :len(s)], cm[k, :len(s)], cd[k, :len(s)] = s, mu, d
    prm = np.zeros((n, NPRM))
    for i, c in enumerate(cases):
        fr = cur_list[curve[i]]
        k = spoint_constants(c, dyn_list[group[i]], fr)
        prm[i] = [k.V, k.dt, k.gamma[0], k.gamma[1], k.K, k.N0, k.delta0, k.C_H, *k.F_static,
                  k.g0[0, 0], k.g0[0, 1], k.g0[1, 0], k.g0[1, 1], fr.mu_max, c.seed_force]
    return prm, curve, (cs, cm, cd, cn)


def _fastsim_inputs(cases):
    from .fastsim import NPRM
    from ..squeal.multipoint import FASTSIM_NY, fastsim_grid

    n = len(cases)
    prm = np.zeros((n, NPRM))
    grid_n = np.zeros((n, 2), np.int32)
    for i, c in enumerate(cases):
        hz, coeffs, xmax, ymax, nx = fastsim_grid(c)
        m = c.material
        prm[i] = [c.speed, c.dt, c.gx, c.gy, c.gw, c.mu, c.preload, hz.delta, hz.C_H, hz.a, hz.b, m.G,
                  *coeffs, xmax, ymax, c.seed_force, c.dx]
        grid_n[i] = nx, FASTSIM_NY
    return prm, grid_n


def _run_taichi(cases, model, threads, tail, n_window, hist_ids, dyn_of, friction) -> dict:
    from .runtime import ensure_taichi

    n = len(cases)
    dyn_list, group, dyn_arrays, P = _pack_dynamics(cases, dyn_of)
    n_steps = np.array([c.n_steps for c in cases], np.int32)
    n_tail = max(tail, n_window)
    hist_index = np.full(n, -1, np.int32)
    for j, h in enumerate(hist_ids):
        hist_index[h] = j
    hist = np.zeros((max(1, len(hist_ids)), int(n_steps.max()) if hist_ids else 1, 5))
    tail_buf = np.zeros((n, n_tail, 7))
    q = np.zeros((n, 4 * P))
    n_open = np.zeros(n, np.int32)
    status = np.zeros(n, np.int32)
    fail_step = np.full(n, -1, np.int32)
    outputs = (tail_buf, hist_index, hist, n_open, status, fail_step)

    if model == "spoint":
        prm, curve, tables = _spoint_inputs(cases, dyn_list, group, friction)
        ensure_taichi(threads)
        from .spoint import spoint_batch
        spoint_batch(n_steps, prm, group, curve, *dyn_arrays, *tables, q, *outputs)
        why = "SPOINT Newton iteration did not converge"
    else:
        prm, grid_n = _fastsim_inputs(cases)
        u = np.zeros((n, int(grid_n[:, 0].max()), int(grid_n[:, 1].max()), 2))
        ensure_taichi(threads)
        from .fastsim import fastsim_batch
        fastsim_batch(n_steps, prm, grid_n, group, *dyn_arrays, q, u, *outputs)
        why = "FASTSIM: the normal load grew the contact beyond its grid"

    out = _empty_result(n, tail)
    for i, c in enumerate(cases):
        if status[i] != 1:
            out["reason"][i] = f"{why} at step {fail_step[i]} (t = {fail_step[i] * c.dt:.6g} s)"
            continue
        tb = tail_buf[i]
        _store(out, i, window_metrics(tb[:, 1], tb[:, 2], c.dt, tb[:, 5], tb[:, 6], int(n_open[i]), n_window))
        if tail:
            out["F2_tail"][i] = tb[-tail:, 1]
            out["F3_tail"][i] = tb[-tail:, 2]
    out["histories"] = {h: hist[j, :n_steps[h]].copy() for j, h in enumerate(hist_ids) if status[h] == 1}
    return out
