r"""The state a case reaches, decided from the envelope of its lateral force while it runs (issue 25).

A fixed simulated time reports the growth phase of every case that has not saturated by then, and that
phase depends on the duration, the seed and the step (measured: μ = 0.3, γ2 = −0.01 shows 31.9 dB at 0.5 s
and a 43.4 dB limit cycle from 0.65 s). So every case runs until its **state** is decided, and its metrics
are taken over the window that follows the decision.

The envelope
    The force change from the static state, :math:`x_k = F_{2,k} - F_2^s` (the seed included), is cut
    into windows of :math:`M` = round(``ENVELOPE_WINDOW`` / Δt) steps. Per window :math:`j`

    .. math::
        a_j = \tfrac12 \ln\big(\overline{x^2} - \bar x^2\big), \qquad
        \omega_j = \frac{\pi\,(n_j - 1)}{(t_{j,\mathrm{last}} - t_{j,\mathrm{first}})\,\Delta t},

    the log of the rms about the window mean (N; :math:`20 a_j/\ln 10` is the window's L_F2) and the
    window's angular frequency from its :math:`n_j` zero crossings, each at the step
    :math:`t = k - 1 + x_{k-1}/(x_{k-1} - x_k)` linearly interpolated between samples of opposite sign (0
    where a window has fewer than two; a step across zero smaller than ``CROSSING_JUMP`` is round-off, not a
    crossing). Successive zero crossings of a sinusoid about the static state,
    growing or decaying alike, are half a period apart, so the estimate is exact up to the interpolation
    (:math:`(\omega\Delta t)^2/12` of a step at each end: 6e-5 at 2.2 kHz); for a mixture it is the
    frequency of the largest component wherever that one's amplitude exceeds the others' sum (their
    crossings are its crossings, moved). The growth phase it is read in oscillates about the static state;
    a saturated window whose mean has moved further than its amplitude has no crossings. A power-weighted
    estimate (the lag-one correlation, used before) is pulled up by the faint high modes the seed leaves
    ringing: it read 469-533 Hz for the 445 Hz mode growing on the 3 x 3 grid.
    Both are accumulated step by step in the same order by the numpy loop and the batch kernels.

The decision, at the end of every window from the ``STATE_WINDOWS``-th on, from the least-squares line
through the last ``STATE_WINDOWS`` values :math:`a_j` (rate :math:`r`, 1/s, and rms residual, dB):

* **decaying** (1): :math:`r < -` ``FLAT_RATE`` on a smooth line (residual :math:`\le` ``FLAT_SPREAD_DB``:
  one mode's decay), no earlier than window ``2 STATE_WINDOWS`` (the first line would span the seed's fast
  transient, under which a growing mode can hide: measured at μ = 0.3, γ2 = −0.01, which falls 25 dB in
  50 ms and then grows), and the level at least ``DECAY_DROP_DB`` below the largest window so far; or,
  from the same window on, fallen below ``QUIET_FLOOR_DB`` (numerical silence, where round-off makes the
  line rough);
* **limit cycle** (3): the envelope is flat (:math:`|r| \le` ``FLAT_RATE``) and smooth (residual
  :math:`\le` ``FLAT_SPREAD_DB``) after it has grown at least ``GROWN_DB`` above its lowest window: a
  saturated, periodic oscillation;
* **irregular** (4): grown, not smooth, and no longer rising or falling on average (the means of the last
  two ``STATE_WINDOWS`` windows within ``IRREGULAR_BAND_DB``; a rough envelope's line is too noisy to be
  flat) for ``IRREGULAR_WINDOWS`` windows in a row;
* **stationary** (5): flat and smooth without having grown ``GROWN_DB`` above its lowest window, from window
  ``2 STATE_WINDOWS`` on, for ``STATIONARY_WINDOWS`` windows in a row: an oscillation at a constant level
  that never grew out of the seed's, either a limit cycle saturated at a small amplitude (measured: implicit
  CONTACT at μ = 0.6, γ2 = −0.01, linearly unstable at 5.5 1/s, flat at −9.7 dB, 0.3 N rms, from 0.5 s to
  the 3 s cap) or lightly damped modes ringing slower than ``FLAT_RATE``, which the envelope cannot tell
  apart. Both are steady; the level decides the verdict as for a limit cycle;
* at the cap (the case's ``duration`` less its analysis window) an undecided case is classified from its
  last line: **growing** (2) where :math:`r >` ``FLAT_RATE`` (the cap was too short: never called quiet),
  decaying where :math:`r < -` ``FLAT_RATE``, limit cycle or irregular by the residual where it is flat
  after growing; flat without having grown for fewer than ``STATIONARY_WINDOWS`` windows it stays
  **undecided** (0), which no verdict calls quiet either.

After the decision at step :math:`k_d` the case runs ``n_window`` steps more, the analysis window of every
metric (:mod:`kernels.squeal.metrics`), and stops (``Case.run_until = "decided"``); with
``run_until = "duration"`` (the paper's fixed-time protocol) it runs to ``duration`` and is classified at
the cap.

The growth rate and frequency (:func:`growth`) are read afterwards from the stored envelope: the slope of
:math:`a_j` over the exponential phase (from ``EXP_START_DB`` above the envelope's lowest window before
saturation, ``EXP_START_DB``, to ``EXP_END_DB`` below the saturated level), the frequency the median of
:math:`\omega_j` over the upper half of that phase; for a decaying case the decision line's slope.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: envelope window, s: five periods of the (2, 0) wheel mode at 445 Hz, ten of its 889 Hz harmonic
ENVELOPE_WINDOW = 0.012
#: windows of the line the decision is read from (about 0.1 s)
STATE_WINDOWS = 8
#: |rate| below which the envelope counts as flat, 1/s (0.1 dB per window; the slowest growth measured on
#: the 3 x 3 grid is 11.7 1/s, a lightly damped wheel mode alone decays at 2 pi 445 Hz 1e-4 = 0.28 1/s)
FLAT_RATE = 1.0
#: rms residual of the decision line below which a flat envelope is a limit cycle, dB
FLAT_SPREAD_DB = 0.5
#: growth above the envelope's lowest window before a flat envelope counts as saturated, dB
GROWN_DB = 10.0
#: drop below the largest window before a falling envelope counts as decayed, dB
DECAY_DROP_DB = 20.0
#: consecutive saturated but rough decision windows that make a case irregular
IRREGULAR_WINDOWS = 3 * STATE_WINDOWS
#: largest change between the means of the last two spans of STATE_WINDOWS windows of a saturated rough
#: envelope, dB (+-3 dB random window levels: 0.85 dB rms; growth at 11.7 1/s: 10 dB)
IRREGULAR_BAND_DB = 3.0
#: consecutive flat, smooth, ungrown decision windows that make a case stationary (0.48 s): long enough that a
#: mode growing at the slowest rate measured on the 3 x 3 grid (11.7 1/s) under ringing modes up to 48 dB
#: above it surfaces within the span and tilts the line (the count restarts), short enough to spare a
#: CONTACT case flat from 0.5 s the 2.5 s to its cap (1849 s of CPU)
STATIONARY_WINDOWS = 40
#: the exponential phase starts this far above the envelope's trough (the lightly damped modes the seed
#: set ringing are 10 dB below the growing one there) and ends this far below the saturated level (where a
#: smooth saturation, amplitude A of A_s, has slowed the growth by (A/A_s)^p: 1 % for p = 4), dB
EXP_START_DB = 10.0
EXP_END_DB = 10.0
#: a level below this is numerical silence, dB re 1 N (1e-5 N rms: far below anything audible, far above
#: the round-off of a 20 kN creep force, -154 dB); the growth of a decaying case is fitted above it
QUIET_FLOOR_DB = -100.0
#: smallest step across zero that counts as a crossing, N (-130 dB re 1 N: eight times the round-off of a
#: 20 kN creep force, -154 dB, so that a case decayed to numerical silence, whose force change is round-off
#: around zero, has no frequency; 30 dB below QUIET_FLOOR_DB, so that anything audible keeps its crossings)
CROSSING_JUMP = 10.0 ** (-130.0 / 20.0)
#: floor of a window's variance, N^2 (-300 dB: an exactly constant force has no logarithm)
VAR_FLOOR = 1e-30

#: dB per neper of amplitude
DB = 20.0 / math.log(10.0)

UNDECIDED, DECAYING, GROWING, LIMIT_CYCLE, IRREGULAR, STATIONARY = 0, 1, 2, 3, 4, 5
#: state code -> name (CF flag_meanings)
STATE_NAMES = ("undecided", "decaying", "growing", "limit_cycle", "irregular", "stationary")
#: the store's attributes of the ``state`` variable
STATE_FLAGS = {"flag_values": list(range(len(STATE_NAMES))), "flag_meanings": " ".join(STATE_NAMES)}


def envelope_steps(dt: float) -> int:
    """Steps per envelope window, round(``ENVELOPE_WINDOW`` / dt), at least 2."""
    return max(2, int(round(ENVELOPE_WINDOW / dt)))


def envelope_windows(n_steps: int, dt: float) -> int:
    """Complete envelope windows a run of ``n_steps`` steps of ``dt`` s can hold, n_steps // envelope_steps(dt):
    the width of a case's stored envelope at its cap (the store's ``envelope_window`` dimension)."""
    return int(n_steps) // envelope_steps(dt)


def envelope_level_db(a) -> np.ndarray:
    r"""The envelope ``a`` (ln N per window, module docstring) as a level, :math:`L_j = 20 a_j / \ln 10`
    = 20 log10(rms), dB re 1 N (the reference of every level here, e.g. ``QUIET_FLOOR_DB``); NaN stays NaN."""
    return np.asarray(a, float) * DB


def crossing_frequency(n: int, t_first: float, t_last: float, dt: float) -> float:
    r"""A window's angular frequency from its ``n`` level crossings, the first and last at steps ``t_first``
    and ``t_last`` (module docstring): :math:`\pi (n - 1) / ((t_{last} - t_{first}) \Delta t)`, rad/s; 0.0
    with fewer than two."""
    return math.pi * (n - 1) / ((t_last - t_first) * dt) if n >= 2 and t_last > t_first else 0.0


def fit_line(a) -> tuple[float, float]:
    r"""Least-squares line through ``a`` (equally spaced windows): (slope per window, rms residual), both in
    the units of ``a``; the closed form the kernels use, :math:`b = \sum (j - \bar j) a_j / \sum (j - \bar j)^2`."""
    a = [float(x) for x in a]
    K = len(a)
    jb = 0.5 * (K - 1)
    sxx = K * (K * K - 1) / 12.0
    am = 0.0  # sums in order, as the kernels add them
    for x in a:
        am += x
    am /= K
    b = 0.0
    for i, x in enumerate(a):
        b += (i - jb) * x
    b /= sxx
    r2 = 0.0
    for i, x in enumerate(a):
        res = x - am - b * (i - jb)
        r2 += res * res
    return b, math.sqrt(r2 / K)


def classify(b: float, spread: float, drift: float, a_j: float, a_min: float, a_max: float, rough: int,
             calm: int, n_windows: int, M: int, dt: float, at_cap: bool) -> tuple[int, int, int]:
    """The decision at the end of window ``n_windows - 1`` (module docstring): ``(state, rough, calm)`` from
    the last line's slope ``b`` (nepers per window) and residual ``spread`` (nepers), the change ``drift``
    between the means of the last two spans of windows (nepers; inf before there are two), the window's level
    ``a_j``, the lowest and largest levels so far and the counts of rough saturated (``rough``) and of flat
    ungrown (``calm``) windows before it. ``at_cap``: the last chance. The batch kernels implement the same
    rules (:mod:`kernels.batch.common`)."""
    rate = b / (M * dt)
    flat = abs(rate) <= FLAT_RATE
    smooth = spread * DB <= FLAT_SPREAD_DB
    if rate < -FLAT_RATE and (at_cap or (n_windows >= 2 * STATE_WINDOWS and (a_max - a_j) * DB >= DECAY_DROP_DB
                                         and (smooth or a_j * DB <= QUIET_FLOOR_DB))):
        return DECAYING, 0, 0
    grown = (a_j - a_min) * DB >= GROWN_DB
    if flat and grown and smooth:
        return LIMIT_CYCLE, 0, 0
    if grown and not smooth and abs(drift) * DB <= IRREGULAR_BAND_DB:
        rough += 1
        if at_cap or rough >= IRREGULAR_WINDOWS:
            return IRREGULAR, rough, 0
        return UNDECIDED, rough, 0
    if flat and smooth and not grown and n_windows >= 2 * STATE_WINDOWS:
        calm += 1
        return (STATIONARY if calm >= STATIONARY_WINDOWS else UNDECIDED), 0, calm
    if at_cap and rate > FLAT_RATE:
        return GROWING, 0, 0
    return UNDECIDED, 0, 0


class StateMonitor:
    """The envelope and the decision of one case, step by step (the numpy loop's; module docstring).

    Parameters
    ----------
    dt : float
        Time step, s.
    n_steps : int
        The cap: the case's steps (``Case.n_steps``).
    n_window : int
        Steps of the analysis window after the decision.
    decide : bool
        Stop once decided (``Case.run_until == "decided"``); else run to the cap and classify there.
    """

    def __init__(self, dt: float, n_steps: int, n_window: int, decide: bool = True):
        self.dt, self.n_steps, self.n_window, self.decide = float(dt), int(n_steps), int(n_window), bool(decide)
        self.M = envelope_steps(dt)
        self.k_cap = self.n_steps - self.n_window - 1  # last step the decision may be taken at
        self.stop = self.n_steps
        self.k_decided = -1
        self.state = UNDECIDED
        self.a, self.w = [], []
        self._s1 = self._s2 = self._prev = 0.0
        self._nc, self._tc0, self._tc1 = 0, 0.0, 0.0  # crossings of the window: count, first, last (steps)
        self._cnt = 0
        self._rough = self._calm = 0
        self._amin, self._amax = math.inf, -math.inf

    def _drift(self) -> float:
        """Mean of the last STATE_WINDOWS levels less the mean of the STATE_WINDOWS before, sums in order."""
        K = STATE_WINDOWS
        if len(self.a) < 2 * K:
            return math.inf
        s_new = s_old = 0.0
        for i in range(K):
            s_new += self.a[-K + i]
            s_old += self.a[-2 * K + i]
        return (s_new - s_old) / K

    def step(self, k: int, x: float) -> bool:
        """Take step ``k``'s force change ``x`` (N); True when the decision was taken at this step (the
        analysis window starts at the next step and the run stops at :attr:`stop`)."""
        x = float(x)
        self._s1 += x
        self._s2 += x * x
        y0 = self._prev
        if k > 0 and (y0 < 0.0) != (x < 0.0) and abs(y0 - x) > CROSSING_JUMP:
            tc = (k - 1) + y0 / (y0 - x)
            if self._nc == 0:
                self._tc0 = tc
            self._tc1 = tc
            self._nc += 1
        self._prev = x
        self._cnt += 1
        decided_now = False
        if self._cnt == self.M:
            M = float(self.M)
            mean = self._s1 / M
            var = max(self._s2 / M - mean * mean, VAR_FLOOR)
            a = 0.5 * math.log(var)
            self.a.append(a)
            self.w.append(crossing_frequency(self._nc, self._tc0, self._tc1, self.dt))
            self._amin, self._amax = min(self._amin, a), max(self._amax, a)
            self._s1 = self._s2 = 0.0
            self._nc = 0
            self._cnt = 0
            if self.state == UNDECIDED and self.decide and len(self.a) >= STATE_WINDOWS and k < self.k_cap:
                b, spread = fit_line(self.a[-STATE_WINDOWS:])
                self.state, self._rough, self._calm = classify(b, spread, self._drift(), a, self._amin, self._amax,
                                                               self._rough, self._calm, len(self.a), self.M,
                                                               self.dt, False)
                decided_now = self.state != UNDECIDED
        if self.state == UNDECIDED and k == self.k_cap:
            n = min(STATE_WINDOWS, len(self.a))
            if n >= 2:
                b, spread = fit_line(self.a[-n:])
                self.state, self._rough, self._calm = classify(b, spread, self._drift(), self.a[-1], self._amin,
                                                               self._amax, self._rough, self._calm, len(self.a),
                                                               self.M, self.dt, True)
            decided_now = True
        if decided_now:
            self.k_decided = k
            self.stop = k + 1 + self.n_window
        return decided_now


@dataclass(frozen=True)
class Growth:
    """Growth of a case's envelope (:func:`growth`): ``rate`` 1/s (negative: decaying), ``frequency`` Hz,
    ``first``, ``last``: the windows fitted (inclusive; -1 when none)."""

    rate: float
    frequency: float
    first: int = -1
    last: int = -1


def growth(a, w, state: int, n_decided: int, M: int, dt: float) -> Growth:
    """Growth rate and frequency from the envelope ``a`` (ln rms per window) and ``w`` (rad/s per window) of a
    case whose state ``state`` was decided after ``n_decided`` complete windows (module docstring):
    :func:`growth_many` of one case.

    A decaying, stationary or undecided case, and one whose exponential phase has fewer than three windows, gets the line
    through its last ``STATE_WINDOWS`` windows above ``QUIET_FLOOR_DB`` (with fewer than two there, the rate
    at which the seed's window falls to that floor in one window: it decays at least that fast); a run of
    fewer than two windows has none: 0.0 and 0.0 (the store reads NaN as a lost result)."""
    a = np.asarray(a, float)[:n_decided]
    w = np.asarray(w, float)[:n_decided]
    g = growth_many(a[None], w[None], [state], [len(a)], M, dt)
    return Growth(float(g["rate"][0]), float(g["frequency"][0]), int(g["first"][0]), int(g["last"][0]))


def growth_many(a, w, state, n_decided, M, dt) -> dict:
    r""":func:`growth` of many cases at once (issue 32: case by case it was the largest serial part of the
    metrics after a batch kernel).

    Per case the windows fitted are chosen as :func:`growth` describes; the rate is the least-squares slope
    through them, in closed form,

    .. math::
        r = \frac{\sum_{j}(j - \bar j)(a_j - \bar a)}{T\sum_{j}(j - \bar j)^2}, \qquad T = M\Delta t,

    (``np.polyfit`` before: the same line solved by SVD, equal to round-off, about 1e-15 of the envelope's
    level per window), the frequency the median of the measured (> 0) window frequencies, as :func:`growth`.

    Parameters
    ----------
    a, w : (n_cases, n_windows) float
        Envelope, ln N, and window frequency, rad/s, per window (entries from ``n_decided`` on are ignored).
    state : (n_cases,) int
        State codes (module constants).
    n_decided : (n_cases,) int
        Complete windows at the decision (<= n_windows).
    M : int or (n_cases,) int
        Steps per envelope window.
    dt : float or (n_cases,) float
        Time step, s.

    Returns
    -------
    dict of (n_cases,) arrays: ``rate`` 1/s, ``frequency`` Hz, ``first``, ``last`` (the windows fitted,
    inclusive; -1 when none).
    """
    a = np.asarray(a, float)
    w = np.asarray(w, float)
    if a.ndim != 2 or w.shape != a.shape:
        raise ValueError(f"a has shape {a.shape} and w {w.shape}, not allowed: must be equal (n_cases, n_windows)")
    n, J = a.shape
    if J == 0:
        return {"rate": np.zeros(n), "frequency": np.zeros(n), "first": np.full(n, -1), "last": np.full(n, -1)}
    state = np.broadcast_to(np.asarray(state, int), (n,))
    nd = np.broadcast_to(np.asarray(n_decided, int), (n,))
    if np.any((nd < 0) | (nd > J)):
        raise ValueError(f"n_decided = {nd[(nd < 0) | (nd > J)][0]} is not allowed: must be in 0..{J} (windows)")
    T = np.broadcast_to(np.asarray(M) * np.asarray(dt, float), (n,))
    j = np.arange(J)
    valid = j < nd[:, None]
    with np.errstate(invalid="ignore"):
        A = np.where(valid, a, np.nan)  # NaN compares False: the windows after the decision drop out
        audible = A * DB > QUIET_FLOOR_DB
    # the last STATE_WINDOWS audible windows: those with at most STATE_WINDOWS audible ones from them on
    from_end = np.cumsum(audible[:, ::-1], axis=1)[:, ::-1]
    last = audible & (from_end <= STATE_WINDOWS)
    n_last = last.sum(axis=1)

    # the exponential phase of the grown cases (limit cycle, irregular, growing)
    grown = np.isin(state, (LIMIT_CYCLE, IRREGULAR, GROWING)) & (nd >= 2) & (n_last >= 2)
    sat = np.full(n, np.inf)  # growing: no saturation, the phase runs to the end
    saturated = grown & (state != GROWING)
    L = np.minimum(nd, STATE_WINDOWS)
    for length in np.unique(L[saturated]):  # np.mean of the last windows, as one case's (rows of one length)
        rows = np.flatnonzero(saturated & (L == length))
        cols = nd[rows, None] - length + np.arange(length)
        sat[rows] = np.take_along_axis(a[rows], cols, axis=1).mean(axis=1)
    hi = sat - EXP_END_DB / DB
    # saturation is reached after the trough before the decision line: the seed's window itself may lie within
    # EXP_END_DB of a low limit cycle (mu = 0.4, gy = -0.007: seed 14.8 dB, limit cycle 25 dB), and taking it
    # as the saturation left no exponential phase (0.95 1/s stored against 10.4 linear)
    trough = np.where(j < np.maximum(nd - STATE_WINDOWS, 1)[:, None], A, np.inf).argmin(axis=1)
    with np.errstate(invalid="ignore"):
        reach = (A >= hi[:, None]) & (j > trough[:, None])
    i_sat = np.where(reach.any(axis=1), reach.argmax(axis=1), nd - 1)
    before = j <= i_sat[:, None]
    i_min = np.where(before & valid, A, np.inf).argmin(axis=1)
    lo = a[np.arange(n), i_min] + EXP_START_DB / DB
    phase = before & (j >= i_min[:, None])
    with np.errstate(invalid="ignore"):
        idx = phase & (A >= lo[:, None]) & (A <= hi[:, None])
    idx = np.where((idx.sum(axis=1) < 3)[:, None], phase, idx)
    grown &= idx.sum(axis=1) >= 3
    fit = np.where(grown[:, None], idx, last)
    k = fit.sum(axis=1)
    # the frequency where the growing mode dominates most: the upper half of the phase (near the trough the
    # crossings are those of the ringing modes it outgrows)
    top = idx & (np.cumsum(idx, axis=1) > (idx.sum(axis=1) // 2)[:, None])
    freq_windows = np.where(grown[:, None], top, last)

    with np.errstate(invalid="ignore", divide="ignore"):
        jm = _row_sums(fit * j) / k
        am = _row_sums(np.where(fit, A, 0.0)) / k
        dj = np.where(fit, j - jm[:, None], 0.0)
        rate = _row_sums(dj * np.where(fit, A - am[:, None], 0.0)) / _row_sums(dj * dj) / T
    frequency = _frequency_many(np.where(freq_windows, w, np.nan))
    first = np.where(k > 0, fit.argmax(axis=1), -1)
    final = np.where(k > 0, J - 1 - fit[:, ::-1].argmax(axis=1), -1)

    # silent from the second window on: it decays at least this fast (the fall from the seed's window to the floor)
    silent = (nd >= 2) & (n_last < 2)
    rate = np.where(silent, (QUIET_FLOOR_DB / DB - a[:, 0]) / T, rate)
    frequency = np.where(silent, _frequency_many(w[:, :1]), frequency)
    first, final = np.where(silent, 0, first), np.where(silent, 0, final)
    short = nd < 2  # no envelope to fit
    return {"rate": np.where(short, 0.0, rate), "frequency": np.where(short, 0.0, frequency),
            "first": np.where(short, -1, first), "last": np.where(short, -1, final)}


def _row_sums(x) -> np.ndarray:
    """Sums along the rows of ``x`` (n_cases, n), left to right: the zeros that pad a row add nothing
    exactly, so a case's sum does not depend on the width of the array, i.e. on the other cases of the
    batch (``x.sum(axis=1)`` adds in blocks of 8 whose bounds move with the width)."""
    return np.cumsum(x, axis=1)[:, -1]


def _frequency_many(w) -> np.ndarray:
    """Per row of ``w`` (n_cases, n) rad/s, NaN: not taken, the median of the windows' frequencies that were
    measured (> 0), Hz; 0.0 where none was. The median as ``np.median`` takes it (the middle value, or the
    mean of the middle two), row by row."""
    if w.shape[1] == 0:
        return np.zeros(len(w))
    with np.errstate(invalid="ignore"):
        s = np.sort(np.where(w > 0, w, np.nan), axis=1)  # NaN last
    c = np.count_nonzero(np.isfinite(s), axis=1)
    r = np.arange(len(s))
    lower, upper = s[r, np.maximum((c - 1) // 2, 0)], s[r, c // 2]
    mid = np.where(c % 2 == 1, lower, (lower + upper) / 2)
    return np.where(c > 0, mid / (2 * np.pi), 0.0)


def state_name(code) -> str:
    """The name of a state code (NaN: 'missing')."""
    try:
        return STATE_NAMES[int(code)]
    except (ValueError, IndexError, TypeError):
        return "missing"
