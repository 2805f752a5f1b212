"""Batch simulation: many cases at once, the production path of every sweep.

``simulate_batch`` resolves each case's dynamics (one set of Green's functions per group of cases that
share them) and, for models that use one, its friction curve, then hands all cases of a model with a
Taichi batch kernel (:data:`kernels.registry.CONTACT_MODELS` ``batch``) to that kernel's runner in one
call; the other models (CONTACT, steady FASTSIM) run case by case through the numpy reference
:func:`kernels.squeal.simulate.simulate`. Every path returns the same metrics, computed here.

A batch runner is ``run_batch(cases, dynamics, friction, n_tail, hist_ids, threads, n_window=None,
sound=True) -> BatchRun`` (``dynamics``/``friction``: one entry per case; a model with a calibration also
gets ``calibrations=``, one per case; ``sound``: accumulate the wheel's modal velocities and powers over
the last ``n_window`` steps, :mod:`kernels.squeal.wheel_power`), see :class:`BatchRun`.
"""

from __future__ import annotations

import functools
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

from ..contact.global_friction import check_friction, friction_curve_for
from ..dynamics.case import Dynamics, case_dynamics
from .._validate import warn_expensive
from ..errors import SolveError
from ..params import Case
from ..registry import CONTACT_MODELS, load
from .runtime import taichi_config
from ..sound.radiation import default_radiation
from ..squeal.metrics import (METRIC_NAMES, N_WINDOW, SQUEAL_LEVEL_DB, SQUEAL_TONALITY_DB, case_radiation,
                              rail_metrics_many, sound_metrics_many, state_metrics_many, window_metrics_many)
from ..squeal.state import envelope_level_db, envelope_windows

#: models run by a Taichi kernel; the others go case by case through the numpy reference
TAICHI_MODELS = tuple(name for name, m in CONTACT_MODELS.items() if m.batch)
#: columns of a batch run's per-step records (``BatchRun.tail``)
TAIL_COLUMNS = ("F1", "F2", "F3", "s1", "s2", "full_slip", "open")
#: columns of a kept full history (``BatchRun.histories``, ``simulate_batch(...)["histories"]``)
HISTORY_COLUMNS = TAIL_COLUMNS[:5]


@dataclass
class BatchRun:
    """What a batch runner returns, per case (``n`` cases).

    Attributes
    ----------
    status : (n,) int
        1 done, 2 failed.
    reason : list of str
        Why a case failed ('' when done).
    tail : (n, n_tail, 7) float
        The last ``n_tail`` steps of :data:`TAIL_COLUMNS` (N, m/s, flags as 0/1).
    n_open : (n,) int
        Contact openings over the whole run.
    histories : dict
        Case index -> (n_steps, 5) array of :data:`HISTORY_COLUMNS`, for the done cases asked for.
    modal_velocity_ms : (n, n_modes) float, optional
        Mean square modal velocity of each wheel mode over the window, kg m^2/s^2 (NaN: failed, or a
        wheel without modal data); None when the run did not accumulate it (``sound=False``).
    P_wheel, P_wheel_damping : (n,) float, optional
        Mean power the contact feeds into the wheel and mean power of its modal damping, W.
    state, k_decided, stop : (n,) int, optional
        The state reached (:mod:`kernels.squeal.state`), the step it was decided at (-1: never) and the step
        the run stopped at (its length).
    envelope, envelope_frequency : (n, n_env) float, optional
        ln rms (ln N) and frequency (rad/s) of F2 per envelope window (NaN beyond the run).
    envelope_steps : (n,) int, optional
        Steps per envelope window.
    """

    status: np.ndarray
    reason: list
    tail: np.ndarray
    n_open: np.ndarray
    histories: dict
    modal_velocity_ms: np.ndarray | None = None
    P_wheel: np.ndarray | None = None
    P_wheel_damping: np.ndarray | None = None
    state: np.ndarray | None = None
    k_decided: np.ndarray | None = None
    stop: np.ndarray | None = None
    envelope: np.ndarray | None = None
    envelope_frequency: np.ndarray | None = None
    envelope_steps: np.ndarray | None = None


def _as_cases(cases) -> list[Case]:
    cases = list(cases)
    if not cases:
        raise ValueError("cases is empty: simulate_batch needs at least one Case")
    for i, c in enumerate(cases):
        if not isinstance(c, Case):
            raise ValueError(f"cases[{i}] = {c!r} is not allowed: must be a kernels.Case")
    return cases


def _empty_result(n: int, tail: int, cases=()) -> dict:
    out = {name: np.full(n, np.nan) for name in METRIC_NAMES}
    # the F2 envelope per window (dB re 1 N), as wide as the longest cap of ``cases`` holds; NaN after a stop
    out["F2_envelope"] = np.full((n, max([envelope_windows(c.n_steps, c.dt) for c in cases], default=0)), np.nan)
    out["squeal"] = np.zeros(n, bool)
    out["loss_of_contact"] = np.zeros(n, np.int32)
    out["modal_velocity_ms"] = np.full((n, 0), np.nan)
    out["sound_power_mode"] = np.full((n, 0), np.nan)
    out["status"] = np.full(n, 2, np.int8)
    out["reason"] = np.array([""] * n, dtype=object)
    if tail:
        out["F2_tail"] = np.full((n, tail), np.nan)
        out["F3_tail"] = np.full((n, tail), np.nan)
    return out


def _store(out: dict, i: int, metrics: dict):
    for name in METRIC_NAMES:
        out[name][i] = metrics[name]
    if "sound_power_mode" in metrics:
        _modal_array(out, i, metrics["sound_power_mode"], "sound_power_mode")
    out["status"][i] = 1
    out["reason"][i] = ""


def _modal_array(out: dict, i: int, ms: np.ndarray, name: str = "modal_velocity_ms"):
    """Case ``i``'s per-mode values into ``out[name]``, widened to the most modes seen."""
    a = out[name]
    if len(ms) > a.shape[1]:
        a = np.pad(a, ((0, 0), (0, len(ms) - a.shape[1])), constant_values=np.nan)
        out[name] = a
    a[i, :len(ms)] = ms


def _rail_sound(cases, dyns, run, n_window, done) -> dict:
    """The rail's sound metrics of the ``done`` cases (indices), name -> array over them, one call per rail
    Green's function (the cases sharing a dynamics share it)."""
    groups = {}
    for j, i in enumerate(done):
        groups.setdefault((id(dyns[i].rail), cases[i].dynamics_key), []).append(j)
    out = {}
    for js in groups.values():
        i0 = done[js[0]]
        m = rail_metrics_many(cases[i0], dyns[i0].rail, run.tail[_rows(done[js]), -n_window:, 1:3])
        for k, v in m.items():
            out.setdefault(k, np.full(len(done), np.nan))[js] = v
    return out


def _rows(idx):
    """``idx`` (increasing case indices) as a slice where they are consecutive, so that the rows of the run's
    arrays are read as a view, not copied (every case done: every piece; issue 32)."""
    idx = np.asarray(idx)
    if len(idx) and idx[-1] - idx[0] == len(idx) - 1:
        return slice(int(idx[0]), int(idx[-1]) + 1)
    return idx


def _per_friction_key(of_case: Callable) -> Callable:
    """``of_case`` called once per :attr:`kernels.params.Case.friction_key` (for the functions of that key
    only: the default friction curve and calibration), not once per case."""
    memo = {}

    def of(case):
        key = case.friction_key
        if key not in memo:
            memo[key] = of_case(case)
        return memo[key]
    return of


def _friction_of(friction) -> Callable:
    if friction is None:
        return _per_friction_key(friction_curve_for)
    if hasattr(friction, "value"):  # one curve for all cases
        return lambda c: friction
    return friction


def simulate_batch(cases: Sequence[Case], model: str = "spoint", *, threads: int | None = None,
                   tail: int = 0, n_window: int = N_WINDOW, histories: Sequence[int] = (),
                   dynamics: Dynamics | Callable[[Case], Dynamics] | None = None,
                   friction=None, calibration=None, squeal_level_db: float = SQUEAL_LEVEL_DB,
                   squeal_tonality_db: float = SQUEAL_TONALITY_DB) -> dict:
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
        Friction curve for all cases, or a function case -> curve (for the models that use one);
        default the CONTACT-derived curve of each case (:func:`kernels.contact.global_friction.friction_curve_for`).
    calibration : object or callable, optional
        For a model with a per-contact calibration (SPOINT-T): one for all cases, or a function
        case -> calibration; default each case's own (derived from CONTACT, cached).
    squeal_level_db, squeal_tonality_db : float
        Squeal verdict thresholds (:func:`kernels.squeal.metrics.window_metrics`).

    Returns
    -------
    dict
        Arrays over cases: every metric of ``kernels.squeal.metrics.METRICS``, ``status`` (int8: 1 done,
        2 failed), ``reason`` (str, '' when done), ``kernel_seconds`` (float, whole call), optional tails,
        ``modal_velocity_ms`` (n_cases, n_modes) kg m^2/s^2, the wheel's mean square modal velocities
        over the window (:mod:`kernels.squeal.wheel_power`; NaN for failed cases; n_modes = 0 when no
        case's wheel has modal data), and ``sound_power_mode`` (n_cases, n_modes) W, the sound power each
        wheel mode radiates (:func:`kernels.squeal.metrics.sound_metrics`), and ``F2_envelope`` (n_cases,
        n_windows) dB re 1 N, the level of every complete envelope window of the run
        (:func:`kernels.squeal.state.envelope_level_db`; n_windows = the most a case's cap holds,
        :func:`kernels.squeal.state.envelope_windows`; NaN after a case stopped and for failed cases).
    """
    cases = _as_cases(cases)
    if model not in CONTACT_MODELS:
        raise ValueError(f"model = {model!r} is not allowed: must be one of {list(CONTACT_MODELS)}")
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
    entry = CONTACT_MODELS[model]
    fr_of = _friction_of(friction) if entry.friction_curve else (lambda c: None)
    cal_of = (None if not entry.calibration else calibration if callable(calibration)
              else (lambda c: calibration) if calibration is not None else _per_friction_key(load(entry.calibration)))
    thresholds = dict(level_db=squeal_level_db, tonality_db=squeal_tonality_db)
    if not entry.batch:  # minutes per case in numpy: say so before the first step
        warn_expensive(cases, model)
    t0 = time.perf_counter()
    if entry.batch:
        out = _run_batch(load(entry.batch), cases, threads, tail, n_window, hist_ids, dyn_of, fr_of, cal_of,
                         thresholds)
    else:
        out = _run_reference(cases, tail, n_window, hist_ids, dyn_of, fr_of, cal_of, thresholds)
    out["kernel_seconds"] = time.perf_counter() - t0
    return out


def _run_reference(cases, tail, n_window, hist_ids, dyn_of, fr_of, cal_of, thresholds) -> dict:
    from ..squeal.simulate import simulate

    out = _empty_result(len(cases), tail, cases)
    out["histories"] = {}
    for i, c in enumerate(cases):
        try:
            th = simulate(c, dynamics=dyn_of(c), friction=fr_of(c), calibration=cal_of(c) if cal_of else None,
                          n_window=n_window)
        except SolveError as exc:
            out["reason"][i] = str(exc)
            continue
        _store(out, i, th.metrics(n_window, **thresholds))
        _modal_array(out, i, th.modal_velocity_ms)
        out["F2_envelope"][i, :len(th.envelope)] = envelope_level_db(th.envelope)
        if tail:
            out["F2_tail"][i] = th.F2[-tail:]
            out["F3_tail"][i] = th.F3[-tail:]
        if i in hist_ids:
            out["histories"][i] = np.column_stack([th.F1, th.F2, th.F3, th.s1, th.s2])
    return out


def _run_batch(runner, cases, threads, tail, n_window, hist_ids, dyn_of, fr_of, cal_of, thresholds) -> dict:
    n = len(cases)
    dyns, frictions, checked = [], [], set()
    for c in cases:  # each check once per distinct (object, case value) pair: they are functions of it
        d = dyn_of(c)
        if ("dt", id(d), c.dt) not in checked:
            d.check_case(c)
            checked.add(("dt", id(d), c.dt))
        dyns.append(d)
        fr = fr_of(c)
        if fr is not None and ("mu", id(fr), c.mu) not in checked:
            check_friction(c, fr)
            checked.add(("mu", id(fr), c.mu))
        frictions.append(fr)
    kw = {"calibrations": [cal_of(c) for c in cases]} if cal_of else {}
    run = runner(cases, dyns, frictions, max(tail, n_window), hist_ids, threads, n_window=n_window, **kw)
    out = _empty_result(n, tail, cases)
    done = np.flatnonzero(np.asarray(run.status) == 1)
    for i in np.flatnonzero(np.asarray(run.status) != 1):
        out["reason"][i] = run.reason[i]
    out["histories"] = run.histories
    if not len(done):
        return out
    # in pieces on the kernel's threads (numpy and scipy release the GIL in their FFTs and array loops); a
    # few cases alone first, so that what the metrics cache (decay-rate tables ...) is computed once (a
    # whole first piece alone left the other threads idle for its time, issue 32)
    rest = done[METRICS_WARM:]
    pieces = [done[:METRICS_WARM]] + (np.array_split(rest, -(-len(rest) // METRICS_PIECE)) if len(rest) else [])
    of = functools.partial(_metrics_of, cases, dyns, run, n_window, thresholds)
    parts = [of(pieces[0])]
    if len(pieces) > 1:
        with ThreadPoolExecutor((taichi_config() or {}).get("threads", 1)) as pool:
            parts += pool.map(of, pieces[1:])
    metrics = {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
    for name in METRIC_NAMES:
        out[name][done] = metrics[name]
    out["status"][done] = 1
    # per-mode arrays as wide as the most modes a done case has (its finite entries come first)
    ms = run.modal_velocity_ms[done]
    width = int(np.isfinite(ms).sum(axis=1).max(initial=0))
    out["modal_velocity_ms"] = np.full((n, width), np.nan)
    out["modal_velocity_ms"][done] = ms[:, :width]
    power = metrics["sound_power_mode"]
    has = np.isfinite(power).any(axis=1)
    if has.any():
        out["sound_power_mode"] = np.full((n, power.shape[1]), np.nan)
        out["sound_power_mode"][done[has]] = power[has]
    # the kernel writes a window when it completes, so the windows after a case's stop stay NaN
    out["F2_envelope"][done] = envelope_level_db(run.envelope[done, :out["F2_envelope"].shape[1]])
    if tail:
        out["F2_tail"][done] = run.tail[done, -tail:, 1]
        out["F3_tail"][done] = run.tail[done, -tail:, 2]
    return out


#: done cases per piece of the metrics after the kernel (pieces stay in cache and share out over threads), at
#: most
METRICS_PIECE = 128
#: done cases whose metrics run alone before the pieces (they fill the metrics' caches once)
METRICS_WARM = 8


def _metrics_of(cases, dyns, run, n_window, thresholds, idx) -> dict:
    """The metrics of the done cases ``idx`` (indices into ``cases``), name -> array over them, and
    ``sound_power_mode`` (len(idx), n_modes), all cases at once (issue 32: case by case in Python they took
    as long as the kernel)."""
    tb = run.tail[_rows(idx)]
    return (window_metrics_many(tb[:, :, 1], tb[:, :, 2], np.array([cases[i].dt for i in idx]), tb[:, :, 5],
                                tb[:, :, 6], run.n_open[idx], n_window, state=run.state[idx], **thresholds)
            | _state_metrics(cases, run, n_window, idx)
            | {"P_wheel": run.P_wheel[idx], "P_wheel_damping": run.P_wheel_damping[idx]}
            | _wheel_sound(cases, run, idx) | _rail_sound(cases, dyns, run, n_window, idx))


def _wheel_sound(cases, run, idx) -> dict:
    """:func:`kernels.squeal.metrics.sound_metrics_many` of the done cases ``idx``, one call per wheel; a
    case with its own wheel gets its sound from its own radiation data and no ``sound_power_mode`` (NaN:
    the store's per-mode axis is the default wheel's modes)."""
    idx = np.asarray(idx)
    wheels = [cases[i].wheel_identity for i in idx]
    if not any(wheels):
        return sound_metrics_many(run.modal_velocity_ms[idx])
    out = None
    for w in dict.fromkeys(wheels):
        sel = np.array([x == w for x in wheels])
        part = sound_metrics_many(run.modal_velocity_ms[idx[sel]], case_radiation(cases[idx[sel][0]]))
        if w:
            part["sound_power_mode"] = np.full((int(sel.sum()), default_radiation().n_modes), np.nan)
        if out is None:
            out = {k: np.full((len(idx),) + np.shape(a)[1:], np.nan) for k, a in part.items()}
        for k, a in part.items():
            out[k][sel] = a
    return out


def _state_metrics(cases, run, n_window, idx) -> dict:
    """:func:`kernels.squeal.metrics.state_metrics_many` of the done cases ``idx`` from the kernel's envelopes,
    name -> array over them (``state`` as float, as the other metrics)."""
    out = state_metrics_many(run.state[idx], run.k_decided[idx], run.envelope[_rows(idx)],
                             run.envelope_frequency[_rows(idx)], run.envelope_steps[idx],
                             [cases[i].dt for i in idx], run.stop[idx], n_window)
    return {k: np.asarray(v, float) for k, v in out.items()}
