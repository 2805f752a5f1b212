r"""Result metrics of a squeal time history (paper §4) and their metadata.

Every metric is computed from the analysis window, the last ``n`` samples (paper: n = 1000).

* Lateral force level (paper eq. 4.1):
  :math:`L_{F2} = 20\log_{10}(F_{2,\mathrm{rms}} / 1\,\mathrm{N})`,
  :math:`F_{2,\mathrm{rms}} = \sqrt{\tfrac1n\sum (F_2 - \bar F_2)^2}`.
* Dominant frequency: the largest peak (DC excluded) of the Hann-windowed periodogram of :math:`F_2`
  in the window; resolution one FFT bin, :math:`1/(n\Delta t)`.
* Tonality: that peak over the median of the periodogram, dB.
* Squeal flag: :math:`L_{F2}` above ``SQUEAL_LEVEL_DB`` **and** tonality above ``SQUEAL_TONALITY_DB``,
  i.e. a strong *and* tonal lateral force oscillation (our threshold, documented, not the paper's), in a
  case that does not decay (:mod:`kernels.squeal.state`: a limit cycle, irregular, or still growing at
  the cap; a decaying case is quiet however loud its window).
* State, growth rate and frequency, window start (:func:`state_metrics`): what the run's envelope decided
  (:mod:`kernels.squeal.state`); the window is the ``n`` samples after the decision.
* Stick fraction: steps of the window in which part of the contact adheres (not full slip); slip
  fraction: steps in full slip. Steps with the contact open count in neither.
* Loss-of-contact count: number of contact openings (closed -> open transitions) over the whole run.
"""

from __future__ import annotations

import numpy as np
from scipy import fft, signal

from ..sound.power import SOUND_METRICS, wheel_sound
from .state import DECAYING, STATE_FLAGS, UNDECIDED, growth_many
from ..sound.rail import RAIL_SOUND_METRICS, rail_sound

#: lateral force level above which an oscillation counts as squeal, dB re 1 N (100 N rms)
SQUEAL_LEVEL_DB = 40.0
#: spectral peak over median above which the oscillation counts as tonal, dB
SQUEAL_TONALITY_DB = 20.0
#: default analysis window, samples (paper)
N_WINDOW = 1000

#: stored metrics: name -> (units, long_name)
METRICS = {
    "L_F2": ("dB re 1 N", "lateral contact force level, 20 log10(F2_rms / 1 N)"),
    "dominant_frequency": ("Hz", "frequency of the largest spectral peak of F2"),
    "tonality": ("dB", "largest spectral peak of F2 over the spectrum median"),
    "squeal": ("1", "squeal flag: L_F2 above threshold and tonal"),
    "stick_fraction": ("1", "fraction of window steps with adhesion in part of the contact"),
    "slip_fraction": ("1", "fraction of window steps in full slip"),
    "loss_of_contact": ("1", "number of contact openings over the run"),
    "F2_mean": ("N", "mean lateral contact force on the wheel in the window"),
    "F3_mean": ("N", "mean normal contact force in the window"),
    # kernels.squeal.wheel_power: accumulated in the time loop, not computed from the force tails
    "P_wheel": ("W", "mean power the contact feeds into the wheel in the window"),
    "P_wheel_damping": ("W", "mean power dissipated by the wheel's modal damping in the window"),
    # kernels.squeal.state: the run's envelope, from the numpy loop and the batch kernels alike
    "state": ("1", "state the case reached: 0 undecided, 1 decaying, 2 growing (at the cap), 3 limit cycle, "
                   "4 irregular, 5 stationary (steady without having grown)"),
    "growth_rate": ("1/s", "growth rate of the F2 envelope in its exponential phase (negative: decaying; 0 for a "
                           "run of fewer than two envelope windows)"),
    "growth_frequency": ("Hz", "frequency of F2 in the exponential phase of its envelope (0: none measured)"),
    "window_start": ("s", "time of the analysis window's first sample"),
    "simulated_time": ("s", "time the case was simulated for (its state decided and its window done, or its cap)"),
}
#: extra attributes of stored metrics (CF flags)
METRIC_ATTRS = {"state": STATE_FLAGS}
# the sound radiated by the wheel (from its modal velocities) and by the rail (upper bound), issue 21
METRICS.update(SOUND_METRICS)
METRICS.update(RAIL_SOUND_METRICS)
METRIC_NAMES = tuple(METRICS)


def _window(x: np.ndarray, n: int) -> np.ndarray:
    x = np.asarray(x, dtype=float)
    if n < 2:
        raise ValueError(f"n = {n!r} is not allowed: the analysis window needs at least 2 samples")
    if len(x) < n:
        raise ValueError(f"history has {len(x)} samples, fewer than the analysis window n = {n}: "
                         "simulate longer or choose a smaller n")
    return x[-n:]


def lateral_force_level(F2, n: int = N_WINDOW) -> float:
    """Lateral force level L_F2 over the last ``n`` samples, dB re 1 N (paper eq. 4.1).

    Returns ``-inf`` for an exactly constant force.
    """
    w = _window(F2, n)
    rms = np.sqrt(np.mean((w - w.mean()) ** 2))
    with np.errstate(divide="ignore"):
        return float(20.0 * np.log10(rms))


def periodogram(x, dt: float) -> tuple[np.ndarray, np.ndarray]:
    r"""Hann-windowed periodogram of every row of ``x`` (..., n), mean removed, one-sided: (frequencies in Hz,
    power spectral density in N^2/Hz per row), bitwise what ``scipy.signal.periodogram(x, 1/dt, "hann",
    detrend="constant")`` returns (``tests/test_batch_threads.py``),

    .. math::
        P_j = \frac{c_j\,\Delta t}{\sum_k w_k^2}\Big|\sum_k w_k (x_k - \bar x) e^{-2\pi i jk/n}\Big|^2,

    :math:`w` the periodic Hann window, :math:`c_j` = 2 but for DC and an even ``n``'s Nyquist bin; its steps
    in scipy's order without the short-time-FFT machinery that scipy 1.17 runs it through (copies of the
    whole batch: 2.5x the time, issue 32).
    """
    x = np.ascontiguousarray(x, dtype=float)
    n = x.shape[-1]
    fs = 1.0 / dt
    win = signal.get_window("hann", n)
    win = win * (1 / np.sqrt(sum(win ** 2) / (1 / fs)))  # scipy's PSD scaling, its Python sum included
    X = fft.rfft((x - np.mean(x, -1, keepdims=True)) * win, n=n, axis=-1)
    P = X.real ** 2 + X.imag ** 2
    P[..., 1:-1 if n % 2 == 0 else None] *= 2  # the bins that stand for a +- pair
    return fft.rfftfreq(n, 1 / fs), P


def spectrum(F2, dt: float, n: int = N_WINDOW) -> tuple[np.ndarray, np.ndarray]:
    """Hann-windowed periodogram of ``F2`` over the last ``n`` samples, mean removed, DC bin dropped:
    (frequencies in Hz, power spectral density in N^2/Hz); :func:`periodogram`."""
    f, P = periodogram(_window(F2, n), dt)
    return f[1:], P[1:]


def spectrum_peak(F2, dt: float, n: int = N_WINDOW) -> tuple[float, float]:
    """(dominant frequency in Hz, tonality in dB) of ``F2`` over the last ``n`` samples (:func:`spectrum`)."""
    f, P = spectrum(F2, dt, n)
    k = int(np.argmax(P))
    med = np.median(P)
    if P[k] <= 0.0:
        return 0.0, 0.0
    tonality = np.inf if med <= 0 else 10.0 * np.log10(P[k] / med)
    return float(f[k]), float(tonality)


def window_metrics(F2, F3, dt, full_slip, contact_open, n_openings: int, n: int = N_WINDOW,
                   level_db: float = SQUEAL_LEVEL_DB, tonality_db: float = SQUEAL_TONALITY_DB,
                   state: int = UNDECIDED) -> dict:
    """The window's metrics of ``METRICS`` from the last ``n`` samples of the histories (tails are enough):
    :func:`window_metrics_many` of one case, as Python scalars.

    ``n_openings`` is the number of contact openings over the whole run (counted by the caller, which
    has seen every step); ``state`` the run's (:mod:`kernels.squeal.state`): a decaying case is quiet.
    """
    def row(x):
        return np.asarray(x, dtype=float)[None]

    out = window_metrics_many(row(F2), row(F3), dt, row(full_slip), row(contact_open), [n_openings], n,
                              level_db, tonality_db, state=[state])
    kind = {"squeal": bool, "loss_of_contact": int}
    return {k: kind.get(k, float)(v[0]) for k, v in out.items()}


def state_metrics(state: int, k_decided: int, envelope, envelope_frequency, M: int, dt: float, n_run: int,
                  n: int = N_WINDOW) -> dict:
    """``state``, ``growth_rate``, ``growth_frequency``, ``window_start``, ``simulated_time`` of a run of
    ``n_run`` steps decided at step ``k_decided`` (-1: never) with the envelope ``envelope`` (ln N per window
    of ``M`` steps) and ``envelope_frequency`` (rad/s), the window its last ``n`` steps
    (:func:`state_metrics_many` of one case, as Python scalars)."""
    out = state_metrics_many([state], [k_decided], np.asarray(envelope, float)[None],
                             np.asarray(envelope_frequency, float)[None], [M], [dt], [n_run], n)
    return {k: (int if k == "state" else float)(v[0]) for k, v in out.items()}


def state_metrics_many(state, k_decided, envelope, envelope_frequency, M, dt, n_run, n: int = N_WINDOW) -> dict:
    """:func:`state_metrics` of many cases, one call of :func:`kernels.squeal.state.growth_many`: ``state``,
    ``k_decided``, ``M`` (steps per envelope window), ``dt`` (s) and ``n_run`` (steps run) one per case,
    ``envelope`` (ln N) and ``envelope_frequency`` (rad/s) (n_cases, n_windows), NaN or anything beyond a
    case's windows (they are not read). Returns each metric as an array over the cases
    (``state`` int, the others float)."""
    state, k_decided, M, n_run = (np.asarray(x, int) for x in (state, k_decided, M, n_run))
    dt = np.asarray(dt, float)
    env = np.asarray(envelope, float)
    if env.ndim != 2 or env.shape[0] != len(state):
        raise ValueError(f"envelope has shape {env.shape}, not allowed: must be ({len(state)}, n_windows)")
    # undecided: every complete window of the run (those the envelope holds)
    n_decided = np.where(k_decided >= 0, (k_decided + 1) // M, np.minimum(n_run // M, env.shape[1]))
    g = growth_many(env, envelope_frequency, state, n_decided, M, dt)
    return {"state": state, "growth_rate": g["rate"], "growth_frequency": g["frequency"],
            "window_start": (n_run - n) * dt, "simulated_time": n_run * dt}


def case_radiation(case):
    """The radiation data of a case's wheel: the shipped default's, or its own section's
    (:func:`kernels.dynamics.wheel_section.case_radiation`)."""
    from ..sound.radiation import default_radiation
    if not case.wheel_identity:
        return default_radiation()
    from ..dynamics.wheel_section import case_radiation as own
    return own(case.wheel_identity)


def sound_metrics(modal_velocity_ms, radiation=None) -> dict:
    """The wheel's sound metrics (:data:`kernels.sound.power.SOUND_METRICS`) of one case from its mean-square
    modal velocities (n_modes,) kg m^2/s^2, in the order of its wheel's modes, and its sound power per
    mode ``sound_power_mode`` (n_modes,) W (:func:`kernels.sound.power.wheel_sound`); ``radiation`` is the
    wheel's radiation data (default: the default wheel's, :func:`case_radiation`). None, or another number
    of modes than the radiation data has (a wheel without modal data): every metric NaN and no
    ``sound_power_mode``."""
    from ..sound.radiation import default_radiation
    rad = default_radiation() if radiation is None else radiation
    if modal_velocity_ms is None or len(modal_velocity_ms) != rad.n_modes:
        return {k: np.nan for k in SOUND_METRICS}
    out = wheel_sound(np.asarray(modal_velocity_ms, float), rad)
    res = {k: float(out[k]) for k in SOUND_METRICS}
    res["sound_power_mode"] = np.asarray(out["W_mode"], float)
    return res


def rail_metrics(case, rail_green, F2, F3, n: int = N_WINDOW) -> dict:
    """The rail's sound metrics (:data:`kernels.sound.rail.RAIL_SOUND_METRICS`, upper bounds) of one case from
    the contact forces over the last ``n`` samples and the rail's Green's function on the case's time grid
    (:func:`rail_metrics_many` of one case)."""
    window = np.column_stack([_window(F2, n), _window(F3, n)])
    return {k: float(v[0]) for k, v in rail_metrics_many(case, rail_green, window[None]).items()}


def rail_metrics_many(case, rail_green, F_windows) -> dict:
    """:data:`kernels.sound.rail.RAIL_SOUND_METRICS` of many cases sharing ``case``'s dynamics
    (:attr:`kernels.params.Case.dynamics_key`: rail model, contact offset, time step) from their windows of
    contact forces ``F_windows`` (n_cases, n, 2) N, directions (2, 3): one call of
    :func:`kernels.sound.rail.rail_sound` (its per-case cost falls tenfold in blocks)."""
    from ..dynamics.rails import rail_for
    out = rail_sound(rail_for(case), rail_green, np.asarray(F_windows, float), case.dt)
    return {k: np.asarray(out[k], float).reshape(len(F_windows)) for k in RAIL_SOUND_METRICS}


def count_openings(contact_open) -> int:
    """Number of closed -> open transitions (a run starting open counts one)."""
    o = np.asarray(contact_open, bool)
    return int(np.count_nonzero(o[1:] & ~o[:-1]) + int(o[0])) if len(o) else 0


# -- many cases at once (the batch path, issue 32): equal to the per-case functions above ---------------

def _windows(name: str, x, n: int, n_cases: int | None = None) -> np.ndarray:
    """The last ``n`` samples of every row of ``x`` (n_cases, n_samples), float."""
    a = np.asarray(x, dtype=float)
    if a.ndim != 2:
        raise ValueError(f"{name} has shape {a.shape}, not allowed: must be (n_cases, n_samples)")
    if n_cases is not None and a.shape[0] != n_cases:
        raise ValueError(f"{name} has {a.shape[0]} cases, not allowed: F2 has {n_cases}")
    if n < 2:
        raise ValueError(f"n = {n!r} is not allowed: the analysis window needs at least 2 samples")
    if a.shape[1] < n:
        raise ValueError(f"{name} has {a.shape[1]} samples, fewer than the analysis window n = {n}: "
                         "simulate longer or choose a smaller n")
    return a[:, -n:]


def spectrum_peaks_many(F2, dt, n: int = N_WINDOW) -> tuple[np.ndarray, np.ndarray]:
    """(dominant frequency in Hz, tonality in dB) per row of ``F2`` (n_cases, n_samples), time step ``dt``
    (s, scalar or one per case): :func:`spectrum_peak` of every case, one
    :func:`periodogram` over the cases of each distinct time step."""
    w = _windows("F2", F2, n)
    dt = np.asarray(dt, dtype=float)
    if dt.ndim and dt.shape != (len(w),):
        raise ValueError(f"dt has shape {dt.shape}, not allowed: must be a scalar or ({len(w)},), one per case")
    dt = np.broadcast_to(dt, (len(w),))
    if not np.all(np.isfinite(dt) & (dt > 0)):
        raise ValueError(f"dt = {dt[~(np.isfinite(dt) & (dt > 0))][0]!r} is not allowed: must be > 0 s")
    f_dom, ton = np.zeros(len(w)), np.zeros(len(w))
    for d in np.unique(dt):
        idx = np.flatnonzero(dt == d)
        f, P = periodogram(w[idx], d)
        f, P = f[1:], P[:, 1:]
        k = np.argmax(P, axis=1)
        peak = P[np.arange(len(idx)), k]
        med = np.median(P, axis=1)
        with np.errstate(divide="ignore", invalid="ignore"):
            t = np.where(med <= 0, np.inf, 10.0 * np.log10(peak / np.where(med <= 0, 1.0, med)))
        quiet = peak <= 0.0
        f_dom[idx] = np.where(quiet, 0.0, f[k])
        ton[idx] = np.where(quiet, 0.0, t)
    return f_dom, ton


def window_metrics_many(F2, F3, dt, full_slip, contact_open, n_openings, n: int = N_WINDOW,
                        level_db: float = SQUEAL_LEVEL_DB, tonality_db: float = SQUEAL_TONALITY_DB,
                        state=None) -> dict:
    """The window metrics (module docstring) of many cases at once: the histories (tails) as
    (n_cases, n_samples) arrays, ``dt`` (s) scalar or one per case, ``n_openings`` and ``state``
    (:mod:`kernels.squeal.state`; None: undecided) one per case; returns each metric as an array over the
    cases (``squeal`` bool, ``loss_of_contact`` int); a case's values do not depend on the others'."""
    w2 = _windows("F2", F2, n)
    m = len(w2)
    w3 = _windows("F3", F3, n, m)
    slip = _windows("full_slip", full_slip, n, m) >= 0.5
    win_open = _windows("contact_open", contact_open, n, m) >= 0.5
    n_open = np.asarray(n_openings)
    if n_open.shape != (m,):
        raise ValueError(f"n_openings has shape {n_open.shape}, not allowed: must be ({m},), one per case")
    rms = np.sqrt(np.mean((w2 - w2.mean(axis=1, keepdims=True)) ** 2, axis=1))
    with np.errstate(divide="ignore"):
        L = 20.0 * np.log10(rms)
    f_dom, ton = spectrum_peaks_many(w2, dt, n)
    state = np.full(m, UNDECIDED) if state is None else np.asarray(state)
    if state.shape != (m,):
        raise ValueError(f"state has shape {state.shape}, not allowed: must be ({m},), one per case")
    return {
        "L_F2": L,
        "dominant_frequency": f_dom,
        "tonality": ton,
        "squeal": (L > level_db) & (ton > tonality_db) & (state != DECAYING),
        "stick_fraction": np.mean(~slip & ~win_open, axis=1),
        "slip_fraction": np.mean(slip & ~win_open, axis=1),
        "loss_of_contact": n_open.astype(int),
        "F2_mean": np.mean(w2, axis=1),
        "F3_mean": np.mean(w3, axis=1),
    }


def sound_metrics_many(modal_velocity_ms, radiation=None) -> dict:
    """:func:`sound_metrics` of many cases of one wheel: ``modal_velocity_ms`` (n_cases, n_modes)
    kg m^2/s^2, NaN where a case has no value for a mode (its finite entries are its modes, as
    :func:`sound_metrics` gets them); ``radiation`` that wheel's radiation data (default: the default
    wheel's). Returns each metric as an array over the cases (NaN for a case without the wheel's modes)
    and ``sound_power_mode`` (n_cases, n_modes of the wheel) W, NaN for those cases; one
    :func:`kernels.sound.power.wheel_sound` call for the cases that have them."""
    from ..sound.radiation import default_radiation
    rad = default_radiation() if radiation is None else radiation
    ms = np.asarray(modal_velocity_ms, dtype=float)
    if ms.ndim != 2:
        raise ValueError(f"modal_velocity_ms has shape {ms.shape}, not allowed: must be (n_cases, n_modes)")
    k = rad.n_modes
    fin = np.isfinite(ms)
    # the cases whose finite entries are exactly the first k columns
    ok = (fin.sum(axis=1) == k) & (fin[:, :k].all(axis=1) if ms.shape[1] >= k else False)
    out = {name: np.full(len(ms), np.nan) for name in SOUND_METRICS}
    out["sound_power_mode"] = np.full((len(ms), k), np.nan)
    if np.any(ok):
        res = wheel_sound(ms[ok, :k], rad)
        for name in SOUND_METRICS:
            out[name][ok] = res[name]
        out["sound_power_mode"][ok] = res["W_mode"]
    return out
